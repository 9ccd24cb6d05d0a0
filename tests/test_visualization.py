"""The meshcat views: geometry, self-contained HTML export (rendered in a real headless
browser), camera framing and the live view's server life cycle."""

from __future__ import annotations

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

from pdg_pin import PdgWarning, load_robot
from pdg_pin.exceptions import InputError
from pdg_pin.visualization import (
    LiveView,
    SceneStyle,
    animation_html,
    empty_scene_html,
    export_html,
    frame_camera,
    visual_model,
)

import browser

#: A white background without grid and axes: every pixel that is not white was drawn.
PLAIN = SceneStyle(grid=False, axes=False, background=(1.0, 1.0, 1.0))
#: Colour difference (0-255 per channel) above which two pixels differ: anti-aliasing
#: and dithering change colours by a few units, a drawn object by far more.
PIXEL_TOL = 24
#: Fewest pixels the 2-link arm must cover in a 400x300 render: it covers ~2-3 % of the
#: frame when framed (measured ~6000 px); 1 % rules out a blank or a speck.
MIN_ROBOT_PIXELS = 1200
#: Pixels by which two renders of the same scene may differ (a few anti-aliased edge
#: pixels at most; different postures differ by thousands).
SAME_SCENE_PIXELS = 150
#: Seconds a server may take to exit after its parent was killed: it gets SIGTERM at
#: once; this only bounds the wait on a loaded machine.
ORPHAN_WAIT_S = 30.0
#: Relative slack on the camera frustum check (the margin of the framing is 15 %).
FRUSTUM_SLACK = 1e-9


def _sweep(robot, duration: float = 2.0, samples: int = 201):
    """A hand-made joint sweep: every joint from 0 to 0.8 rad and back, (t, x)."""
    t = np.linspace(0.0, duration, samples)
    x = 0.8 * np.sin(np.pi * t / duration)[:, None] * np.ones(robot.n)
    return t, x


def test_import_starts_no_server_and_imports_no_meshcat():
    code = "import sys, pdg_pin; print('meshcat' in sys.modules, 'zmq' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_visual_model_of_shipped_and_mesh_robots(planar2, ur5):
    geometry = visual_model(planar2)
    assert geometry.ngeoms == 4  # a cylinder and a sphere per link (tools/generate_models.py)
    assert {o.parentJoint for o in geometry.geometryObjects} == {1, 2}
    meshes = visual_model(ur5)
    assert meshes.ngeoms == ur5.n + 1  # base + one mesh per link
    assert all(Path(o.meshPath).is_file() for o in meshes.geometryObjects)


def test_locked_joint_geometry_matches_full_model(planar2):
    """The reduced geometry at q1 sits where the full model puts it at (q1, locked)."""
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


def test_missing_mesh_warns_and_draws_the_rest(tmp_path):
    """The intake drops a visual whose mesh does not exist (with a warning); the rest of
    the arm is drawn."""
    text = (load_robot("planar2").urdf.text).replace(
        '<geometry><sphere radius="0.025"/></geometry>',
        '<geometry><mesh filename="package://nowhere/ball.stl"/></geometry>',
        1,
    )
    path = tmp_path / "planar2_mesh.urdf"
    path.write_text(text)
    with pytest.warns(PdgWarning, match="nowhere/ball.stl"):
        robot = load_robot(path)
    with warnings.catch_warnings():
        warnings.simplefilter("error", PdgWarning)
        assert visual_model(robot).ngeoms == 3


def test_mesh_pinocchio_cannot_find_is_dropped_with_a_warning(planar2):
    """Second line of defence: a mesh that reaches Pinocchio but is not found there (a
    search path the intake knows and Pinocchio does not) is left out, with a warning."""
    import dataclasses

    import defusedxml.ElementTree as DET

    text = planar2.urdf.text.replace(
        '<geometry><sphere radius="0.025"/></geometry>',
        '<geometry><mesh filename="package://nowhere/ball.stl"/></geometry>',
        1,
    )
    urdf = dataclasses.replace(planar2.urdf, text=text, root=DET.fromstring(text))
    robot = dataclasses.replace(planar2, urdf=urdf)
    with pytest.warns(PdgWarning, match="nowhere/ball.stl"):
        geometry = visual_model(robot)
    assert geometry.ngeoms == 3


def test_html_is_self_contained_and_animates_every_visual(planar2):
    t, x = _sweep(planar2)
    html = animation_html(planar2, t, x, qd=[math.pi / 3, math.pi / 4])
    assert not re.search(r"<(script|link|img|iframe)[^>]+(src|href)\s*=", html, re.IGNORECASE)
    assert "MeshCat.Viewer" in html and "handle_command_bytearray" in html
    # One command per recorded scene node, each decodable: the animation is there.
    commands = _commands(html)
    animations = [c for c in commands if c["type"] == "set_animation"]
    assert len(animations) == 1
    clips = animations[0]["animations"]
    animated = {clip["path"].rsplit("/", 1)[-1] for clip in clips}
    assert animated == {o.name for o in visual_model(planar2).geometryObjects}
    frames = int(math.floor((t[-1] - t[0]) * 30)) + 1  # DEFAULT_FPS, real time
    assert all(len(track["keys"]) == frames for clip in clips for track in clip["clip"]["tracks"])
    ghosts = [c for c in commands if c["type"] == "set_object" and "/target/" in c["path"]]
    assert len(ghosts) == 4  # the target posture, one ghost per visual


