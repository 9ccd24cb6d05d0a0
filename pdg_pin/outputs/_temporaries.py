"""The temporaries pdg_pin makes beside its outputs: their names, the locks that claim a
report directory, and the sweep of those a dead run left behind.

Every temporary path is named ``.<target>.pdg-<host>-<pid>.<random>.tmp[<suffix>]`` and
a lock ``.<target>.pdg-lock`` holds ``<host> <pid>``: a run killed before it could clean
up (SIGKILL, a power cut) leaves something the next run into the same place recognises as
a dead process's and removes (:func:`sweep_leftovers`). Used by :mod:`pdg_pin.outputs.writing`.
"""

from __future__ import annotations

import os
import re
import shutil
import socket
import time
import zlib
from pathlib import Path

#: This machine, as 8 hex digits in temporary names (a process id means something only
#: on the host that made it: a shared file system may hold several hosts' temporaries).
HOST = f"{zlib.crc32(socket.gethostname().encode('utf-8', 'surrogateescape')):08x}"
#: Longest part of a target's name repeated in its temporaries' names: with the rest
#: of the name they stay below the usual 255-byte limit of a file name.
_NAME_PART = 120
#: A temporary of pdg_pin: ``.<name>.pdg-<host>-<pid>.<random>.tmp[<suffix>]``.
_TEMPORARY = re.compile(r"^\.(?P<name>.+)\.pdg-(?P<host>[0-9a-f]{8})-(?P<pid>\d+)\.[A-Za-z0-9_]+\.tmp(\..*)?$")
#: An empty lock file is being written by its owner; one older than this [s] is a
#: leftover of a run killed between creating and writing it.
_EMPTY_LOCK_AGE = 60.0


def part(name: str) -> str:
    """The part of a target's name its temporaries repeat."""
    return name[:_NAME_PART]


def prefix(name: str) -> str:
    """The start of the name of this process's temporaries for the target ``name``."""
    return f".{part(name)}.pdg-{HOST}-{os.getpid()}."


def lock_path(target: Path) -> Path:
    """The lock that claims the report directory ``target``: beside it, hidden."""
    return target.parent / f".{part(target.name)}.pdg-lock"


def _alive(pid: int) -> bool:
    """Whether process ``pid`` exists on this host (another user's counts)."""
    if pid <= 0:
        return True  # never signal a process group; not a name pdg_pin makes
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # EPERM: it exists, and is not ours
        return True
    return True


def sweep_leftovers(target: str | os.PathLike[str]) -> list[Path]:
    """Remove the temporaries and lock of dead pdg_pin runs into ``target``.

    Only paths named as this module names them, made on this host by a process that no
    longer exists, are removed. Returns the removed paths.
    """
    target = Path(os.path.abspath(target))
    where = nearest_existing(target.parent)
    removed = []
    try:
        entries = list(os.scandir(where))
    except OSError:
        return []
    for entry in entries:
        found = _TEMPORARY.match(entry.name)
        if found is None or found["name"] != part(target.name) or found["host"] != HOST:
            continue
        if _alive(int(found["pid"])):
            continue
        try:
            if entry.is_dir(follow_symlinks=False):
                shutil.rmtree(entry.path)
            else:
                os.unlink(entry.path)
        except OSError:
            continue
        removed.append(Path(entry.path))
    lock = where / lock_path(target).name
    if where == target.parent and stale_lock(lock):
        try:
            lock.unlink()
            removed.append(lock)
        except OSError:
            pass
    return removed


def lock_owner(lock: Path) -> tuple[str, int] | None:
    """(host, pid) written in a lock file, or None when it cannot be read."""
    try:
        host, pid = lock.read_text(encoding="ascii").split()
        return host, int(pid)
    except (OSError, ValueError, UnicodeDecodeError):
        return None


def stale_lock(lock: Path) -> bool:
    """A lock left by a dead process of this host (or empty for :data:`_EMPTY_LOCK_AGE`)."""
    if not lock.is_file():
        return False
    owner = lock_owner(lock)
    if owner is None:
        try:
            return time.time() - lock.stat().st_mtime > _EMPTY_LOCK_AGE
        except OSError:
            return False
    host, pid = owner
    return host == HOST and not _alive(pid)


def nearest_existing(path: Path) -> Path:
    """``path`` or its closest ancestor that exists (the directory a new ``path`` is made
    in); a symbolic link to nothing counts as existing (and is then refused as no directory)."""
    path = Path(os.path.abspath(path))
    while not os.path.lexists(path) and path != path.parent:
        path = path.parent
    return path
