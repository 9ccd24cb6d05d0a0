"""What a meshcat scene of pdg_pin holds, drawn into any meshcat ``Visualizer`` (the
in-process recorder of the HTML pages, or a live server): the style, the floor grid, the
robot, the target ghost and the tool's path.

Everything pdg_pin draws lives under ``/meshcat`` (meshcat's default root), which the
camera shifts as a whole (:func:`pdg_pin.views.camera.set_camera`): the floor stays under
the robot whatever the camera does.

The floor is a grid of its own, not meshcat's ``/Grid`` (hidden): meshcat's is a
three.js ``GridHelper`` of 20 m lines (``viewer/src/index.js``: ``GridHelper(20, 40)``
turned into the z-up world by ``rotateX(pi / 2)`` on the object under ``/Grid``). Its
lines run under and behind the camera, and a renderer drops such a line whole (Chromium's
software renderer does: a camera 1 m above the ground showed only the grid's far edge, a
band above the robot). The floor here is made of one segment per cell edge, sized to the
scene, in the plane z = 0 of the base (or lower, at the lowest point the robot reaches).
"""

from __future__ import annotations

import itertools
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..exceptions import InputError, PdgWarning
from ._meshcat import meshcat
from .camera import Framing, set_camera
from .geometry import has_meshes
from .mesh_parts import meshcat_visualizer_class
from .motion import target_configuration

if TYPE_CHECKING:
    from ..model.robot import Robot

#: Colour (RGBA) of the target-posture ghost: translucent green, distinct from any arm.
GHOST_RGBA = (0.1, 0.8, 0.3, 0.3)
#: Colour of the tool's path: a warm red, distinct from the arms' blue and the ghost.
PATH_RGB = 0xD62728
#: Colour of the floor grid's lines: meshcat's own grid grey.
FLOOR_RGB = 0x888888
#: Radius of the target marker's spheres, as a fraction of the scene size.
_MARKER_SIZE = 0.03
#: Half-width of the floor, in scene radii: the robot's shadow region and some around.
_FLOOR_EXTENT = 2.5
#: Grid cells per scene radius (rounded to a 1-2-5 spacing): a dozen or so across.
_FLOOR_CELLS_PER_RADIUS = 3.0


@dataclass(frozen=True)
class SceneStyle:
    """How the meshcat scene around the robot looks.

    Attributes:
        grid: show the floor grid (in the base's z = 0 plane).
        axes: show meshcat's world axes at the base.
        background: one RGB colour (components in [0, 1]) for the whole background,
            or None for meshcat's grey gradient.
        path: draw the path of the tool point over the run, as a line.
    """

    grid: bool = True
    axes: bool = True
    background: tuple[float, float, float] | None = None
    path: bool = True


#: The default look: floor, axes, meshcat's background, tool path.
DEFAULT_STYLE = SceneStyle()


def apply_style(viewer: Any, style: SceneStyle) -> None:
    """Hide meshcat's own grid (see the module docstring), show or hide its axes, set the
    background.

    Raises:
        InputError: a background that is not 3 numbers in [0, 1].
    """
    viewer["/Grid"].set_property("visible", False)
    viewer["/Axes"].set_property("visible", bool(style.axes))
    if style.background is not None:
        rgb = [float(c) for c in style.background]
        if len(rgb) != 3 or not all(0.0 <= c <= 1.0 for c in rgb):
            raise InputError(
                f"background must be 3 numbers in [0, 1], got {style.background}",
                parameter="background",
                got=style.background,
            )
        viewer["/Background"].set_property("top_color", rgb)
        viewer["/Background"].set_property("bottom_color", rgb)


def _nice_spacing(length: float) -> float:
    """The 1-2-5 number (x 10^k) nearest above ``length`` [m]."""
    power = 10.0 ** math.floor(math.log10(length))
    return next(step * power for step in (1.0, 2.0, 5.0, 10.0) if step * power >= length * (1 - 1e-12))


def floor_height(points: NDArray[np.float64]) -> float:
    """Height [m] of the floor under a robot sweeping ``points`` (K, 3): the base's z = 0
    plane, or the lowest point when the robot reaches below it."""
    return min(0.0, float(np.min(points[:, 2]))) if len(points) else 0.0


