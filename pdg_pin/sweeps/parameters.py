"""What a sweep can vary: :data:`PARAMETERS`, the grid of cells, and ``NAME=START:STOP:COUNT``.

A sweep runs one closed-loop simulation per *cell* of a full grid over one or more
parameters. Each parameter acts either on the **controller** (the gains: the controller
still believes the nominal model) or on the **plant** (the robot that is simulated, which
the controller does not know has changed):

==============  ==========  ======  ============================================
name            acts on     unit    meaning (nominal value)
==============  ==========  ======  ============================================
alpha           controller  -       Method 4's factor, kp = alpha k_gi (the tuning's alpha)
kp_scale        controller  -       every kp multiplied by it after tuning, kd kept (1)
mass_scale      plant       -       every link's mass and rotational inertia times it, 1e-6 to 1e6 (1)
payload         plant       kg      a point mass at the payload frame, the last link's (0)
gravity_scale   plant       -       the plant's gravity times it (1)
==============  ==========  ======  ============================================

The cells are the grid's points in C order: the last parameter varies fastest.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..exceptions import InputError
from ..validation import number_text, shown

#: Most cells of one sweep: a million 1-second runs are days of CPU time on a cluster,
#: and the results (~100 numbers per cell) still fit in memory. A typo in a COUNT
#: (``:1000000``) fails here instead of building a grid that never finishes.
MAX_CELLS = 1_000_000


#: The factors ``mass_scale`` may take: a mass known to within six orders of magnitude.
#: Far smaller, the plant's inertias underflow towards the denormals and its mass matrix
#: stops being positive definite in floating point (a factor of 1e-30 already does on
#: planar2), which no simulation of the robot can mean.
MASS_SCALE_RANGE = (1e-6, 1e6)


@dataclass(frozen=True)
class Parameter:
    """One thing a sweep can vary.

    Attributes:
        name: the key in ``params`` (``mass_scale``).
        acts_on: ``"controller"`` (the gains) or ``"plant"`` (the simulated robot).
        unit: the unit of its values (``"kg"``; ``"-"`` for a factor).
        lowest: the smallest value accepted.
        strict: True when ``lowest`` itself is refused (a factor of 0).
        meaning: one line for help texts and the docs.
        highest: the largest value accepted (inf: none).
    """

    name: str
    acts_on: str
    unit: str
    lowest: float
    strict: bool
    meaning: str
    highest: float = math.inf

    def check(self, value: float) -> float:
        """``value`` as a float inside the parameter's domain.

        Raises:
            InputError: not a finite number, or below :attr:`lowest`.
        """
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise InputError(
                f"{{parameter}} {self.name} takes numbers, got {shown(value)}", parameter="params", got=shown(value)
            ) from None
        low_ok = number > self.lowest if self.strict else number >= self.lowest
        if not (math.isfinite(number) and low_ok and number <= self.highest):
            bound = f"> {self.lowest:g}" if self.strict else f">= {self.lowest:g}"
            if math.isfinite(self.highest):
                bound += f" and <= {self.highest:g}"
            raise InputError(
                f"{{parameter}} {self.name} must be finite and {bound} ({self.meaning}), got {number:g}",
                parameter="params",
                expected=bound,
                got=number,
            )
        return number


#: The parameters a sweep can vary, by name (see the module docstring).
PARAMETERS: dict[str, Parameter] = {
    p.name: p
    for p in (
        Parameter("alpha", "controller", "-", 0.0, True, "Method 4's kp = alpha k_gi"),
        Parameter("kp_scale", "controller", "-", 0.0, True, "factor on every tuned kp, kd unchanged"),
        Parameter(
            "mass_scale",
            "plant",
            "-",
            MASS_SCALE_RANGE[0],
            False,
            "factor on every link's mass and inertia",
            MASS_SCALE_RANGE[1],
        ),
        Parameter("payload", "plant", "kg", 0.0, False, "point mass at the payload frame"),
        Parameter("gravity_scale", "plant", "-", 0.0, False, "factor on the plant's gravity"),
    )
}


def parameter(name: str) -> Parameter:
    """The :class:`Parameter` called ``name``.

    Raises:
        InputError: an unknown name, with the close matches and the list.
    """
    if name in PARAMETERS:
        return PARAMETERS[name]
    close = difflib.get_close_matches(name, PARAMETERS, n=1, cutoff=0.5)
    hint = f"did you mean {close[0]}? " if close else ""
    raise InputError(
        f"{{parameter}}: unknown parameter '{shown(name)}'; {hint}choose from {', '.join(PARAMETERS)}",
        parameter="params",
        expected=tuple(PARAMETERS),
        got=name,
    )


def parse_param(text: str) -> tuple[str, tuple[float, ...]]:
    """``NAME=START:STOP:COUNT`` (COUNT evenly spaced values from START to STOP, both
    included) or ``NAME=VALUE`` (one value), as (name, values).

    Raises:
        InputError: a malformed spec, an unknown name, a COUNT that is not an integer
            >= 1, or a value outside the parameter's domain; one line each.
    """
    name, sep, spec = str(text).partition("=")
    name = name.strip()
    form = "write NAME=START:STOP:COUNT (e.g. mass_scale=0.8:1.2:9) or NAME=VALUE"
    if not sep or not name or not spec.strip():
        raise InputError(
            f"{{parameter}} '{shown(text)}' is not a parameter range; {form}", parameter="params", got=text
        )
    param = parameter(name)
    parts = spec.split(":")
    if len(parts) not in (1, 3):
        raise InputError(
            f"{{parameter}} '{shown(text)}' has {len(parts)} ':'-separated fields; {form}", parameter="params", got=text
        )
    try:
        numbers = [number_text(p) for p in parts[:2]]
    except ValueError:
        raise InputError(
            f"{{parameter}} '{shown(text)}': START and STOP must be numbers; {form}", parameter="params", got=text
        ) from None
    if len(parts) == 1:
        return name, (param.check(numbers[0]),)
    try:
        cells = int(parts[2]) if "_" not in parts[2] else 0
    except ValueError:
        cells = 0
    if cells < 1 or parts[2].strip() != str(cells):
        raise InputError(
            f"{{parameter}} '{shown(text)}': COUNT must be a whole number >= 1, got '{shown(parts[2])}'",
            parameter="params",
            got=text,
        )
    start, stop = numbers
    if cells == 1 and start != stop:
        raise InputError(
            f"{{parameter}} '{shown(text)}': one value cannot span {start:g} to {stop:g}; "
            f"write {name}={start:g} or a COUNT >= 2",
            parameter="params",
            got=text,
        )
    if cells > MAX_CELLS:
        raise InputError(
            f"{{parameter}} '{shown(text)}': {cells:,} values is above the limit of {MAX_CELLS:,} cells",
            parameter="params",
            expected=MAX_CELLS,
            got=cells,
        )
    for bound in (start, stop):
        param.check(bound)
    return name, tuple(float(v) for v in np.linspace(start, stop, cells))


def parse_params(texts: Sequence[str]) -> dict[str, tuple[float, ...]]:
    """Several :func:`parse_param` specs as ``{name: values}`` (the ``params`` of a sweep).

    Raises:
        InputError: as :func:`parse_param`, or a parameter given twice.
    """
    params: dict[str, tuple[float, ...]] = {}
    for text in texts:
        name, values = parse_param(text)
        if name in params:
            raise InputError(
                f"{{parameter}} {name} is given twice; give each parameter once", parameter="params", got=text
            )
        params[name] = values
    return params


@dataclass(frozen=True)
class Grid:
    """The full grid of a sweep.

    Attributes:
        names: the swept parameters, in the order given.
        axes: each parameter's values, in the order given.
    """

    names: tuple[str, ...]
    axes: tuple[tuple[float, ...], ...]

    @property
    def shape(self) -> tuple[int, ...]:
        """Values per parameter."""
        return tuple(len(axis) for axis in self.axes)

    @property
    def size(self) -> int:
        """Number of cells."""
        return math.prod(self.shape)

    def cells(self) -> NDArray[np.float64]:
        """Every cell's parameter values, shape (size, len(names)), C order (the last
        parameter varies fastest)."""
        mesh = np.meshgrid(*[np.asarray(a, float) for a in self.axes], indexing="ij")
        return np.stack([m.reshape(-1) for m in mesh], axis=1)


def grid(params: Mapping[str, Sequence[float]]) -> Grid:
    """The :class:`Grid` of ``params`` ({name: values}), checked.

    Raises:
        InputError: no parameter, an unknown name, an empty or out-of-domain list of
            values, or more than :data:`MAX_CELLS` cells.
    """
    if not params:
        raise InputError(
            "{parameter} is empty; give at least one parameter to sweep, e.g. {'alpha': [1.2, 2.0]}", parameter="params"
        )
    names, axes = [], []
    for name, values in params.items():
        param = parameter(str(name))
        try:
            listed = list(np.atleast_1d(np.asarray(values, dtype=object)).ravel())
        except (TypeError, ValueError):
            listed = [values]
        if not listed:
            raise InputError(f"{{parameter}} {name} has no values; give at least one", parameter="params", got=values)
        names.append(param.name)
        axes.append(tuple(param.check(v) for v in listed))
    result = Grid(tuple(names), tuple(axes))
    if result.size > MAX_CELLS:
        raise InputError(
            f"{{parameter}} make {result.size:,} cells ({' x '.join(map(str, result.shape))}), above the "
            f"limit of {MAX_CELLS:,}; use fewer values",
            parameter="params",
            expected=MAX_CELLS,
            got=result.size,
        )
    return result
