"""Closed-loop PD+G simulation: :func:`simulate`, the one driver for every mechanism.

The plant is the robot's rigid-body dynamics ``M(q) qddot + C(q, qdot) qdot + G(q) = tau``
(eq. 1); the controller is the PD+G law of eq. (9) on the tuned coordinates
(:class:`pdg_pin.simulation.controller.Controller`). The driver checks the arguments, warns before
running when dt is outside the scheme's stability region on the linearised loop, allocates
the run, lets the robot's mechanism step it (:mod:`pdg_pin.simulation.steppers`: the tree's one-ABA
semi-implicit step or RK4; a closed chain's reduced, projected steps), checks every
:data:`pdg_pin.simulation.steppers.CHECK_EVERY` steps that the state stays finite and bounded, reports
progress, and returns a frozen :class:`pdg_pin.simulation.trajectory.Trajectory` whose applied torque
is computed on first read.

Schemes (``scheme=``): ``"semi-implicit"`` (default; the damping implicit, one ABA call per
step on a tree) and ``"rk4"`` (classical Runge-Kutta 4, more accurate, 4-5x slower).

What a real drive adds (docs/real-arm.md): ``saturate`` clamps the torque at the effort
limits, ``ramp`` moves the set point along a minimum-jerk path, ``control_period`` samples
the law and holds it (zero-order hold) while the plant steps at dt; every mechanism and
scheme runs them (:mod:`pdg_pin.simulation.steppers`).
Measured against a DOP853 reference (tests/simulation/test_simulation.py, docs/simulation.md): the
metrics of the paper's 8 runs are within 0.1 % at dt = 1e-3.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..drives.actuators import effort_limits
from ..drives.control_rate import period_limit
from ..exceptions import InputError, PdgWarning, SimulationDiverged
from ..model.mechanism import Mechanism
from ..model.robot import Robot, robot_argument
from ..spatial import wrap_angle
from ..tuning.gains import Gains, gain_vectors
from ..validation import (
    MAX_COORDINATE,
    joint_target,
    positive_number,
    progress_argument,
    time_grid,
)
from .controller import Controller
from .setpoints import MinimumJerk
from .steppers import CHECK_EVERY, DEFAULT_SCHEME, SCHEMES, stepper_for
from .trajectory import Trajectory

__all__ = [
    "CHECK_EVERY",
    "DEFAULT_DT",
    "DEFAULT_DURATION",
    "DEFAULT_SCHEME",
    "DEFAULT_STEPS_PER_PERIOD",
    "SCHEMES",
    "Samples",
    "simulate",
]

DEFAULT_DURATION = 10.0  # [s], the paper's runs (Section IV)
DEFAULT_DT = 1e-3  # [s], 1 kHz, a usual joint-control rate
#: Plant steps per control period that front ends choose when a control period is given
#: without a dt: the plant integration error within one held period stays ~5 % of the
#: held torque's effect (semi-implicit Euler's (k + 1) / 2k against the exact 1/2).
DEFAULT_STEPS_PER_PERIOD = 20
#: A joint velocity beyond this [rad/s or m/s] is an exploding state, not a motion: no
#: arm joint exceeds ~50 rad/s, and a numerical instability grows exponentially, so it
#: crosses any such threshold within a few steps of leaving the physical range.
EXPLODING_VELOCITY = 1e4
#: A configuration coordinate beyond this [rad or m] is an exploding state as well: ten
#: times the largest target or start accepted (validation.MAX_COORDINATE).
EXPLODING_COORDINATE = 10 * MAX_COORDINATE
#: Stability limits of the schemes on the linearised loop (eigenvalues of M^-1 K):
#: symplectic Euler is stable for dt omega < 2; RK4's region reaches 2.785 on the
#: negative real axis and 2.828 on the imaginary axis.
_STIFFNESS_LIMIT = {"semi-implicit": 2.0, "rk4": 2.828}
_DAMPING_LIMIT = {"semi-implicit": math.inf, "rk4": 2.785}
#: The suggested dt keeps this fraction of the stability limit, for the variation of
#: M(q) along the motion that the check at q0 and qd does not see.
_DT_SAFETY = 0.5
#: Most steps of the short run that checks a time step suggested after a divergence
#: (:func:`stays_finite`): a short check, not a second simulation.
MAX_CHECK_STEPS = 20_000


def simulate(
    robot: Robot,
    gains: Gains,
    *,
    qd: Sequence[float] | NDArray[np.float64],
    q0: Sequence[float] | NDArray[np.float64] | None = None,
    qdot0: Sequence[float] | NDArray[np.float64] | None = None,
    duration: float = DEFAULT_DURATION,
    dt: float = DEFAULT_DT,
    scheme: str = DEFAULT_SCHEME,
    gravity_model: pin.Model | Robot | None = None,
    progress: Callable[[int], None] | None = None,
    check_stability: bool = True,
    effort_limit: Sequence[float] | NDArray[np.float64] | None = None,
    saturate: bool = False,
    ramp: float | None = None,
    control_period: float | None = None,
    monitor: Callable[[Samples], bool] | None = None,
) -> Trajectory:
    """Simulate the PD+G closed loop of ``robot`` under ``gains`` towards ``qd``.

    Args:
        robot: a :class:`pdg_pin.model.robot.Robot` (open or closed chain).
        gains: a :class:`pdg_pin.tuning.gains.Gains` for its n tuned joints.
        qd: set point, tuned coordinates [rad or m], shape (n,).
        q0: initial tuned coordinates, shape (n,); zeros by default.
        qdot0: initial tuned velocities, shape (n,); zeros by default.
        duration: simulated time [s] (rounded to a whole number of steps).
        dt: time step [s].
        scheme: ``"semi-implicit"`` (default) or ``"rk4"``.
        gravity_model: the model the controller's G comes from when it is not the
            plant's: a ``pinocchio.Model`` or a Robot with the same tree joints.
        progress: called with the number of steps done since the previous call.
        check_stability: warn (PdgWarning) before running when dt is outside the
            scheme's stability region on the linearised loop at q0 and qd (with a
            control period: when the period is beyond the sampled loop's limit there,
            :func:`pdg_pin.drives.control_rate.period_limit`).
        effort_limit: the actuators' limits, one per tuned joint [N m or N] (0: none);
            default the URDF's ``<limit effort>`` (:func:`pdg_pin.drives.actuators.effort_limits`).
            The run records them (``Trajectory.effort_limit``; ``Metrics.saturated_time``
            is measured against them) and clamps at them with ``saturate``.
        saturate: clamp the applied torque at the effort limits, like a real drive
            (joints without a limit are not clamped; with none, nothing is, and the run
            is the unclamped one, ``Trajectory.saturated`` False).
        ramp: move the set point from q0 to qd along a minimum-jerk path over this many
            seconds, then hold it (:class:`pdg_pin.simulation.setpoints.MinimumJerk`); None: a step.
            The metrics stay defined against the final qd.
        control_period: compute the torque every this many seconds and hold it (a
            sampled controller with a zero-order hold); a whole multiple of dt (to a
            relative 1e-9). None: a continuous-time controller.
        monitor: called after each chunk of :data:`CHECK_EVERY` steps with the
            :class:`Samples` the chunk adds (their applied torque); True ends the run
            there, and the trajectory is then shorter than ``duration``.

    Returns:
        the :class:`Trajectory` of N = steps + 1 samples (fewer when ``monitor`` ended it).

    Raises:
        InputError: a vector of the wrong length or non-finite, dt or duration not
            positive, an unknown scheme, a gravity model of another robot, a negative
            effort limit, a ramp not > 0, a control period not a multiple of dt.
        ModelError: a closed chain that does not assemble at q0 or qd.
        SimulationDiverged: the state left the finite range (with the time and a
            suggested dt); no partial result is returned.
    """
    robot_argument(robot)
    progress_argument(progress)
    steps = time_grid(dt, duration)
    dt = float(dt)  # checked: a real number (a NumPy float32 would reach Pinocchio as itself)
    _check_scheme(scheme)
    mech = robot.mechanism
    x_d = joint_target(robot, qd, "qd")
    x_0 = np.zeros(robot.n) if q0 is None else joint_target(robot, q0, "q0")
    xdot_0 = np.zeros(robot.n) if qdot0 is None else robot.vector(qdot0, "qdot0")
    kp, kd = gain_vectors(robot, gains)
    limits = effort_limits(robot, effort_limit)
    hold = control_hold(control_period, dt)
    controller = Controller(
        kp,
        kd,
        x_d,
        mech.configuration(x_d),
        mech.continuous,
        _gravity_model(gravity_model, robot.model),
        effort_limit=limits if saturate and np.isfinite(limits).any() else None,
        ramp=_ramp(ramp, x_0, x_d, mech.continuous),
        hold=hold,
    )
    if check_stability:
        if hold is None:
            warn_if_unstable(mech, controller, (x_0, x_d), dt, scheme)
        else:
            warn_if_period_unstable(mech, controller, (x_0, x_d), hold * dt)

    def advice(time: float) -> Advice:
        if hold is not None:  # a dt is the advice for a continuous controller only
            return Advice(
                mech, controller, (x_0, x_d), scheme, hint=_period_hint(mech, controller, (x_0, x_d), hold * dt)
            )
        return Advice(
            mech,
            controller,
            (x_0, x_d),
            scheme,
            check=lambda candidate: stays_finite(
                robot, controller, x_0, xdot_0, scheme=scheme, dt=candidate, duration=min(steps * dt, 2 * time)
            ),
        )

    q_traj, v_traj = _integrate(
        robot,
        controller,
        x_0,
        xdot_0,
        steps=steps,
        dt=dt,
        scheme=scheme,
        advice=advice,
        progress=progress,
        monitor=monitor,
    )
    return trajectory_of(robot, controller, q_traj, v_traj, dt=dt, scheme=scheme, x_0=x_0, effort_limit=limits)


def _integrate(
    robot: Robot,
    controller: Controller,
    x_0: NDArray[np.float64],
    xdot_0: NDArray[np.float64],
    *,
    steps: int,
    dt: float,
    scheme: str,
    advice: Callable[[float], Advice],
    progress: Callable[[int], None] | None,
    monitor: Callable[[Samples], bool] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The recorded tree states q (steps + 1, nq), v (steps + 1, nv) of a run (read-only;
    fewer rows when ``monitor`` ended it)."""
    mech = robot.mechanism
    q_start = mech.configuration(x_0)
    q_traj = np.empty((steps + 1, robot.nq))
    v_traj = np.empty((steps + 1, robot.nv))
    q_traj[0], v_traj[0] = q_start, mech.velocity(q_start, xdot_0)
    watch = None if monitor is None else _Watch(robot, controller, q_traj, v_traj, dt, monitor)
    checker = _DivergenceCheck(q_traj, v_traj, advice, dt, progress, watch)
    stepper = stepper_for(mech, controller, dt, scheme)
    with np.errstate(over="ignore", invalid="ignore"):  # divergence is detected, not warned
        done = stepper.run(q_traj[0].copy(), v_traj[0].copy(), q_traj[1:], v_traj[1:], checker)
    checker(done)  # the last, partial chunk
    if done < steps:  # the monitor ended the run
        q_traj, v_traj = q_traj[: done + 1], v_traj[: done + 1]
    q_traj.flags.writeable = v_traj.flags.writeable = False  # the results' own memory, never changed again
    return q_traj, v_traj


