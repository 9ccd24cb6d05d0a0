"""The process around a ``pdg`` command: termination signals and the standard streams.

- SIGINT (Ctrl-C), SIGTERM and SIGHUP end a command alike: :class:`Terminated` is raised
  where the command is, so that its outputs' temporaries are removed on the way out
  (:func:`pdg_pin.outputs.writing.staged_outputs`), and ``pdg`` exits with 128 + the signal.
  A second such signal while cleaning up ends the process at once (the next run into
  the same place removes what is left, :func:`pdg_pin.outputs.writing.sweep_leftovers`).
- stdout and stderr are wrapped (:class:`_Stream`): a character the stream's encoding
  cannot write (a non-ASCII joint name under ``LC_ALL=C``) is written escaped
  (``\\xf6``) instead of ending the command half-way through a table; a failed write
  of stdout (a full disk, a reader gone) becomes :class:`StdoutFailed`; a failed write of
  stderr is dropped (there is nowhere left to say it).
- A closed standard file descriptor (``2>&-``) is pointed at /dev/null first, so that
  no file the command opens takes its number (and receives what a library prints there).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any, TextIO

from ..outputs.writing import defer_signal

#: The signals that end a command cleanly, besides SIGINT (KeyboardInterrupt).
TERMINATING = tuple(getattr(signal, name) for name in ("SIGTERM", "SIGHUP") if hasattr(signal, name))
#: The signals received while :func:`termination_signals` is in force: an exception raised
#: by a handler may reach ``main`` as another one (a module whose import it interrupted
#: fails with ``ImportError: initialization failed``), so ``main`` asks here.
_received: list[int] = []


def _raise(signum: int) -> None:
    raise Terminated(signum)


def received_signal() -> int | None:
    """The signal that ended the command (SIGINT, SIGTERM or SIGHUP), or None."""
    return _received[0] if _received else None


class Terminated(BaseException):
    """SIGINT, SIGTERM or SIGHUP arrived (a BaseException, like KeyboardInterrupt, so that
    no ``except Exception`` of the library swallows it; not a KeyboardInterrupt, which
    CPython remembers when it crosses an ``exec`` of a string, e.g. in an import, and then
    turns into a death by SIGINT at exit whatever ``main`` returned)."""

    def __init__(self, signum: int) -> None:
        self.signum = signum
        super().__init__(signal.Signals(signum).name)


class StdoutFailed(Exception):
    """Writing stdout failed (the OSError is the cause): a full disk, a closed pipe."""

    def __init__(self, error: OSError) -> None:
        self.error = error
        super().__init__(str(error))


@contextmanager
def termination_signals() -> Iterator[None]:
    """While the block runs, SIGINT, SIGTERM and SIGHUP raise :class:`Terminated`, the
    first one recorded (:func:`received_signal`); while outputs are renamed into place
    (:func:`pdg_pin.outputs.writing.defer_signal`) the exception waits until they all are. Main
    thread only (signal handlers cannot be set elsewhere); the previous handlers come back
    after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    handled = (signal.SIGINT, *TERMINATING)
    previous = {signum: signal.getsignal(signum) for signum in handled}

    def handler(signum: int, frame: FrameType | None) -> None:
        if not _received:
            _received.append(signum)
        if signum != signal.SIGINT:
            for other in TERMINATING:  # a second SIGTERM or SIGHUP ends the process at once
                signal.signal(other, signal.SIG_DFL)
        if defer_signal(lambda: _raise(signum)):
            return  # outputs are being put in place: raised as soon as they all are
        _raise(signum)

    _received.clear()
    for signum in handled:
        signal.signal(signum, handler)
    try:
        yield
    finally:
        for signum, old in previous.items():
            signal.signal(signum, old if old is not None else signal.SIG_DFL)


def reserve_standard_descriptors() -> None:
    """Point each closed standard descriptor (0, 1, 2) at /dev/null."""
    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            null = os.open(os.devnull, os.O_RDWR)
            if null != fd:
                os.dup2(null, fd)
                os.close(null)


def stdout_closed() -> bool:
    """Whether the process was started without a stdout (``>&-``)."""
    return sys.stdout is None


class _Stream:
    """A text stream that escapes what its encoding cannot write, and reports or drops
    failed writes (see the module's docstring)."""

    def __init__(self, stream: TextIO | _Null, *, is_stdout: bool) -> None:
        self._stream = stream
        self._is_stdout = is_stdout

    def write(self, text: str) -> int:
        try:
            try:
                return self._stream.write(text)
            except UnicodeEncodeError:
                return self._stream.write(_encodable(text, self._stream))
        except OSError as exc:
            if self._is_stdout:
                raise StdoutFailed(exc) from exc
            return len(text)

    def flush(self) -> None:
        try:
            self._stream.flush()
        except OSError as exc:
            if self._is_stdout:
                raise StdoutFailed(exc) from exc

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def _encodable(text: str, stream: TextIO | _Null) -> str:
    """``text`` with every character ``stream``'s encoding cannot write backslash-escaped."""
    encoding = getattr(stream, "encoding", None) or "ascii"
    errors = getattr(stream, "errors", None) or "strict"
    out = []
    for char in text:
        try:
            char.encode(encoding, errors)
            out.append(char)
        except UnicodeEncodeError:
            out.append(char.encode("ascii", "backslashreplace").decode("ascii"))
    return "".join(out)


class _Null:
    """Where stderr goes when the process has none (``2>&-``)."""

    encoding = "utf-8"
    errors = "strict"

    def write(self, text: str) -> int:
        return len(text)

    def flush(self) -> None:
        pass

    def isatty(self) -> bool:
        return False


@contextmanager
def guarded_streams() -> Iterator[None]:
    """stdout and stderr wrapped in :class:`_Stream` for the block (a missing stderr
    replaced by a sink: an error line must never fall back to stdout)."""
    saved = sys.stdout, sys.stderr
    err: TextIO | _Null = sys.stderr if sys.stderr is not None else _Null()
    sys.stderr = _Stream(err, is_stdout=False)
    if sys.stdout is not None:
        sys.stdout = _Stream(sys.stdout, is_stdout=True)
    try:
        yield
    finally:
        sys.stdout, sys.stderr = saved


def silence_stdout() -> None:
    """Point stdout at /dev/null, so that the interpreter's last flush of what could not
    be written does not fail again (Python's recipe for a closed pipe)."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.__stdout__.fileno())  # type: ignore[union-attr]
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # no real file descriptor (in-process capture)
        pass
