"""``pdg``'s parser, its error and warning rendering, and its exit codes."""

from __future__ import annotations

import argparse
import codecs
import errno
import importlib
import json
import os
import signal
import sys
import warnings
from collections.abc import Callable, Sequence
from types import ModuleType

from .._version import __version__
from ..exceptions import OutputError, PdgError, PdgWarning, SimulationDiverged, library_parameter
from ..outputs.writing import is_write_failure, jsonable, write_error
from ..validation import shown
from ._commands import PROG, top_parser
from ._options import Outcome, UsageError
from ._process import (
    StdoutFailed,
    Terminated,
    guarded_streams,
    received_signal,
    reserve_standard_descriptors,
    silence_stdout,
    stdout_closed,
    termination_signals,
)


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as one line and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(f"{shown(message)} (see '{self.prog} --help')")


def build_parser() -> argparse.ArgumentParser:
    """The full parser: every command's arguments (each command's module imported)."""

    def configure(name: str, parser: argparse.ArgumentParser) -> None:
        command: ModuleType = importlib.import_module(f".{name}", __package__)
        command.add_arguments(parser)
        parser.set_defaults(_command=command, _parser=parser)

    return top_parser(_Parser, configure)


def _exit_code(error: BaseException) -> int:
    """1 for a run-time failure (a diverged simulation, an output the system could not
    write), 2 for bad input or usage."""
    return 1 if isinstance(error, (SimulationDiverged, OutputError)) else 2


#: How the command words the :data:`pdg_pin.exceptions.LIBRARY_TERMS` of a message.
COMMAND_TERMS = {
    "robot_list": "'pdg robots'",
    "tune_record": "'pdg tune --json'",
    "json_export": "'pdg export --format json'",
}


def _flags(parser: argparse.ArgumentParser | None) -> Callable[[str], str]:
    """The function naming a library parameter as this command's flag (``kp`` -> ``--kp``)
    and a library term as the command's (:data:`COMMAND_TERMS`)."""
    options = set(parser._option_string_actions) if parser is not None else set()

    def name(parameter: str) -> str:
        if parameter in COMMAND_TERMS:
            return COMMAND_TERMS[parameter]
        flag = "--" + parameter.replace("_", "-").replace(".", "-")  # certify.tolerance -> --certify-tolerance
        return flag if flag in options else parameter

    return name


def _message(error: BaseException, parser: argparse.ArgumentParser | None) -> str:
    text = error.render(_flags(parser)) if isinstance(error, PdgError) else str(error)
    return " ".join(text.splitlines())  # one line, whatever names from a URDF it quotes


#: How a command words a parameter a warning names, where its flag alone would not say how
#: to use it.
WARNING_FLAGS = {"--ramp": "--ramp auto"}


def _warning_words(parser: argparse.ArgumentParser | None) -> Callable[[str], str]:
    """The function naming a parameter a warning names as this command's flag (with
    :data:`WARNING_FLAGS`), or in the library's words where the command has no such flag."""
    options = set(parser._option_string_actions) if parser is not None else set()

    def name(parameter: str) -> str:
        flag = "--" + parameter.replace("_", "-")
        return WARNING_FLAGS.get(flag, flag) if flag in options else library_parameter(parameter)

    return name


def _warning_text(warning: warnings.WarningMessage, parser: argparse.ArgumentParser | None) -> str:
    message = warning.message
    text = message.render(_warning_words(parser)) if isinstance(message, PdgWarning) else str(message)
    return " ".join(text.splitlines())


def _print_warnings(caught: list[warnings.WarningMessage], parser: argparse.ArgumentParser | None = None) -> None:
    """Each PdgWarning once, one line each (compare runs four simulations of one task), its
    parameters worded as the command's flags."""
    shown = dict.fromkeys(_warning_text(w, parser) for w in caught if issubclass(w.category, PdgWarning))
    for message in shown:
        _error(f"warning: {message}")


#: Longest line of an error or warning [characters]: each quotation of the input is at
#: most QUOTE_LIMIT (:func:`pdg_pin.validation.shown`), so only a message that quotes
#: something unshortened (another engine's message holding a huge name) gets here; its
#: middle is left out, keeping what it is about (the start) and the fix (the end).
LINE_LIMIT = 2000


def one_line(message: str, limit: int = LINE_LIMIT) -> str:
    """``message`` on one line of at most about ``limit`` characters."""
    text = " ".join(message.splitlines())
    if len(text) <= limit:
        return text
    half = limit // 2
    return f"{text[:half]} ... ({len(text) - 2 * half:,} characters left out) ... {text[-half:]}"