def stays_finite(
    robot: Robot,
    controller: Controller,
    x_0: NDArray[np.float64],
    xdot_0: NDArray[np.float64],
    *,
    scheme: str,
    dt: float,
    duration: float,
) -> bool:
    """Whether a run of ``controller`` (a continuous one: no control period) from
    (x_0, xdot_0) at time step ``dt`` stays finite and bounded for ``duration`` [s] (at
    most :data:`MAX_CHECK_STEPS` steps): the check of a time step suggested after a
    divergence."""
    steps = max(1, min(math.ceil(duration / dt), MAX_CHECK_STEPS))
    try:
        _integrate(
            robot,
            controller,
            x_0,
            xdot_0,
            steps=steps,
            dt=dt,
            scheme=scheme,
            advice=lambda time: Advice(robot.mechanism, controller, (x_0, controller.x_d), scheme),
            progress=None,
        )
    except SimulationDiverged:
        return False
    return True


def trajectory_of(
    robot: Robot,
    controller: Controller,
    q: NDArray[np.float64],
    v: NDArray[np.float64],
    *,
    dt: float,
    scheme: str,
    x_0: NDArray[np.float64],
    threads: int | None = None,
    gravity_source: pin.Model | None = None,
    effort_limit: NDArray[np.float64] | None = None,
) -> Trajectory:
    """The :class:`Trajectory` of recorded tree states q (N, nq), v (N, nv) under
    ``controller``; its torque (and a closed chain's closure error) computed on first read,
    from the models as they are now (``gravity_source``: a copy of the controller's
    gravity model already made, shared by the runs of a batch). ``effort_limit``: the
    limits the run is measured against (default: the controller's clamp, else the
    robot's URDF limits)."""
    mech = robot.mechanism
    if effort_limit is None:
        effort_limit = controller.effort_limit if controller.effort_limit is not None else effort_limits(robot)
    x = mech.coordinate_trajectory(q)
    xdot = mech.tuned_velocity(v)
    source = gravity_source if gravity_source is not None else (controller.gravity_model or robot.model).copy()
    closure = _ClosureTrace(mech, q) if robot.is_closed_chain else None
    return Trajectory(
        t=np.arange(q.shape[0], dtype=float) * dt,
        q=q,
        qdot=v,
        tau=cast(
            "NDArray[np.float64]", _TorqueTrace(controller, mech, source, q, x, xdot, float(dt), threads)
        ),  # on first read
        x=x,
        qd=controller.x_d,
        q0=x_0,
        continuous=mech.continuous,
        joint_names=tuple(robot.joint_names),
        robot=robot.name,
        dt=float(dt),
        scheme=scheme,
        xdot=xdot,
        closure_error=cast("NDArray[np.float64] | None", closure),  # on first read
        effort_limit=np.asarray(effort_limit, dtype=float),
        saturated=controller.effort_limit is not None,
        ramp=controller.ramp.duration if controller.ramp is not None else None,
        control_period=controller.hold * dt if controller.hold is not None else None,
    )


