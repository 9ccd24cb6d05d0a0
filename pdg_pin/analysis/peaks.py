"""The peak torque of a task's run, simulated only as far as it can change the verdict:
:func:`peak_run` -> :class:`PeakRun`.

The torque checks (:func:`pdg_pin.analysis.gate.check`'s torque margin and each candidate
of :func:`pdg_pin.analysis.ramp.shortest_ramp`) need max_t |tau_i(t)| / effort_limit_i
over the task's run. Most of a run is the arm at rest near qd; the peak is made during
the ramp and the transient after it. The run is therefore watched chunk by chunk
(``simulate(..., monitor=...)``) and ended

- (``stop_over=True``, a ramp candidate) once a joint has gone over its limit and the
  ramp is well over (1.5 times its duration): the candidate does not fit, and the peak
  so far (a lower bound of the run's) says by how much;
- once the rest of the run cannot change the largest ratio any more. With the set
  point held (past the ramp) and the controller's G the plant's, the continuous loop's
  energy ``V1 = 1/2 xdot^T M(x) xdot + 1/2 e^T Kp e`` (the paper's Lyapunov function of
  Section III-A) does not increase: ``dV1/dt = -xdot^T Kd xdot``. So from then on
  ``e^T Kp e <= 2 V1``, ``|xdot_i| <= sqrt(2 V1 w_i)`` with ``w_i`` a bound of
  ``(M(x)^-1)_ii`` and ``|G_i(x) - G_i(x_d)| <= sum_j c_ij |e_j|`` with ``c_ij`` a bound of
  ``|dG_i/dx_j|``; dG/dx is the Hessian of the potential, symmetric, so
  ``c_ij = min(k_gi, k_gj) / n`` (k_gi = n max_j |dG_i/dx_j|: a joint without gravity load,
  such as a vertical base axis, couples to none). By Cauchy-Schwarz

      |tau_i| <= |G_i(x_d)| + sqrt(2 V1) (sqrt(kp_i) + kd_i sqrt(w_i) + sqrt(sum_j c_ij^2 / kp_j)).

  ``w_i`` is twice the largest ``(M^-1)_ii`` of x_d and :data:`INVERSE_SAMPLES` random
  postures of the box ``|x_j - x_d,j| <= sqrt(2 V1 / kp_j)`` (within the joint box) that
  holds the rest of the run, and at most ``1 / lambda_min``.

  The run ends when :data:`TAIL_SAFETY` times that bound's excess over |G_i(x_d)| is
  within ``limit_i`` times the largest ratio so far, on every joint: the largest ratio
  (the check's value and its joint) is then the full run's.

The argument is the continuous loop's; the simulated loop is a semi-implicit Euler step,
possibly sampled (zero-order hold), whose energy is not exactly monotone: hence the
factor :data:`TAIL_SAFETY` on the bound, and the cut is used only with a control period
at most :data:`TAIL_PERIOD_FRACTION` of the sampled loop's limit linearised at qd (there
the sampled loop is close to the continuous one), with the bounds' lambda_min and k_gi
(the certified k_gi_upper when computed), an unclamped torque and the plant's own G. In
every other case the run goes to its end. The tests compare every cut run with the full
one (the same largest ratio and joint, to rounding) on planar, 6- and 7-joint arms.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._frozen import ReadOnlyArrays
from ..bounds.compute import DynamicsBounds
from ..drives.actuators import effort_limits
from ..drives.control_rate import batch_mass_matrices, period_limit
from ..model.robot import Robot
from ..simulation.driver import DEFAULT_DT, DEFAULT_DURATION, Samples, simulate
from ..simulation.steppers import DEFAULT_SCHEME
from ..spatial import wrap_angle
from ..tuning.gains import Gains, gain_vectors
from ..validation import joint_target, time_grid

__all__ = ["TAIL_PERIOD_FRACTION", "TAIL_SAFETY", "PeakRun", "peak_run"]

#: Factor on the energy bound of the rest of the run (module docstring): the simulated
#: loop's energy may rise a little where the continuous loop's cannot.
TAIL_SAFETY = 2.0
#: The energy bound cuts a sampled run only with a control period at most this fraction
#: of the sampled loop's limit linearised at qd.
TAIL_PERIOD_FRACTION = 0.5
#: Random postures of the box around x_d whose (M^-1)_ii bound the velocities (module
#: docstring).
INVERSE_SAMPLES = 64
#: A candidate over its limit is ended this many ramp durations into the run.
_OVER_RAMPS = 1.5


@dataclass(frozen=True, eq=False)
class PeakRun(ReadOnlyArrays):
    """The peak torque of one run of a task (:func:`peak_run`).

    Attributes:
        peak_tau: max |tau_i| over the simulated part [N m or N], shape (n,).
        effort_limit: the limits [N m or N], shape (n,), inf where unlimited.
        simulated: how much of the run was simulated [s].
        duration: the task's run [s].
        over: the run was ended because a joint went over its limit (a ramp candidate
            that does not fit; ``peak_tau`` is then a lower bound of the run's).
        tail: the bound on |tau_i| over the rest of the run [N m or N], shape (n,), None
            when the run was simulated to its end or ended ``over``.
        task: what the run was (gains, task, numerics), to tell whether another run
            would be the same.
    """

    peak_tau: NDArray[np.float64]
    effort_limit: NDArray[np.float64]
    simulated: float
    duration: float
    over: bool
    tail: NDArray[np.float64] | None
    task: tuple[Any, ...]

    @property
    def ratio(self) -> NDArray[np.float64]:
        """peak_tau / effort_limit per joint (0 where unlimited), shape (n,)."""
        return self.peak_tau / self.effort_limit

    @property
    def fits(self) -> bool:
        """Every joint's peak within its limit over the whole run."""
        return not self.over and bool(np.all(self.peak_tau <= self.effort_limit))

    @property
    def cut(self) -> bool:
        """The run was ended before its duration."""
        return self.simulated < self.duration * (1 - 1e-12)


def task_key(
    gains: Gains,
    x_d: NDArray[np.float64],
    x_0: NDArray[np.float64],
    ramp: float | None,
    duration: float,
    dt: float,
    scheme: str,
    control_period: float | None,
    limits: NDArray[np.float64],
) -> tuple[Any, ...]:
    """What makes two runs the same run (the task, the gains, the numerics)."""
    return (
        np.asarray(gains.kp).tobytes(),
        np.asarray(gains.kd).tobytes(),
        x_d.tobytes(),
        x_0.tobytes(),
        None if ramp is None else float(ramp),
        float(duration),
        float(dt),
        scheme,
        None if control_period is None else float(control_period),
        limits.tobytes(),
    )


def peak_run(
    robot: Robot,
    gains: Gains,
    *,
    qd: Sequence[float] | NDArray[np.float64],
    q0: Sequence[float] | NDArray[np.float64] | None = None,
    ramp: float | None = None,
    duration: float = DEFAULT_DURATION,
    dt: float = DEFAULT_DT,
    scheme: str = DEFAULT_SCHEME,
    control_period: float | None = None,
    effort_limit: Sequence[float] | NDArray[np.float64] | None = None,
    bounds: DynamicsBounds | None = None,
    stop_over: bool = False,
    check_stability: bool = True,
    gravity_model: Any = None,
) -> PeakRun:
    """The peak |tau| of the run of ``gains`` from q0 to qd, simulated as far as it can
    change the largest peak-to-limit ratio (module docstring).

    Args:
        robot, gains, qd, q0, ramp, duration, dt, scheme, control_period, gravity_model:
            the run, as :func:`pdg_pin.simulation.driver.simulate` (unclamped).
        effort_limit: as :func:`pdg_pin.drives.actuators.effort_limits` (None: the URDF's).
        bounds: the robot's bounds (lambda_min and k_gi: the energy bound of the rest of
            the run); None: the run goes to its end (or to ``stop_over``'s end).
        stop_over: end the run once a joint is over its limit (past 1.5 ramps).
        check_stability: as simulate's.

    Raises:
        InputError, SimulationDiverged: as :func:`pdg_pin.simulation.driver.simulate`.
    """
    limits = effort_limits(robot, effort_limit)
    x_d = joint_target(robot, qd, "qd")
    x_0 = np.zeros(robot.n) if q0 is None else joint_target(robot, q0, "q0")
    kp, kd = gain_vectors(robot, gains)
    tail = _TailBound.of(robot, kp, kd, x_d, bounds, control_period, gravity_model)
    peak = np.zeros(robot.n)
    state: dict[str, Any] = {"over": False, "tail": None}
    held_from = 0.0 if ramp is None else float(ramp)
    over_after = _OVER_RAMPS * held_from

    def monitor(samples: Samples) -> bool:
        if samples.tau.size:
            np.maximum(peak, np.abs(samples.tau).max(axis=0), out=peak)
        if stop_over and samples.end >= over_after and np.any(peak > limits):
            state["over"] = True
            return True
        if tail is None or samples.end < held_from:
            return False
        finite = np.isfinite(limits)
        worst = float(np.max(np.where(finite, peak / np.where(finite, limits, 1.0), 0.0)))
        within = np.where(finite, limits * worst, peak) if finite.any() else peak.copy()
        bound = tail(samples.x_end, samples.xdot_end, within)
        if bound is not None and np.all(bound <= within):
            state["tail"] = bound
            return True
        return False

    run = simulate(
        robot,
        gains,
        qd=x_d,
        q0=x_0,
        duration=duration,
        dt=dt,
        scheme=scheme,
        ramp=ramp,
        control_period=control_period,
        effort_limit=limits,
        check_stability=check_stability,
        gravity_model=gravity_model,
        monitor=monitor,
    )
    return PeakRun(
        peak,
        limits,
        float(run.t[-1]),
        time_grid(dt, duration) * float(dt),
        bool(state["over"]),
        state["tail"],
        task_key(gains, x_d, x_0, ramp, duration, dt, scheme, control_period, limits),
    )


@dataclass(frozen=True)
class _TailBound:
    """The energy bound of the rest of a run (module docstring), per joint."""

    mechanism: Any
    kp: NDArray[np.float64]
    kd: NDArray[np.float64]
    x_d: NDArray[np.float64]
    continuous: NDArray[np.bool_]
    gravity_at_target: NDArray[np.float64]
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    inverse_cap: float  # 1 / lambda_min
    coupling: NDArray[np.float64]  # sqrt(sum_j c_ij^2 / kp_j)
    rng: np.random.Generator

    @classmethod
    def of(
        cls,
        robot: Robot,
        kp: NDArray[np.float64],
        kd: NDArray[np.float64],
        x_d: NDArray[np.float64],
        bounds: DynamicsBounds | None,
        control_period: float | None,
        gravity_model: Any,
    ) -> _TailBound | None:
        """The bound, or None where it does not apply (module docstring)."""
        if bounds is None or gravity_model is not None or bounds.lambda_min is None or bounds.k_gi is None:
            return None
        if tuple(bounds.joint_names) != tuple(robot.joint_names) or not bounds.lambda_min > 0:
            return None
        mech = robot.mechanism
        if control_period is not None:
            if control_period > TAIL_PERIOD_FRACTION * period_limit(mech.mass_matrix(x_d), kp, kd):
                return None
        k_gi = np.asarray(bounds.k_gi_upper if bounds.k_gi_upper is not None else bounds.k_gi, float)
        entries = np.minimum.outer(k_gi, k_gi) / robot.n  # c_ij
        return cls(
            mech,
            kp,
            kd,
            x_d,
            np.asarray(mech.continuous, bool),
            np.abs(mech.gravity(x_d)),
            np.asarray(mech.lower, float),
            np.asarray(mech.upper, float),
            1.0 / float(bounds.lambda_min),
            np.sqrt((entries**2 / kp[None, :]).sum(axis=1)),
            np.random.default_rng(0),
        )

    def __call__(
        self, x: NDArray[np.float64], xdot: NDArray[np.float64], within: NDArray[np.float64] | None = None
    ) -> NDArray[np.float64] | None:
        """The bound on |tau_i| from the state (x, xdot) on, with the set point held, (n,);
        with ``within`` (n,): None as soon as the bound cannot be within it."""
        e = self.x_d - x
        if self.continuous.any():
            e = np.where(self.continuous, wrap_angle(e), e)
        energy = max(0.5 * float(xdot @ self.mechanism.mass_matrix(x) @ xdot) + 0.5 * float(self.kp @ (e * e)), 0.0)
        scale = TAIL_SAFETY * math.sqrt(2 * energy)
        partial = self.gravity_at_target + scale * (np.sqrt(self.kp) + self.coupling)
        if within is not None and np.any(partial > within):
            return None  # the velocity term only adds: no need to sample the inertia
        radius = np.sqrt(2 * energy / self.kp)
        low, high = np.maximum(self.x_d - radius, self.lower), np.minimum(self.x_d + radius, self.upper)
        postures = low + (high - low) * self.rng.random((INVERSE_SAMPLES, self.x_d.size))
        w = np.minimum(2.0 * max_inverse_diagonal(self.mechanism, np.vstack([postures, self.x_d])), self.inverse_cap)
        return np.asarray(partial + scale * self.kd * np.sqrt(w), dtype=float)


def max_inverse_diagonal(mechanism: Any, postures: NDArray[np.float64]) -> NDArray[np.float64]:
    """max over ``postures`` (N, n) of the diagonal of M(x)^-1, shape (n,)."""
    masses = batch_mass_matrices(mechanism, postures)
    return np.asarray(np.linalg.inv(masses).diagonal(axis1=1, axis2=2).max(axis=0), dtype=float)
