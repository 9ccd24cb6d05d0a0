"""The ``pdg`` command: one thin adapter per command over the Python API.

Every command accepts ``--json`` (one JSON object on stdout, nothing else) and
``--quiet`` (no progress bar). Errors are one line on stderr, ``pdg: error: ...``, with
exit code 2 for bad input and 1 for run-time failures; ``--debug`` shows the traceback.
The library's errors name parameters (``kp``); here they name the flags (``--kp``).
"""

from ._main import PROG, build_parser, main

__all__ = ["PROG", "build_parser", "main"]
