"""Checks of user-given values, shared by the library and every front end.

Bad input fails here, at the boundary, with an :class:`InputError` that names the
parameter (the message's ``{parameter}``, filled in by whoever shows it) and the fix; the
numeric core then assumes valid input. Per-joint vectors are checked by
:meth:`pdg_pin.model.robot.Robot.vector` (length n, finite numbers); this module adds what
several stages need on top of it:

- :func:`finite_number`, :func:`positive_number`, :func:`count`, :func:`seed_value`: scalars;
  :func:`real_array`: numbers as an array (no text, booleans or None passed as numbers);
- :func:`positive_values`, :func:`positive_vector`: gains (a Gains: :func:`pdg_pin.tuning.gains.gain_vectors`)
  object given to a simulation;
- :func:`joint_target`: a configuration (``qd``, ``q0``), warned about outside the joint
  limits;
- :func:`time_grid`: ``dt`` and ``duration`` of a simulation;
- :func:`instance_argument`, :func:`progress_argument`: objects (a Robot: :func:`pdg_pin.model.robot.robot_argument`)
  passed to the library's functions;
- :func:`shown`, :func:`shown_names`: values and names quoted in a message, shortened
  (every message that quotes the input goes through them).
"""

from __future__ import annotations

import errno
import math
import numbers
import os
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .exceptions import InputError, PdgWarning

#: Largest number of integration steps of one simulation: 1000 s at dt = 1 ms, or 10 s
#: at 10 us. A trajectory stores q, v and tau per step, 170 MB for a 7-DOF arm at this
#: size, and minutes of stepping on the four-bar.
MAX_STEPS = 1_000_000
#: Largest joint coordinate accepted in a target or start [rad or m]: 160 000 turns or
#: 1000 km. Beyond it the error torque Kp (qd - q) overflows, and the run "diverges"
#: with a misleading hint about dt.
MAX_COORDINATE = 1e6
#: Furthest a target or start may be outside the limits of a revolute joint whose range is
#: less than a turn [rad]: a whole turn. Beyond it no motion of the joint gets there (its
#: limits are the box the bounds cover), and a run only measures an absurd step. (A joint
#: whose range is a whole turn is periodic: any angle is one of its configurations.)
FAR_OUTSIDE = 2 * math.pi
#: Slack on joint limits before a target is reported outside them [rad or m]: a
#: target given as the limit itself, rounded, must not be flagged.
_LIMIT_SLACK = 1e-9
#: Longest quotation of a user's value in a message [characters]: a message stays one
#: readable line whatever was given.
QUOTE_LIMIT = 200

Vector = Sequence[float] | NDArray[np.float64]


def shown(value: object, limit: int = QUOTE_LIMIT) -> str:
    """``repr(value)`` (``str`` for a string), at most ``limit`` characters."""
    text = value if isinstance(value, str) else repr(value)
    return text if len(text) <= limit else text[:limit] + f"... ({len(text):,} characters)"


def usable_path(path: str | os.PathLike[str], parameter: str) -> Path:
    """``path`` as a :class:`~pathlib.Path`, refused where the system cannot even look it
    up: a name longer than the file system allows (ENAMETOOLONG, 255 bytes a name on most),
    a loop of symbolic links (ELOOP), an embedded NUL, a character the file system's
    encoding cannot write (a non-ASCII name under an ASCII locale). A path that does not exist is usable
    (an output is made there; an input is then refused by its own check).

    Raises:
        InputError: one of the above, naming ``parameter``.
    """
    text = os.fspath(path)
    try:
        os.stat(text)
    except (FileNotFoundError, NotADirectoryError):
        pass
    except UnicodeEncodeError:  # a ValueError too: a character the file names' encoding lacks
        encoding = sys.getfilesystemencoding()
        raise InputError(
            f"{{parameter}} '{shown(str(text))}' has characters that file names cannot hold in this "
            f"system's encoding ({encoding}); use ASCII characters in the name, or a UTF-8 locale "
            "(e.g. LC_ALL=C.UTF-8)",
            parameter=parameter,
        ) from None
    except ValueError:  # an embedded NUL
        raise InputError(
            f"{{parameter}} '{shown(str(text))}' contains a NUL character; give a real path", parameter=parameter
        ) from None
    except OSError as exc:
        if exc.errno == errno.ENAMETOOLONG:
            raise InputError(
                f"{{parameter}} '{shown(str(text))}' is a name too long for the file system; give a shorter path",
                parameter=parameter,
            ) from None
        if exc.errno == errno.ELOOP:
            raise InputError(
                f"{{parameter}} '{shown(str(text))}' goes through a loop of symbolic links; give another path",
                parameter=parameter,
            ) from None
        # another error (permission): the caller's own check says what it means for it
    return Path(text)


