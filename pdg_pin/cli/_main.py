"""``pdg``'s parser, its error and warning rendering, and its exit codes."""

from __future__ import annotations

import argparse
import json
import os
import sys
import warnings
from collections.abc import Sequence
from types import ModuleType

from ..exceptions import PdgError, PdgWarning, SimulationDiverged
from ..outputs import jsonable
from ..validation import shown
from . import bounds, check, compare, crosscheck, export, reproduce, robots, simulate, sweep, tune
from ._options import Outcome, UsageError

PROG = "pdg"
#: The commands, in the order ``pdg --help`` lists them.
COMMANDS: tuple[ModuleType, ...] = (robots, bounds, tune, simulate, check, compare, sweep, export, crosscheck,
                                    reproduce)


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as one line and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(f"{shown(message)} (see '{self.prog} --help')")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog=PROG, description="Tune PD + gravity compensation controllers from URDF.")
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for command in COMMANDS:
        p = sub.add_parser(command.NAME, help=command.HELP)
        command.add_arguments(p)
        p.set_defaults(_command=command, _parser=p)
    return parser


def _exit_code(error: BaseException) -> int:
    """1 for a run-time failure (a diverged simulation), 2 for bad input or usage."""
    return 1 if isinstance(error, SimulationDiverged) else 2


def _flags(parser: argparse.ArgumentParser | None):
    """The function naming a library parameter as this command's flag (``kp`` -> ``--kp``)."""
    options = set(parser._option_string_actions) if parser is not None else set()

    def name(parameter: str) -> str:
        flag = "--" + parameter.replace("_", "-")
        return flag if flag in options else parameter

    return name


def _message(error: BaseException, parser: argparse.ArgumentParser | None) -> str:
    text = error.render(_flags(parser)) if isinstance(error, PdgError) else str(error)
    return " ".join(text.splitlines())  # one line, whatever names from a URDF it quotes


def _print_warnings(caught: list[warnings.WarningMessage]) -> None:
    """Each PdgWarning once, one line each (compare runs four simulations of one task)."""
    shown = dict.fromkeys(" ".join(str(w.message).splitlines()) for w in caught if issubclass(w.category, PdgWarning))
    for message in shown:
        print(f"{PROG}: warning: {message}", file=sys.stderr)


def _silence_stdout() -> None:
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # no real file descriptor (in-process capture)
        pass


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``pdg`` with ``argv`` (default: sys.argv[1:]); return the exit code.

    Warnings go to stderr before the result. When a command fails at run time (exit 1,
    e.g. a diverged simulation) its warnings are printed before the error line, since
    they often explain it (the pre-run stability warning), in every mode (also when
    --json still prints the failed run's JSON object); a bad-input error (exit 2) stays
    a single line. A closed stdout (``pdg ... --json | head -c 100``) ends the command
    quietly with exit code 1.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    parser = build_parser()
    caught: list[warnings.WarningMessage] = []
    command_parser: argparse.ArgumentParser | None = None
    try:
        args = parser.parse_args(argv)
        if args.version:
            from importlib.metadata import version

            print(version("pdg_pin"))
            return 0
        if args.command is None:
            parser.print_help()
            return 2
        command_parser = args._parser
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", PdgWarning)
            outcome: Outcome = args._command.run(args)
        _print_warnings(caught)
        if outcome.failure is not None:
            print(f"{PROG}: error: {_message(outcome.failure, command_parser)}", file=sys.stderr)
        if args.json:
            print(json.dumps(jsonable(outcome.data), allow_nan=False))
        sys.stdout.flush()  # a closed pipe shows here, not at the interpreter's exit
        return outcome.exit_code if outcome.failure is None else _exit_code(outcome.failure)
    except BrokenPipeError:
        # The reader went away (``| head``): nothing more to say to it. Python's recipe:
        # point stdout at devnull so the interpreter's final flush does not fail again.
        _silence_stdout()
        return 1
    except (PdgError, UsageError) as exc:
        if debug:
            raise
        if _exit_code(exc) != 2:
            _print_warnings(caught)
        print(f"{PROG}: error: {_message(exc, command_parser)}", file=sys.stderr)
        return _exit_code(exc)
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug of pdg_pin: still one line, unless --debug
        if debug:
            raise
        print(
            f"{PROG}: internal error: {type(exc).__name__}: {exc} "
            "(run again with --debug for the traceback and report it)",
            file=sys.stderr,
        )
        return 1