@dataclass(frozen=True, eq=False)
class _TorqueTrace:
    """The applied torque of ``controller`` along a run, computed when called (the lazily
    computed :attr:`Trajectory.tau`), with G from ``model`` (a snapshot of the controller's
    gravity model taken when the run was made)."""

    controller: Controller
    mechanism: Mechanism
    model: pin.Model
    q: NDArray[np.float64]
    x: NDArray[np.float64]
    xdot: NDArray[np.float64]
    dt: float  # [s], the samples' spacing (the ramp's times, the hold's instants)
    threads: int | None = None  # of the gravity evaluation (None: the machine's cores)

    def __call__(self) -> NDArray[np.float64]:
        gravity = self.mechanism.gravity_trajectory(self.q, model=self.model, threads=self.threads)
        times = np.arange(self.q.shape[0], dtype=float) * self.dt
        return self.controller.applied_torque(times, self.x, self.xdot, gravity)


@dataclass(frozen=True, eq=False)
class _ClosureTrace:
    """A closed chain's closure error along a run, computed when called."""

    mechanism: Mechanism
    q: NDArray[np.float64]

    def __call__(self) -> NDArray[np.float64] | None:
        return self.mechanism.closure_error_trajectory(self.q)


# ----------------------------------------------------------------------------- checks


