"""``pdg bounds``: the paper's dynamics bounds of a robot."""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from ..model.robot import Robot
from ._options import Outcome, add_bounds, add_common, add_robot, bounds_of, check_gravity, load
from ._render import print_bounds


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_robot(p)
    add_bounds(p)
    add_common(p)


def run(args: argparse.Namespace) -> Outcome:
    robot = load(args)
    check_gravity(args, robot)
    bounds = bounds_of(args, robot)
    result = bounds.to_dict()
    if robot.is_closed_chain:
        result["closed_chain"] = closed_chain_info(robot, args.gravity)
    if not args.json:
        print_bounds(bounds)
        if robot.is_closed_chain:
            print(f"  closed chain: {result['closed_chain']['note']}")
    return Outcome(result)


def closed_chain_info(robot: Robot, gravity: str) -> dict[str, Any]:
    """What the bounds of a closed chain are taken over."""
    lower, upper = robot.sample_lower, robot.sample_upper
    box = ", ".join(f"{n} in [{lo:.4g}, {hi:.4g}]" for n, lo, hi in zip(robot.joint_names, lower, upper))
    source = "finite differences of the paper's printed G(q)" if gravity == "paper" else "dG_a/dq_a, G_a = S^T G"
    return {
        "actuated": list(robot.joint_names),
        "passive": list(robot.passive_joints),
        "closures": [c.name for c in robot.closures],
        "box_lower": np.asarray(lower).tolist(),
        "box_upper": np.asarray(upper).tolist(),
        "gravity": gravity,
        "note": (
            f"reduced dynamics on the actuated joints (M_a = S^T M S; k_c from the derivatives of "
            f"M_a along the closure; k_g from {source}) over the declared working range "
            f"{box}, where the mechanism assembles"
        ),
    }
