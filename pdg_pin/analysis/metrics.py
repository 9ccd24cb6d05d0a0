"""Performance indexes of a closed-loop run (paper Section IV): :func:`evaluate`.

With ``e(t) = qd - x(t)`` the position error (joint coordinates, wrapped on continuous
joints), ``tau(t)`` the applied torque (PD+G law including gravity compensation),
``T = t_f - t_0`` and every integral taken by the trapezoid rule on the samples:

- ``l2_error = sqrt(1/T * int ||e||^2 dt)``, eq. (44) [rad];
- ``tau_rms = sqrt(1/T * int ||tau||^2 dt)`` and ``tau_mean = 1/T * int ||tau|| dt``
  [N m]: the paper's ``||tau|| = sqrt(tau^T tau)`` reduced over the run in two ways;
- ``overshoot_percent[i] = 100 * max(0, max_t (x_i(t) - x_i(0)) / s_i - 1)`` with the
  step ``s_i = qd_i - x_i(0)``; None where ``|s_i| <`` :data:`ZERO_STEP` (a joint
  with no step has no overshoot to speak of);
- ``settling_time[i]``: the first sample time from which ``|e_i|`` stays within
  :data:`SETTLING_BAND` (2 %) of ``|s_i|`` to the end of the run [s]; None where the
  step is zero or the joint never settles within the run;
- ``peak_tau[i] = max_t |tau_i(t)|`` [N m];
- ``saturated_time[i]``: the time during which ``|tau_i|`` is at or beyond joint i's
  effort limit (``Trajectory.effort_limit``) [s]: sample k counts for ``t_{k+1} - t_k``
  (the torque of a sample is applied until the next one); for a clamped run the time the
  drive spent at its limit, for an unclamped one the time it was asked for more than it
  has; 0 where the joint is unlimited;
- ``final_error = ||e(t_f)||`` [rad].

:func:`effort_limit_exceeded` sets ``peak_tau`` against the actuators' effort limits of
the URDF (``<limit effort=...>``, :attr:`pdg_pin.model.robot.Robot.effort_limit`): the paper's
rules do not look at them, so a tuned run can ask for more torque than the motors have.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._frozen import ReadOnlyArrays
from ..exceptions import PdgWarning
from ..model.robot import Robot
from ..simulation.trajectory import Trajectory
from ..validation import instance_argument

#: Width of the settling band, relative to the step (the usual 2 % criterion).
SETTLING_BAND = 0.02
#: A step smaller than this [rad or m] counts as no step (overshoot and settling
#: undefined): far below any set-point change, far above rounding.
ZERO_STEP = 1e-9


@dataclass(frozen=True, eq=False)
class Metrics(ReadOnlyArrays):
    """The indexes of one run (definitions in the module docstring).

    Attributes:
        l2_error: eq. (44) [rad].
        tau_rms: RMS over time of ||tau|| [N m].
        tau_mean: time mean of ||tau|| [N m].
        overshoot_percent: per joint [%], None where the step is zero.
        settling_time: per joint [s], None where the step is zero or it never settles.
        peak_tau: per joint max |tau_i| [N m], shape (n,).
        final_error: ||qd - x(t_f)|| [rad].
        saturated_time: per joint, time at or beyond the effort limit [s], shape (n,).
    """

    l2_error: float
    tau_rms: float
    tau_mean: float
    overshoot_percent: tuple[float | None, ...]
    settling_time: tuple[float | None, ...]
    peak_tau: NDArray[np.float64]
    final_error: float
    saturated_time: NDArray[np.float64]

    def to_dict(self) -> dict[str, Any]:
        return {
            "l2_error": self.l2_error,
            "tau_rms": self.tau_rms,
            "tau_mean": self.tau_mean,
            "overshoot_percent": list(self.overshoot_percent),
            "settling_time": list(self.settling_time),
            "peak_tau": self.peak_tau.tolist(),
            "final_error": self.final_error,
            "saturated_time": self.saturated_time.tolist(),
        }


def time_mean(t: NDArray[np.float64], values: NDArray[np.float64]) -> float:
    """1/T * int values dt by the trapezoid rule (values shape (N,))."""
    span = float(t[-1] - t[0])
    return float(np.trapezoid(values, t) / span)


def _norms(values: NDArray[np.float64]) -> tuple[NDArray[np.float64], float]:
    """(||v_k|| / s per row, s): the row norms scaled by s = max |v| (1 when it is 0 or
    not finite), so that squares of values up to the float limit do not overflow."""
    scale = float(np.max(np.abs(values))) if values.size else 0.0
    if not (np.isfinite(scale) and scale > 0):
        scale = 1.0
    return np.linalg.norm(values / scale, axis=1), scale


def evaluate(trajectory: Trajectory, qd: NDArray[np.float64] | None = None) -> Metrics:
    """Indexes of ``trajectory`` towards ``qd`` (joint coordinates (n,); default: the
    trajectory's own set point).

    Norms and RMS values are computed without overflow for torques up to the float limit
    (a model with inertias of 1e200 kg m^2 gives finite ones); an index that is still not
    finite (the torques themselves overflowed) is reported in a :class:`PdgWarning`.

    Raises:
        InputError: ``qd`` is not one finite number per joint of the run.
    """
    instance_argument(trajectory, Trajectory, "trajectory", "a Trajectory (from simulate(...))")
    t = trajectory.t
    error = trajectory.error(qd)
    tau = trajectory.tau
    tau_norm, scale = _norms(tau)
    step = error[0]  # = qd - x(0), wrapped on continuous joints
    overshoot: list[float | None] = []
    settling: list[float | None] = []
    for i, s in enumerate(step):
        if abs(s) < ZERO_STEP:
            overshoot.append(None)
            settling.append(None)
            continue
        progress = 1.0 - error[:, i] / s  # (x_i - x_i(0)) / s_i, 1 at the set point
        overshoot.append(100.0 * max(0.0, float(progress.max()) - 1.0))
        outside = np.flatnonzero(np.abs(error[:, i]) > SETTLING_BAND * abs(s))
        if outside.size == 0:
            settling.append(float(t[0]))
        elif outside[-1] == t.size - 1:
            settling.append(None)
        else:
            settling.append(float(t[outside[-1] + 1]))
    metrics = Metrics(
        l2_error=float(np.sqrt(time_mean(t, np.sum(error**2, axis=1)))),
        tau_rms=scale * float(np.sqrt(time_mean(t, tau_norm**2))),
        tau_mean=scale * time_mean(t, tau_norm),
        overshoot_percent=tuple(overshoot),
        settling_time=tuple(settling),
        peak_tau=np.abs(tau).max(axis=0),
        final_error=float(np.linalg.norm(error[-1])),
        saturated_time=saturated_time(trajectory),
    )
    _warn_if_not_finite(metrics)
    return metrics


def _warn_if_not_finite(metrics: Metrics) -> None:
    values = {
        "l2_error": metrics.l2_error,
        "tau_rms": metrics.tau_rms,
        "tau_mean": metrics.tau_mean,
        "peak_tau": float(np.max(metrics.peak_tau)),
        "final_error": metrics.final_error,
    }
    bad = [name for name, value in values.items() if not np.isfinite(value)]
    if bad:
        warnings.warn(
            PdgWarning(
                f"{', '.join(bad)} of the run {'is' if len(bad) == 1 else 'are'} not finite (the torques or errors "
                "overflow the float range): the model's masses, inertias or lengths, or the gains, are far from a "
                "real arm's; check their values and units (kg, kg m^2, m)"
            ),
            stacklevel=3,
        )


def saturated_time(trajectory: Trajectory) -> NDArray[np.float64]:
    """Per joint, the time [s] during which |tau_i| is at or beyond the run's effort limit
    (module docstring), shape (n,); zeros when the run has no limits."""
    n = trajectory.tau.shape[1]
    if trajectory.effort_limit is None:
        return np.zeros(n)
    at_limit = np.abs(trajectory.tau[:-1]) >= trajectory.effort_limit  # inf: never
    return np.diff(trajectory.t) @ at_limit


@dataclass(frozen=True)
class EffortExcess:
    """A joint whose peak applied |tau| is above its actuator's effort limit.

    Attributes:
        joint: the joint's name.
        peak: max_t |tau_i(t)| of the run [N m, or N for a prismatic joint].
        limit: the URDF's effort limit of the joint [N m or N].
    """

    joint: str
    peak: float
    limit: float

    def to_dict(self) -> dict[str, Any]:
        return {"joint": self.joint, "peak": self.peak, "limit": self.limit}


def effort_limit_exceeded(
    robot: Robot, trajectory: Trajectory, metrics: Metrics | None = None
) -> tuple[EffortExcess, ...]:
    """The joints of ``trajectory`` whose peak |tau| exceeds ``robot``'s effort limit.

    Args:
        robot: the :class:`pdg_pin.model.robot.Robot` that was simulated (its ``joint_names``
            and ``effort_limit`` (n,) [N m or N], used when the run does not record the
            limits it was measured against, ``Trajectory.effort_limit``).
        trajectory: the run; its ``joint_names`` name the columns of its ``tau``.
        metrics: the run's :func:`evaluate` (its ``peak_tau`` is used), or None to take
            the peak from ``trajectory.tau``.

    Returns:
        one :class:`EffortExcess` per exceeding joint, in the trajectory's joint order;
        joints whose limit is missing, zero or not finite (no limit to respect) are skipped.
    """
    peak = np.abs(trajectory.tau).max(axis=0) if metrics is None else np.asarray(metrics.peak_tau, dtype=float)
    recorded = trajectory.effort_limit  # a run made by simulate records its limits (None otherwise)
    limits = dict(
        zip(
            trajectory.joint_names if recorded is not None else robot.joint_names,
            np.asarray(recorded if recorded is not None else robot.effort_limit, dtype=float),
        )
    )
    found = []
    for name, value in zip(trajectory.joint_names, peak):
        limit = limits.get(name)
        if limit is None or not (np.isfinite(limit) and limit > 0):
            continue
        if value > limit:
            found.append(EffortExcess(name, float(value), float(limit)))
    return tuple(found)
