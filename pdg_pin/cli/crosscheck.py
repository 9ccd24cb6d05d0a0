"""``pdg crosscheck``: G(q) and M(q) of Pinocchio against MuJoCo on the same URDF."""

from __future__ import annotations

import argparse

import pinocchio as pin

from ..analysis.crosscheck import DEFAULT_SAMPLES, DEFAULT_SEED, DEFAULT_TOLERANCE, crosscheck
from ._options import Outcome, add_common, add_robot, integer, load, positive


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_robot(p)
    p.add_argument(
        "--samples", type=integer, default=DEFAULT_SAMPLES, help="random configurations (default %(default)s)"
    )
    p.add_argument("--seed", type=integer, default=DEFAULT_SEED, help="random seed (default %(default)s)")
    p.add_argument(
        "--tolerance",
        type=positive,
        default=DEFAULT_TOLERANCE,
        help="largest relative difference accepted (default %(default)g)",
    )
    add_common(p)


def run(args: argparse.Namespace) -> Outcome:
    robot = load(args)
    result = crosscheck(robot, samples=args.samples, seed=args.seed, tolerance=args.tolerance)
    if not args.json:
        print(
            f"{robot.name}: Pinocchio {pin.__version__} against {result.engine}, "
            f"{result.samples} random configurations (seed {result.seed})"
        )
        width = max(len(name) for name in result.joint_names)
        print(f"  {'joint':{width}s}  {'G rel. diff':>12s}  {'M rel. diff':>12s}")
        for name, g, m in zip(result.joint_names, result.gravity_error, result.inertia_error):
            mark = "  (above the tolerance)" if name in result.failing else ""
            print(f"  {name:{width}s}  {g:12.3g}  {m:12.3g}{mark}")
        verdict = "agree" if result.passed else "DISAGREE"
        print(f"largest {result.largest:.3g}, tolerance {result.tolerance:g}: the engines {verdict}")
    return Outcome(result.to_dict(), exit_code=0 if result.passed else 1)