def _check_scheme(scheme: str) -> None:
    if scheme not in SCHEMES:
        raise InputError(
            f"unknown {{parameter}} '{scheme}'; choose one of {', '.join(SCHEMES)}",
            parameter="scheme",
            expected=SCHEMES,
            got=scheme,
        )


#: A control period within this relative distance of a whole number of time steps is
#: that number of steps (T given in ms and dt in s round differently).
PERIOD_RTOL = 1e-9


def period_step(control_period: object, duration: object) -> float:
    """The plant step when only a control period is given: the period /
    :data:`DEFAULT_STEPS_PER_PERIOD` [s], checked against ``duration`` as :func:`time_grid`
    checks a dt, but refused under the name the caller gave (``control_period``).

    Raises:
        InputError: the period is not a number > 0, or its step is not smaller than the
            duration, or makes more steps than :data:`pdg_pin.validation.MAX_STEPS`.
    """
    period = positive_number(control_period, "control_period")
    total = positive_number(duration, "duration")
    step = period / DEFAULT_STEPS_PER_PERIOD
    try:
        time_grid(step, total)
    except InputError as exc:
        problem = (
            "not smaller than {duration} " + f"{total:g} s"
            if step >= total
            else f"{total / step:.3g} steps over {{duration}} {total:g} s, above the limit"
        )
        raise InputError(
            f"{{parameter}} {period:g} s makes the plant step {step:g} s (the period / {DEFAULT_STEPS_PER_PERIOD}, "
            f"no {{dt}} being given), {problem}; give a {'shorter' if step >= total else 'longer'} {{parameter}}, "
            f"another {{duration}}, or {{dt}}",
            parameter="control_period",
            also=("duration", "dt"),
            got=period,
        ) from exc
    return step


