"""Writing output files safely: atomically, never half-written, never silently over.

Every file pdg_pin writes (``--plot``, ``--html``, ``--out`` reports, exported gains)
goes through :func:`atomic_write` or a :class:`Staging`: the content is written to a
temporary file in the target's directory and renamed over the target only when
complete, so a failed or interrupted run leaves no partial file behind.

A command with several outputs checks every one of them first
(:func:`check_output_file`, :func:`check_output_dir`: nothing is created) and then
writes them through one :class:`Staging` (:func:`staged_outputs`): into temporaries,
renamed onto their targets only when the whole command succeeded, so that it writes
all its outputs or none (no figure left behind by a failed animation, no empty
report directory left by a bad input).

A report directory is *claimed* when its staging starts (:meth:`Staging.directory`): a
lock file beside it, made exclusively, so that of two runs into the same ``--out``
exactly one writes the report and the other fails at once, before computing.

Temporaries and locks are named so that those of a run killed before it could clean up
(SIGKILL, a power cut) are recognised and removed by the next run into the same place
(:mod:`pdg_pin.outputs._temporaries`, :func:`sweep_leftovers`).

Writes that fail for a reason outside the input (no space left on the device, a quota,
an I/O error) raise :class:`pdg_pin.exceptions.OutputError` naming the output; the
temporaries are removed.
"""

from __future__ import annotations

import errno
import math
import os
import shutil
import signal
import tempfile
import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from ..exceptions import InputError, OutputError
from ..validation import usable_path
from ._temporaries import (
    HOST,
    lock_owner,
    lock_path,
    nearest_existing,
    prefix,
    stale_lock,
    sweep_leftovers,
)

__all__ = [
    "Staging",
    "atomic_path",
    "atomic_write",
    "check_output_dir",
    "check_output_file",
    "defer_signal",
    "is_write_failure",
    "jsonable",
    "staged_outputs",
    "sweep_leftovers",
    "write_error",
]


def jsonable(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None: standard JSON (no NaN)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    return value


# ----------------------------------------------------------------------------- write errors

#: errno values of a write failing for a reason outside the input: the device is full,
#: a quota is reached, the file grew too large, an I/O error, a read-only file system.
_WRITE_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EIO, errno.EROFS})


def _reason(exc: OSError) -> str:
    text = exc.strerror or os.strerror(exc.errno or 0)
    return text[:1].lower() + text[1:]


def write_error(
    exc: OSError, shown: str, path: str | os.PathLike[str] | None = None, parameter: str | None = None
) -> OutputError:
    """The :class:`OutputError` of an OSError (one of :data:`_WRITE_ERRNOS`) met writing
    the output ``shown`` (as messages name it, ``{parameter}`` standing for ``parameter``)
    at ``path``."""
    reason = _reason(exc)
    return OutputError(
        f"{reason} writing {shown}; nothing was written",
        path=None if path is None else os.fspath(path),
        reason=reason,
        parameter=parameter,
    )


def is_write_failure(exc: BaseException) -> bool:
    """An OSError that says the output cannot be written for a reason outside the input."""
    return isinstance(exc, OSError) and exc.errno in _WRITE_ERRNOS


# ----------------------------------------------------------------------------- one file


def _refuse_unusable_name(path: str | os.PathLike[str], what: str) -> Path:
    """An empty name, a name the system refuses (too long, a symbolic-link loop), or a
    symbolic link to nothing (found only at the final rename)."""
    if os.fspath(path) == "":
        raise InputError("{parameter} is empty; give a name", parameter=what)
    path = usable_path(path, what)
    if os.path.islink(path) and not path.exists():
        raise InputError(
            f"{{parameter}} '{path}' is a symbolic link to '{os.readlink(path)}', which does not exist; "
            "give an existing place or another {parameter}",
            parameter=what,
        )
    return path