def draw_floor(viewer: Any, framing: Framing, height: float) -> None:
    """A square grid in the plane z = ``height`` around the point under the camera's
    target, its lines through the world origin, one segment per cell edge."""
    radius = framing.radius
    spacing = _nice_spacing(radius / _FLOOR_CELLS_PER_RADIUS)
    cells = math.ceil(_FLOOR_EXTENT * radius / spacing)
    cx, cy = (round(float(c) / spacing) * spacing for c in framing.target[:2])
    ticks = np.arange(-cells, cells + 1) * spacing
    segments = []
    for a in ticks:
        for b0, b1 in itertools.pairwise(ticks):
            segments += [(cx + a, cy + b0), (cx + a, cy + b1), (cx + b0, cy + a), (cx + b1, cy + a)]
    xy = np.array(segments)
    points = np.column_stack([xy, np.full(len(xy), height)])
    mg = meshcat().geometry
    viewer["floor"].set_object(
        mg.LineSegments(mg.PointsGeometry(points.T.astype(np.float32)), mg.LineBasicMaterial(color=FLOOR_RGB))
    )


def load_robot_nodes(
    viewer: Any, robot: Robot, geometry: pin.GeometryModel, *, root: str, rgba: Sequence[float] | None = None
) -> Any:
    """A Pinocchio MeshcatVisualizer of ``robot`` drawing into ``viewer`` under ``root``
    (mesh files drawn as :mod:`~pdg_pin.views.mesh_parts` reads them; meshcat's warnings
    passed on as :class:`PdgWarning`)."""
    visualizer = meshcat_visualizer_class()(robot.model, collision_model=None, visual_model=geometry)
    visualizer.initViewer(viewer=viewer)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        visualizer.loadViewerModel(rootNodeName=root, visual_color=list(rgba) if rgba is not None else None)
    for w in caught:
        source = "" if isinstance(w.message, PdgWarning) else "meshcat: "
        warnings.warn(PdgWarning(f"{robot.name}: {source}{str(w.message).splitlines()[0]}"), stacklevel=3)
    return visualizer


def _rgb_int(rgba: Sequence[float]) -> int:
    r, g, b = (round(255 * c) for c in rgba[:3])
    return (r << 16) | (g << 8) | b


def draw_target(viewer: Any, robot: Robot, geometry: pin.GeometryModel, qd: Any, scale: float) -> None:
    """Show the target posture: a translucent ghost of the robot when its geometry is
    made of primitives, else (meshes would double the page) a skeleton of spheres at the
    joint origins joined by a line. ``scale`` [m] is the size of the scene."""
    q_target = target_configuration(robot, qd)
    if not has_meshes(geometry):
        ghost = load_robot_nodes(viewer, robot, geometry, root="target", rgba=GHOST_RGBA)
        ghost.display(q_target)
        return
    mg = meshcat().geometry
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


def draw_path(viewer: Any, points: NDArray[np.float64]) -> None:
    """The tool point's path (N, 3) [m, world], as one line."""
    mg = meshcat().geometry
    viewer["path"].set_object(
        mg.Line(mg.PointsGeometry(np.asarray(points, dtype=np.float32).T), mg.LineBasicMaterial(color=PATH_RGB))
    )


def node_transforms(visualizer: Any, q: NDArray[np.float64]) -> list[tuple[str, NDArray[np.float64]]]:
    """(viewer node name, 4x4 transform) of every visual at configuration q, exactly as
    ``MeshcatVisualizer.display`` would send them."""
    from pinocchio.visualize.meshcat_visualizer import (
        applyScalingOnHomegeneousTransform,
    )

    pin.forwardKinematics(visualizer.model, visualizer.data, q)
    pin.updateGeometryPlacements(visualizer.model, visualizer.data, visualizer.visual_model, visualizer.visual_data)
    out = []
    for k, obj in enumerate(visualizer.visual_model.geometryObjects):
        name = visualizer.getViewerNodeName(obj, pin.GeometryType.VISUAL)
        transform = applyScalingOnHomegeneousTransform(visualizer.visual_data.oMg[k].homogeneous, obj.meshScale)
        out.append((name, transform))
    return out


def draw_scene(
    viewer: Any,
    robot: Robot,
    geometry: pin.GeometryModel,
    *,
    framing: Framing,
    style: SceneStyle,
    floor: float,
    qd: Any | None,
    rest: NDArray[np.float64],
) -> Any:
    """Style, camera, floor (at height ``floor`` [m]), target ghost and the robot shown at
    ``rest`` (nq,): the static part of every pdg_pin scene. Returns the robot's
    MeshcatVisualizer (its nodes are under ``/meshcat/pinocchio``)."""
    apply_style(viewer, style)
    set_camera(viewer, framing)
    if style.grid:
        draw_floor(viewer, framing, floor)
    if qd is not None:
        draw_target(viewer, robot, geometry, qd, framing.radius)
    visualizer = load_robot_nodes(viewer, robot, geometry, root="pinocchio")
    visualizer.display(rest)
    return visualizer