def test_camera_frames_the_whole_motion(planar2, ur5):
    """Every swept point lies inside the camera's view cone (both arms)."""
    from pdg_pin import visualization as vis

    for robot in (planar2, ur5):
        t, x = _sweep(robot)
        q = np.array([robot.configuration(xi) for xi in x])
        points = vis._swept_points(robot.model, visual_model(robot), q)
        target, position = vis._camera_pose(robot.model, points)
        axis = (target - position) / np.linalg.norm(target - position)
        rays = points - position
        cos = rays @ axis / np.linalg.norm(rays, axis=1)
        half_fov = math.radians(vis._CAMERA_FOV_DEG) / 2
        assert np.all(cos >= math.cos(half_fov) - FRUSTUM_SLACK), robot.name
        # ... and fills it: the farthest point is beyond half the cone.
        assert np.min(cos) < math.cos(half_fov / 2), robot.name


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


@pytest.fixture(scope="module")
def chromium():
    path = browser.find_browser()
    if path is None:
        pytest.skip(
            "no headless browser found (tried " + ", ".join(browser.BROWSERS) + "); "
            "install Debian's 'chromium' package (.ci/run does) to test the HTML export"
        )
    return path


def test_exported_html_draws_and_moves_the_robot_in_a_browser(chromium, planar2, tmp_path):
    """Render three exports from disk in headless Chromium and read the pixels.

    - the empty scene is one colour: the render works and shows only the background;
    - a still export of the arm covers many pixels more than the empty scene;
    - an animation from rest (its first frame, shown when the page opens) to the end
      posture, screenshot after it ended, matches the still export of the end posture:
      the motion played.
    """
    rest, end = [0.0, 0.0], [math.pi / 2, -math.pi / 2]
    t = np.linspace(0.0, 1.0, 101)
    camera = frame_camera(planar2, [rest, end])  # one viewpoint for all renders
    pages = {
        "empty": empty_scene_html(style=PLAIN),
        "end": animation_html(planar2, [0.0], [end], style=PLAIN, camera=camera),
        "moving": animation_html(planar2, t, np.outer(t, end), style=PLAIN, camera=camera),
    }
    jobs = []
    for name, html in pages.items():
        (tmp_path / f"{name}.html").write_text(html, encoding="utf-8")
        jobs.append((tmp_path / f"{name}.html", tmp_path / f"{name}.png"))
    images = dict(zip(pages, browser.render_all(chromium, jobs)))

    def differing(a, b) -> int:
        return int(np.count_nonzero(np.any(np.abs(a - b) > PIXEL_TOL, axis=2)))

    empty = images["empty"]
    white = np.full_like(empty, 255)
    gui_rows = 20  # meshcat's "Open Controls" bar along the top edge
    assert differing(empty[gui_rows:], white[gui_rows:]) == 0, "empty scene is not one colour"
    drawn = differing(images["end"], empty)
    assert drawn >= MIN_ROBOT_PIXELS, f"the robot covers only {drawn} px"
    # The rest posture, drawn in the same view, would differ from the end posture by
    # about as many pixels as the arm covers: the animation must have left it.
    assert differing(images["moving"], images["end"]) <= SAME_SCENE_PIXELS, "animation did not reach its end"


def test_export_html_writes_the_file(planar2, tmp_path):
    t, x = _sweep(planar2)
    out = export_html(tmp_path / "sub" / "run.html", planar2, t, x)
    assert out.read_text(encoding="utf-8").startswith("<!DOCTYPE html>")
    assert list((tmp_path / "sub").iterdir()) == [out]  # no temporary file left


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
        "from pdg_pin import load_robot, LiveView\n"
        "view = LiveView(load_robot('planar2'))\n"
        "print(view._proc.pid, flush=True)\n"
        "time.sleep(600)\n"
    )
    root = Path(__file__).resolve().parent.parent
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


def _commands(html: str) -> list[dict]:
    import base64

    import umsgpack

    payloads = re.findall(r'^"([A-Za-z0-9+/=]+)",?$', html, re.MULTILINE)
    return [umsgpack.unpackb(base64.b64decode(p)) for p in payloads]


def test_closed_chain_ghost_sits_where_the_motion_ends():
    """Four-bar: the target is given on the actuated cranks only; the ghost (passive
    joints assembled) must coincide with the last frame of a motion that ends there."""
    robot = load_robot("fourbar")
    chain = robot.closed_chain
    q0, qd = [0.0, math.pi / 2], [math.pi / 2, -math.pi / 4]
    t = [0.0, 1.0]
    q = np.array([chain.assemble(np.array(q0)), chain.assemble(np.array(qd))])
    commands = _commands(animation_html(robot, t, q, qd=qd))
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
    for name in ghost:
        np.testing.assert_allclose(ghost[name], last[name], atol=1e-9)


def test_views_start_from_an_assembled_closed_chain(planar2):
    """Before anything plays, a view shows the four-bar assembled (its neutral tree
    configuration breaks the loop), and an open chain at its neutral configuration."""
    from pdg_pin.visualization import _rest_configuration

    robot = load_robot("fourbar")
    assert robot.closed_chain.closure_error(robot.neutral) > 1e-2
    rest = _rest_configuration(robot)
    assert robot.closed_chain.closure_error(rest) < 1e-12
    np.testing.assert_allclose(robot.coordinates(rest), 0.0, atol=1e-12)  # the actuated cranks
    np.testing.assert_array_equal(_rest_configuration(planar2), planar2.neutral)
