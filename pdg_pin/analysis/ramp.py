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
3. a bracket: T = duration / 16 of the run, doubled until it fits (or halved until it
   does not), never beyond the run's duration (the ramp must end within the run);
4. bisection of the bracket [lo, hi] (lo does not fit, hi fits) until
   ``hi - lo <= tolerance * hi``; the answer is hi.

It assumes the peak is non-increasing in T, which holds for the minimum-jerk path (its
velocity and acceleration scale as 1/T and 1/T^2) up to the transients' details; the
answer is always a T that was simulated and fits. Cost: 1 + 2..5 + log2(1 / tolerance)
runs, about 11 for 1 % (``RampSearch.runs`` says how many).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._frozen import ReadOnlyArrays
from ..drives.actuators import effort_limits
from ..exceptions import InputError
from ..model.robot import Robot
from ..simulation.simulate import DEFAULT_DT, DEFAULT_DURATION, simulate
from ..simulation.steppers import DEFAULT_SCHEME
from ..tuning.tune import Gains
from ..validation import finite_number, joint_target
from .metrics import evaluate

__all__ = ["DEFAULT_RAMP_TOLERANCE", "PATH_POINTS", "RampSearch", "shortest_ramp"]

#: Relative accuracy of the ramp duration found: 1 %.
DEFAULT_RAMP_TOLERANCE = 0.01
#: Points of the path from q0 to qd where the gravity load is checked: the load is smooth
#: along the segment (a few periods of sin/cos of the joint angles at most), so 201 points
#: (0.5 % of the way apart) find its maximum to well under 1e-3 relative.
PATH_POINTS = 201
#: The first ramp tried, as a fraction of the run's duration (1/16: 0.6 s of a 10 s run).
_FIRST_FRACTION = 1.0 / 16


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
    """

    duration: float
    lower: float | None
    peak_tau: NDArray[np.float64]
    effort_limit: NDArray[np.float64]
    gravity_peak: NDArray[np.float64]
    runs: int
    joint_names: tuple[str, ...]

    def to_dict(self) -> dict[str, Any]:
        return {
            "ramp_duration": self.duration,
            "lower": self.lower,
            "peak_tau": self.peak_tau.tolist(),
            "effort_limit": self.effort_limit.tolist(),
            "gravity_peak": self.gravity_peak.tolist(),
            "runs": self.runs,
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
    dt: float = DEFAULT_DT,
    scheme: str = DEFAULT_SCHEME,
    control_period: float | None = None,
    gravity_model: Any = None,
    tolerance: float = DEFAULT_RAMP_TOLERANCE,
    progress: Callable[[int], None] | None = None,
) -> RampSearch:
    """The shortest minimum-jerk ramp from q0 to qd whose simulated peak torque stays
    within every effort limit (module docstring).

    Args:
        robot, gains, qd, q0, duration, dt, scheme, control_period, gravity_model: the
            run, as :func:`pdg_pin.simulation.simulate.simulate` (unclamped: the search keeps the
            clamp from acting).
        effort_limit: as :func:`pdg_pin.drives.actuators.effort_limits` (None: the URDF's).
        tolerance: relative accuracy of the duration (0 < tolerance < 1).
        progress: called with 1 after each simulation.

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
        raise InputError(f"no joint of {robot.name} has an effort limit: there is nothing to fit the ramp to; "
                         "give {parameter}", parameter="effort_limit")
    x_d = joint_target(robot, qd, "qd")
    x_0 = np.zeros(robot.n) if q0 is None else joint_target(robot, q0, "q0")
    gravity_peak = _check_path_gravity(robot, x_0, x_d, limits)
    runs = 0

    def peak(ramp: float | None) -> NDArray[np.float64]:
        nonlocal runs
        trajectory = simulate(robot, gains, qd=x_d, q0=x_0, duration=duration, dt=dt, scheme=scheme,
                              gravity_model=gravity_model, ramp=ramp, control_period=control_period,
                              effort_limit=limits, check_stability=runs == 0)
        runs += 1
        if progress is not None:
            progress(1)
        return evaluate(trajectory).peak_tau.copy()

    def fits(values: NDArray[np.float64]) -> bool:
        return bool(np.all(values <= limits))

    found = peak(None)
    if fits(found):
        return RampSearch(0.0, None, found, limits, gravity_peak, runs, tuple(robot.joint_names))
    length = float(duration)
    low, high, at_high = 0.0, _FIRST_FRACTION * length, None
    while at_high is None:  # the bracket: double until it fits, within the run
        values = peak(high)
        if fits(values):
            at_high = values
        elif high >= length:
            worst = int(np.argmax(values / limits))
            raise InputError(
                f"no ramp within the run's {length:g} s keeps the torque within the effort limits: with a "
                f"{length:g} s ramp {robot.joint_names[worst]} still peaks at {values[worst]:.4g} (limit "
                f"{limits[worst]:.4g}); lengthen {{parameter}} or lower the gains",
                parameter="duration", joint=robot.joint_names[worst],
            )
        else:
            low, high = high, min(2 * high, length)
    while low == 0.0 and high > tol * length:  # the first guess fitted: halve until it does not
        values = peak(high / 2)
        if not fits(values):
            low = high / 2
            break
        high, at_high = high / 2, values
    while high - low > tol * high:
        middle = math.sqrt(low * high) if low > 0 else high / 2
        values = peak(middle)
        if fits(values):
            high, at_high = middle, values
        else:
            low = middle
    return RampSearch(high, low, at_high, limits, gravity_peak, runs, tuple(robot.joint_names))


def _check_path_gravity(robot: Robot, x_0: NDArray[np.float64], x_d: NDArray[np.float64],
                        limits: NDArray[np.float64]) -> NDArray[np.float64]:
    """max |G_i| along the segment from x_0 to x_d (the short way round on continuous
    joints); InputError where it exceeds a limit."""
    mech = robot.mechanism
    step = x_d - x_0
    if mech.continuous.any():
        step = np.where(mech.continuous, (step + math.pi) % (2 * math.pi) - math.pi, step)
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
            parameter="qd", joint=name, got=float(loads[point, joint]), expected=float(limits[joint]),
        )
    return loads.max(axis=0)
