"""3-D views of a robot's motion with meshcat: self-contained HTML animations and a live view.

Two ways to look at a joint trajectory (times ``t`` (N,) [s], configurations ``q``
(N, nq) or joint coordinates (N, n)):

- :func:`animation_html` / :func:`export_html`: one HTML file that holds the whole
  meshcat viewer (its JavaScript inlined), the robot's geometry and the animation. It
  opens from disk with no network and no server, and plays the motion (the meshcat
  "Animations" panel replays it). The target posture can be shown as a translucent ghost
  (for robots drawn with meshes, as markers at its joints, so that the page does not
  hold every mesh twice). The camera frames the whole motion.
  The scene is recorded in-process (:class:`_SceneRecorder` mirrors what the meshcat
  server stores), so no server, port or subprocess is involved.
- :class:`LiveView`: Pinocchio's ``MeshcatVisualizer`` on a meshcat server
  subprocess; prints its URL, plays the motion in real time (or at ``speed``), replays
  on request, and stops the server on :meth:`LiveView.close` (also at exit, and when
  the parent process dies, on Linux).

The robot's visual geometry comes from its URDF (:func:`visual_model`), reduced like
the robot for locked joints; a mesh that cannot be found is left out with a warning.

meshcat is imported only inside these functions: ``import pdg_pin`` starts nothing.
"""

from __future__ import annotations

import atexit
import base64
import contextlib
import copy
import io
import math
import os
import re
import subprocess
import sys
import threading
import time
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from .exceptions import InputError, ModelError, PdgError, PdgWarning
from .limits import animation_rate, check_mesh_bytes, check_playback, check_visuals
from .outputs import atomic_write

#: Frames per second of exported animations: smooth to the eye, and 10 s of a 6-DOF arm
#: stay well below 1 MB of keyframes.
DEFAULT_FPS = 30
#: Colour (RGBA) of the target-posture ghost: translucent green, distinct from any arm.
GHOST_RGBA = (0.1, 0.8, 0.3, 0.3)
#: Vertical field of view of meshcat's default perspective camera [deg] (meshcat 0.3.2).
_CAMERA_FOV_DEG = 75.0
#: Distance of the camera beyond the one at which the swept bounding sphere just fits:
#: a little air around the robot, which still fills most of the frame.
_CAMERA_MARGIN = 1.15
#: Elevation of the camera above the viewing plane [rad] for a planar motion: the arm is
#: seen almost face-on, with a hint of depth.
_CAMERA_ELEVATION = math.radians(12.0)
#: Two joint axes count as parallel when the sine of their angle is below this.
_PARALLEL_TOL = 1e-6
#: Smallest scene radius framed [m]: a robot without geometry still gets a sane view.
_MIN_SCENE_RADIUS = 0.05
#: View direction (from the target to the camera) for non-planar arms: front-right,
#: above, like a photograph of an arm on a table.
_OBLIQUE_VIEW = (1.0, 0.8, 0.6)
#: Radius of the target marker's spheres, as a fraction of the scene size.
_MARKER_SIZE = 0.02
#: Frames sampled to bound the swept volume when placing the camera.
_CAMERA_SAMPLES = 60
#: Seconds to wait for a meshcat server to report its URLs before giving up.
_SERVER_START_TIMEOUT = 30.0
#: Milliseconds a request to the meshcat server may take before the server is
#: considered dead (a REQ socket would otherwise block forever).
_SERVER_REQUEST_TIMEOUT_MS = 20_000
#: Seconds to wait for the server to exit after SIGTERM before killing it.
_SERVER_STOP_TIMEOUT = 5.0

#: meshcat's bundled viewer (three.js and all), inlined into every exported page.
_VIEWER_SCRIPT = Path("viewer", "dist", "main.min.js")
_INSTALL_HINT = "pip install meshcat (or pip install pdg_pin, which depends on it)"
_MISSING_MESH = re.compile(r"Mesh (.+?) could not be found")


