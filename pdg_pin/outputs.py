"""Writing output files safely: atomically, never half-written, never silently over.

Every file pdg_pin writes (``--plot``, ``--html``, ``--out`` reports, exported gains)
goes through :func:`atomic_write` or :func:`output_dir`: the content is written to a
temporary file in the target's directory and renamed over the target only when
complete, so a failed or interrupted run leaves no partial file behind.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Callable, Iterator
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