def control_hold(control_period: float | None, dt: float) -> int | None:
    """Plant steps per control period (``round(T / dt)``), None without a period.

    Raises:
        InputError: the period is not a positive number, or not a whole multiple of dt
            (to a relative :data:`PERIOD_RTOL`).
    """
    if control_period is None:
        return None
    period = positive_number(control_period, "control_period")
    hold = round(period / dt)
    if hold < 1 or abs(hold * dt - period) > PERIOD_RTOL * period:
        below, above = max(1, math.floor(period / dt)), max(1, math.ceil(period / dt))
        raise InputError(
            f"{{parameter}} {period:g} s is not a whole multiple of {{dt}} {dt:g} s; the plant steps at dt "
            f"and the torque is held for whole steps: use {below * dt:g} or {above * dt:g} s, or a dt that "
            f"divides it (e.g. {period / 20:g} s)",
            parameter="control_period",
            also=("dt",),
            got=period,
        )
    return int(hold)


def _ramp(
    duration: float | None, x_0: NDArray[np.float64], x_d: NDArray[np.float64], continuous: NDArray[np.bool_]
) -> MinimumJerk | None:
    """The ramp from x_0 to x_d (the short way round on continuous joints), or None."""
    if duration is None:
        return None
    if isinstance(duration, str):
        raise InputError(
            f"{{parameter}} must be a duration in s, got {duration!r}; find the shortest one "
            "within the effort limits with pdg_pin.analysis.ramp.shortest_ramp",
            parameter="ramp",
        )
    length = positive_number(duration, "ramp")
    step = x_d - x_0
    if continuous.any():
        step = np.where(continuous, wrap_angle(step), step)
    return MinimumJerk(x_0.copy(), x_0 + step, length)


