"""The shortest set-point ramp within the actuators' limits: :func:`shortest_ramp`.

A step asks joint i for ``kp_i |qd_i - q0_i|`` at once; a minimum-jerk ramp of the set
point (:class:`pdg_pin.simulation.setpoints.MinimumJerk`) spreads the motion over T seconds, and the
peak torque falls as T grows, towards the gravity load along the path. The search finds
the shortest T (to a relative ``tolerance``) for which the *simulated* peak ``|tau_i|``
stays within every joint's effort limit:

1. the gravity load along the path, ``|G_i(x)|`` at :data:`PATH_POINTS` points of the
   segment from q0 to qd: beyond a limit, no gain can hold that posture, and the search
   stops with an error saying where;
2. the step itself (T = 0): when it fits, no ramp is needed (``duration = 0``);
3. a first guess: 1/8 of the T whose inertial torque ``M(x_r) x_r''`` along the path
   (peak acceleration ``5.77 |qd - q0| / T^2``) fills each joint's headroom over its gravity
   load (the arms lag their set point and need less; a guess below the answer is cheap);
4. the next T from the runs so far: ``log(ratio)`` taken as linear in ``log(T)`` (ratio:
   the largest peak over limit), through the bracket [lo, hi] (lo does not fit, hi fits),
   or with the inertial torque's slope -2 while one end is open, with the Illinois
   correction when one end is kept twice; each T aimed a third of the tolerance below the
   predicted root (twice the tolerance while nothing fits: an extrapolation; a run that
   does not fit is cheap, it ends early), or, when the root is
   predicted within the tolerance of the end just found, the T one tolerance from that end
   (the run then closes the bracket either way it falls), until ``hi - lo <= tolerance *
   hi``; the answer is hi. Usually one run fits: the answer's. Should the
   interpolation not close it within :data:`_MOST_RUNS` runs (a peak far from monotone
   in T), bisection does.

Each run is a :func:`pdg_pin.analysis.peaks.peak_run`: a candidate that goes over a limit is
ended 1.5 ramps into the run, and, given the robot's bounds, one that fits is ended where
the energy bound shows that the rest of the run cannot change its largest ratio. The run
of the answer is kept (``RampSearch.run``): :func:`pdg_pin.analysis.gate.check` reuses it
as its torque margin's run.

It assumes the peak is non-increasing in T, which holds for the minimum-jerk path (its
velocity and acceleration scale as 1/T and 1/T^2) up to the transients' details; the
answer is always a T that was simulated and fits. Cost: about 4-7 runs for 1 %
(``RampSearch.runs`` says how many), most of them short.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._frozen import ReadOnlyArrays
from ..bounds.compute import DynamicsBounds
from ..drives.actuators import effort_limits
from ..exceptions import InputError
from ..model.robot import Robot
from ..simulation.driver import DEFAULT_DT, DEFAULT_DURATION, period_step
from ..simulation.setpoints import PEAK_ACCELERATION_FACTOR
from ..simulation.steppers import DEFAULT_SCHEME
from ..spatial import wrap_angle
from ..tuning.gains import Gains
from ..validation import finite_number, joint_target
from .peaks import PeakRun, peak_run

__all__ = ["DEFAULT_RAMP_TOLERANCE", "PATH_POINTS", "RampSearch", "shortest_ramp"]

#: Relative accuracy of the ramp duration found: 1 %.
DEFAULT_RAMP_TOLERANCE = 0.01
#: Points of the path from q0 to qd where the gravity load is checked: the load is smooth
#: along the segment (a few periods of sin/cos of the joint angles at most), so 201 points
#: (0.5 % of the way apart) find its maximum to well under 1e-3 relative.
PATH_POINTS = 201
#: The first ramp tried, as a fraction of the inertial estimate (module docstring): low,
#: since a run that goes over a limit ends early, and one that fits runs until its tail
#: is bounded. The arms tried need 1/6-1/5 of the estimate (they lag their set point).
_FIRST_GUESS = 1.0 / 8
#: Most runs of the interpolating search before it falls back to bisection.
_MOST_RUNS = 24


@dataclass(frozen=True, eq=False)
class RampSearch(ReadOnlyArrays):
    """The result of :func:`shortest_ramp`.

    Attributes:
        duration: the shortest ramp found [s] (0: the step itself fits).
        lower: the longest ramp tried that does not fit [s] (``duration`` is within the
            tolerance of it); None when the step fits.
        peak_tau: simulated peak |tau_i| with the ramp ``duration`` [N m or N], shape (n,).
        effort_limit: the limits [N m or N], shape (n,), inf where unlimited.
        gravity_peak: max |G_i| along the path from q0 to qd [N m or N], shape (n,).
        runs: simulations the search made.
        joint_names: the n tuned joints.
        run: the run with the ramp ``duration`` (:class:`pdg_pin.analysis.peaks.PeakRun`),
            which :func:`pdg_pin.analysis.gate.check` reuses for its torque margin.
    """

    duration: float
    lower: float | None
    peak_tau: NDArray[np.float64]
    effort_limit: NDArray[np.float64]
    gravity_peak: NDArray[np.float64]
    runs: int
    joint_names: tuple[str, ...]
    run: PeakRun | None = field(default=None, repr=False)

    def to_dict(self) -> dict[str, Any]:
        return {
            "ramp_duration": self.duration,
            "lower": self.lower,
            "peak_tau": self.peak_tau.tolist(),
            "effort_limit": self.effort_limit.tolist(),
            "gravity_peak": self.gravity_peak.tolist(),
            "runs": self.runs,
            "simulated": None if self.run is None else self.run.simulated,
            "joint_names": list(self.joint_names),
        }


def shortest_ramp(
    robot: Robot,
    gains: Gains,
    *,
    qd: Sequence[float] | NDArray[np.float64],
    q0: Sequence[float] | NDArray[np.float64] | None = None,
    effort_limit: Sequence[float] | NDArray[np.float64] | None = None,
    duration: float = DEFAULT_DURATION,
    dt: float | None = None,
    scheme: str = DEFAULT_SCHEME,
    control_period: float | None = None,
    gravity_model: Any = None,
    tolerance: float = DEFAULT_RAMP_TOLERANCE,
    progress: Callable[[int], None] | None = None,
    bounds: DynamicsBounds | None = None,
) -> RampSearch:
    """The shortest minimum-jerk ramp from q0 to qd whose simulated peak torque stays
    within every effort limit (module docstring).

    Args:
        robot, gains, qd, q0, duration, dt, scheme, control_period, gravity_model: the
            run, as :func:`pdg_pin.simulation.driver.simulate` (unclamped: the search keeps the
            clamp from acting); ``dt`` None: a twentieth of ``control_period``, else 1 ms,
            as :func:`pdg_pin.check` chooses it, so that check reuses the search's run.
        effort_limit: as :func:`pdg_pin.drives.actuators.effort_limits` (None: the URDF's).
        tolerance: relative accuracy of the duration (0 < tolerance < 1).
        progress: called with 1 after each simulation.
        bounds: the robot's :class:`pdg_pin.bounds.compute.DynamicsBounds`: with them a
            run that fits ends where the energy bound shows the rest cannot change its
            verdict (:mod:`pdg_pin.analysis.peaks`); None: it runs to its end.

    Raises:
        InputError: no joint has an effort limit; the gravity load alone exceeds a limit
            on the path (no gain can hold that posture); no ramp within the run's
            duration fits; a bad tolerance (and whatever simulate refuses).
    """
    limits = effort_limits(robot, effort_limit)
    tol = finite_number(tolerance, "tolerance")
    if not 0 < tol < 1:
        raise InputError(f"{{parameter}} must be in (0, 1), got {tol:g}", parameter="tolerance", got=tol)
    if not np.isfinite(limits).any():
        raise InputError(
            f"no joint of {robot.name} has an effort limit: there is nothing to fit the ramp to; give {{parameter}}",
            parameter="effort_limit",
        )
    x_d = joint_target(robot, qd, "qd")
    x_0 = np.zeros(robot.n) if q0 is None else joint_target(robot, q0, "q0")
    if dt is None:  # as check and the CLI choose it: a twentieth of the control period, else 1 ms
        dt = DEFAULT_DT if control_period is None else period_step(control_period, duration)
    gravity_peak = _check_path_gravity(robot, x_0, x_d, limits)
    length = float(duration)
    runs = 0

    def run(ramp: float | None) -> PeakRun:
        nonlocal runs
        result = peak_run(
            robot,
            gains,
            qd=x_d,
            q0=x_0,
            ramp=ramp,
            duration=duration,
            dt=dt,
            scheme=scheme,
            control_period=control_period,
            effort_limit=limits,
            bounds=bounds,
            stop_over=True,
            check_stability=runs == 0,
            gravity_model=gravity_model,
        )
        runs += 1
        if progress is not None:
            progress(1)
        return result

    def ratio(result: PeakRun) -> float:
        return float(np.max(np.where(np.isfinite(limits), result.ratio, 0.0)))

    def found(high: float, low: float | None, at_high: PeakRun) -> RampSearch:
        return RampSearch(
            high, low, at_high.peak_tau.copy(), limits, gravity_peak, runs, tuple(robot.joint_names), at_high
        )

    step = run(None)
    if step.fits:
        return found(0.0, None, step)
    low = 0.0  # the longest ramp known not to fit
    high, at_high = math.inf, None  # the shortest known to fit
    shortest = 4 * (control_period if control_period is not None else dt)  # a ramp of a few samples at least
    guess = min(max(_FIRST_GUESS * _inertial_ramp(robot, x_0, x_d, limits, gravity_peak), shortest), length)
    tried: list[tuple[float, float, float, bool]] = [(0.0, ratio(step), 0.0, False)]
    gravity_ratio = np.where(np.isfinite(limits), gravity_peak / np.where(np.isfinite(limits), limits, 1.0), 0.0)
    for _ in range(_MOST_RUNS):
        result = run(guess)
        if result.fits:
            high, at_high = guess, result
        elif guess >= length:
            worst = int(np.argmax(result.ratio))
            raise InputError(
                f"no ramp within the run's {length:g} s keeps the torque within the effort limits: with a "
                f"{length:g} s ramp {robot.joint_names[worst]} still peaks at {result.peak_tau[worst]:.4g} (limit "
                f"{limits[worst]:.4g}); lengthen {{parameter}} or lower the gains",
                parameter="duration",
                joint=robot.joint_names[worst],
            )
        else:
            low = guess
        tried.append((guess, ratio(result), float(gravity_ratio[int(np.argmax(result.ratio))]), result.fits))
        if at_high is not None and low > 0 and high - low <= tol * high:
            return found(high, low, at_high)
        guess = _next_guess(tried, low, high, tol, length)
    # the interpolation did not close the bracket (a peak that is not monotone in T): bisect
    while at_high is None or low == 0.0 or high - low > tol * high:
        guess = min(2 * low, length) if at_high is None else (math.sqrt(low * high) if low > 0 else high / 2)
        result = run(guess)
        if result.fits:
            high, at_high = guess, result
        elif guess >= length:
            raise InputError(
                f"no ramp within the run's {length:g} s keeps the torque within the effort limits; "
                "lengthen {parameter} or lower the gains",
                parameter="duration",
            )
        else:
            low = guess
    return found(high, low, at_high)


def _inertial_ramp(
    robot: Robot,
    x_0: NDArray[np.float64],
    x_d: NDArray[np.float64],
    limits: NDArray[np.float64],
    gravity_peak: NDArray[np.float64],
) -> float:
    """The ramp whose inertial torque ``M(x_r) x_r''`` (peak ``5.77 |qd - q0| / T^2``, at
    points of the path) fills each joint's headroom over its gravity load: the arm
    following the set point exactly."""
    mech = robot.mechanism
    step = np.abs(x_d - x_0)
    torque = np.max(
        [np.abs(mech.mass_matrix(x_0 + f * (x_d - x_0)) @ step) for f in (0.0, 0.25, 0.5, 0.75, 1.0)], axis=0
    )
    headroom = np.maximum(limits - gravity_peak, 1e-9 * limits)
    finite = np.isfinite(limits)
    return float(np.sqrt(np.max(np.where(finite, PEAK_ACCELERATION_FACTOR * torque / headroom, 0.0))))


def _next_guess(
    tried: list[tuple[float, float, float, bool]], low: float, high: float, tol: float, length: float
) -> float:
    """The next ramp to try, from the runs so far ``tried``: (T, ratio, the worst joint's
    gravity ratio, fits) (module docstring)."""
    last_fits = tried[-1][3]
    # below the root (a run that does not fit ends early); further below while nothing fits
    # (an extrapolation: a few per cent off on the arms tried)
    aim = 1.0 - (2 * tol if math.isinf(high) else tol / 3)
    points = [(t, r, g, f) for t, r, g, f in tried if t > 0]
    if not math.isinf(high) and low > 0:  # a bracket: its two ends
        ends = [p for p in points if p[0] in (low, high)]
        pair = sorted(ends, key=lambda p: p[0])[:2]
        if len(points) >= 3 and points[-1][3] == points[-2][3]:  # Illinois: pull towards the end kept twice
            kept = pair[0] if points[-1][3] else pair[1]
            pair = [p if p is not kept else (p[0], 1.0 + (p[1] - 1.0) / 2, p[2], p[3]) for p in pair]
    else:
        pair = points[-2:]
    if len(pair) < 2:
        t, r, g, _ = pair[0]
        slope = -2.0  # the inertial torque's
        excess, target = max(r - g, 1e-12), max(1.0 - g, 1e-12)
        root = t * (target / excess) ** (1 / slope)
    else:
        (t1, r1, g1, _), (t2, r2, g2, _) = pair
        g = min(g1, g2, min(r1, r2) * (1 - 1e-9))
        e1, e2, target = math.log(max(r1 - g, 1e-12)), math.log(max(r2 - g, 1e-12)), math.log(max(1.0 - g, 1e-12))
        slope = (e2 - e1) / (math.log(t2) - math.log(t1)) if t1 != t2 else -2.0
        if not slope < -0.05:  # flat or rising: no prediction; halve the bracket
            return (
                math.sqrt(low * high)
                if low > 0 and not math.isinf(high)
                else (high / 2 if math.isinf(low) or low == 0 else min(2 * low, length))
            )
        root = t1 * math.exp((target - e1) / slope)
    guess = root * aim
    if not last_fits and low > 0 and root * (1 + tol / 3) <= low / (1 - tol):
        guess = low / (1 - tol) * (1 - tol / 100)  # the longest T that closes the bracket if it fits
    elif last_fits and not math.isinf(high) and root * (1 - tol / 3) >= high * (1 - tol):
        guess = high * (1 - tol) * (1 + tol / 100)  # the shortest that closes it if it does not fit
    if math.isinf(high):
        guess = min(max(guess, low * (1 + tol / 2)), 8 * max(low, 1e-12), length)
    elif low == 0.0:
        guess = max(min(guess, high * (1 - tol / 2)), high / 8)
    else:
        margin = tol * high / 6
        guess = min(max(guess, low + margin), high - margin)
    return float(guess)


def _check_path_gravity(
    robot: Robot, x_0: NDArray[np.float64], x_d: NDArray[np.float64], limits: NDArray[np.float64]
) -> NDArray[np.float64]:
    """max |G_i| along the segment from x_0 to x_d (the short way round on continuous
    joints); InputError where it exceeds a limit."""
    mech = robot.mechanism
    step = x_d - x_0
    if mech.continuous.any():
        step = np.where(mech.continuous, wrap_angle(step), step)
    fractions = np.linspace(0.0, 1.0, PATH_POINTS)
    loads = np.abs(np.array([mech.gravity(x_0 + s * step) for s in fractions]))  # (points, n)
    over = loads > limits
    if over.any():
        point, joint = np.unravel_index(int(np.argmax(np.where(over, loads / limits, 0.0))), over.shape)
        name = robot.joint_names[joint]
        raise InputError(
            f"the gravity load alone exceeds the effort limit of {name} on the path from q0 to qd: "
            f"|G| = {loads[point, joint]:.4g} > {limits[joint]:.4g} at {fractions[point]:.0%} of the way; "
            "no gain can hold that posture: change {parameter} or q0, or the actuators",
            parameter="qd",
            joint=name,
            got=float(loads[point, joint]),
            expected=float(limits[joint]),
        )
    return loads.max(axis=0)