def _meshcat():
    """Import meshcat lazily, with an install hint."""
    try:
        with warnings.catch_warnings():  # meshcat 0.3.2's server module uses a deprecated zmq API
            warnings.simplefilter("ignore", DeprecationWarning)
            import meshcat
            import meshcat.animation  # noqa: F401  (submodules used below)
            import meshcat.geometry  # noqa: F401
            import meshcat.servers.tree  # noqa: F401
    except ImportError as exc:  # pragma: no cover - meshcat is a dependency
        raise PdgError(f"the 3-D view needs meshcat ({exc}); {_INSTALL_HINT}") from None
    return meshcat


def _meshcat_visualizer_class():
    _meshcat()
    from pinocchio.visualize import MeshcatVisualizer

    return MeshcatVisualizer


# ----------------------------------------------------------------------------- geometry


def visual_model(robot) -> pin.GeometryModel:
    """The robot's visual geometry, placed on ``robot.model`` (locked joints removed).

    Built from the robot's URDF text with its package directories. A mesh file that
    cannot be found is left out (with a :class:`PdgWarning` naming it): the rest of the
    robot is still drawn.

    Raises:
        ModelError: the URDF's geometry cannot be built for another reason.
    """
    text = robot.urdf.text
    dirs = [d for d in robot.package_dirs if d]
    full = pin.buildModelFromXML(text)
    missing: list[str] = []
    root: ET.Element | None = None
    for _ in range(_count_visuals(robot.urdf.root) + 1):
        try:
            geometry = pin.buildGeomFromUrdfString(full, text, pin.GeometryType.VISUAL, package_dirs=dirs)
            break
        except ValueError as exc:
            found = _MISSING_MESH.search(str(exc))
            if not found:
                raise ModelError(f"cannot build the visual geometry of {robot.name}: {exc}") from None
            if root is None:
                root = copy.deepcopy(robot.urdf.root)
            uri = found.group(1)
            if not _drop_visuals_with_mesh(root, uri):
                raise ModelError(f"cannot build the visual geometry of {robot.name}: {exc}") from None
            missing.append(uri)
            text = ET.tostring(root, encoding="unicode")
    else:  # pragma: no cover - each round drops at least one visual
        raise ModelError(f"cannot build the visual geometry of {robot.name}")
    if missing:
        warnings.warn(
            PdgWarning(
                f"{robot.name}: mesh file(s) not found, drawn without them: {', '.join(missing)}; "
                "pass load_robot(..., package_dirs=[...]) where package:// URIs resolve"
            ),
            stacklevel=2,
        )
    check_mesh_bytes(robot.name, (obj.meshPath for obj in geometry.geometryObjects))
    if robot.locked:
        ids, reference = _locked_reference(full, robot.locked)
        _, geometry = pin.buildReducedModel(full, geometry, ids, reference)
    return geometry


def _count_visuals(root: ET.Element) -> int:
    return sum(1 for _ in root.iter("visual"))


def _drop_visuals_with_mesh(root: ET.Element, uri: str) -> bool:
    """Remove every <visual> whose mesh filename is ``uri``; True if one was removed."""
    dropped = False
    for link in root.iter("link"):
        for visual in list(link.findall("visual")):
            mesh = visual.find("geometry/mesh")
            if mesh is not None and mesh.get("filename") == uri:
                link.remove(visual)
                dropped = True
    return dropped


def _locked_reference(full: pin.Model, locked: dict[str, float]) -> tuple[list[int], NDArray[np.float64]]:
    """Joint ids and the full configuration a robot's locked joints were reduced at."""
    reference = pin.neutral(full)
    ids = []
    for name, value in locked.items():
        joint_id = full.getJointId(name)
        delta = np.zeros(full.nv)
        delta[full.idx_vs[joint_id]] = value
        reference = pin.integrate(full, reference, delta)
        ids.append(joint_id)
    return ids, reference


# ----------------------------------------------------------------------------- inputs