@contextmanager
def atomic_path(target: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``target``; rename it onto ``target`` on success.

    The parent directories are created. On any exception the temporary file is removed
    and ``target`` is left as it was.

    Raises:
        InputError: ``target`` is a directory, or its place cannot be made.
        OutputError: the device is full (or another write failure of the system).

    Example::

        with atomic_path("fig.png") as tmp:
            figure.savefig(tmp, format="png")
    """
    target = _refuse_unusable_name(target, "output")
    if target.is_dir():
        raise InputError(f"output '{target}' is a directory; give a file name")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create directory '{target.parent}': {exc.strerror}") from None
    tmp: Path | None = None
    try:
        with _signals_held():  # a signal between making the temporary and knowing it would leak it
            try:
                fd, name = tempfile.mkstemp(prefix=prefix(target.name), suffix=".tmp", dir=target.parent)
            except OSError as exc:
                if is_write_failure(exc):
                    raise write_error(exc, f"'{target}'", target) from None
                raise InputError(f"cannot write in '{target.parent}': {exc.strerror}") from None
            os.close(fd)
            tmp = Path(name)
        yield tmp
        # mkstemp makes the file private (0600); the output gets the usual permissions.
        os.chmod(tmp, _DEFAULT_FILE_MODE & ~_umask())
        os.replace(tmp, target)
    except OSError as exc:
        if is_write_failure(exc):
            raise write_error(exc, f"'{target}'", target) from None
        raise
    finally:
        if tmp is not None:
            tmp.unlink(missing_ok=True)


#: Mode of a new file before the umask, as ``open()`` creates it.
_DEFAULT_FILE_MODE = 0o666


def _umask() -> int:
    """The process umask (reading it means setting it: set it straight back)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(target: str | os.PathLike[str], content: str | bytes | Callable[[Path], None]) -> Path:
    """Write ``content`` (text, bytes, or a function writing to a given path) atomically."""
    with atomic_path(target) as tmp:
        if callable(content):
            content(tmp)
        elif isinstance(content, bytes):
            tmp.write_bytes(content)
        else:
            tmp.write_text(content, encoding="utf-8")
    return Path(target)


def _not_empty(path: Path, what: str) -> InputError:
    return InputError(
        f"output directory '{path}' is not empty; choose another {{parameter}} or pass {{force}}",
        parameter=what,
        also=("force",),
    )


def _probe_writable(directory: Path, target: Path, what: str) -> None:
    """Refuse ``target`` if nothing can be created where it would be made: a real test
    (a temporary file made and removed), since ``os.access`` says yes to root even on /proc."""
    where = nearest_existing(directory)
    if not where.is_dir():
        kind = "a symbolic link to nothing" if where.is_symlink() and not where.exists() else "a file"
        raise InputError(
            f"cannot create directory '{directory}' for {{parameter}} '{target}': '{where}' is {kind}", parameter=what
        )
    try:
        fd, name = tempfile.mkstemp(prefix=prefix("probe"), suffix=".tmp", dir=where)
    except OSError as exc:
        if exc.errno in (errno.ENOSPC, errno.EDQUOT):  # the device, not the place chosen (a read-only one is)
            raise write_error(exc, f"{{parameter}} '{target}'", parameter=what) from None
        raise InputError(
            f"cannot write {{parameter}} '{target}' in '{where}': {exc.strerror}", parameter=what
        ) from None
    os.close(fd)
    os.unlink(name)


def check_output_file(target: str | os.PathLike[str], *, what: str, suffixes: Sequence[str] | None = None) -> Path:
    """Check, before any computation, that the file ``target`` can be written; create
    nothing (but remove the leftovers of dead runs into it, :func:`sweep_leftovers`).

    Args:
        what: the parameter that names the output (``"plot"``), as messages call it.
        suffixes: the accepted file name endings (``(".html", ".htm")``), case-insensitive.

    Raises:
        InputError: an empty name, a symbolic link to nothing, a wrong suffix, a
            directory, or a place where no file can be made.
    """
    target = _refuse_unusable_name(target, what)
    if target.is_dir():
        raise InputError(f"{{parameter}} '{target}' is a directory; give a file name", parameter=what)
    if suffixes is not None and target.suffix.lower() not in suffixes:
        raise InputError(
            f"{{parameter}} '{target}' must end in {', '.join(suffixes)}, got "
            f"{target.suffix or 'no suffix'}; rename it",
            parameter=what,
        )
    _probe_writable(target.parent, target, what)
    sweep_leftovers(target)
    return target


def check_output_dir(path: str | os.PathLike[str], *, force: bool = False, what: str = "out") -> Path:
    """Check, before computing, that ``path`` can become a report directory (new, or
    existing and empty, or any with ``force``); create nothing. The leftovers of dead
    runs into ``path`` are removed first. ``what``: the parameter naming the directory.

    Raises:
        InputError: an empty name, a symbolic link to nothing, a file, a non-empty
            directory without ``force``, a place that cannot be created or written, or
            a report directory another live run is writing.
    """
    path = _refuse_unusable_name(path, what)
    sweep_leftovers(path)
    if path.exists() and not path.is_dir():
        raise InputError(f"output directory '{path}' is a file; choose another {{parameter}}", parameter=what)
    if path.is_dir() and any(path.iterdir()) and not force:
        raise _not_empty(path, what)
    _probe_writable(path, path, what)
    _refuse_locked(Path(os.path.realpath(path)), path, what)
    return path


def _refuse_locked(real: Path, shown: Path, what: str) -> None:
    owner = lock_owner(lock_path(real)) if lock_path(real).exists() else None
    if lock_path(real).exists():
        pid = f" (pid {owner[1]})" if owner is not None else ""
        raise InputError(
            f"another pdg run{pid} is writing into '{shown}'; wait for it to finish or choose another {{parameter}}",
            parameter=what,
        )


#: Mode of a new directory before the umask, as ``mkdir`` creates it.
_DEFAULT_DIR_MODE = 0o777
#: The signals that end a run (see :mod:`pdg_pin.cli._signals`): held back while the
#: outputs are renamed into place, so that they appear all together or not at all.
_HELD_SIGNALS = frozenset(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))


