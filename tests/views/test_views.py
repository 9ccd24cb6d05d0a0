"""The meshcat views without a browser: the geometry, the camera framing, the floor, the
tool path, the HTML pages' content and the live view's server life cycle.
(``test_views_browser.py`` renders the pages; ``test_views_meshcat.py`` holds the
checks on the meshcat release the views rely on.)"""

from __future__ import annotations

import dataclasses
import math
import re
import subprocess
import sys
import urllib.request
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import views_pages

from pdg_pin import ModelError, PdgWarning, load_robot
from pdg_pin.exceptions import InputError
from pdg_pin.views import (
    DEFAULT_FPS,
    LiveView,
    animation_html,
    export_html,
    frame_camera,
    report_html,
    visual_model,
)
from pdg_pin.views import camera as cam
from pdg_pin.views.geometry import TOOL_FRAMES, swept_points, tool_path
from pdg_pin.views.motion import animation_frames, playback_rate, rest_configuration

#: Seconds a server may take to exit after its parent was killed: it gets SIGTERM at
#: once; this only bounds the wait on a loaded machine.
ORPHAN_WAIT_S = 30.0
#: Slack on projected coordinates [normalised device units]: the fits bisect to 2^-50.
NDC_TOL = 1e-6


def _sweep(robot, duration: float = 2.0, samples: int = 201):
    """A hand-made joint sweep: every joint from 0 to 0.8 rad and back, (t, x)."""
    t = np.linspace(0.0, duration, samples)
    x = 0.8 * np.sin(np.pi * t / duration)[:, None] * np.ones(robot.n)
    return t, x


def test_import_starts_no_server_and_imports_no_meshcat():
    code = "import sys, pdg_pin; print('meshcat' in sys.modules, 'zmq' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


# ----------------------------------------------------------------------------- geometry


def test_visual_model_of_shipped_and_mesh_robots_is_built_once(planar2, ur5):
    geometry = visual_model(planar2)
    assert geometry.ngeoms == 4  # a cylinder and a sphere per link (tools/generate_models.py)
    assert {o.parentJoint for o in geometry.geometryObjects} == {1, 2}
    assert visual_model(planar2) is geometry  # cached per Robot
    meshes = visual_model(ur5)
    assert meshes.ngeoms == ur5.n + 1  # base + one mesh per link
    assert all(Path(o.meshPath).is_file() for o in meshes.geometryObjects)
    copy = dataclasses.replace(planar2)  # another Robot: its own geometry
    assert visual_model(copy) is not geometry and visual_model(copy).ngeoms == 4


def test_locked_joint_geometry_matches_full_model(planar2):
    """The geometry of a robot with a locked joint, placed on its reduced model, sits at
    q1 where the full model's sits at (q1, locked)."""
    locked_value = 0.7
    reduced = load_robot("planar2", lock={"joint2": locked_value})
    geometry = visual_model(reduced)
    assert reduced.n == 1 and geometry.ngeoms == 4
    full_geometry = visual_model(planar2)
    q1 = 0.3
    placements = []
    for robot, geom, q in ((reduced, geometry, [q1]), (planar2, full_geometry, [q1, locked_value])):
        data, gdata = robot.model.createData(), pin.GeometryData(geom)
        pin.forwardKinematics(robot.model, data, np.array(q))
        pin.updateGeometryPlacements(robot.model, data, geom, gdata)
        placements.append({o.name: gdata.oMg[k].homogeneous for k, o in enumerate(geom.geometryObjects)})
    for name, transform in placements[1].items():
        np.testing.assert_allclose(placements[0][name], transform, atol=1e-12)


def _with_missing_mesh(planar2) -> str:
    return re.sub(
        r'<geometry><sphere radius="[^"]*"/></geometry>',
        '<geometry><mesh filename="package://nowhere/ball.stl"/></geometry>',
        planar2.urdf.text,
        count=1,
    )


def test_missing_mesh_is_dropped_by_the_intake_and_the_rest_drawn(planar2, tmp_path):
    path = tmp_path / "planar2_mesh.urdf"
    path.write_text(_with_missing_mesh(planar2))
    with pytest.warns(PdgWarning, match="nowhere/ball.stl"):
        robot = load_robot(path)
    with warnings.catch_warnings():
        warnings.simplefilter("error", PdgWarning)
        assert visual_model(robot).ngeoms == 3