def _configurations(robot, t: Any, q: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Check (t, q); return t (N,) and Pinocchio configurations (N, nq)."""
    t_a = np.asarray(t, dtype=float).reshape(-1)
    q_a = np.asarray(q, dtype=float)
    if q_a.ndim == 1:
        q_a = q_a.reshape(1, -1)
    if q_a.ndim != 2 or q_a.shape[0] != t_a.size or t_a.size == 0:
        raise InputError(
            f"trajectory shapes do not match: t has shape {t_a.shape}, q {np.shape(q)}; "
            "give t (N,) and q (N, nq)"
        )
    if not (np.all(np.isfinite(t_a)) and np.all(np.isfinite(q_a))):
        raise InputError("trajectory contains NaN or inf; give finite times and configurations")
    if np.any(np.diff(t_a) <= 0):
        raise InputError("trajectory times must be strictly increasing")
    if q_a.shape[1] == robot.nq:
        return t_a, q_a
    if q_a.shape[1] == robot.n:
        return t_a, np.array([robot.configuration(x) for x in q_a])
    closed = " (a closed chain: give every tree joint, e.g. Trajectory.q)" if getattr(robot, "closures", ()) else ""
    raise InputError(
        f"q has {q_a.shape[1]} columns but {robot.name} has nq = {robot.nq} (n = {robot.n}); "
        f"give Pinocchio configurations or joint coordinates{closed}"
    )


def _rest_configuration(robot) -> NDArray[np.float64]:
    """What a view shows before anything is played: the neutral configuration, or for a
    closed chain the mechanism assembled at zero actuated coordinates (its neutral
    configuration violates the closure) when it assembles there."""
    if not getattr(robot, "closures", ()):
        return robot.neutral
    try:
        return robot.closed_chain.assemble(np.zeros(len(robot.actuated_joints)))
    except ModelError:  # no assembly at zero: show the tree as it is
        return robot.neutral


def _target_configuration(robot, qd: Any) -> NDArray[np.float64]:
    """Pinocchio configuration of a target posture given as joint coordinates (n,) --
    for a closed chain, as its actuated coordinates, the passive joints assembled."""
    array = np.asarray(qd, dtype=float).reshape(-1)
    if getattr(robot, "closures", ()):
        return robot.closed_chain.assemble(robot.vector(array, "target posture qd"))
    if array.size == robot.nq and robot.nq != robot.n:
        return array
    return robot.configuration(robot.vector(array, "target posture qd"))


def _resample(model: pin.Model, t: NDArray, q: NDArray, times: NDArray) -> NDArray[np.float64]:
    """Configurations at ``times`` (inside [t0, tN]), interpolated on the configuration
    manifold with ``pin.interpolate`` (right for continuous joints too)."""
    index = np.clip(np.searchsorted(t, times, side="right") - 1, 0, max(t.size - 2, 0))
    out = np.empty((times.size, q.shape[1]))
    for k, (i, tk) in enumerate(zip(index, times)):
        if t.size == 1:
            out[k] = q[0]
            continue
        alpha = float(np.clip((tk - t[i]) / (t[i + 1] - t[i]), 0.0, 1.0))
        out[k] = pin.interpolate(model, q[i], q[i + 1], alpha)
    return out


def _frame_times(t: NDArray, fps: float, speed: float) -> NDArray[np.float64]:
    """Trajectory times shown at each frame of a playback at ``speed`` x real time."""
    if not (math.isfinite(fps) and fps > 0):
        raise InputError(f"fps must be a positive number, got {fps}")
    if not (math.isfinite(speed) and speed > 0):
        raise InputError(f"speed must be a positive number, got {speed}")
    duration = t[-1] - t[0]
    frames = int(math.floor(duration / speed * fps)) + 1
    return np.minimum(t[0] + np.arange(frames) * speed / fps, t[-1])


# ----------------------------------------------------------------------------- scene


@dataclass(frozen=True)
class SceneStyle:
    """How the meshcat scene around the robot looks.

    Attributes:
        grid: show meshcat's ground grid.
        axes: show meshcat's world axes.
        background: one RGB colour (components in [0, 1]) for the whole background,
            or None for meshcat's grey gradient.
    """

    grid: bool = True
    axes: bool = True
    background: tuple[float, float, float] | None = None


class _SceneRecorder:
    """A stand-in for meshcat's ``ViewerWindow`` that keeps the scene in-process.

    It stores every command in the same tree the meshcat server keeps (so that the
    scene is the one a server would serve) and writes the static HTML a server's
    ``static_html()`` would, with the viewer's JavaScript inlined: no server needed.
    """

    def __init__(self) -> None:
        _meshcat()
        from meshcat.servers.tree import SceneTree

        self.tree = SceneTree()

    def send(self, command: Any) -> None:
        import umsgpack
        from meshcat.servers.tree import find_node

        data = command.lower()
        kind = data["type"]
        path = [p for p in data["path"].split("/") if p]
        packed = umsgpack.packb(data)
        if kind == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                from meshcat.servers.tree import SceneTree

                self.tree = SceneTree()
            return
        node = find_node(self.tree, path)
        if kind == "set_transform":
            node.transform = packed
        elif kind == "set_object":
            node.object = packed
            node.properties = []
        elif kind == "set_property":
            node.properties.append(packed)
        elif kind == "set_animation":
            node.animation = packed
        else:  # pragma: no cover - meshcat has no other scene command
            raise PdgError(f"unexpected meshcat command '{kind}'")

    def commands(self) -> list[bytes]:
        """The recorded commands, in the order the meshcat server replays them."""
        from meshcat.servers.tree import walk

        out: list[bytes] = []
        for node in walk(self.tree):
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
            if node.animation is not None:
                out.append(node.animation)
        return out

    def get_scene(self, title: str = "pdg_pin") -> str:
        """The whole scene as one self-contained HTML page."""
        meshcat = _meshcat()
        script = (Path(meshcat.__file__).parent / _VIEWER_SCRIPT).read_text(encoding="utf-8")
        # Decoded and applied synchronously, in order (the server's static_html uses one
        # fetch() per command instead, whose promises may resolve in any order).
        calls = _chain_commands(self.commands())
        return _HTML_TEMPLATE.format(title=_html_escape(title), script=script, commands=calls)


def _chain_commands(commands: Sequence[bytes]) -> str:
    """JavaScript applying the recorded commands one after the other."""
    payload = ",\n".join('"' + base64.b64encode(c).decode("ascii") + '"' for c in commands)
    return (
        "const commands = [\n" + payload + "\n];\n"
        "for (const c of commands) {\n"
        "  const bytes = Uint8Array.from(atob(c), ch => ch.charCodeAt(0));\n"
        "  viewer.handle_command_bytearray(bytes);\n"
        "}\n"
    )


def _html_escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


_HTML_TEMPLATE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>body {{ margin: 0; }} #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}</style>
</head>
<body>
<div id="meshcat-pane"></div>
<script>
{script}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
{commands}
</script>
</body>
</html>
"""


def _apply_style(viewer, style: SceneStyle) -> None:
    viewer["/Grid"].set_property("visible", bool(style.grid))
    viewer["/Axes"].set_property("visible", bool(style.axes))
    if style.background is not None:
        rgb = [float(c) for c in style.background]
        if len(rgb) != 3 or not all(0.0 <= c <= 1.0 for c in rgb):
            raise InputError(f"background must be 3 numbers in [0, 1], got {style.background}")
        viewer["/Background"].set_property("top_color", rgb)
        viewer["/Background"].set_property("bottom_color", rgb)


def _swept_points(model: pin.Model, geometry: pin.GeometryModel, q_frames: NDArray) -> NDArray[np.float64]:
    """World points bounding the robot's visual geometry over sampled frames, (K, 3)."""
    data = model.createData()
    gdata = pin.GeometryData(geometry)
    corners = []
    boxes = []
    for obj in geometry.geometryObjects:
        try:
            obj.geometry.computeLocalAABB()
            box = obj.geometry.aabb_local
            lo, hi = np.array(box.min_), np.array(box.max_)
            if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
                raise ValueError
            lo, hi = lo * np.asarray(obj.meshScale), hi * np.asarray(obj.meshScale)
        except (AttributeError, RuntimeError, ValueError):
            lo = hi = np.zeros(3)
        boxes.append(np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]))
    step = max(1, len(q_frames) // _CAMERA_SAMPLES)
    for q in q_frames[::step]:
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, geometry, gdata)
        for k, box in enumerate(boxes):
            placement = gdata.oMg[k]
            corners.append(box @ placement.rotation.T + placement.translation)
        for j in range(model.njoints):
            corners.append(data.oMi[j].translation.reshape(1, 3))
    return np.vstack(corners) if corners else np.zeros((1, 3))