def _gravity_model(value: pin.Model | Robot | None, model: pin.Model) -> pin.Model | None:
    if value is None:
        return None
    other = value.model if isinstance(value, Robot) else value
    if not isinstance(other, pin.Model):
        raise InputError(
            f"{{parameter}} must be a pinocchio Model or a Robot, got {type(value).__name__}", parameter="gravity_model"
        )
    if other.nq != model.nq or other.nv != model.nv or list(other.names) != list(model.names):
        raise InputError(
            "{parameter} has other joints than the robot; give a model of the same robot", parameter="gravity_model"
        )
    return other


def stability_numbers(
    mass: NDArray[np.float64], kp: NDArray[np.float64], kd: NDArray[np.float64]
) -> tuple[float, float]:
    """(lambda_max(M^-1 Kd) [1/s], sqrt(lambda_max(M^-1 Kp)) [rad/s]) for an inertia matrix M."""
    inv_chol = np.linalg.inv(np.linalg.cholesky(mass))  # M = L L^T: eig(M^-1 K) = eig(L^-1 K L^-T)
    lam_d = np.linalg.eigvalsh(inv_chol @ np.diag(kd) @ inv_chol.T).max()
    lam_p = np.linalg.eigvalsh(inv_chol @ np.diag(kp) @ inv_chol.T).max()
    return float(lam_d), float(math.sqrt(max(lam_p, 0.0)))


def _worst(mech: Mechanism, c: Controller, configurations: Sequence[NDArray[np.float64]]) -> tuple[float, float]:
    lam_d, omega = 0.0, 0.0
    for x in configurations:
        d, w = stability_numbers(mech.mass_matrix(x), c.kp, c.kd)
        lam_d, omega = max(lam_d, d), max(omega, w)
    return lam_d, omega


def suggested_dt(
    mech: Mechanism, c: Controller, configurations: Sequence[NDArray[np.float64]], scheme: str
) -> float | None:
    """A time step inside the scheme's stability region (with :data:`_DT_SAFETY`) on the
    linearised loop at ``configurations`` (tuned coordinates), or None when any works."""
    lam_d, omega = _worst(mech, c, configurations)
    limits = [_STIFFNESS_LIMIT[scheme] / omega if omega > 0 else math.inf]
    if lam_d > 0:
        limits.append(_DAMPING_LIMIT[scheme] / lam_d)
    dt = _DT_SAFETY * min(limits)
    return dt if math.isfinite(dt) else None


def warn_if_unstable(
    mech: Mechanism, c: Controller, configurations: Sequence[NDArray[np.float64]], dt: float, scheme: str
) -> None:
    """A PdgWarning when dt is outside the scheme's stability region at ``configurations``."""
    lam_d, omega = _worst(mech, c, configurations)
    problems = []
    if dt * omega >= _STIFFNESS_LIMIT[scheme]:
        problems.append(f"dt sqrt(lambda_max(M^-1 Kp)) = {dt * omega:.3g} >= {_STIFFNESS_LIMIT[scheme]}")
    if dt * lam_d >= _DAMPING_LIMIT[scheme]:
        problems.append(f"dt lambda_max(M^-1 Kd) = {dt * lam_d:.3g} >= {_DAMPING_LIMIT[scheme]}")
    if problems:
        suggested = suggested_dt(mech, c, configurations, scheme)
        shown = f"{suggested:.3g}" if suggested is not None else "a smaller value"
        damping_only = scheme == "rk4" and len(problems) == 1 and "Kd" in problems[0]
        warnings.warn(
            PdgWarning(
                f"dt = {dt:g} s is outside the {scheme} scheme's stability region ({'; '.join(problems)}); "
                f"the run may diverge: use dt <= {shown} s"
                + (" or scheme 'semi-implicit' (implicit damping)" if damping_only else "")
            ),
            stacklevel=3,
        )


