"""Writing output files safely: atomically, never half-written, never silently over.

Every file pdg_pin writes (``--plot``, ``--html``, ``--out`` reports, exported gains)
goes through :func:`atomic_write` or :func:`output_dir`: the content is written to a
temporary file in the target's directory and renamed over the target only when
complete, so a failed or interrupted run leaves no partial file behind.

A command with several outputs checks every one of them first
(:func:`check_output_file`, :func:`check_output_dir`: nothing is created) and then
writes them through one :class:`Staging` (:func:`staged_outputs`): into temporaries,
renamed onto their targets only when the whole command succeeded, so that it writes
all its outputs or none (no figure left behind by a failed animation, no empty
report directory left by a bad input).
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from .exceptions import InputError


def jsonable(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None: standard JSON (no NaN)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    return value


@contextmanager
def atomic_path(target: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``target``; rename it onto ``target`` on success.

    The parent directories are created. On any exception the temporary file is removed
    and ``target`` is left as it was.

    Example::

        with atomic_path("fig.png") as tmp:
            figure.savefig(tmp, format="png")
    """
    target = Path(target)
    if target.is_dir():
        raise InputError(f"output '{target}' is a directory; give a file name")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create directory '{target.parent}': {exc.strerror}") from None
    try:
        fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    except OSError as exc:
        raise InputError(f"cannot write in '{target.parent}': {exc.strerror}") from None
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        # mkstemp makes the file private (0600); the output gets the usual permissions.
        os.chmod(tmp, _DEFAULT_FILE_MODE & ~_umask())
        os.replace(tmp, target)
    finally:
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


def output_dir(path: str | os.PathLike[str], *, force: bool = False) -> Path:
    """Check (and create) an output directory for a report.

    Raises:
        InputError: ``path`` is a file, or a non-empty directory and ``force`` is False.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError(f"output directory '{path}' is a file; choose another --out")
    if path.is_dir() and any(path.iterdir()) and not force:
        raise InputError(f"output directory '{path}' is not empty; choose another --out or pass --force")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create output directory '{path}': {exc.strerror}") from None
    return path


def _nearest_existing(path: Path) -> Path:
    """``path`` or its closest ancestor that exists (the directory a new ``path`` is made in)."""
    path = Path(os.path.abspath(path))
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def _probe_writable(directory: Path, target: Path, what: str) -> None:
    """Refuse ``target`` if nothing can be created where it would be made: a real test
    (a temporary file made and removed), since ``os.access`` says yes to root even on /proc."""
    where = _nearest_existing(directory)
    if not where.is_dir():
        raise InputError(f"cannot create directory '{directory}' for {what} '{target}': '{where}' is a file")
    try:
        fd, name = tempfile.mkstemp(prefix=".pdg-probe.", dir=where)
    except OSError as exc:
        raise InputError(f"cannot write {what} '{target}' in '{where}': {exc.strerror}") from None
    os.close(fd)
    os.unlink(name)


def check_output_file(
    target: str | os.PathLike[str], *, what: str, suffixes: Sequence[str] | None = None
) -> Path:
    """Check, before any computation, that the file ``target`` can be written; create nothing.

    Args:
        what: how the output is called in messages (``"--plot"``).
        suffixes: the accepted file name endings (``(".html", ".htm")``), case-insensitive.

    Raises:
        InputError: a wrong suffix, a directory, or a place where no file can be made.
    """
    target = Path(target)
    if target.is_dir():
        raise InputError(f"{what} '{target}' is a directory; give a file name")
    if suffixes is not None and target.suffix.lower() not in suffixes:
        raise InputError(
            f"{what} '{target}' must end in {', '.join(suffixes)}, got "
            f"{target.suffix or 'no suffix'}; rename it"
        )
    _probe_writable(target.parent, target, what)
    return target


def check_output_dir(path: str | os.PathLike[str], *, force: bool = False, what: str = "--out") -> Path:
    """The checks of :func:`output_dir` without creating anything (run them before computing).

    Raises:
        InputError: ``path`` is a file, a non-empty directory without ``force``, or
            cannot be created / written.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError(f"output directory '{path}' is a file; choose another {what}")
    if path.is_dir() and any(path.iterdir()) and not force:
        raise InputError(f"output directory '{path}' is not empty; choose another {what} or pass --force")
    _probe_writable(path, path, what)
    return path