def _view_direction(model: pin.Model) -> NDArray[np.float64]:
    """Unit vector from the scene centre to the camera.

    A planar arm (every revolute axis parallel, as in the paper's arms) is seen along
    that axis, tilted up by a few degrees; any other arm from the front-right, above.
    """
    data = model.createData()
    q = pin.neutral(model)
    jacobian = pin.computeJointJacobians(model, data, q)
    axes = [w / np.linalg.norm(w) for w in jacobian[3:].T if np.linalg.norm(w) > 1e-9]
    if axes and all(np.linalg.norm(np.cross(axes[0], w)) < _PARALLEL_TOL for w in axes):
        normal = axes[0]
        # Look from the side of the plane facing +x (then +y): meshcat's default side.
        if normal @ np.array([1.0, 1e-3, 1e-6]) < 0:
            normal = -normal
        up = np.array([0.0, 0.0, 1.0])
        tilt = up - (up @ normal) * normal
        direction = normal * math.cos(_CAMERA_ELEVATION)
        if np.linalg.norm(tilt) > 1e-9:
            direction = direction + tilt / np.linalg.norm(tilt) * math.sin(_CAMERA_ELEVATION)
    else:
        direction = np.asarray(_OBLIQUE_VIEW, dtype=float)
    return direction / np.linalg.norm(direction)


