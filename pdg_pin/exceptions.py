"""The one error hierarchy of pdg_pin.

Every error a user can cause derives from :class:`PdgError`. Each message says what was
asked, what is wrong and how to fix it, in one line. Errors carry what they are about as
fields (``parameter``, ``expected``, ``got``, ``joint``), so that a program can act on them
without parsing the message.

A message names the parameter it is about with the placeholder ``{parameter}``:
``str(error)`` fills in the library's name (``kp``), and a front end fills in its own
(the ``pdg`` command: ``--kp``) with :meth:`PdgError.render`. Nothing here knows about
exit codes: the command line maps error classes to them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

#: The placeholder of a message that stands for the parameter's name.
PARAMETER = "{parameter}"


class PdgError(Exception):
    """Base class of every error raised by pdg_pin on purpose.

    Args:
        message: one line; ``{parameter}`` stands for the parameter's name.
        parameter: the library parameter the error is about (``"kp"``, ``"qd"``), or None.
        expected: what was expected (a shape, a range, a type), or None.
        got: what was given, or None.
        joint: the joint the error is about, or None.
    """

    def __init__(
        self,
        message: str,
        *,
        parameter: str | None = None,
        expected: Any = None,
        got: Any = None,
        joint: str | None = None,
    ) -> None:
        self.template = message
        self.parameter = parameter
        self.expected = expected
        self.got = got
        self.joint = joint
        super().__init__(self.render())

    def render(self, name: Callable[[str], str] | None = None) -> str:
        """The message with ``{parameter}`` replaced by ``name(parameter)`` (default: the
        parameter itself)."""
        if self.parameter is None or PARAMETER not in self.template:
            return self.template
        shown = name(self.parameter) if name is not None else self.parameter
        return self.template.replace(PARAMETER, shown)

    def __str__(self) -> str:
        return self.render()

    def __reduce__(self) -> tuple[Any, ...]:  # picklable across processes (sweeps)
        return (_rebuild, (type(self), self.template, self.__dict__.copy()))


def _rebuild(cls: type[PdgError], template: str, state: dict[str, Any]) -> PdgError:
    error = cls.__new__(cls)
    Exception.__init__(error, template)
    error.__dict__.update(state)
    return error


class InputError(PdgError, ValueError):
    """A value passed by the user is malformed: wrong length, NaN, out of range."""


class UrdfError(PdgError):
    """A URDF file cannot be read, is hostile, or describes an invalid model."""


class ModelError(PdgError):
    """A robot model loads but cannot be used as asked (unknown name, joint, limit)."""


class TuningError(PdgError):
    """A tuning rule was asked for without what it needs (e.g. Method 1 without kp)."""


class SimulationDiverged(PdgError):
    """A closed-loop simulation left the finite range; carries where and a suggestion.

    Attributes:
        time: simulated time at which the divergence was detected [s].
        suggested_dt: a time step expected to be stable [s], or None.
    """

    def __init__(self, message: str, *, time: float, suggested_dt: float | None = None, **fields: Any) -> None:
        self.time = time
        self.suggested_dt = suggested_dt
        super().__init__(message, **fields)


class PdgWarning(UserWarning):
    """Something works but deserves the user's attention (a floored joint, alpha <= 1)."""


#: Most characters of a name or value from the input that a message quotes: a message
#: stays one readable line even when the input is a 10 MB robot name or joint list.
QUOTE_LIMIT = 200


def quoted(value: object, limit: int = QUOTE_LIMIT) -> str:
    """``value`` as text for a message, cut to ``limit`` characters.

    Every name or value a message takes from the input (a robot name, a joint name, an
    attribute, a list the user passed) goes through here; a cut value ends with
    ``...`` and says how long it was.
    """
    text = str(value)
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text):,} characters)"


#: Most names one message lists; the rest are counted.
LISTED_NAMES = 10


def quoted_names(names: Sequence[object], *, quote: bool = True) -> str:
    """``'a', 'b' and 3 more``: names from the input listed in one message, each
    :func:`quoted` (with ``quote=False`` the items are taken as already formatted)."""
    items = list(names)
    shown = ", ".join(f"'{quoted(n)}'" if quote else str(n) for n in items[:LISTED_NAMES])
    return shown + (f" and {len(items) - LISTED_NAMES} more" if len(items) > LISTED_NAMES else "")
