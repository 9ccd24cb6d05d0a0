"""The ``pdg`` command: one thin adapter per command over the Python API.

Every command accepts ``--json`` (one JSON object on stdout, nothing else) and
``--quiet`` (no progress bar). Errors are one line on stderr, ``pdg: error: ...``, with
exit code 2 for bad input and 1 for run-time failures; ``--debug`` shows the traceback.
The library's errors name parameters (``kp``); here they name the flags (``--kp``).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

from .._version import __version__
from ._commands import PROG, top_parser

__all__ = ["PROG", "build_parser", "main"]


def __getattr__(name: str) -> Any:
    if name == "build_parser":  # the full parser loads every command (and Pinocchio): only when asked
        from ._main import build_parser

        return build_parser
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


#: The command lines answered without loading any command.
_LIGHT: tuple[list[str], ...] = (["--version"], ["--help"], ["-h"], [])


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``pdg`` with ``argv`` (default: sys.argv[1:]); return the exit code
    (``--help`` exits through SystemExit(0), as argparse does)."""
    arguments = list(sys.argv[1:] if argv is None else argv)
    if arguments not in _LIGHT:
        from ._main import main as run_command

        return run_command(argv)
    try:
        if arguments == ["--version"]:
            print(__version__)
            return 0
        parser = top_parser()
        if arguments:
            parser.parse_args(arguments)  # --help: prints the help, exits 0
        parser.print_help()
        sys.stdout.flush()
    except (OSError, ValueError):  # a closed or full stdout: nobody to tell
        return 1
    return 2  # a bare ``pdg``: no command given