def test_a_mesh_pinocchio_cannot_find_is_a_model_error(planar2):
    """The views trust the intake's resolution: a mesh that reaches Pinocchio unresolved
    (a Robot made by hand around the intake) is an error naming it, not a retry."""
    import defusedxml.ElementTree as DET

    text = _with_missing_mesh(planar2)
    robot = dataclasses.replace(planar2, urdf=dataclasses.replace(planar2.urdf, text=text, root=DET.fromstring(text)))
    with pytest.raises(ModelError, match="visual geometry of planar2"):
        visual_model(robot)


def test_relative_mesh_path_is_found(tmp_path, planar2):
    """A mesh named relative to the URDF's folder (here a one-triangle STL) is drawn."""
    import struct

    (tmp_path / "meshes").mkdir()
    with open(tmp_path / "meshes" / "tri.stl", "wb") as f:
        f.write(b"\0" * 80 + struct.pack("<I", 1) + struct.pack("<12fH", 0, 0, 1, 0, 0, 0, 0.1, 0, 0, 0, 0.1, 0, 0))
    text = re.sub(
        r'<geometry><sphere radius="[^"]*"/></geometry>',
        '<geometry><mesh filename="meshes/tri.stl"/></geometry>',
        planar2.urdf.text,
        count=1,
    )
    (tmp_path / "arm.urdf").write_text(text)
    robot = load_robot(tmp_path / "arm.urdf")
    paths = [o.meshPath for o in visual_model(robot).geometryObjects]
    assert str(tmp_path / "meshes" / "tri.stl") in paths


def test_tool_path_of_the_planar_arm_is_its_tip(planar2):
    """planar2 has no tool frame: the traced point is its last link's tip mass, at
    (l1 cos q1 + l2 cos(q1 + q2), l1 sin q1 + l2 sin(q1 + q2)) in the y-z plane."""
    rng = np.random.default_rng(0)
    x = rng.uniform(-math.pi, math.pi, size=(20, 2))
    q = np.array([planar2.configuration(xi) for xi in x])
    path = tool_path(planar2.model, q)
    l1, l2 = 0.2, 0.18  # paper Table 1
    y = l1 * np.cos(x[:, 0]) + l2 * np.cos(x[:, 0] + x[:, 1])
    z = l1 * np.sin(x[:, 0]) + l2 * np.sin(x[:, 0] + x[:, 1])
    np.testing.assert_allclose(path, np.column_stack([np.zeros(20), y, z]), atol=1e-12)


def test_tool_path_of_ur5_is_its_tool0_frame(ur5):
    q = np.array([ur5.configuration(xi) for xi in _sweep(ur5, samples=11)[1]])
    data = ur5.model.createData()
    frame = ur5.model.getFrameId("tool0")
    expected = []
    for qk in q:
        pin.framesForwardKinematics(ur5.model, data, qk)
        expected.append(data.oMf[frame].translation.copy())
    np.testing.assert_allclose(tool_path(ur5.model, q), expected, atol=1e-12)


def test_tool_path_of_panda_is_its_hand_tcp_frame():
    """panda has no frame of :data:`TOOL_FRAMES`; its ``panda_hand_tcp`` (a name ending in
    ``_tcp``) is traced, between the fingers, not a finger's origin (the last joint)."""
    with pytest.warns(PdgWarning, match="follows its master"):  # finger 2 mimics finger 1
        panda = load_robot("panda")
    assert not any(panda.model.existFrame(name) for name in TOOL_FRAMES)
    q = np.array([panda.configuration(xi) for xi in _sweep(panda, samples=11)[1]])
    data = panda.model.createData()
    tcp, finger = panda.model.getFrameId("panda_hand_tcp"), panda.model.getFrameId("panda_rightfinger")
    expected, fingers = [], []
    for qk in q:
        pin.framesForwardKinematics(panda.model, data, qk)
        expected.append(data.oMf[tcp].translation.copy())
        fingers.append(data.oMf[finger].translation.copy())
    path = tool_path(panda.model, q)
    np.testing.assert_allclose(path, expected, atol=1e-12)
    # the TCP lies 4.5 cm from the finger frame (2 cm: a margin that no rounding reaches)
    assert np.min(np.linalg.norm(path - np.array(fingers), axis=1)) > 0.02