#: Mode of a new directory before the umask, as ``mkdir`` creates it.
_DEFAULT_DIR_MODE = 0o777


class Staging:
    """The outputs of one command, made in temporaries and put in place together.

    :meth:`file` and :meth:`directory` hand out a temporary path for each target (in
    the closest existing ancestor of the target, so on the same file system, and with
    nothing created at the target yet); :meth:`commit` renames them all onto their
    targets, creating missing parent directories; :meth:`discard` removes them.
    Use it through :func:`staged_outputs`.
    """

    def __init__(self) -> None:
        self._files: list[tuple[Path, Path]] = []  # (temporary, target)
        self._dirs: list[tuple[Path, Path]] = []

    def file(self, target: str | os.PathLike[str]) -> Path:
        """A temporary path with ``target``'s suffix (writers choose the format by it)."""
        target = Path(target)
        where = _nearest_existing(target.parent)
        try:
            fd, name = tempfile.mkstemp(prefix=f".{target.stem}.", suffix=f".tmp{target.suffix}", dir=where)
        except OSError as exc:
            raise InputError(f"cannot write '{target}' in '{where}': {exc.strerror}") from None
        os.close(fd)
        self._files.append((Path(name), target))
        return Path(name)

    def directory(self, target: str | os.PathLike[str]) -> Path:
        """A temporary directory whose entries become ``target``'s (new, or existing and
        checked by :func:`check_output_dir`)."""
        target = Path(target)
        where = _nearest_existing(target.parent)  # beside the target, never inside it
        try:
            name = tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=where)
        except OSError as exc:
            raise InputError(f"cannot write in '{where}': {exc.strerror}") from None
        self._dirs.append((Path(name), target))
        return Path(name)

    def commit(self) -> None:
        """Rename every temporary onto its target (targets replaced, parents created).

        Raises:
            InputError: a target that cannot be replaced (checked for all of them before
                anything is renamed: a directory where a file goes, or the reverse), or a
                rename the system refuses.
        """
        self._check_targets()
        try:
            self._rename_all()
        except OSError as exc:
            raise InputError(f"cannot put the output in place: {exc.strerror} ({exc.filename})") from None
        self._files.clear()
        self._dirs.clear()

    def _check_targets(self) -> None:
        pairs = [(tmp, target) for tmp, target in self._files]
        for tmp, target in self._dirs:
            if target.exists() and not target.is_dir():
                raise InputError(f"output directory '{target}' is a file; choose another --out")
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

    def discard(self) -> None:
        """Remove every temporary; the targets stay as they were."""
        for tmp, _ in self._files:
            tmp.unlink(missing_ok=True)
        for tmp, _ in self._dirs:
            shutil.rmtree(tmp, ignore_errors=True)
        self._files.clear()
        self._dirs.clear()


def _make_parent(target: Path) -> None:
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create directory '{target.parent}': {exc.strerror}") from None


@contextmanager
def staged_outputs() -> Iterator[Staging]:
    """A :class:`Staging` committed when the block ends normally, discarded on any exception.

    Example::

        check_output_file(plot, what="--plot")          # before the computation
        with staged_outputs() as stage:
            traj = simulate(...)
            save_figure(run_figure(traj, title="run"), stage.file(plot))
            export_html(stage.file(html), robot, traj.t, traj.q)
        # both files are in place, or neither
    """
    stage = Staging()
    try:
        yield stage
    except BaseException:
        stage.discard()
        raise
    try:
        stage.commit()
    finally:
        stage.discard()