def _error(message: str) -> None:
    """One ``pdg: ...`` line on stderr (never on stdout, whatever stderr is)."""
    print(f"{PROG}: {one_line(message)}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``pdg`` with ``argv`` (default: sys.argv[1:]); return the exit code.

    Warnings go to stderr before the result. When a command fails at run time (exit 1,
    e.g. a diverged simulation) its warnings are printed before the error line, since
    they often explain it (the pre-run stability warning), in every mode (also when
    --json still prints the failed run's JSON object); a bad-input error (exit 2) stays
    a single line. A closed stdout (``pdg ... --json | head -c 100``, or ``>&-``) ends
    the command quietly with exit code 1; a stdout on a full disk with a one-line error
    and exit code 1. SIGINT, SIGTERM and SIGHUP end it with 128 + the signal, its
    outputs' temporaries removed (:mod:`pdg_pin.cli._process`).
    """
    if stdout_closed():
        return 1  # nobody to tell the result to: as a reader that went away
    reserve_standard_descriptors()
    with guarded_streams(), termination_signals():
        return _run(list(_utf8_arguments(sys.argv[1:]) if argv is None else argv))


def _utf8_arguments(argv: Sequence[str]) -> list[str]:
    """The command line as UTF-8 also where Python decoded it as ASCII (the C locale with
    the locale coercion off): a non-ASCII joint name typed there arrives as surrogate
    escapes of its UTF-8 bytes, which name no joint of a URDF read as UTF-8."""
    if codecs.lookup(sys.getfilesystemencoding()).name != "ascii":  # UTF-8, Latin-1, ...: decoded right
        return list(argv)
    return [os.fsencode(a).decode("utf-8", "surrogateescape") for a in argv]


def _run(argv: list[str]) -> int:
    debug = "--debug" in argv
    parser = build_parser()
    caught: list[warnings.WarningMessage] = []
    command_parser: argparse.ArgumentParser | None = None
    try:
        args = parser.parse_args(argv)
        if args.version:
            print(__version__)
            return 0
        if args.command is None:
            parser.print_help()
            return 2
        command_parser = args._parser
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", PdgWarning)
            outcome: Outcome = args._command.run(args)
        _print_warnings(caught, command_parser)
        if outcome.failure is not None:
            _error(f"error: {_message(outcome.failure, command_parser)}")
        if args.json:
            print(json.dumps(jsonable(outcome.data), allow_nan=False))
        sys.stdout.flush()  # a closed pipe or a full disk shows here, not at the interpreter's exit
        return outcome.exit_code if outcome.failure is None else _exit_code(outcome.failure)
    except BaseException as exc:
        return _failure(exc, debug=debug, caught=caught, parser=command_parser)


def _failure(
    exc: BaseException, *, debug: bool, caught: list[warnings.WarningMessage], parser: argparse.ArgumentParser | None
) -> int:
    """The exit code of a command that raised ``exc`` (after saying what happened)."""
    signum = received_signal()
    if signum is not None and not isinstance(exc, StdoutFailed):
        # ended by a signal, whatever the exception became on its way here
        _error("interrupted" if signum == signal.SIGINT else f"terminated ({signal.Signals(signum).name})")
        return 128 + signum
    if isinstance(exc, StdoutFailed):
        # The reader went away (``| head``): nothing more to say to it. A full disk: say so.
        if exc.error.errno != errno.EPIPE:
            _error(f"error: {write_error(exc.error, 'stdout').reason} writing stdout")
        silence_stdout()
        return 1
    if isinstance(exc, (KeyboardInterrupt, Terminated)):
        signum = exc.signum if isinstance(exc, Terminated) else signal.SIGINT
        _error("interrupted" if signum == signal.SIGINT else f"terminated ({signal.Signals(signum).name})")
        return 128 + signum
    if not isinstance(exc, Exception) or debug:  # SystemExit (--help), or a traceback asked for
        raise exc
    if isinstance(exc, (PdgError, UsageError)):
        if _exit_code(exc) != 2:
            _print_warnings(caught, parser)
        _error(f"error: {_message(exc, parser)}")
        return _exit_code(exc)
    if is_write_failure(exc):  # written outside the outputs' staging: still the system's failure
        assert isinstance(exc, OSError)
        _error(f"error: {_message(write_error(exc, repr(exc.filename) if exc.filename else 'an output'), None)}")
        return 1
    # a bug of pdg_pin: still one line, unless --debug
    _error(
        f"internal error: {type(exc).__name__}: {shown(str(exc))} "
        "(run again with --debug for the traceback and report it)"
    )
    return 1