def warn_if_period_unstable(
    mech: Mechanism, c: Controller, configurations: Sequence[NDArray[np.float64]], period: float
) -> None:
    """A PdgWarning when the sampled loop with ``period`` [s] is unstable, linearised at
    one of ``configurations`` (:func:`pdg_pin.drives.control_rate.period_limit`)."""
    limit = _period_limit_at(mech, c, configurations)
    if period > limit:
        warnings.warn(
            PdgWarning(
                f"control period {period:g} s is beyond the sampled loop's stability limit at q0/qd ({limit:.4g} s, "
                "zero-order hold linearised there); the run may not converge: use a shorter period or lower gains"
            ),
            stacklevel=3,
        )


def _period_limit_at(mech: Mechanism, c: Controller, configurations: Sequence[NDArray[np.float64]]) -> float:
    return min(period_limit(mech.mass_matrix(x), c.kp, c.kd) for x in configurations)


def _period_hint(mech: Mechanism, c: Controller, configurations: Sequence[NDArray[np.float64]], period: float) -> str:
    limit = _period_limit_at(mech, c, configurations)
    if period > limit:
        return (
            f"the control period {period:g} s is beyond the sampled loop's limit {limit:.4g} s at q0/qd: "
            "use a shorter period or lower gains"
        )
    return "the control period is within the linearised limit at q0/qd: lower the gains, the period or dt"


@dataclass(frozen=True)
class Advice:
    """What a divergence's message can say: the linearised loop of ``controller`` at
    ``configurations`` (tuned coordinates: the start and the target) and ``check(dt)``, a
    short run at a candidate step (None: not checked); or ``hint``, the advice when it is
    not about dt (a sampled controller: its period)."""

    mechanism: Mechanism
    controller: Controller
    configurations: Sequence[NDArray[np.float64]]
    scheme: str
    check: Callable[[float], bool] | None = None
    hint: str | None = None


def diverged(time: float, dt: float, advice: Advice) -> SimulationDiverged:
    """The error of a run that left the finite range at ``time`` [s].

    The time step it suggests is the linearised loop's (:func:`suggested_dt`), or dt/10
    when that says dt is already stable; it is then checked by a short run
    (``advice.check``, over twice the time the run lasted). When that run diverges too,
    the time step is not the cause: the message says so and names the step from q0 to
    qd instead, with no suggested dt. With ``advice.hint`` (a sampled controller) no dt
    is suggested; the hint is the advice.
    """
    what = (
        f"simulation diverged at t = {time:.4g} s (state not finite, |qdot| > {EXPLODING_VELOCITY:g} or "
        f"|q| > {EXPLODING_COORDINATE:g})"
    )
    if advice.hint is not None:
        return SimulationDiverged(f"{what}; {advice.hint}", time=time, suggested_dt=None)
    suggested = suggested_dt(advice.mechanism, advice.controller, advice.configurations, advice.scheme)
    # the linearised loop stable at dt while the run diverged: the motion disagrees with it
    candidate = dt / 10 if suggested is None or suggested >= dt else suggested
    if advice.check is not None and not advice.check(candidate):
        start, target = advice.configurations[0], advice.configurations[-1]
        step = np.abs(np.asarray(target) - np.asarray(start))
        joint = advice.mechanism.joint_names[int(np.argmax(step))]
        return SimulationDiverged(
            f"{what}; a run at dt = {candidate:.3g} s diverges too, so the time step is not the cause: the step "
            f"from q0 to qd (largest {float(step.max()):.4g} rad or m, on {joint}) or the gains are too large: "
            "give a nearer qd or lower gains",
            time=time,
            suggested_dt=None,
            joint=joint,
        )
    return SimulationDiverged(f"{what}; use dt <= {candidate:.3g} s or lower gains", time=time, suggested_dt=candidate)