# ----------------------------------------------------------------------------- camera


@pytest.mark.parametrize("name", ["planar2", "planar6", "ur5"])
def test_framing_centres_the_swept_volume_and_fills_the_view(name, request):
    """Every swept point projects inside the view; the projection is centred, and spans
    FILL of the width or the height (whichever binds) at the nominal aspect."""
    robot = request.getfixturevalue(name)
    q = np.array([robot.configuration(xi) for xi in _sweep(robot)[1]])
    framing = frame_camera(robot, q)
    ndc = cam.project(swept_points(robot, q), framing.target, framing.position, aspect=cam.NOMINAL_ASPECT)
    lo, hi = ndc.min(axis=0), ndc.max(axis=0)
    assert np.all(hi <= cam.FILL + NDC_TOL) and np.all(lo >= -cam.FILL - NDC_TOL), (lo, hi)
    np.testing.assert_allclose(lo + hi, 0.0, atol=1e-6)  # centred
    assert max(hi) == pytest.approx(cam.FILL, abs=1e-6)  # the binding dimension is filled


def test_fit_distance_at_other_aspects_keeps_the_points_in_view(ur5):
    """The distance refit a page does at its own aspect (fit.js mirrors fit_distance)."""
    _, x = _sweep(ur5)
    framing = frame_camera(ur5, [ur5.configuration(xi) for xi in x])
    for aspect in (0.6, 1.0, 1.75, 3.0):
        d = cam.fit_distance(framing.points - framing.target, framing.direction, aspect=aspect)
        ndc = cam.project(framing.points, framing.target, framing.target + framing.direction * d, aspect=aspect)
        assert np.max(np.abs(ndc)) == pytest.approx(cam.FILL, abs=1e-6), aspect


def _one_joint_urdf(tmp_path) -> Path:
    path = tmp_path / "pendulum.urdf"
    path.write_text("""<?xml version="1.0"?>
<robot name="pendulum">
  <link name="base"/>
  <joint name="hinge" type="revolute">
    <parent link="base"/><child link="arm"/>
    <origin xyz="0 0 0.5" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-3.14" upper="3.14" effort="50" velocity="5"/>
  </joint>
  <link name="arm">
    <inertial><origin xyz="0 0.3 0"/><mass value="1"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0.15 0" rpy="-1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.02" length="0.3"/></geometry></visual>
  </link>
</robot>
""")
    return path


def test_one_joint_robot_exports_and_is_seen_along_its_axis(tmp_path):
    """nv = 1: Pinocchio's joint Jacobian comes back with shape (6,), not (6, 1)."""
    robot = load_robot(_one_joint_urdf(tmp_path))
    direction = cam.view_direction(robot.model)
    assert direction[0] == pytest.approx(math.cos(cam.PLANAR_ELEVATION))  # along the +x axis, tilted up
    t = np.linspace(0.0, 1.0, 11)
    out = export_html(robot, t, np.outer(t, [1.0]), tmp_path / "pendulum.html", qd=[1.0])
    commands = views_pages.commands(out.read_text(encoding="utf-8"))
    assert any(c["type"] == "set_animation" for c in commands)


def test_view_direction_of_a_horizontal_planar_arm_is_from_above(tmp_path):
    """An arm whose axes are all vertical (a SCARA-like plane) is seen from above at a
    slant, never straight down (orbit controls have no 'up' there)."""
    text = _one_joint_urdf(tmp_path).read_text().replace('<axis xyz="1 0 0"/>', '<axis xyz="0 0 1"/>')
    (tmp_path / "flat.urdf").write_text(text)
    direction = cam.view_direction(load_robot(tmp_path / "flat.urdf").model)
    assert direction[2] == pytest.approx(math.sin(cam.TOP_ELEVATION))


# ----------------------------------------------------------------------------- pages