#: Depth of the sections that put outputs in place (:func:`_signals_held`), and what a
#: signal handler deferred to the end of the outermost one (:func:`defer_signal`).
_held_depth = 0
_deferred: list[Callable[[], None]] = []


def defer_signal(action: Callable[[], None]) -> bool:
    """For a signal handler (Python runs them in the main thread, between two bytecodes):
    while outputs are being put in place, keep ``action`` (raising the handler's
    exception) for the end of that section and return True; else return False."""
    if _held_depth == 0:
        return False
    _deferred.append(action)
    return True


@contextmanager
def _signals_held() -> Iterator[None]:
    """A section that makes or renames outputs and records them: SIGINT, SIGTERM and
    SIGHUP wait until it ends. Blocked at the OS level (main thread, POSIX), and, since a
    signal blocked there may reach another thread of the process (BLAS, Pinocchio) whose
    Python handler still runs in the main thread, a handler that uses
    :func:`defer_signal` (the CLI's) raises only when the outermost section ends."""
    global _held_depth
    block = hasattr(signal, "pthread_sigmask") and threading.current_thread() is threading.main_thread()
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, _HELD_SIGNALS) if block else None
    _held_depth += 1
    try:
        yield
    finally:
        _held_depth -= 1
        if previous is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, previous)
        if _held_depth == 0 and _deferred:
            action = _deferred[0]
            _deferred.clear()
            action()


