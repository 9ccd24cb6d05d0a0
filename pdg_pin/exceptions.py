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

from collections.abc import Callable
from typing import Any

#: The placeholder of a message that stands for the parameter's name.
PARAMETER = "{parameter}"

#: Placeholders of messages that point to a way of doing something, and how the library
#: words it (a front end words it its own way: the ``pdg`` command names its commands).
LIBRARY_TERMS = {
    "robot_list": "pdg_pin.intake.robot_names()",
    "tune_record": "Gains.to_dict()",
    "json_export": "export(robot, gains, 'json', path)",
}


class PdgError(Exception):
    """Base class of every error raised by pdg_pin on purpose.

    Args:
        message: one line; ``{parameter}`` stands for the parameter's name.
        parameter: the library parameter the error is about (``"kp"``, ``"qd"``), or None.
        expected: what was expected (a shape, a range, a type), or None.
        got: what was given, or None.
        joint: the joint the error is about, or None.
        also: other parameters the message names, as ``{name}`` placeholders.
    """

    def __init__(
        self,
        message: str,
        *,
        parameter: str | None = None,
        expected: Any = None,
        got: Any = None,
        joint: str | None = None,
        also: tuple[str, ...] = (),
    ) -> None:
        self.template = message
        self.also = tuple(also)
        self.parameter = parameter
        self.expected = expected
        self.got = got
        self.joint = joint
        super().__init__(self.render())

    def render(self, name: Callable[[str], str] | None = None) -> str:
        """The message with ``{parameter}`` replaced by ``name(parameter)`` and each
        ``{other}`` of ``also`` by ``name(other)`` (default: the names themselves, and
        the library's words for :data:`LIBRARY_TERMS`)."""
        text = self.template
        label = name if name is not None else _library_words
        if self.parameter is not None:
            text = text.replace(PARAMETER, label(self.parameter))
        for other in self.also:
            text = text.replace("{" + other + "}", label(other))
        return text

    def __str__(self) -> str:
        return self.render()

    def __reduce__(self) -> tuple[Any, ...]:  # picklable across processes (sweeps)
        return (_rebuild, (type(self), self.template, self.__dict__.copy()))


def _library_words(name: str) -> str:
    return LIBRARY_TERMS.get(name, name)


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


class OutputError(PdgError):
    """An output could not be written for a reason that is not the input's: no space
    left on the device, a quota, an I/O error. Nothing partial is left behind.

    Attributes:
        path: the output that could not be written (the file or report directory the
            user named), or None.
        reason: what the system said, e.g. ``"no space left on device"``.
    """

    def __init__(self, message: str, *, path: str | None = None, reason: str | None = None, **fields: Any) -> None:
        self.path = path
        self.reason = reason
        super().__init__(message, **fields)


class PdgWarning(UserWarning):
    """Something works but deserves the user's attention (a floored joint, alpha <= 1)."""