def test_html_is_self_contained_and_animates_every_visual(planar2):
    t, x = _sweep(planar2)
    html = animation_html(planar2, t, x, qd=[math.pi / 3, math.pi / 4])
    assert not re.search(r"<(script|link|img|iframe)[^>]+(src|href)\s*=", html, re.IGNORECASE)
    assert "MeshCat.Viewer" in html and "handle_command_bytearray" in html
    commands = views_pages.commands(html)
    animations = [c for c in commands if c["type"] == "set_animation"]
    assert len(animations) == 1
    clips = animations[0]["animations"]
    animated = {clip["path"].rsplit("/", 1)[-1] for clip in clips}
    assert animated == {o.name for o in visual_model(planar2).geometryObjects}
    frames = math.floor((t[-1] - t[0]) * 30) + 1  # DEFAULT_FPS, real time
    assert all(len(track["keys"]) == frames for clip in clips for track in clip["clip"]["tracks"])
    ghosts = [c for c in commands if c["type"] == "set_object" and "/target/" in c["path"]]
    assert len(ghosts) == 4  # the target posture, one ghost per visual


def test_floor_lies_in_the_base_plane_under_the_robot_and_moves_with_it(ur5, planar2):
    """meshcat's grid is hidden; the floor is drawn under /meshcat (shifted with the
    robot by the camera) in the base's z = 0 plane, or lower at the lowest point the
    robot reaches (planar2's tip sphere below the horizontal arm, ur5's wrist mesh when
    the arm is stretched out), with a grid line through the base, and covering the
    robot's footprint."""
    tasks = ((ur5, [0.5, -1.0, 1.2, 0, 0.5, 0], -0.06), (planar2, [math.pi / 3, math.pi / 4], -0.05))
    for robot, qd, deepest in tasks:
        t = np.linspace(0.0, 1.0, 21)
        q = np.array([robot.configuration(s * np.array(qd)) for s in t])
        commands = views_pages.commands(animation_html(robot, t, q))
        assert {"type": "set_property", "path": "/Grid", "property": "visible", "value": False} in commands
        points = views_pages.floor_points(commands)
        swept = swept_points(robot, q)
        expected = min(0.0, swept[:, 2].min())
        assert deepest < expected < 0.0, robot.name  # just below the base: not the grid band above it
        np.testing.assert_allclose(points[:, 2], expected, atol=1e-6)
        assert np.any(np.all(np.abs(points[:, :2]) < 1e-6, axis=1))  # a grid vertex at the base
        assert np.all(points[:, :2].min(axis=0) < swept[:, :2].min(axis=0))
        assert np.all(points[:, :2].max(axis=0) > swept[:, :2].max(axis=0))
        (shift,) = [c for c in commands if c["type"] == "set_transform" and c["path"] == "/meshcat"]
        fps = playback_rate(t, fps=DEFAULT_FPS, speed=1.0, nodes=len(visual_model(robot).geometryObjects))
        framing = frame_camera(robot, animation_frames(robot, t, q, fps=fps, speed=1.0))  # the page's frames
        np.testing.assert_allclose(np.array(shift["matrix"]).reshape(4, 4).T[:3, 3], -framing.target, atol=1e-9)


def test_tool_path_follows_the_run_not_the_frames(planar2):
    """At 8x speed a 2 s run plays in a few frames; the path is drawn through the run's
    own samples (in a single-run page and in report.html), so it stays smooth; a run of
    more than PATH_POINTS samples is drawn through PATH_POINTS of them, ends included,
    each on the run's path."""
    from pdg_pin.views.motion import PATH_POINTS

    t, x = _sweep(planar2, samples=201)
    q = np.array([planar2.configuration(xi) for xi in x])
    assert len(animation_frames(planar2, t, x, fps=DEFAULT_FPS, speed=8.0)) < 10
    (line,) = [
        c for c in views_pages.commands(animation_html(planar2, t, x, speed=8.0)) if c["path"] == "/meshcat/path"
    ]
    np.testing.assert_allclose(views_pages.positions(line), tool_path(planar2.model, q), atol=1e-6)  # float32
    _, (own, _) = views_pages.report_commands(
        report_html(planar2, {"a": views_pages.Run(t, x), "b": "a note"}, speed=8.0)
    )
    (line,) = [c for c in own if c["path"] == "/meshcat/path"]
    np.testing.assert_allclose(views_pages.positions(line), tool_path(planar2.model, q), atol=1e-6)
    t, x = _sweep(planar2, samples=2 * PATH_POINTS + 1)
    fine = tool_path(planar2.model, np.array([planar2.configuration(xi) for xi in x]))
    (line,) = [c for c in views_pages.commands(animation_html(planar2, t, x)) if c["path"] == "/meshcat/path"]
    drawn = views_pages.positions(line)
    assert len(drawn) == PATH_POINTS
    np.testing.assert_allclose(drawn[[0, -1]], fine[[0, -1]], atol=1e-6)
    # every drawn point lies between two samples of the run: within half a sample step
    # (1 % for the arc's curvature, 1e-6 m for float32) of the nearest
    half_step = np.max(np.linalg.norm(np.diff(fine, axis=0), axis=1)) / 2
    assert np.max(np.min(np.linalg.norm(drawn[:, None] - fine[None], axis=2), axis=1)) < 1.01 * half_step + 1e-6


