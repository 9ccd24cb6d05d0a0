"""``pdg export``: tune, then write the gains for another engine or stack."""

from __future__ import annotations

import argparse
import warnings

from ..drives.actuators import effort_limits
from ..exceptions import PdgWarning
from ..exporters import FORMATS, export
from ..exporters.ros2_control import CONTROLLERS, DEFAULT_CONTROLLER
from ..outputs.writing import check_output_file
from ..tuning.gains import tune
from ..validation import joint_target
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
    number,
    positive,
    rule_of,
    warn_ignored_options,
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_robot(p)
    p.add_argument(
        "--format",
        required=True,
        choices=tuple(FORMATS),
        dest="format",
        help="mjcf (.xml), ros2_control (.yaml), drake (.py), isaaclab (.py) or json (.json)",
    )
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="the file to write (replaced atomically)")
    add_tuning(p)
    p.add_argument(
        "--qd",
        type=number,
        nargs="+",
        metavar="V",
        help="target, one value per joint [rad or m] (default zeros): MJCF keyframes, Drake, Isaac Lab, "
        "G(q_d) in the ros2_control comment",
    )
    p.add_argument(
        "--q0",
        type=number,
        nargs="+",
        metavar="V",
        help="start, one value per joint (MJCF keyframe 'start', Drake's initial state)",
    )
    p.add_argument(
        "--control-period",
        type=positive,
        metavar="S",
        help="controller period [s]: MJCF time step, ros2_control update_rate, Drake step (default 0.001)",
    )
    add_effort_limit(p, "MJCF actuatorfrcrange, Drake's actuators, Isaac Lab's effort_limit, json's effort_limit")
    p.add_argument(
        "--ros2-controller",
        choices=CONTROLLERS,
        default=None,
        help=f"ros2_control: the controller to configure (default {DEFAULT_CONTROLLER}; "
        "gravity_compensation_pd_controller is a proposed PD+G controller)",
    )
    add_bounds(p)
    add_common(p)


def run(args: argparse.Namespace) -> Outcome:
    warn_ignored_options(args)
    check_output_file(args.output, what="output", suffixes=FORMATS[args.format][1])
    if args.ros2_controller is not None and args.format != "ros2_control":
        warnings.warn(
            PdgWarning(f"--ros2-controller applies to --format ros2_control only; ignored for {args.format}"),
            stacklevel=2,
        )
    robot = load(args)
    check_gravity(args, robot)
    effort_limits(robot, args.effort_limit)  # checked before the bounds
    rule = rule_of(args, robot, args.method)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)  # export checks them again, and warns once
        qd = None if args.qd is None else joint_target(robot, args.qd, "qd")
        q0 = None if args.q0 is None else joint_target(robot, args.q0, "q0")
    bounds = bounds_of(args, robot)
    gains = tune(robot, rule, bounds=bounds)
    provenance = {
        "method": args.method,
        **rule.options(),
        "samples": args.samples,
        "seed": args.seed,
        "refine": not args.no_refine,
        "gravity": args.gravity,
        "effort_limit": args.effort_limit,
    }
    path = export(
        robot,
        gains,
        args.format,
        args.output,
        qd=qd,
        q0=q0,
        control_period=args.control_period,
        ros2_controller=args.ros2_controller or DEFAULT_CONTROLLER,
        effort_limit=args.effort_limit,
        bounds=bounds,
        options=provenance,
    )
    if not args.json:
        print(f"wrote {path} ({args.format}: {robot.name}, Method {gains.method}, {len(gains.kp)} joints)")
    return Outcome(
        {
            "robot": robot.name,
            "format": args.format,
            "file": str(path),
            "method": gains.method,
            "joint_names": list(gains.joint_names),
            "kp": gains.kp.tolist(),
            "kd": gains.kd.tolist(),
        }
    )
