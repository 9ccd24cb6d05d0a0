"""Checks of user-given values, shared by the library and every CLI command.

Bad input fails here, at the boundary, with an :class:`InputError` that names the
option and the fix; the numeric core then assumes valid input. Per-joint vectors are
checked by :meth:`pdg_pin.robot.Robot.vector` (length n, finite numbers); this module
adds what several commands need on top of it:

- :func:`finite_number`, :func:`positive_number`, :func:`count`: scalars;
- :func:`positive_vector`: gains (``--kp``, ``--kd``); :func:`gain_vectors`: a Gains
  object given to a simulation;
- :func:`joint_target`: a configuration (``--qd``, ``--q0``), warned about outside the
  joint limits;
- :func:`time_grid`: ``--dt`` and ``--duration`` of a simulation.
"""

from __future__ import annotations

import math
import numbers
import warnings
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from .exceptions import InputError, PdgWarning, quoted

#: Largest number of integration steps of one simulation: 1000 s at dt = 1 ms, or 10 s
#: at 10 us. A trajectory stores q, v and tau per step, 170 MB for a 7-DOF arm at this
#: size; a step costs ~10 us on an open chain (benchmarks/simulation_vs_mujoco.py) and
#: ~0.2-1 ms on the four-bar (README): 10 s to 15 minutes.
MAX_STEPS = 1_000_000
#: Largest joint coordinate accepted in a target or start [rad or m]: 160 000 turns or
#: 1000 km. Beyond it the error torque Kp (qd - q) overflows, and the run "diverges"
#: with a misleading hint about dt.
MAX_COORDINATE = 1e6
#: Slack on joint limits before a target is reported outside them [rad or m]: a
#: target given as the limit itself, rounded, must not be flagged.
_LIMIT_SLACK = 1e-9


def finite_number(value: object, what: str) -> float:
    """``value`` as a float, refusing non-numbers, booleans, NaN and inf."""
    if isinstance(value, (bool, np.bool_)):
        raise InputError(f"{what} must be a number, got {quoted(repr(value))}")
    if not isinstance(value, (numbers.Real, np.floating, np.integer)):
        try:
            value = float(value)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise InputError(f"{what} must be a number, got {quoted(repr(value))}") from None
    number = float(value)  # type: ignore[arg-type]
    if not math.isfinite(number):
        raise InputError(f"{what} must be a finite number, got {number}")
    return number


def positive_number(value: object, what: str) -> float:
    """A finite number > 0."""
    number = finite_number(value, what)
    if number <= 0:
        raise InputError(f"{what} must be > 0, got {number:g}")
    return number


def count(value: object, what: str, *, low: int = 1, high: int) -> int:
    """An integer in [low, high] (sample counts, steps): absurd values fail fast."""
    if isinstance(value, bool) or not isinstance(value, (numbers.Integral, np.integer)):
        raise InputError(f"{what} must be an integer, got {quoted(repr(value))}")
    if not low <= int(value) <= high:
        raise InputError(f"{what} must be between {low:,} and {high:,}, got {int(value):,}")
    return int(value)


def positive_vector(robot, values: Sequence[float] | NDArray[np.float64], what: str) -> NDArray[np.float64]:
    """A per-joint vector of strictly positive gains, shape (n,) (e.g. ``--kp``)."""
    array = robot.vector(values, what)
    bad = [name for name, v in zip(robot.actuated_joints, array) if v <= 0]
    if bad:
        raise InputError(
            f"{what} must be positive on every joint; {', '.join(bad)} got "
            f"{', '.join(f'{v:g}' for v in array if v <= 0)}"
        )
    return array


def gain_vectors(robot, gains: object) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(kp, kd) of a :class:`pdg_pin.tuning.Gains` given for ``robot``: strictly positive
    (eq. 21), one per actuated joint, and for the robot's joints."""
    if not (hasattr(gains, "kp") and hasattr(gains, "kd")):
        raise InputError(
            f"gains must be a Gains (from tune(...) or Gains.manual(kp, kd, joint_names)), got {type(gains).__name__}"
        )
    names = tuple(getattr(gains, "joint_names", ()) or ())
    if names and names != tuple(robot.actuated_joints):
        raise InputError(
            f"the gains are for joints ({', '.join(names)}) but {robot.name} drives ({', '.join(robot.actuated_joints)}); "
            "tune for this robot or give Gains.manual(kp, kd, robot.actuated_joints)"
        )
    return positive_vector(robot, gains.kp, "kp"), positive_vector(robot, gains.kd, "kd")


def joint_target(robot, values: Sequence[float] | NDArray[np.float64], what: str = "--qd") -> NDArray[np.float64]:
    """Joint coordinates x (n,) [rad or m] given by the user (a target ``--qd`` or a start
    ``--q0``): length, finiteness and magnitude (:data:`MAX_COORDINATE`) checked, a
    :class:`PdgWarning` per call listing the joints outside their limits (periodic joints
    never are)."""
    x = robot.vector(values, what)
    names = robot.actuated_joints  # every joint of an open chain
    huge = [name for name, v in zip(names, x) if abs(v) > MAX_COORDINATE]
    if huge:
        raise InputError(
            f"{what} is absurdly large on joint(s) {', '.join(huge)} (|x| > {MAX_COORDINATE:g} rad or m); "
            "give angles in rad and positions in m"
        )
    listed = ", ".join(f"{name} = {value:.4g} not in [{lo:.4g}, {hi:.4g}]"
                       for name, value, lo, hi in outside_limits(robot, x))
    if listed:
        warnings.warn(
            PdgWarning(
                f"{what} is outside the joint limits ({listed}); the bounds were taken over the limits, "
                "so the gains' guarantees do not cover it"
            ),
            stacklevel=2,
        )
    return x


def outside_limits(robot, x: NDArray[np.float64]) -> list[tuple[str, float, float, float]]:
    """(joint, x_i, lower, upper) of every actuated joint whose coordinate x_i (x: shape
    (n_actuated,)) is outside its position limits (periodic joints never are)."""
    names = robot.actuated_joints
    index = [robot.joint_names.index(name) for name in names]
    lower = np.asarray(robot.lower, float)[index]
    upper = np.asarray(robot.upper, float)[index]
    periodic = np.asarray(robot.periodic, bool)[index]
    outside = ~periodic & ((x < lower - _LIMIT_SLACK) | (x > upper + _LIMIT_SLACK))
    return [(names[i], float(x[i]), float(lower[i]), float(upper[i])) for i in np.flatnonzero(outside)]


def time_grid(
    dt: object,
    duration: object,
    *,
    max_steps: int = MAX_STEPS,
    names: tuple[str, str] = ("--dt", "--duration"),
) -> int:
    """Check a simulation's time step and duration [s]; return the number of steps,
    ``round(duration / dt)`` (the duration is rounded to a whole number of steps).

    Args:
        names: how the two values are called in messages (options or arguments).

    Raises:
        InputError: dt or duration not a finite positive number, dt >= duration, or
            more than ``max_steps`` steps.
    """
    dt_name, duration_name = names
    step = positive_number(dt, dt_name)
    total = positive_number(duration, duration_name)
    if step >= total:
        raise InputError(f"{dt_name} ({step:g} s) must be smaller than {duration_name} ({total:g} s)")
    steps = round(total / step)
    if steps > max_steps:
        raise InputError(
            f"{duration_name} {total:g} s at {dt_name} {step:g} s is {steps:,} steps, above the limit of "
            f"{max_steps:,}; raise {dt_name} or shorten {duration_name}"
        )
    return steps