def test_tool_path_is_drawn_as_a_line(planar2):
    t, x = _sweep(planar2, samples=21)
    commands = views_pages.commands(animation_html(planar2, t, x))
    (line,) = [c for c in commands if c["type"] == "set_object" and c["path"] == "/meshcat/path"]
    assert line["object"]["object"]["type"] == "Line"
    drawn = views_pages.positions(line)
    q = np.array([planar2.configuration(xi) for xi in x])
    np.testing.assert_allclose(drawn[[0, -1]], tool_path(planar2.model, q[[0, -1]]), atol=1e-6)  # float32


def test_bad_trajectories_are_refused(planar2):
    t, x = _sweep(planar2)
    with pytest.raises(InputError, match="strictly increasing"):
        animation_html(planar2, t[::-1], x)
    with pytest.raises(InputError, match="columns"):
        animation_html(planar2, t, np.zeros((t.size, 3)))
    with pytest.raises(InputError, match="shapes do not match"):
        animation_html(planar2, t[:-1], x)
    with pytest.raises(InputError, match="speed"):
        animation_html(planar2, t, x, speed=0.0)


def test_export_html_writes_the_file(planar2, tmp_path):
    t, x = _sweep(planar2)
    out = export_html(planar2, t, x, tmp_path / "sub" / "run.html")
    assert out.read_text(encoding="utf-8").startswith("<!DOCTYPE html>")
    assert list((tmp_path / "sub").iterdir()) == [out]  # no temporary file left


def test_report_html_holds_the_viewer_and_the_shared_scene_once(planar2):
    """Four panels (one a note), one copy of meshcat's viewer and of the robot's scene,
    one animation and one tool path per run, the tables and the figure inlined."""
    from pdg_pin.views._meshcat import viewer_script

    t, x = _sweep(planar2, samples=21)
    run = views_pages.Run(t, np.array([planar2.configuration(xi) for xi in x]))
    runs = {"Method 1": run, "Method 2": run, "Method 3": "diverged at t = 0.5 s", "Method 4": run}
    markdown = (
        "# planar2: the rules\n\n| a | b \\| c |\n|---|---|\n| **no** | 1 |\n\n"
        "![Joint positions](positions.png)\n\n![L2[q~] per method](l2.png)\n"
    )
    images = {"positions.png": b"\x89PNG-bytes", "l2.png": b"\x89PNG-other"}
    html = report_html(planar2, runs, qd=[0.5, 0.5], markdown=markdown, images=images)
    assert not re.search(r"<(script|link|img|iframe)[^>]+(src|href)\s*=\s*\"(?!data:)", html, re.IGNORECASE)
    assert html.count(viewer_script()[:500]) == 1
    assert "<title>planar2: the rules</title>" in html and "<th>b | c</th>" in html
    assert "<strong>no</strong>" in html and html.count('src="data:image/png;base64,') == 2
    assert "diverged at t = 0.5 s" in html and html.count('class="pdg-pane"') == 3
    base, per_run = views_pages.report_commands(html)
    assert sum(c["type"] == "set_object" and "/pinocchio/visuals/" in c["path"] for c in base) == 4
    assert per_run[2] is None
    for commands in (per_run[0], per_run[1], per_run[3]):
        kinds = sorted(c["type"] for c in commands)
        assert kinds == ["set_animation", "set_object"]  # its animation and its tool path
        (animation,) = [c for c in commands if c["type"] == "set_animation"]
        assert animation["options"]["play"] is False  # the page's clock plays it


