"""The motion a view shows: a checked trajectory, its frames at a playback rate, and the
configurations shown at rest and as the target.

Times ``t`` are (N,) [s], strictly increasing; configurations are Pinocchio's ``q``
(N, nq), the coordinates of every tree joint (N, nv), or the tuned coordinates (N, n) (a
closed chain assembled at each: see :meth:`pdg_pin.model.robot.Robot.configuration`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..exceptions import InputError, ModelError
from ..resources import animation_rate, check_playback
from ..validation import positive_number, real_array

if TYPE_CHECKING:
    from ..model.robot import Robot


def configurations(robot: Robot, t: Any, q: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Check (t, q); return t (N,) and Pinocchio configurations (N, nq).

    Raises:
        InputError: shapes that do not match, non-finite values, times not increasing.
    """
    t_a = np.asarray(t, dtype=float).reshape(-1)
    q_a = np.asarray(q, dtype=float)
    if q_a.ndim == 1:
        q_a = q_a.reshape(1, -1)
    if q_a.ndim != 2 or q_a.shape[0] != t_a.size or t_a.size == 0:
        raise InputError(
            f"trajectory shapes do not match: t has shape {t_a.shape}, q {np.shape(q)}; give t (N,) and q (N, nq)",
            parameter="q",
            expected=(t_a.size, robot.nq),
            got=np.shape(q),
        )
    if not (np.all(np.isfinite(t_a)) and np.all(np.isfinite(q_a))):
        raise InputError("trajectory contains NaN or inf; give finite times and configurations", parameter="q")
    if np.any(np.diff(t_a) <= 0):
        raise InputError("trajectory times must be strictly increasing", parameter="t")
    if q_a.shape[1] == robot.nq:
        return t_a, q_a
    if q_a.shape[1] == robot.nv:
        return t_a, np.array([pin.integrate(robot.model, robot.neutral, x) for x in q_a])
    if q_a.shape[1] == robot.n:
        return t_a, np.array([robot.configuration(x) for x in q_a])
    raise InputError(
        f"q has {q_a.shape[1]} columns but {robot.name} has nq = {robot.nq}, nv = {robot.nv}, n = {robot.n}; "
        "give Pinocchio configurations, tree joint coordinates or tuned coordinates",
        parameter="q",
        expected=robot.nq,
        got=q_a.shape[1],
    )


def playback_rate(t: Any, *, fps: float, speed: float, nodes: int | None) -> float:
    """Frames per second of a playback of times ``t`` (N,) [s] at ``speed``: ``fps``,
    lowered so that an animation of ``nodes`` moving visual elements (None: a live view)
    stays within the keyframe limits, and never more frames than ``t`` has samples
    (:func:`pdg_pin.resources.animation_rate`).

    Raises:
        InputError: ``fps`` or ``speed`` not a positive number, or a playback longer than
            :data:`pdg_pin.resources.MAX_PLAYBACK`.
    """
    return animation_rate(real_array(t, "t").reshape(-1), speed=speed, fps=fps, nodes=nodes)


def frame_times(t: NDArray[np.float64], fps: float, speed: float) -> NDArray[np.float64]:
    """Trajectory times [s] shown at each frame of a playback at ``speed`` x real time
    and ``fps`` frames per second of wall time (choose ``fps`` with :func:`playback_rate`).

    Raises:
        InputError: ``fps`` or ``speed`` not a positive number, or a playback longer than
            :data:`pdg_pin.resources.MAX_PLAYBACK`.
    """
    rate = positive_number(fps, "fps")
    duration = float(t[-1] - t[0])
    speed = check_playback(duration, speed)
    frames = math.floor(duration / speed * rate) + 1
    return np.minimum(t[0] + np.arange(frames) * speed / rate, t[-1])


def resample(
    model: pin.Model, t: NDArray[np.float64], q: NDArray[np.float64], times: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Configurations at ``times`` (inside [t0, tN]), interpolated on the configuration
    manifold with ``pin.interpolate`` (right for continuous joints too): (len(times), nq)."""
    index = np.clip(np.searchsorted(t, times, side="right") - 1, 0, max(t.size - 2, 0))
    out = np.empty((times.size, q.shape[1]))
    for k, (i, tk) in enumerate(zip(index, times)):
        if t.size == 1:
            out[k] = q[0]
            continue
        alpha = float(np.clip((tk - t[i]) / (t[i + 1] - t[i]), 0.0, 1.0))
        out[k] = pin.interpolate(model, q[i], q[i + 1], alpha)
    return out


def animation_frames(robot: Robot, t: Any, q: Any, *, fps: float, speed: float) -> NDArray[np.float64]:
    """The checked trajectory's configurations at each frame of a playback: (F, nq)."""
    t_a, q_a = configurations(robot, t, q)
    return resample(robot.model, t_a, q_a, frame_times(t_a, fps, speed))


#: Most configurations a drawn tool path is made of: a 10 s run at the default 1 ms
#: step has 10 001 samples; 2 000 (one per 5 ms there) stay smooth at any zoom while a
#: path costs ~32 KB of the page. The animation's frames are not used: at a high
#: playback speed they are a few dozen, and the path drawn through them was jagged.
PATH_POINTS = 2000


def path_configurations(robot: Robot, t: Any, q: Any) -> NDArray[np.float64]:
    """The configurations a tool path is drawn through: the checked trajectory's own
    samples, or :data:`PATH_POINTS` of them interpolated at even times when it has more:
    shape (min(N, PATH_POINTS), nq)."""
    t_a, q_a = configurations(robot, t, q)
    if t_a.size <= PATH_POINTS:
        return q_a
    return resample(robot.model, t_a, q_a, np.linspace(t_a[0], t_a[-1], PATH_POINTS))


def rest_configuration(robot: Robot) -> NDArray[np.float64]:
    """What a view shows before anything is played: the neutral configuration, or for a
    closed chain the mechanism assembled at zero actuated coordinates (its neutral
    configuration violates the closure) when it assembles there."""
    if not robot.is_closed_chain:
        return robot.neutral
    try:
        return robot.configuration(np.zeros(robot.n))
    except ModelError:  # no assembly at zero: show the tree as it is
        return robot.neutral


def target_configuration(robot: Robot, qd: Any) -> NDArray[np.float64]:
    """Pinocchio configuration (nq,) of a target posture given as tuned coordinates (n,)
    -- for a closed chain its actuated coordinates, the passive joints assembled -- or,
    for an open chain with continuous joints, as a configuration (nq,)."""
    array = np.asarray(qd, dtype=float).reshape(-1)
    if not robot.is_closed_chain and array.size == robot.nq != robot.nv:
        return array
    return robot.configuration(robot.vector(array, "qd"))
