"""Self-contained HTML animations of a robot's motion.

:func:`animation_html` / :func:`export_html` make one HTML file that holds the whole
meshcat viewer (its JavaScript inlined), the robot's geometry and the animation. It opens
from disk with no network and no server, and plays the motion (meshcat's "Animations"
panel replays it). The floor grid lies under the base, the tool point's path is drawn as
a line, the target posture is a translucent ghost (for robots drawn with meshes, markers
at its joints, so that the page does not hold every mesh twice), and the camera frames
the whole motion at the window's own size.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..exceptions import InputError
from ..outputs.writing import atomic_write
from ._meshcat import meshcat
from .camera import Framing, frame_points, view_direction
from .geometry import swept_points, tool_path, visual_model
from .motion import animation_frames, path_configurations, playback_rate
from .recorder import SceneRecorder, scene_page
from .scene import (
    DEFAULT_STYLE,
    SceneStyle,
    apply_style,
    draw_path,
    draw_scene,
    floor_height,
    node_transforms,
)

if TYPE_CHECKING:
    from ..model.robot import Robot

#: Frames per second of exported animations: smooth to the eye, and 10 s of a 6-DOF arm
#: stay well below 1 MB of keyframes.
DEFAULT_FPS = 30
#: meshcat's "forever" for an animation's repetitions is a large count.
_FOREVER = 2**31 - 1


def keyframe_pose(transform: NDArray[np.float64]) -> tuple[list[float], list[float]]:
    """(position, quaternion x y z w) of a visual's 4x4 transform, as three.js's
    ``Matrix4.decompose`` splits it when meshcat sets it: the rotation left once the
    columns' lengths (the mesh's scale) are divided out, the first negated when the
    transform mirrors (a negative ``scale`` of the URDF). meshcat's own keyframes take the
    quaternion of the whole matrix, which is no rotation of a mirrored mesh: the animation
    turned such a mesh away from where the still view drew it. The scale itself is not
    keyed: it does not move, and stays as the still view set it."""
    linear = np.asarray(transform, dtype=float)[:3, :3]
    scale = np.linalg.norm(linear, axis=0)
    if np.linalg.det(linear) < 0:
        scale[0] = -scale[0]
    rotation = np.eye(4)
    rotation[:3, :3] = linear / scale
    w, x, y, z = meshcat().transformations.quaternion_from_matrix(rotation)
    return [float(c) for c in transform[:3, 3]], [float(x), float(y), float(z), float(w)]


def add_animation(
    viewer: Any, visualizer: Any, frames: NDArray[np.float64], *, fps: float, repetitions: int = 1, play: bool = True
) -> None:
    """Key every visual of ``visualizer`` at each configuration of ``frames`` (F, nq),
    ``fps`` frames per second, as one meshcat animation (poses by :func:`keyframe_pose`)."""
    animation = meshcat().animation.Animation(default_framerate=fps)
    for k, qk in enumerate(frames):
        with animation.at_frame(viewer, k) as frame:
            for name, transform in node_transforms(visualizer, qk):
                position, quaternion = keyframe_pose(transform)
                frame[name].set_property("position", "vector3", position)
                frame[name].set_property("quaternion", "quaternion", quaternion)
    viewer.set_animation(animation, play=play, repetitions=repetitions)


def scene_extent(robot: Robot, frames: Sequence[NDArray[np.float64]]) -> NDArray[np.float64]:
    """World points bounding the robot's geometry over every configuration of every
    array in ``frames`` (each (F, nq)): shape (K, 3)."""
    return np.vstack([swept_points(robot, f) for f in frames])


def animation_html(
    robot: Robot,
    t: Any,
    q: Any,
    *,
    qd: Any | None = None,
    fps: float = DEFAULT_FPS,
    speed: float = 1.0,
    style: SceneStyle = DEFAULT_STYLE,
    title: str | None = None,
    loop: bool = False,
    camera: Framing | tuple[Sequence[float], Sequence[float]] | None = None,
) -> str:
    """A self-contained HTML page animating ``robot`` along a joint trajectory.

    Args:
        robot: a :class:`pdg_pin.model.robot.Robot`.
        t: times [s], shape (N,), strictly increasing.
        q: Pinocchio configurations, shape (N, nq), or joint coordinates, shape (N, n).
        qd: target posture (joint coordinates, shape (n,)), drawn as a translucent ghost.
        fps: most frames per second of the animation (lowered for a long or slow
            playback: :func:`~pdg_pin.views.motion.playback_rate`).
        speed: playback speed (1 = real time, 0.5 = half speed); the playback may last
            at most :data:`pdg_pin.resources.MAX_PLAYBACK`.
        style: floor grid, axes, background and tool path of the scene.
        title: the page title (default: the robot's name).
        loop: replay the animation forever (default: play once; the meshcat
            "Animations" panel replays it).
        camera: a :class:`~pdg_pin.views.camera.Framing` (e.g. :func:`frame_camera` of
            several runs, to show them from one viewpoint), or a (target, camera
            position) pair in world coordinates [m], kept as given; default: framed
            so that the whole motion fills the view.

    Returns:
        The HTML text (meshcat's viewer inlined: no network access is needed to view it).

    Raises:
        InputError: a trajectory of the wrong shape, or a bad ``fps``/``speed``.
    """
    geometry = visual_model(robot)  # within the limits of what an animation draws
    fps = playback_rate(t, fps=fps, speed=speed, nodes=len(geometry.geometryObjects))
    frames = animation_frames(robot, t, q, fps=fps, speed=speed)
    extent = scene_extent(robot, [frames])
    framing = Framing.of(camera) if camera is not None else frame_points(extent, view_direction(robot.model))
    recorder = SceneRecorder()
    viewer = meshcat().Visualizer(window=recorder)
    floor = floor_height(np.vstack([extent, framing.points]))
    visualizer = draw_scene(viewer, robot, geometry, framing=framing, style=style, floor=floor, qd=qd, rest=frames[0])
    if style.path:
        draw_path(viewer, tool_path(robot.model, path_configurations(robot, t, q)))
    add_animation(viewer, visualizer, frames, fps=fps, repetitions=_FOREVER if loop else 1)
    return scene_page(recorder, title=title or f"pdg_pin: {robot.name}", framing=framing)


def empty_scene_html(*, style: SceneStyle = DEFAULT_STYLE, title: str = "pdg_pin: empty scene") -> str:
    """The HTML page of :func:`animation_html` with nothing in the scene.

    A reference for checks: a render of it shows only the background (and the axes if
    ``style`` shows them).
    """
    recorder = SceneRecorder()
    apply_style(meshcat().Visualizer(window=recorder), style)
    return scene_page(recorder, title=title, framing=None)


def export_html(robot: Robot, t: Any, q: Any, path: str | os.PathLike[str], **options: Any) -> Path:
    """Write :func:`animation_html` of the trajectory to ``path`` (atomically): the robot
    first and the output last, as :func:`pdg_pin.export` takes them.

    ``options`` are those of :func:`animation_html` (``qd``, ``fps``, ``speed``, ``style``,
    ``title``, ``loop``, ``camera``). Returns the path written.

    Raises:
        InputError: ``robot`` is a path (the order of 0.2, ``export_html(path, robot, t, q)``).
    """
    if isinstance(robot, (str, os.PathLike)):
        raise InputError(
            "export_html takes the robot first and the path last since 0.3: export_html(robot, t, q, path)",
            parameter="robot",
        )
    html = animation_html(robot, t, q, **options)
    return atomic_write(path, html)