def test_report_html_refuses_nothing_to_show(planar2):
    with pytest.raises(InputError, match="no run"):
        report_html(planar2, {})
    with pytest.raises(InputError, match="every run is a note"):
        report_html(planar2, {"Method 1": "diverged"})


# ----------------------------------------------------------------------------- live view


def test_live_view_serves_plays_and_stops_its_server(planar2):
    t, x = _sweep(planar2, duration=0.2, samples=21)
    with warnings.catch_warnings():
        warnings.simplefilter("error", PdgWarning)
        view = LiveView(planar2, qd=[0.5, 0.5])
    try:
        assert view.running and view.url.startswith("http://127.0.0.1:")
        with urllib.request.urlopen(view.url, timeout=20) as reply:  # the viewer page
            assert b"main.min.js" in reply.read()
        assert view.url in view.jupyter_cell().data  # the notebook iframe points at it
        view.play(t, x, speed=4.0)
        view.play(t, x, speed=4.0)  # replay
        view.display(x[-1])
    finally:
        proc = view._proc
        view.close()
    assert not view.running and proc.poll() is not None
    view.close()  # idempotent


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="parent-death signal is Linux-only")
def test_live_view_server_dies_with_a_killed_parent():
    """A process holding a LiveView is SIGKILLed (no atexit, no close): its server goes too."""
    import os
    import signal
    import time

    code = (
        "import sys, time\n"
        "from pdg_pin import load_robot\n"
        "from pdg_pin.views import LiveView\n"
        "view = LiveView(load_robot('planar2'))\n"
        "print(view._proc.pid, flush=True)\n"
        "time.sleep(600)\n"
    )
    root = Path(__file__).resolve().parents[2]
    child = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, cwd=root)
    try:
        server = int(child.stdout.readline())
        os.kill(server, 0)  # alive while its parent lives
    finally:
        child.kill()
        child.wait()

    def gone() -> bool:  # exited, or a zombie waiting for a (container) init to reap it
        try:
            stat = Path(f"/proc/{server}/stat").read_text()
        except OSError:
            return True
        return stat.rsplit(")", 1)[1].split()[0] in ("Z", "X")

    deadline = time.monotonic() + ORPHAN_WAIT_S
    while time.monotonic() < deadline:
        if gone():
            return
        time.sleep(0.05)
    os.kill(server, signal.SIGKILL)  # do not leave it behind ourselves
    raise AssertionError(f"meshcat server {server} outlived its killed parent")


# ----------------------------------------------------------------------------- closed chains


def test_closed_chain_ghost_sits_where_the_motion_ends():
    """Four-bar: the target is given on the actuated cranks only; the ghost (passive
    joints assembled) must coincide with the last frame of a motion that ends there."""
    robot = load_robot("fourbar")
    chain = robot.closed_chain
    q0, qd = [0.0, math.pi / 2], [math.pi / 2, -math.pi / 4]
    t = [0.0, 1.0]
    q = np.array([chain.assemble(np.array(q0)), chain.assemble(np.array(qd))])
    commands = views_pages.commands(animation_html(robot, t, q, qd=qd))
    ghost = {
        c["path"].rsplit("/", 1)[-1]: np.array(c["matrix"]).reshape(4, 4).T[:3, 3]
        for c in commands
        if c["type"] == "set_transform" and "/target/visuals/" in c["path"]
    }
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    last = {}
    for clip in animation["animations"]:
        position = next(tr for tr in clip["clip"]["tracks"] if tr["name"] == ".position")
        last[clip["path"].rsplit("/", 1)[-1]] = np.array(position["keys"][-1]["value"])
    assert ghost and set(ghost) == set(last)
    for name, position in ghost.items():
        np.testing.assert_allclose(position, last[name], atol=1e-9)


def test_views_start_from_an_assembled_closed_chain(planar2):
    """Before anything plays, a view shows the four-bar assembled (its neutral tree
    configuration breaks the loop), and an open chain at its neutral configuration."""
    robot = load_robot("fourbar")
    assert robot.closed_chain.closure_error(robot.neutral) > 1e-2
    rest = rest_configuration(robot)
    assert robot.closed_chain.closure_error(rest) < 1e-12
    np.testing.assert_allclose(robot.coordinates(rest), 0.0, atol=1e-12)  # the actuated cranks
    np.testing.assert_array_equal(rest_configuration(planar2), planar2.neutral)