#: Most names one message lists; the rest are counted.
LISTED_NAMES = 10


def shown_names(names: Sequence[object], *, quote: bool = True) -> str:
    """``'a', 'b' and 3 more``: names from the input listed in one message, each
    :func:`shown` in quotes (with ``quote=False`` the items are taken as formatted)."""
    items = list(names)
    listed = ", ".join(f"'{shown(n)}'" if quote else str(n) for n in items[:LISTED_NAMES])
    return listed + (f" and {len(items) - LISTED_NAMES} more" if len(items) > LISTED_NAMES else "")


#: Deepest nesting of lists accepted for a vector or a matrix of numbers (a matrix is 2).
_MAX_NESTING = 8


def _not_a_number(value: object) -> bool:
    """Values that convert to a float but are not meant as one: text (``"3"``), booleans,
    None; and complex numbers (``1+0j``), which do not convert."""
    return value is None or isinstance(value, (str, bytes, bool, np.bool_, complex, np.complexfloating))


def _refuse_non_numbers(values: object, what: str) -> None:
    """Walk (nested) sequences and object arrays; refuse the first non-number."""
    pending: list[tuple[object, int]] = [(values, 0)]
    while pending:
        value, depth = pending.pop()
        if isinstance(value, np.ndarray):
            if value.dtype.kind in "iuf":
                continue
            if value.dtype.kind != "O":
                raise InputError(f"{{parameter}} must be numbers, got an array of {value.dtype}", parameter=what)
            value = value.tolist()
        if _not_a_number(value):
            raise InputError(
                f"{{parameter}} must be numbers, got {shown(value)} ({type(value).__name__})", parameter=what, got=value
            )
        if isinstance(value, (list, tuple)):
            if depth >= _MAX_NESTING:
                raise InputError(
                    f"{{parameter}} is nested {depth + 1} lists deep; give a vector or a matrix", parameter=what
                )
            pending.extend((v, depth + 1) for v in value)


def real_array(values: object, what: str) -> NDArray[np.float64]:
    """``values`` (a number, a sequence or array of numbers, nested for a matrix) as a new
    float array; refusing text, booleans, None and complex numbers (NumPy would turn
    ``"3"`` and ``True`` into 3.0 and 1.0), ragged nesting, and integers beyond the float
    range. Finiteness is the caller's check."""
    _refuse_non_numbers(values, what)
    try:
        return np.array(values, dtype=float)
    except OverflowError:
        raise InputError(
            f"{{parameter}} has a value beyond the float range (|x| > 1.8e308), got {shown(values)}", parameter=what
        ) from None
    except (TypeError, ValueError):
        raise InputError(f"{{parameter}} must be numbers, got {shown(values)}", parameter=what) from None


def vector_array(values: object, what: str) -> NDArray[np.float64]:
    """:func:`real_array` of a vector: a number (a one-joint vector) or shape (k,); a
    nested list or a matrix is refused (it is not a per-joint vector)."""
    array = real_array(values, what)
    if array.ndim > 1:
        raise InputError(
            f"{{parameter}} must be a vector (one number per joint), got shape {array.shape}",
            parameter=what,
            got=array.shape,
        )
    return array.reshape(-1)


