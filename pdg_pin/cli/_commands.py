"""The commands of ``pdg`` and the answers that need none of them.

Only the standard library: ``pdg --version``, ``pdg --help`` and a bare ``pdg`` are
answered from this table (:func:`pdg_pin.cli.main`) without NumPy or Pinocchio; every other
command line goes to :func:`pdg_pin.cli._main.main`, whose full parser is built on
:func:`top_parser`.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

PROG = "pdg"
DESCRIPTION = "Tune PD + gravity compensation controllers from URDF."
#: The commands, in the order ``pdg --help`` lists them, each with its one-line help; the
#: module ``pdg_pin.cli.<name>`` implements it.
COMMANDS: tuple[tuple[str, str], ...] = (
    ("robots", "list the shipped and example-robot-data arms"),
    ("bounds", "the paper's dynamics bounds of a robot"),
    ("tune", "PD gains by one of the paper's rules"),
    ("simulate", "simulate the PD+G closed loop under tuned gains"),
    ("check", "every stability and actuator check of a set of gains (exit 0: passed, 1: not)"),
    ("compare", "the four rules on one task: report.json, figures, report.md"),
    ("sweep", "many runs over a grid of model errors and gains: sweep.csv, sweep.json, sweep.png"),
    ("export", "tune, then write the gains for MuJoCo, ros2_control, Drake, Isaac Lab or JSON"),
    ("crosscheck", "G(q) and M(q) of Pinocchio against MuJoCo on the same URDF (exit 1 if they differ)"),
    ("reproduce", "the paper's simulation studies (Sections IV and V), with its claims checked"),
)


def top_parser(
    parser_class: type[argparse.ArgumentParser] = argparse.ArgumentParser,
    configure: Callable[[str, argparse.ArgumentParser], None] | None = None,
) -> argparse.ArgumentParser:
    """``pdg``'s parser: ``--version`` and one sub-parser per command, each given to
    ``configure(name, sub_parser)`` to add its arguments (none without ``configure``)."""
    parser = parser_class(prog=PROG, description=DESCRIPTION)
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=parser_class)
    for name, text in COMMANDS:
        command_parser = sub.add_parser(name, help=text)
        if configure is not None:
            configure(name, command_parser)
    return parser
