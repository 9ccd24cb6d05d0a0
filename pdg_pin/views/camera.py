"""Where the camera looks from: a view direction chosen from the robot's joint axes, and
a distance at which the swept volume's projection fills most of the view.

meshcat's camera is three.js' perspective camera (its vertical field of view set to
:data:`CAMERA_FOV_DEG`), whose orbit controls always look at the scene origin. A view
therefore shifts the scene by ``-target`` (:func:`set_camera`) and places the camera at
``position - target``. The distance is fitted to the projection of the swept points (not
to their bounding sphere, which leaves a long arm small in a wide view): at the nominal
aspect :data:`NOMINAL_ASPECT` here, and again in the page at the window's real aspect
(``views/js/fit.js``, the same computation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from .._frozen import ReadOnlyArrays
from .geometry import swept_points
from .motion import configurations

if TYPE_CHECKING:
    from ..model.robot import Robot

#: Vertical field of view of the camera [deg], set on meshcat's (whose default is 75): a
#: longer lens stands farther back, so that an arm filling the view is not distorted
#: as by a wide angle close up (UR5's base looked detached from its arm at 75).
CAMERA_FOV_DEG = 40.0
#: Width / height of the view the camera is fitted to when the real one is unknown (the
#: live view; a page refits at its own): a usual browser window.
NOMINAL_ASPECT = 16 / 9
#: Fraction of the view's width or height (whichever binds) the swept points' projection
#: spans: the geometry, inside its bounding boxes, still fills well over half the view,
#: with a margin around it.
FILL = 0.8
#: Elevation of the camera above the plane of a planar arm [rad]: seen almost face-on,
#: with a hint of depth.
PLANAR_ELEVATION = math.radians(12.0)
#: Elevation of the camera above an arm that moves in a horizontal plane [rad]: from above
#: at a slant (straight down, the orbit controls have no "up").
TOP_ELEVATION = math.radians(55.0)
#: View direction (from the target to the camera) for non-planar arms: front-right,
#: above, like a photograph of an arm on a table.
OBLIQUE_VIEW = (1.0, 0.8, 0.6)
#: Two joint axes count as parallel when the sine of their angle is below this.
_PARALLEL_TOL = 1e-6
#: Smallest scene radius framed [m]: a robot without geometry still gets a sane view.
MIN_SCENE_RADIUS = 0.05
#: Least depth of a kept point in front of the camera, in scene radii: the camera never
#: touches the geometry (meshcat's near plane is at 0.01 m).
NEAR_GAP = 0.05
#: Bisection steps of the fits: the bracket shrinks 2^-50, far below a pixel.
_FIT_STEPS = 50
_UP = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True, eq=False)
class Framing(ReadOnlyArrays):
    """A camera placement that keeps a set of points in view.

    Attributes:
        target: the point looked at [m, world], shape (3,).
        position: the camera [m, world], shape (3,).
        points: the world points [m] kept in view, shape (K, 3) (the vertices of the
            swept volume's hull); a page refits its camera distance to them at its own
            aspect. Empty (0, 3) for a placement given by hand, which is kept as it is.
    """

    target: NDArray[np.float64]
    position: NDArray[np.float64]
    points: NDArray[np.float64]

    @property
    def direction(self) -> NDArray[np.float64]:
        """Unit vector from the target to the camera, shape (3,)."""
        offset = self.position - self.target
        return offset / np.linalg.norm(offset)

    @property
    def radius(self) -> float:
        """Size of the scene [m]: the largest distance of a kept point from the target
        (the camera distance when no point is kept)."""
        if len(self.points) == 0:
            return float(np.linalg.norm(self.position - self.target))
        return max(float(np.max(np.linalg.norm(self.points - self.target, axis=1))), MIN_SCENE_RADIUS)

    @classmethod
    def of(cls, camera: Framing | tuple[Any, Any]) -> Framing:
        """A Framing, or one made of a (target, position) pair given by hand."""
        if isinstance(camera, Framing):
            return camera
        target, position = (np.asarray(v, dtype=float).reshape(3) for v in camera)
        return cls(target=target, position=position, points=np.zeros((0, 3)))


def view_direction(model: pin.Model) -> NDArray[np.float64]:
    """Unit vector from the scene centre to the camera, shape (3,).

    A planar arm (every revolute axis parallel, as in the paper's arms) is seen along
    that axis, tilted up by :data:`PLANAR_ELEVATION` (from above at
    :data:`TOP_ELEVATION` when the axis is vertical); any other arm along
    :data:`OBLIQUE_VIEW`.
    """
    data = model.createData()
    # (6, nv); Pinocchio returns shape (6,) when nv = 1
    jacobian = np.asarray(pin.computeJointJacobians(model, data, pin.neutral(model))).reshape(6, model.nv)
    axes = [w / np.linalg.norm(w) for w in jacobian[3:].T if np.linalg.norm(w) > 1e-9]
    oblique = np.asarray(OBLIQUE_VIEW, dtype=float)
    if axes and all(np.linalg.norm(np.cross(axes[0], w)) < _PARALLEL_TOL for w in axes):
        normal = axes[0]
        # Look from the side of the plane facing +x (then +y): meshcat's default side.
        if normal @ np.array([1.0, 1e-3, 1e-6]) < 0:
            normal = -normal
        tilt = _UP - (_UP @ normal) * normal
        if np.linalg.norm(tilt) > 1e-6:
            direction = normal * math.cos(PLANAR_ELEVATION) + tilt / np.linalg.norm(tilt) * math.sin(PLANAR_ELEVATION)
        else:  # the arm moves in a horizontal plane
            ground = oblique * np.array([1.0, 1.0, 0.0])
            direction = ground / np.linalg.norm(ground) * math.cos(TOP_ELEVATION) + _UP * math.sin(TOP_ELEVATION)
    else:
        direction = oblique
    return direction / np.linalg.norm(direction)


def _camera_basis(direction: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
    """(forward, right, up) unit vectors of a camera looking along ``-direction`` with
    world z up, as three.js' lookAt builds them."""
    forward = -direction
    right = np.cross(forward, _UP)
    if np.linalg.norm(right) < 1e-9:  # looking straight up or down
        right = np.array([1.0, 0.0, 0.0])
    right = right / np.linalg.norm(right)
    return forward, right, np.cross(right, forward)


def project(
    points: NDArray[np.float64],
    target: NDArray[np.float64],
    position: NDArray[np.float64],
    *,
    aspect: float,
    fov_deg: float = CAMERA_FOV_DEG,
) -> NDArray[np.float64]:
    """Normalised device coordinates (x right, y up, both in [-1, 1] inside the view) of
    world ``points`` (K, 3) seen by a camera at ``position`` looking at ``target``, with a
    view of ``aspect`` = width / height: shape (K, 2). Points behind the camera get inf."""
    offset = np.asarray(position, float) - np.asarray(target, float)
    forward, right, up = _camera_basis(offset / np.linalg.norm(offset))
    rel = np.asarray(points, dtype=float) - np.asarray(position, float)
    depth = rel @ forward
    tan_half = math.tan(math.radians(fov_deg) / 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        x = (rel @ right) / (depth * tan_half * aspect)
        y = (rel @ up) / (depth * tan_half)
    behind = depth <= 0
    x[behind], y[behind] = np.inf, np.inf
    return np.column_stack([x, y])


def _bisect(decreasing: Any, lo: float, hi: float, level: float, steps: int) -> float:
    """The argument in [lo, hi] where a decreasing function crosses ``level``."""
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if decreasing(mid) > level else (lo, mid)
    return 0.5 * (lo + hi)


def _distance_bracket(
    ahead: NDArray[np.float64], radius: float, fill: float, tan_half: float, aspect: float
) -> tuple[float, float]:
    """Camera distances between which the fit lies: every point in front of the camera
    (by :data:`NEAR_GAP` radii), and far enough for the bounding sphere to fit."""
    lo = max(float(np.max(-ahead)), 0.0) + NEAR_GAP * radius
    return lo, max(lo, radius * (1 + 1 / (fill * tan_half * min(aspect, 1.0))))


def fit_distance(
    rel: NDArray[np.float64],
    direction: NDArray[np.float64],
    *,
    aspect: float,
    fill: float = FILL,
    fov_deg: float = CAMERA_FOV_DEG,
) -> float:
    """Camera distance [m] from the target at which points ``rel`` (K, 3) [m, relative to
    the target] span ``fill`` of the view's width or height, whichever binds, the camera
    looking at the target along ``-direction``. The extent shrinks monotonically with
    the distance, so a bisection finds it. (``views/js/fit.js`` is this function.)"""
    forward, right, up = _camera_basis(direction)
    tan_half = math.tan(math.radians(fov_deg) / 2)
    radius = max(float(np.max(np.linalg.norm(rel, axis=1))), MIN_SCENE_RADIUS)
    across, high, ahead = np.abs(rel @ right), np.abs(rel @ up), rel @ forward

    def extent(d: float) -> float:
        depth = ahead + d
        return float(max(np.max(across / (depth * tan_half * aspect)), np.max(high / (depth * tan_half))))

    lo, hi = _distance_bracket(ahead, radius, fill, tan_half, aspect)
    return lo if extent(lo) <= fill else _bisect(extent, lo, hi, fill, _FIT_STEPS)


def _hull(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """The vertices of the points' convex hull (what a projection's extent depends on),
    or the points themselves when they are too few or flat for a hull."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        return points[ConvexHull(points).vertices]
    except (QhullError, ValueError):
        return points


def frame_points(
    points: NDArray[np.float64], direction: NDArray[np.float64], *, aspect: float = NOMINAL_ASPECT, fill: float = FILL
) -> Framing:
    """The framing along ``direction`` whose view of ``aspect`` shows the points'
    projection centred, spanning ``fill`` of the width or the height.

    The camera moves in its own frame: sideways by ``a``, up by ``b``, back by ``c``.
    A point's screen x, (X - a) / (depth + c), only depends on ``a`` (and ``c``), its y
    only on ``b``: for each ``c`` the centring offsets are two independent monotone
    roots, and the extent of the centred projection shrinks with ``c`` -- three
    bisections, no iteration that could oscillate.
    """
    kept = _hull(np.asarray(points, dtype=float))
    origin = (kept.min(axis=0) + kept.max(axis=0)) / 2
    forward, right, up = _camera_basis(direction)
    rel = kept - origin
    across, high, ahead = rel @ right, rel @ up, rel @ forward
    tan_half = math.tan(math.radians(CAMERA_FOV_DEG) / 2)
    radius = max(float(np.max(np.linalg.norm(rel, axis=1))), MIN_SCENE_RADIUS)

    def centre(values: NDArray[np.float64], depth: NDArray[np.float64]) -> float:
        def imbalance(a: float) -> float:  # max + min of the screen coordinate: 0 when centred
            screen = (values - a) / depth
            return float(screen.max() + screen.min())

        return _bisect(imbalance, float(values.min()), float(values.max()), 0.0, _FIT_STEPS)

    def placed(c: float) -> tuple[float, float, float]:
        depth = ahead + c
        a, b = centre(across, depth), centre(high, depth)
        spread = max(float(np.max(np.abs(across - a) / depth)) / aspect, float(np.max(np.abs(high - b) / depth)))
        return a, b, spread / tan_half

    lo, hi = _distance_bracket(ahead, radius, fill, tan_half, aspect)
    c = lo if placed(lo)[2] <= fill else _bisect(lambda c: placed(c)[2], lo, hi, fill, _FIT_STEPS)
    a, b, _ = placed(c)
    target = origin + a * right + b * up
    return Framing(target=target, position=target + direction * c, points=kept)


def frame_camera(robot: Robot, q: Any) -> Framing:
    """The :class:`Framing` from which the robot's geometry over the configurations ``q``
    (N, nq) or coordinates (N, n) fills the view.

    Pass it as ``camera=`` to several exports to show them from the same viewpoint.
    """
    q2 = np.atleast_2d(np.asarray(q, dtype=float))
    _, q_a = configurations(robot, np.arange(len(q2), dtype=float), q2)
    return frame_points(swept_points(robot, q_a), view_direction(robot.model))


#: Scene nodes shifted together so that the camera's target sits at the origin: the
#: robot and everything else pdg_pin draws (under /meshcat) and meshcat's axes.
_SHIFTED_NODES = ("/meshcat", "/Axes")
#: Length of meshcat's axes [m] (its AxesHelper(0.5)), and the fraction of the scene's
#: size they are scaled to: visible, never longer than the arm.
_MESHCAT_AXES_LENGTH = 0.5
_AXES_FRACTION = 0.15


def set_camera(viewer: Any, framing: Framing) -> None:
    """Aim meshcat's default camera as ``framing`` says.

    The scene -- the robot and meshcat's axes (scaled to the scene) -- is shifted by
    ``-target``, and the camera is placed at ``position - target``. The camera object
    sits under ``rotated``, which turns meshcat's z-up world into three.js' y-up frame:
    world (x, y, z) is (x, z, -y) there. (Pinocchio's setCameraPosition/Target raise with
    meshcat 0.3.2.)
    """
    shift = np.eye(4)
    shift[:3, 3] = -framing.target
    viewer[_SHIFTED_NODES[0]].set_transform(shift)
    axes = shift.copy()
    axes[:3, :3] *= _AXES_FRACTION * framing.radius / _MESHCAT_AXES_LENGTH
    viewer[_SHIFTED_NODES[1]].set_transform(axes)
    x, y, z = (float(v) for v in framing.position - framing.target)
    lens = viewer["/Cameras/default/rotated/<object>"]
    lens.set_property("fov", CAMERA_FOV_DEG)
    lens.set_property("position", [x, z, -y])