def finite_rows(q: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Per row of (q, v): finite and not exploding (see EXPLODING_VELOCITY)."""
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(q).all(axis=1) & np.isfinite(v).all(axis=1)
        ok &= (np.abs(v) < EXPLODING_VELOCITY).all(axis=1) & (np.abs(q) < EXPLODING_COORDINATE).all(axis=1)
    return np.asarray(ok, dtype=bool)


class _DivergenceCheck:
    """Called by a stepper every CHECK_EVERY steps: checks the new rows, reports progress."""

    def __init__(
        self,
        q_traj: NDArray[np.float64],
        v_traj: NDArray[np.float64],
        advice: Callable[[float], Advice],
        dt: float,
        progress: Callable[[int], None] | None,
        watch: _Watch | None = None,
    ) -> None:
        self._q, self._v, self._advice, self._dt = q_traj, v_traj, advice, dt
        self._progress = progress
        self._watch = watch
        self._checked = 0
        self._stopped = False

    def __call__(self, done: int) -> bool:
        start, end = self._checked, done
        if end <= start:
            return True
        rows = finite_rows(self._q[1 + start : 1 + end], self._v[1 + start : 1 + end])
        if not rows.all():
            first = start + 1 + int(np.argmax(~rows))
            raise diverged(first * self._dt, self._dt, self._advice(first * self._dt))
        self._checked = end
        if self._progress is not None:
            self._progress(end - start)
        if self._watch is not None and not self._stopped:
            self._stopped = self._watch(end)
        return not self._stopped


@dataclass(frozen=True, eq=False)
class Samples:
    """What a chunk of a run adds, as :func:`simulate`'s ``monitor`` sees it: the samples
    whose applied torque the chunk sets (every sample of a continuous controller; the
    control instants of a sampled one, each torque held until the next instant).

    Attributes:
        t: their times [s], shape (k,).
        x: tuned coordinates [rad or m], shape (k, n).
        xdot: tuned velocities, shape (k, n).
        tau: the applied torque there [N m or N], shape (k, n).
        end: the time of the chunk's last sample [s] (the run so far).
        x_end, xdot_end: the state there, shape (n,).
    """

    t: NDArray[np.float64]
    x: NDArray[np.float64]
    xdot: NDArray[np.float64]
    tau: NDArray[np.float64]
    end: float
    x_end: NDArray[np.float64]
    xdot_end: NDArray[np.float64]


class _Watch:
    """The applied torque of each chunk of a run, given to the run's monitor."""

    def __init__(
        self,
        robot: Robot,
        controller: Controller,
        q_traj: NDArray[np.float64],
        v_traj: NDArray[np.float64],
        dt: float,
        monitor: Callable[[Samples], bool],
    ) -> None:
        self._mech, self._c, self._q, self._v, self._dt = robot.mechanism, controller, q_traj, v_traj, dt
        self._model = controller.gravity_model or robot.model
        self._monitor = monitor
        self._next = 0  # the first sample whose torque the monitor has not seen

    def __call__(self, done: int) -> bool:
        """Give the monitor samples ``_next .. done`` (row ``done`` is the last written)."""
        hold = self._c.hold or 1
        first = -(-self._next // hold) * hold  # the first control instant not seen
        rows = np.arange(first, done + 1, hold)
        self._next = done + 1
        mech, q, v = self._mech, self._q, self._v
        x, xdot = mech.coordinate_trajectory(q[rows]), mech.tuned_velocity(v[rows])
        gravity = mech.gravity_trajectory(q[rows], model=self._model, threads=1) if rows.size else x
        times = rows.astype(float) * self._dt
        tau = self._c.torque(x, xdot, gravity, times) if rows.size else x
        end_x = mech.coordinate_trajectory(q[done : done + 1])[0]
        end_v = mech.tuned_velocity(v[done : done + 1])[0]
        return bool(self._monitor(Samples(times, x, xdot, tau, done * self._dt, end_x, end_v)))
