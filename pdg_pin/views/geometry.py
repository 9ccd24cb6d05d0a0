"""The robot's visual geometry, built once per :class:`~pdg_pin.model.robot.Robot`, and what the
views measure on it: the volume the geometry sweeps and the tool point's path.

The geometry comes from what the intake resolved: ``robot.urdf.text`` names only mesh
files that exist (the intake dropped the others, with a warning), and
``robot.package_dirs`` are where its ``package://`` URIs resolve. It is placed on
``robot.model`` itself: Pinocchio's reduced model keeps the frames of the links behind a
locked joint, placed at the locked value, so the geometry of a robot with locked joints
needs no locking of its own.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..exceptions import ModelError
from ..resources import check_mesh_bytes, check_visuals
from ..validation import shown

if TYPE_CHECKING:
    from ..model.robot import Robot

#: Frame names taken as the tool point when the model has one (ROS-Industrial's ``tool0``
#: and the usual others), in order of preference.
TOOL_FRAMES = ("tool0", "tcp", "tool", "ee_link", "end_effector", "flange")
#: Name endings of a tool frame with the robot's prefix (franka's ``panda_hand_tcp``, a
#: dual arm's ``left_tool0``), in order of preference; tried after :data:`TOOL_FRAMES`.
TOOL_FRAME_SUFFIXES = ("_tcp", "_tool0", "_ee")
#: A leaf link whose centre of mass is closer than this to its joint [m] has no tip to
#: trace there (a wrist, a slider block): its joint's origin is traced instead.
_TIP_MIN_OFFSET = 1e-3
#: Configurations sampled to bound the swept volume: the camera needs its extent, not
#: every frame.
SWEEP_SAMPLES = 60

#: Directions along which each visual's outline keeps its farthest point: a mesh's
#: thousands of vertices become this many points whose projection spans the mesh's
#: (to a few per cent: the largest gap between directions is ~25 deg).
OUTLINE_DIRECTIONS = 64
#: Points on a circle of a cylinder, capsule or cone outline.
_CIRCLE_POINTS = 24


@dataclass(frozen=True, eq=False)
class _Visuals:
    geometry: pin.GeometryModel
    outlines: tuple[NDArray[np.float64], ...]  # per visual, (k, 3) [m] in its own frame, scaled


_CACHE: weakref.WeakKeyDictionary[Robot, _Visuals] = weakref.WeakKeyDictionary()


def _visuals(robot: Robot) -> _Visuals:
    found = _CACHE.get(robot)
    if found is None:
        check_visuals(robot)  # before Pinocchio loads every mesh
        dirs = [d for d in robot.package_dirs if d]
        try:
            geometry = pin.buildGeomFromUrdfString(
                robot.model, robot.urdf.text, pin.GeometryType.VISUAL, package_dirs=dirs
            )
        except (RuntimeError, ValueError) as exc:
            first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            raise ModelError(f"cannot build the visual geometry of {shown(robot.name)}: {shown(first)}") from None
        check_mesh_bytes(robot.name, (obj.meshPath for obj in geometry.geometryObjects))
        outlines = tuple(_outline(obj) for obj in geometry.geometryObjects)
        found = _CACHE[robot] = _Visuals(geometry, outlines)
    return found


def visual_model(robot: Robot) -> pin.GeometryModel:
    """The robot's visual geometry, placed on ``robot.model`` (built on first use, then
    shared by every view of this Robot; nothing draws into it).

    Raises:
        ModelError: Pinocchio cannot build the geometry (e.g. a mesh file it cannot read).
    """
    return _visuals(robot).geometry


def has_meshes(geometry: pin.GeometryModel) -> bool:
    """True when some visual is a mesh file (not a primitive shape)."""
    return any(obj.meshPath and Path(obj.meshPath).suffix for obj in geometry.geometryObjects)


def _directions(count: int) -> NDArray[np.float64]:
    """``count`` unit vectors spread evenly over the sphere (a Fibonacci lattice), (count, 3)."""
    k = np.arange(count) + 0.5
    z = 1 - 2 * k / count
    phi = k * np.pi * (3 - np.sqrt(5))
    rho = np.sqrt(1 - z**2)
    return np.column_stack([rho * np.cos(phi), rho * np.sin(phi), z])


def _circle(radius: float, z: float) -> NDArray[np.float64]:
    a = np.linspace(0, 2 * np.pi, _CIRCLE_POINTS, endpoint=False)
    return np.column_stack([radius * np.cos(a), radius * np.sin(a), np.full(a.size, z)])


def _shape_points(shape: object) -> NDArray[np.float64]:
    """Points whose convex hull is (or closely bounds) a coal shape, in its frame [m]."""
    import coal

    sphere = _directions(OUTLINE_DIRECTIONS)
    if isinstance(shape, coal.BVHModelBase):
        return np.asarray(shape.vertices(), dtype=float).reshape(-1, 3)
    if isinstance(shape, coal.Sphere):
        return shape.radius * sphere
    if isinstance(shape, coal.Ellipsoid):
        return sphere * np.asarray(shape.radii)
    if isinstance(shape, coal.Box):
        h = np.asarray(shape.halfSide)
        return np.array([[x, y, z] for x in (-h[0], h[0]) for y in (-h[1], h[1]) for z in (-h[2], h[2])])
    if isinstance(shape, coal.Cylinder):
        return np.vstack([_circle(shape.radius, -shape.halfLength), _circle(shape.radius, shape.halfLength)])
    if isinstance(shape, coal.Capsule):
        return np.vstack(
            [shape.radius * sphere + [0, 0, -shape.halfLength], shape.radius * sphere + [0, 0, shape.halfLength]]
        )
    if isinstance(shape, coal.Cone):
        return np.vstack([_circle(shape.radius, -shape.halfLength), [[0.0, 0.0, shape.halfLength]]])
    shape.computeLocalAABB()  # type: ignore[attr-defined]
    lo, hi = np.array(shape.aabb_local.min_), np.array(shape.aabb_local.max_)  # type: ignore[attr-defined]
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


def _outline(obj: pin.GeometryObject) -> NDArray[np.float64]:
    """At most :data:`OUTLINE_DIRECTIONS` points of a visual, in its frame, scaled: its
    farthest point along each direction. A visual of no known extent is its origin."""
    try:
        points = _shape_points(obj.geometry) * np.asarray(obj.meshScale)
    except (AttributeError, RuntimeError, TypeError, ValueError):
        return np.zeros((1, 3))
    if points.size == 0 or not np.all(np.isfinite(points)):
        return np.zeros((1, 3))
    if len(points) <= OUTLINE_DIRECTIONS:
        return points
    return points[np.unique(np.argmax(points @ _directions(OUTLINE_DIRECTIONS).T, axis=0))]


def swept_points(robot: Robot, q_frames: NDArray[np.float64]) -> NDArray[np.float64]:
    """World points [m] outlining the robot's visual geometry over the configurations
    ``q_frames`` (N, nq) (at most :data:`SWEEP_SAMPLES` of them, evenly spread, the first
    and the last always), with every joint origin: shape (K, 3)."""
    visuals = _visuals(robot)
    model, geometry = robot.model, visuals.geometry
    data, gdata = model.createData(), pin.GeometryData(geometry)
    frames = np.asarray(q_frames)
    picks = np.unique(np.linspace(0, len(frames) - 1, min(len(frames), SWEEP_SAMPLES)).round().astype(int))
    points = []
    for q in frames[picks]:
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, geometry, gdata)
        for k, outline in enumerate(visuals.outlines):
            placement = gdata.oMg[k]
            points.append(outline @ placement.rotation.T + placement.translation)
        points.append(np.array([data.oMi[j].translation for j in range(model.njoints)]))
    return np.vstack(points)


def tool_point(model: pin.Model) -> tuple[int, NDArray[np.float64]]:
    """(joint id, point in that joint's frame [m]) traced as the robot's end effector.

    A frame named in :data:`TOOL_FRAMES`; else the first frame (in the model's order)
    whose name ends in one of :data:`TOOL_FRAME_SUFFIXES`; else the centre of mass of the
    deepest link (a planar arm's tip mass); else, when that sits on its joint, the
    joint's origin.
    """
    names = [frame.name for frame in model.frames]
    for name in TOOL_FRAMES:
        if name in names:
            return _frame_point(model, names.index(name))
    for suffix in TOOL_FRAME_SUFFIXES:
        for index, name in enumerate(names):
            if name.endswith(suffix):
                return _frame_point(model, index)
    deepest = max(range(1, model.njoints), key=lambda j: (len(model.supports[j]), j), default=0)
    lever = np.array(model.inertias[deepest].lever)
    if deepest and np.linalg.norm(lever) > _TIP_MIN_OFFSET:
        return deepest, lever
    return deepest, np.zeros(3)


def _frame_point(model: pin.Model, index: int) -> tuple[int, NDArray[np.float64]]:
    """(parent joint id, origin in that joint's frame [m]) of frame ``index``."""
    frame = model.frames[index]
    return int(frame.parentJoint), np.array(frame.placement.translation)


def tool_path(model: pin.Model, q_frames: NDArray[np.float64]) -> NDArray[np.float64]:
    """World positions [m] of :func:`tool_point` at each configuration of ``q_frames``
    (N, nq): shape (N, 3)."""
    joint, point = tool_point(model)
    data = model.createData()
    path = np.empty((len(q_frames), 3))
    for k, q in enumerate(q_frames):
        pin.forwardKinematics(model, data, q)
        placement = data.oMi[joint]
        path[k] = placement.rotation @ point + placement.translation
    return path
