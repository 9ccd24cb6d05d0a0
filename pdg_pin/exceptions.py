"""The one error hierarchy of pdg_pin.

Every error a user can cause derives from :class:`PdgError`. Each message says what
was asked, what is wrong and how to fix it, in one line, so that the CLI can print it
as it is (``pdg: error: ...``) and exit with :attr:`PdgError.exit_code`.

Exit codes: 2 for bad input or usage (the default), 1 for a run-time failure such as
a diverged simulation.
"""

from __future__ import annotations


class PdgError(Exception):
    """Base class of every error raised by pdg_pin on purpose."""

    #: Exit code of the ``pdg`` command when this error reaches it.
    exit_code: int = 2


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

    exit_code = 1

    def __init__(self, message: str, *, time: float, suggested_dt: float | None = None):
        super().__init__(message)
        self.time = time
        self.suggested_dt = suggested_dt


class PdgWarning(UserWarning):
    """Something works but deserves the user's attention (a floored joint, alpha <= 1)."""