def finite_number(value: object, what: str) -> float:
    """``value`` as a float, refusing non-numbers (text, booleans, None, complex), NaN,
    inf and integers beyond the float range; a NumPy scalar or 0-d array is a number."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if _not_a_number(value):
        raise InputError(
            f"{{parameter}} must be a number, got {shown(value)} ({type(value).__name__})", parameter=what, got=value
        )
    try:
        number = float(value)  # type: ignore[arg-type]
    except OverflowError:
        raise InputError(f"{{parameter}} must be a finite number, got {shown(value)}", parameter=what) from None
    except (TypeError, ValueError):
        raise InputError(f"{{parameter}} must be a number, got {shown(value)}", parameter=what) from None
    if not math.isfinite(number):
        raise InputError(f"{{parameter}} must be a finite number, got {number}", parameter=what, got=number)
    return number


def number_text(text: str) -> float:
    """A number written as text (a command line's, a sweep's range) as a float: what
    ``float`` reads, but no ``_`` between digits (``1_0`` is 10.0 to Python; a URDF's
    numbers refuse it, and so does every number given as text).

    Raises:
        ValueError: not a number (the caller words the message).
    """
    if "_" in text:
        raise ValueError(f"'_' in a number: {text}")
    return float(text)


def positive_number(value: object, what: str) -> float:
    """A finite number > 0."""
    number = finite_number(value, what)
    if number <= 0:
        raise InputError(f"{{parameter}} must be > 0, got {number:g}", parameter=what, got=number)
    return number


def count(value: object, what: str, *, low: int = 1, high: int) -> int:
    """An integer in [low, high] (sample counts, steps): absurd values fail fast."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Integral, np.integer)):
        raise InputError(f"{{parameter}} must be an integer, got {shown(value)}", parameter=what)
    if not low <= int(value) <= high:
        raise InputError(
            f"{{parameter}} must be between {low:,} and {high:,}, got {int(value):,}",
            parameter=what,
            expected=(low, high),
            got=int(value),
        )
    return int(value)


def instance_argument(value: object, kind: type | tuple[type, ...], what: str, hint: str) -> None:
    """Refuse a ``value`` that is not a ``kind``: ``hint`` says where one comes from."""
    if not isinstance(value, kind):
        raise InputError(f"{{parameter}} must be {hint}, got {type(value).__name__}", parameter=what)


def progress_argument(value: object) -> None:
    """``progress``: None or a function of the number of steps (or samples) done."""
    if value is not None and not callable(value):
        raise InputError(
            f"{{parameter}} must be None or a function (the progress callback), got {type(value).__name__}",
            parameter="progress",
        )


