"""``pdg tune``: PD gains by one of the paper's rules."""

from __future__ import annotations

import argparse

from ..tuning import tune
from ._options import (
    Outcome,
    add_bounds,
    add_common,
    add_robot,
    add_tuning,
    bounds_of,
    check_gravity,
    load,
    rule_of,
    warn_ignored_options,
)
from ._render import print_bounds, print_gains

NAME = "tune"
HELP = "PD gains by one of the paper's rules"


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_robot(p)
    add_tuning(p)
    add_bounds(p)
    add_common(p)


def run(args: argparse.Namespace) -> Outcome:
    warn_ignored_options(args)
    robot = load(args)
    check_gravity(args, robot)
    rule = rule_of(args, robot, args.method)  # the whole request checked before the bounds
    bounds = bounds_of(args, robot)
    gains = tune(robot, rule, bounds=bounds)
    if not args.json:
        print_bounds(bounds)
        print_gains(gains)
    return Outcome({"robot": robot.name, **gains.to_dict(), "bounds": bounds.to_dict()})