def _camera_pose(model: pin.Model, points: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(target, camera position) framing ``points`` (world, m): the camera sees the
    bounding sphere of the points whole, along :func:`_view_direction`."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    center = (lo + hi) / 2.0
    radius = max(float(np.linalg.norm(hi - lo)) / 2.0, _MIN_SCENE_RADIUS)
    distance = _CAMERA_MARGIN * radius / math.sin(math.radians(_CAMERA_FOV_DEG) / 2.0)
    return center, center + _view_direction(model) * distance


#: Scene nodes shifted together so that the camera's target sits at the origin: the
#: robot (everything pdg_pin draws lives under /meshcat), the ground grid and the axes.
_SHIFTED_NODES = ("/meshcat", "/Grid", "/Axes")


def _set_camera(viewer, target: Any, position: Any) -> None:
    """Aim meshcat's default camera at ``target`` from ``position`` (world, m).

    meshcat's orbit controls always look at the origin (moving ``/Cameras/default``
    moves the camera but not the point it looks at), so the scene itself -- robot, grid
    and axes alike -- is shifted by ``-target``, and the camera is placed at
    ``position - target``. The camera object sits under ``rotated``, which turns
    meshcat's z-up world into three.js' y-up frame: world (x, y, z) is (x, z, -y) there.
    (Pinocchio's setCameraPosition/Target raise with meshcat 0.3.2.)
    """
    target = np.asarray(target, dtype=float).reshape(3)
    shift = np.eye(4)
    shift[:3, 3] = -target
    for node in _SHIFTED_NODES:
        viewer[node].set_transform(shift)
    x, y, z = (float(v) for v in np.asarray(position, dtype=float).reshape(3) - target)
    viewer["/Cameras/default/rotated/<object>"].set_property("position", [x, z, -y])


def _load_robot_nodes(viewer, robot, geometry: pin.GeometryModel, *, root: str, rgba=None):
    """A Pinocchio MeshcatVisualizer of ``robot`` drawing into ``viewer`` under ``root``."""
    MeshcatVisualizer = _meshcat_visualizer_class()
    viz = MeshcatVisualizer(robot.model, collision_model=None, visual_model=geometry)
    viz.initViewer(viewer=viewer)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        viz.loadViewerModel(rootNodeName=root, visual_color=list(rgba) if rgba is not None else None)
    for w in caught:
        warnings.warn(PdgWarning(f"{robot.name}: meshcat: {str(w.message).splitlines()[0]}"), stacklevel=3)
    return viz


def _has_meshes(geometry: pin.GeometryModel) -> bool:
    return any(obj.meshPath and Path(obj.meshPath).suffix for obj in geometry.geometryObjects)


def _draw_target(viewer, robot, geometry: pin.GeometryModel, qd: Any, scale: float) -> None:
    """Show the target posture: a translucent ghost of the robot when its geometry is
    made of primitives, else (meshes would double the page) a skeleton of spheres at the
    joint origins joined by a line. ``scale`` [m] is the size of the scene."""
    q_target = _target_configuration(robot, qd)
    if not _has_meshes(geometry):
        ghost = _load_robot_nodes(viewer, robot, geometry, root="target", rgba=GHOST_RGBA)
        ghost.display(q_target)
        return
    import meshcat.geometry as mg

    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q_target)
    points = np.array([data.oMi[j].translation for j in range(robot.model.njoints)])
    color = _rgb_int(GHOST_RGBA)
    material = mg.MeshLambertMaterial(color=color, opacity=0.6, transparent=True)
    for j, point in enumerate(points):
        node = viewer[f"target/joint_{j}"]
        node.set_object(mg.Sphere(_MARKER_SIZE * scale), material)
        transform = np.eye(4)
        transform[:3, 3] = point
        node.set_transform(transform)
    viewer["target/skeleton"].set_object(
        mg.Line(mg.PointsGeometry(points.T), mg.LineBasicMaterial(color=color, linewidth=3))
    )