def seed_value(value: object, what: str = "seed") -> int:
    """A seed of NumPy's random generator: an integer >= 0 (NumPy refuses negative ones)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Integral, np.integer)) or value < 0:
        raise InputError(f"{{parameter}} must be a non-negative integer, got {shown(value)}", parameter=what, got=value)
    return int(value)


def positive_values(values: Any, what: str) -> NDArray[np.float64]:
    """A vector (a copy, shape (k,)) of finite, strictly positive numbers (e.g. gains)."""
    array = vector_array(values, what)
    if array.size == 0:
        raise InputError("{parameter} is empty; give one value per joint", parameter=what)
    if not np.all(np.isfinite(array)):
        raise InputError(
            f"{{parameter}} contains NaN or inf ({shown(array.tolist())}); give finite numbers", parameter=what
        )
    bad = [f"{v:g}" for v in array if v <= 0]
    if bad:
        raise InputError(f"{{parameter}} must be positive on every joint; got {', '.join(bad)}", parameter=what)
    return array


def positive_vector(robot: Any, values: Vector, what: str) -> NDArray[np.float64]:
    """A per-joint vector of strictly positive gains, shape (n,) (e.g. ``kp``)."""
    array = robot.vector(values, what)
    bad = [name for name, v in zip(robot.joint_names, array) if v <= 0]
    if bad:
        raise InputError(
            f"{{parameter}} must be positive on every joint; {', '.join(bad)} got "
            f"{', '.join(f'{v:g}' for v in array if v <= 0)}",
            parameter=what,
            joint=bad[0],
        )
    return array


def joint_target(robot: Any, values: Vector, what: str = "qd") -> NDArray[np.float64]:
    """Tuned joint coordinates x (n,) [rad or m] given by the user (a target ``qd`` or a
    start ``q0``): length, finiteness and magnitude (:data:`MAX_COORDINATE`) checked,
    refused further than :data:`FAR_OUTSIDE` outside a revolute joint's limits, a
    :class:`PdgWarning` per call listing the joints outside their limits (periodic joints
    never are)."""
    x = robot.vector(values, what)
    names = robot.joint_names
    huge = [name for name, v in zip(names, x) if abs(v) > MAX_COORDINATE]
    if huge:
        raise InputError(
            f"{{parameter}} is absurdly large on joint(s) {', '.join(huge)} (|x| > {MAX_COORDINATE:g} rad or m); "
            "give angles in rad and positions in m",
            parameter=what,
            joint=huge[0],
        )
    outside = outside_limits(robot, x)  # never a periodic joint: any angle is one of its configurations
    kinds = dict(zip(names, robot.joint_types))
    far = [
        (name, value, lo, hi)
        for name, value, lo, hi in outside
        if kinds[name] == "revolute" and max(lo - value, value - hi) > FAR_OUTSIDE
    ]
    if far:
        listed = ", ".join(f"{name} = {value:.4g} not in [{lo:.4g}, {hi:.4g}]" for name, value, lo, hi in far)
        raise InputError(
            f"{{parameter}} is more than a turn ({FAR_OUTSIDE:.4g} rad) outside the limits of revolute joint(s) "
            f"{listed}; the joint cannot get there: give a value within its limits (in rad)",
            parameter=what,
            joint=far[0][0],
            got=far[0][1],
            expected=(far[0][2], far[0][3]),
        )
    listed = ", ".join(f"{name} = {value:.4g} not in [{lo:.4g}, {hi:.4g}]" for name, value, lo, hi in outside)
    if listed:
        warnings.warn(
            PdgWarning(
                f"{what} is outside the joint limits ({listed}); the bounds were taken over the limits, "
                "so the gains' guarantees do not cover it"
            ),
            stacklevel=2,
        )
    return x


def outside_limits(robot: Any, x: NDArray[np.float64]) -> list[tuple[str, float, float, float]]:
    """(joint, x_i, lower, upper) of every tuned joint whose coordinate x_i (x: shape (n,))
    is outside its position limits (periodic joints never are)."""
    lower = np.asarray(robot.lower, float)
    upper = np.asarray(robot.upper, float)
    periodic = np.asarray(robot.periodic, bool)
    outside = ~periodic & ((x < lower - _LIMIT_SLACK) | (x > upper + _LIMIT_SLACK))
    names = robot.joint_names
    return [(names[i], float(x[i]), float(lower[i]), float(upper[i])) for i in np.flatnonzero(outside)]


def default_coordinates(robot: Any, what: str, *, meaning: str, given: str, advice: str) -> NDArray[np.float64]:
    """The default joint coordinates of ``what`` when none is given: zeros, shape (n,)
    [rad or m], with a :class:`PdgWarning` naming the joints whose limits exclude 0
    (panda's joint 4: [-3.07, -0.07]), since nobody chose that value.

    Args:
        robot: a :class:`pdg_pin.model.robot.Robot`.
        what: the parameter's name (``qd``, ``q0``).
        meaning: what the value is (``start``, ``target``).
        given: how the caller would have given it (``none given``, the CLI's flag).
        advice: the consequence and the fix, the end of the warning.
    """
    x = np.zeros(robot.n)
    outside = outside_limits(robot, x)
    if outside:
        listed = ", ".join(f"{name}: [{lo:.4g}, {hi:.4g}]" for name, _, lo, hi in outside)
        warnings.warn(
            PdgWarning(f"the default {meaning} {what} = 0 ({given}) is outside the joint limits of {listed}; {advice}"),
            stacklevel=3,
        )
    return x


def _count(value: float) -> str:
    """A large count as digits (10,000,000,000), in exponent form beyond 1e15."""
    if not math.isfinite(value):
        return "more than 1e308"
    return f"{value:,.0f}" if value < 1e15 else f"{value:.3g}"


def time_grid(dt: object, duration: object, *, max_steps: int = MAX_STEPS) -> int:
    """Check a simulation's time step ``dt`` and ``duration`` [s]; return the number of
    steps, ``round(duration / dt)`` (the duration is rounded to a whole number of steps).

    Raises:
        InputError: dt or duration not a finite positive number, dt >= duration, or
            more than ``max_steps`` steps.
    """
    step = positive_number(dt, "dt")
    total = positive_number(duration, "duration")
    if step >= total:
        raise InputError(
            f"{{parameter}} ({step:g} s) must be smaller than {{duration}} ({total:g} s)",
            parameter="dt",
            also=("duration",),
        )
    ratio = total / step  # inf for dt = 5e-324: more steps than any limit
    steps = round(ratio) if math.isfinite(ratio) else max_steps + 1
    if steps > max_steps:
        raise InputError(
            f"{{duration}} {total:g} s at {{parameter}} {step:g} s is {_count(ratio)} steps, above the limit of "
            f"{max_steps:,}; raise {{parameter}} or shorten {{duration}}",
            parameter="dt",
            also=("duration",),
            got=steps,
            expected=max_steps,
        )
    return steps
