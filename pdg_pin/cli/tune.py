"""``pdg tune``: PD gains by one of the paper's rules, and what they ask of the drives."""

from __future__ import annotations

import argparse
import math

from ..drives.actuators import DriveLimits, drive_limits, effort_limits
from ..model.robot import Robot
from ..tuning.gains import tune
from ._options import (
    Outcome,
    add_bounds,
    add_common,
    add_effort_limit,
    add_robot,
    add_tuning,
    bounds_of,
    check_gravity,
    load,
    rule_of,
    warn_ignored_options,
)
from ._render import print_bounds, print_gains


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_robot(p)
    add_tuning(p)
    add_effort_limit(p, "for max_step")
    add_bounds(p)
    add_common(p)


def run(args: argparse.Namespace) -> Outcome:
    warn_ignored_options(args)
    robot = load(args)
    check_gravity(args, robot)
    effort_limits(robot, args.effort_limit)  # checked before the bounds
    rule = rule_of(args, robot, args.method)  # the whole request checked before the bounds
    bounds = bounds_of(args, robot)
    gains = tune(robot, rule, bounds=bounds)
    drives = drive_limits(robot, gains, effort_limit=args.effort_limit, seed=args.seed)
    if not args.json:
        print_bounds(bounds)
        print_gains(gains)
        print_drive_limits(robot, drives)
    return Outcome({"robot": robot.name, **gains.to_dict(), **drives.to_dict(), "bounds": bounds.to_dict()})


def print_drive_limits(robot: Robot, drives: DriveLimits) -> None:
    print("Drives (max_step: the largest step from rest within the effort limit, kp_i |step| + max |G_i| <= limit):")
    width = max(len(name) for name in robot.joint_names)
    print(f"  {'joint':{width}s}  {'limit':>10s}  {'max |G_i|':>10s}  {'max_step':>10s}")
    for name, kind, limit, g, step in zip(
        drives.joint_names, robot.joint_types, drives.effort_limit, drives.gravity_load.load, drives.max_step
    ):
        unit = "m" if kind == "prismatic" else "rad"
        shown_limit = "none" if limit == math.inf else f"{limit:.4g}"
        shown_step = "unlimited" if step == math.inf else f"{step:.4g} {unit}"
        print(f"  {name:{width}s}  {shown_limit:>10s}  {g:10.4g}  {shown_step:>10s}")
    print(f"  max_control_period = {drives.max_control_period:.4g} s (sampled loop at the worst-case inertia)")