def _rgb_int(rgba: Sequence[float]) -> int:
    r, g, b = (int(round(255 * c)) for c in rgba[:3])
    return (r << 16) | (g << 8) | b


def _node_transforms(viz, q: NDArray) -> list[tuple[str, NDArray[np.float64]]]:
    """(viewer node name, 4x4 transform) of every visual at configuration q, exactly as
    ``MeshcatVisualizer.display`` would send them."""
    from pinocchio.visualize.meshcat_visualizer import applyScalingOnHomegeneousTransform

    pin.forwardKinematics(viz.model, viz.data, q)
    pin.updateGeometryPlacements(viz.model, viz.data, viz.visual_model, viz.visual_data)
    out = []
    for k, obj in enumerate(viz.visual_model.geometryObjects):
        name = viz.getViewerNodeName(obj, pin.GeometryType.VISUAL)
        transform = applyScalingOnHomegeneousTransform(viz.visual_data.oMg[k].homogeneous, obj.meshScale)
        out.append((name, transform))
    return out


def frame_camera(robot, q: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(target, camera position) [m, world] from which the robot's geometry over the
    configurations ``q`` (N, nq) or coordinates (N, n) fills the view.

    Pass it as ``camera=`` to several exports to show them from the same viewpoint.
    """
    _, q_a = _configurations(robot, np.arange(len(np.atleast_2d(q)), dtype=float), np.atleast_2d(q))
    return _camera_pose(robot.model, _swept_points(robot.model, visual_model(robot), q_a))


def animation_html(
    robot,
    t: Any,
    q: Any,
    *,
    qd: Any | None = None,
    fps: float = DEFAULT_FPS,
    speed: float = 1.0,
    style: SceneStyle = SceneStyle(),
    title: str | None = None,
    loop: bool = False,
    camera: tuple[Sequence[float], Sequence[float]] | None = None,
) -> str:
    """A self-contained HTML page animating ``robot`` along a joint trajectory.

    Args:
        robot: a :class:`pdg_pin.robot.Robot`.
        t: times [s], shape (N,), strictly increasing.
        q: Pinocchio configurations, shape (N, nq), or joint coordinates, shape (N, n).
        qd: target posture (joint coordinates, shape (n,)), drawn as a translucent ghost.
        fps: most keyframes per second of the animation (lowered for a long or slow
            playback: :func:`pdg_pin.limits.animation_rate`).
        speed: playback speed (1 = real time, 0.5 = half speed); the playback may
            last at most :data:`pdg_pin.limits.MAX_PLAYBACK`.
        style: grid, axes and background of the scene.
        title: the page title (default: the robot's name).
        loop: replay the animation forever (default: play once; the meshcat
            "Animations" panel replays it).
        camera: (target, camera position) in world coordinates [m]; default: framed
            so that the whole motion fills the view.

    Returns:
        The HTML text (meshcat's viewer inlined: no network access is needed to view it).
    """
    t_a, q_a = _configurations(robot, t, q)
    speed = check_playback(float(t_a[-1] - t_a[0]), speed)
    fps = animation_rate(t_a, speed=speed, fps=fps, nodes=check_visuals(robot))  # bounded keyframes
    frames = _resample(robot.model, t_a, q_a, _frame_times(t_a, fps, speed))
    meshcat = _meshcat()
    recorder = _SceneRecorder()
    viewer = meshcat.Visualizer(window=recorder)
    geometry = visual_model(robot)
    _apply_style(viewer, style)
    target, position = camera if camera is not None else _camera_pose(
        robot.model, _swept_points(robot.model, geometry, frames)
    )
    _set_camera(viewer, target, position)
    if qd is not None:
        scale = float(np.linalg.norm(np.asarray(position, float) - np.asarray(target, float)))
        _draw_target(viewer, robot, geometry, qd, scale)
    viz = _load_robot_nodes(viewer, robot, geometry, root="pinocchio")
    viz.display(frames[0])
    animation = meshcat.animation.Animation(default_framerate=fps)
    for k, qk in enumerate(frames):
        with animation.at_frame(viewer, k) as frame:
            for name, transform in _node_transforms(viz, qk):
                frame[name].set_transform(transform)
    repetitions = 2**31 - 1 if loop else 1  # meshcat's "forever" is a large count
    viewer.set_animation(animation, play=True, repetitions=repetitions)
    return recorder.get_scene(title or f"pdg_pin: {robot.name}")


def empty_scene_html(*, style: SceneStyle = SceneStyle(), title: str = "pdg_pin: empty scene") -> str:
    """The HTML page of :func:`animation_html` with nothing in the scene.

    A reference for checks: a render of it shows only the background (and the grid and
    axes if ``style`` shows them).
    """
    meshcat = _meshcat()
    recorder = _SceneRecorder()
    viewer = meshcat.Visualizer(window=recorder)
    _apply_style(viewer, style)
    return recorder.get_scene(title)


def export_html(path: str | os.PathLike[str], robot, t: Any, q: Any, **options: Any) -> Path:
    """Write :func:`animation_html` of the trajectory to ``path`` (atomically).

    ``options`` are those of :func:`animation_html` (``qd``, ``fps``, ``speed``, ``style``,
    ``title``, ``loop``). Returns the path written.
    """
    html = animation_html(robot, t, q, **options)
    return atomic_write(path, html)


# ----------------------------------------------------------------------------- live view


def _die_with_parent() -> None:  # pragma: no cover - runs in the child before exec
    """Ask Linux to SIGTERM this (child) process when its parent dies: no orphan server."""
    try:
        import ctypes
        import signal

        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        pr_set_pdeathsig = 1
        libc.prctl(pr_set_pdeathsig, signal.SIGTERM)
    except (OSError, AttributeError):
        pass


def _start_server() -> tuple[subprocess.Popen, str, str]:
    """Start a meshcat server subprocess; return (process, zmq URL, web URL).

    The server picks free ports itself (zmq from 6000, web from 7000, counting up when
    busy), so parallel servers do not collide. Its output is drained by a thread so that
    a chatty server never blocks on a full pipe.
    """
    _meshcat()
    args = [sys.executable, "-u", "-m", "meshcat.servers.zmqserver"]
    preexec = _die_with_parent if sys.platform.startswith("linux") else None
    try:
        proc = subprocess.Popen(
            args,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            preexec_fn=preexec,
        )
    except OSError as exc:
        raise PdgError(f"cannot start the meshcat server: {exc.strerror}") from None
    urls: dict[str, str] = {}
    ready = threading.Event()

    def drain() -> None:
        assert proc.stdout is not None
        for raw in proc.stdout:
            line = raw.decode("utf-8", "replace").strip()
            for key in ("zmq_url", "web_url"):
                if line.startswith(key + "="):
                    urls[key] = line.split("=", 1)[1]
            if len(urls) == 2:
                ready.set()
        ready.set()

    threading.Thread(target=drain, name="meshcat-server-output", daemon=True).start()
    if not ready.wait(_SERVER_START_TIMEOUT) or len(urls) != 2:
        _stop_process(proc)
        raise PdgError(
            "the meshcat server did not start (no URL within "
            f"{_SERVER_START_TIMEOUT:.0f} s); check that 'python -m meshcat.servers.zmqserver' runs"
        )
    return proc, urls["zmq_url"], urls["web_url"]


def _stop_process(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=_SERVER_STOP_TIMEOUT)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    if proc.stdout is not None:
        proc.stdout.close()


class LiveView:
    """A live meshcat view of a robot (Pinocchio's ``MeshcatVisualizer``).

    Starts its own meshcat server subprocess; open :attr:`url` in a browser. Use it as a
    context manager, or call :meth:`close`: the server is stopped then (and at
    interpreter exit; on Linux also when this process dies).

    Example::

        with LiveView(robot, qd=qd) as view:
            print(view.url)
            view.play(traj.t, traj.q, speed=0.5)
    """

    def __init__(self, robot, *, qd: Any | None = None, style: SceneStyle = SceneStyle()) -> None:
        meshcat = _meshcat()
        import zmq

        self.robot = robot
        self._proc, zmq_url, self.url = _start_server()
        atexit.register(self.close)
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL itself
                self.viewer = meshcat.Visualizer(zmq_url=zmq_url)
            socket = self.viewer.window.zmq_socket
            socket.setsockopt(zmq.RCVTIMEO, _SERVER_REQUEST_TIMEOUT_MS)
            socket.setsockopt(zmq.SNDTIMEO, _SERVER_REQUEST_TIMEOUT_MS)
            socket.setsockopt(zmq.LINGER, 0)
            self._geometry = visual_model(robot)
            _apply_style(self.viewer, style)
            if qd is not None:
                target, position = _camera_pose(
                    robot.model, _swept_points(robot.model, self._geometry, robot.neutral[None])
                )
                _draw_target(self.viewer, robot, self._geometry, qd, float(np.linalg.norm(position - target)))
            self.viz = _load_robot_nodes(self.viewer, robot, self._geometry, root="pinocchio")
            rest = _rest_configuration(robot)
            self.viz.display(rest)
            self._frame([rest])
        except BaseException:
            self.close()
            raise

    def _frame(self, q_frames: Sequence[NDArray]) -> None:
        points = _swept_points(self.robot.model, self._geometry, np.asarray(q_frames))
        _set_camera(self.viewer, *_camera_pose(self.robot.model, points))

    def display(self, q: Any) -> None:
        """Show one configuration (nq,) or joint coordinates (n,)."""
        _, q_a = _configurations(self.robot, [0.0], np.asarray(q, dtype=float).reshape(1, -1))
        self.viz.display(q_a[0])

    def play(self, t: Any, q: Any, *, speed: float = 1.0, fps: float = DEFAULT_FPS, frame: bool = True) -> None:
        """Play a trajectory in the viewer at ``speed`` x real time (blocks until done).

        Args:
            t: times [s], shape (N,).
            q: configurations (N, nq) or joint coordinates (N, n).
            speed: 1 = real time, 2 = twice as fast.
            fps: display updates per second of wall time.
            frame: first aim the camera so that the whole motion is in view.
        """
        t_a, q_a = _configurations(self.robot, t, q)
        speed = check_playback(float(t_a[-1] - t_a[0]), speed)
        fps = animation_rate(t_a, speed=speed, fps=fps, nodes=None)
        frames = _resample(self.robot.model, t_a, q_a, _frame_times(t_a, fps, speed))
        if frame:
            self._frame(frames)
        start = time.perf_counter()
        for k, qk in enumerate(frames):
            delay = start + k / fps - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            self.viz.display(qk)

    def jupyter_cell(self, height: int = 400):
        """The live view as an IPython HTML iframe, to show inside a notebook (make it
        the last expression of a cell, or pass it to ``IPython.display.display``)."""
        return self.viewer.jupyter_cell(height=height)

    def close(self) -> None:
        """Stop the meshcat server (idempotent)."""
        proc = getattr(self, "_proc", None)
        if proc is None:
            return
        viewer = getattr(self, "viewer", None)
        if viewer is not None:
            with contextlib.suppress(Exception):
                viewer.window.zmq_socket.close(linger=0)
        _stop_process(proc)
        self._proc = None
        atexit.unregister(self.close)

    @property
    def running(self) -> bool:
        """Whether the server subprocess is alive."""
        return self._proc is not None and self._proc.poll() is None

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def __del__(self) -> None:  # last resort; close() is the way
        with contextlib.suppress(Exception):
            self.close()