class Staging:
    """The outputs of one command, made in temporaries and put in place together.

    :meth:`file` and :meth:`directory` hand out a temporary path for each target (in
    the closest existing ancestor of the target, so on the same file system, and with
    nothing created at the target yet; a directory is claimed, see the module's
    docstring); :meth:`commit` renames them all onto their targets, creating missing
    parent directories; :meth:`discard` removes them and releases the claims.
    Use it through :func:`staged_outputs`.
    """

    def __init__(self) -> None:
        self._files: list[tuple[Path, Path]] = []  # (temporary, target)
        self._dirs: list[tuple[Path, Path]] = []
        self._locks: list[Path] = []
        self._made: list[Path] = []  # directories made for a lock, released if still empty

    def file(self, target: str | os.PathLike[str]) -> Path:
        """A temporary path with ``target``'s suffix (writers choose the format by it)."""
        target = Path(target)
        where = nearest_existing(target.parent)
        with _signals_held():  # made and registered at once
            try:
                fd, name = tempfile.mkstemp(prefix=prefix(target.name), suffix=f".tmp{target.suffix}", dir=where)
            except OSError as exc:
                if is_write_failure(exc):
                    raise write_error(exc, f"'{target}'", target) from None
                raise InputError(f"cannot write '{target}' in '{where}': {exc.strerror}") from None
            os.close(fd)
            self._files.append((Path(name), target))
        return Path(name)

    def directory(self, target: str | os.PathLike[str], *, force: bool = False, what: str = "out") -> Path:
        """Claim the report directory ``target`` and return a temporary directory whose
        entries become ``target``'s (new, or existing: empty, or any with ``force``).

        Raises:
            InputError: ``target`` fails :func:`check_output_dir`, or another run claimed it.
        """
        shown = Path(target)
        check_output_dir(shown, force=force, what=what)
        real = Path(os.path.realpath(shown))
        with _signals_held():  # made and registered at once: a signal between would leak them
            self._claim(real, shown, what)
            if real.is_dir() and any(real.iterdir()) and not force:
                # a run that finished between the check and the claim: its report stays
                raise _not_empty(shown, what)
            try:
                name = tempfile.mkdtemp(prefix=prefix(real.name), suffix=".tmp", dir=real.parent)
            except OSError as exc:
                if is_write_failure(exc):
                    raise write_error(exc, f"the report in '{shown}'") from None
                raise InputError(f"cannot write in '{real.parent}': {exc.strerror}") from None
            self._dirs.append((Path(name), real))
        return Path(name)

    def _claim(self, real: Path, shown: Path, what: str) -> None:
        """Make the lock beside ``real`` exclusively (its parents first), or refuse."""
        missing = []
        parent = real.parent
        while not os.path.lexists(parent) and parent != parent.parent:
            missing.append(parent)
            parent = parent.parent
        for directory in reversed(missing):
            try:
                directory.mkdir()
            except FileExistsError:
                continue
            except OSError as exc:
                raise InputError(f"cannot create directory '{directory}': {exc.strerror}") from None
            self._made.append(directory)
        lock = lock_path(real)
        for _ in range(2):  # a second try after removing a dead run's lock
            try:
                fd = os.open(lock, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                if stale_lock(lock):
                    lock.unlink(missing_ok=True)
                    continue
                _refuse_locked(real, shown, what)
                continue  # released meanwhile: try again
            except OSError as exc:
                if is_write_failure(exc):
                    raise write_error(exc, f"the report in '{shown}'") from None
                raise InputError(f"cannot write in '{real.parent}': {exc.strerror}") from None
            self._locks.append(lock)
            try:
                with os.fdopen(fd, "w", encoding="ascii") as handle:
                    handle.write(f"{HOST} {os.getpid()}\n")
            except OSError as exc:
                if is_write_failure(exc):
                    raise write_error(exc, f"the report in '{shown}'") from None
                raise
            return
        _refuse_locked(real, shown, what)
        raise InputError(
            f"cannot claim '{shown}': another run keeps taking it; choose another {{parameter}}", parameter=what
        )

    def target_of(self, path: str | os.PathLike[str] | None) -> str:
        """How messages name the output a temporary ``path`` stands for (all of them
        when ``path`` is None or not one of this staging's)."""
        found = self._output_of(path)
        if found is not None:
            return f"'{found}'"
        named = [f"'{target}'" for _, target in self._files + self._dirs]
        return ", ".join(named) if named else "the outputs"

    def _output_of(self, path: str | os.PathLike[str] | None) -> Path | None:
        if path is None:
            return None
        path = Path(os.fspath(path))
        for tmp, target in self._files:
            if path == tmp:
                return target
        for tmp, target in self._dirs:
            if path == tmp or tmp in path.parents:
                return target / path.relative_to(tmp)
        return None

    def commit(self) -> None:
        """Rename every temporary onto its target (targets replaced, parents created),
        with SIGINT, SIGTERM and SIGHUP held back until it is done; release the claims.

        Raises:
            InputError: a target that cannot be replaced (checked for all of them before
                anything is renamed: a directory where a file goes, or the reverse), or a
                rename the system refuses.
            OutputError: the device is full (or another write failure of the system).
        """
        self._check_targets()
        with _signals_held():
            try:
                self._rename_all()
            except OSError as exc:
                if is_write_failure(exc):
                    raise write_error(exc, self.target_of(exc.filename)) from None
                raise InputError(f"cannot put the output in place: {exc.strerror} ({exc.filename})") from None
            self._files.clear()
            self._dirs.clear()
            self._made.clear()  # they hold the outputs now
            self._release()

    def _check_targets(self) -> None:
        pairs = [(tmp, target) for tmp, target in self._files]
        for tmp, target in self._dirs:
            if target.exists() and not target.is_dir():
                raise InputError(f"output directory '{target}' is a file; choose another place for it")
            if target.is_dir():
                pairs += [(entry, target / entry.name) for entry in tmp.iterdir()]
        for source, destination in pairs:
            if destination.is_dir() != source.is_dir() and destination.exists():
                kind = "a directory" if destination.is_dir() else "a file"
                raise InputError(f"cannot write '{destination}': {kind} of that name is in the way; move it")

    def _rename_all(self) -> None:
        for tmp, target in self._dirs:
            if target.is_dir():
                for entry in sorted(tmp.iterdir()):
                    os.replace(entry, target / entry.name)
                tmp.rmdir()
            else:
                _make_parent(target)
                os.chmod(tmp, _DEFAULT_DIR_MODE & ~_umask())  # mkdtemp's is private (0700)
                os.replace(tmp, target)
        for tmp, target in self._files:
            _make_parent(target)
            os.chmod(tmp, _DEFAULT_FILE_MODE & ~_umask())
            os.replace(tmp, target)

    def _release(self) -> None:
        for lock in self._locks:
            lock.unlink(missing_ok=True)
        self._locks.clear()
        for directory in reversed(self._made):
            try:
                directory.rmdir()  # only if still empty
            except OSError:
                pass
        self._made.clear()

    def discard(self) -> None:
        """Remove every temporary and release the claims; the targets stay as they were."""
        for tmp, _ in self._files:
            tmp.unlink(missing_ok=True)
        for tmp, _ in self._dirs:
            shutil.rmtree(tmp, ignore_errors=True)
        self._files.clear()
        self._dirs.clear()
        self._release()


def _make_parent(target: Path) -> None:
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        if is_write_failure(exc):
            raise
        raise InputError(f"cannot create directory '{target.parent}': {exc.strerror}") from None


@contextmanager
def staged_outputs() -> Iterator[Staging]:
    """A :class:`Staging` committed when the block ends normally, discarded on any
    exception (also KeyboardInterrupt and the CLI's termination signals).

    A write failure of the system in the block (:class:`OSError` with ENOSPC, EDQUOT,
    EIO, ...) becomes an :class:`OutputError` naming the output it was for.

    Example::

        check_output_file(plot, what="plot")            # before the computation
        with staged_outputs() as stage:
            traj = simulate(...)
            save_figure(run_figure(traj, title="run"), stage.file(plot))
            export_html(robot, traj.t, traj.q, stage.file(html))
        # both files are in place, or neither
    """
    stage = Staging()
    try:
        yield stage
    except OutputError as exc:  # from a writer inside the block: name the output, not its temporary
        output = stage._output_of(exc.path)
        stage.discard()
        if output is None:
            raise
        raise OutputError(
            f"{exc.reason} writing '{output}'; nothing was written", path=os.fspath(output), reason=exc.reason
        ) from None
    except OSError as exc:
        stage.discard()
        if is_write_failure(exc):
            raise write_error(exc, stage.target_of(exc.filename)) from None
        raise
    except BaseException:
        stage.discard()
        raise
    try:
        stage.commit()
    finally:
        stage.discard()
