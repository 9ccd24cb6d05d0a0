"""``pdg reproduce``: the paper's simulation studies (Sections IV and V), claims checked."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..model.robot import load_robot
from ..outputs.writing import check_output_dir, staged_outputs
from ..paper import EXPERIMENTS, reproduce, study_bounds, write_reproduction
from ..validation import time_grid
from . import _checks
from ._options import (
    Outcome,
    add_bounds,
    add_common,
    add_numerics,
    add_out,
    add_view,
    check_gravity,
    phase_bars,
    steps_bar,
)
from ._reports import run_failures, write_run_animations


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("experiment", choices=sorted(EXPERIMENTS), help="which study")
    add_numerics(p)
    add_out(p)
    add_view(p, per_method=True)
    add_bounds(p)
    add_common(p)


def run(args: argparse.Namespace) -> Outcome:
    exp = EXPERIMENTS[args.experiment]
    steps = time_grid(args.dt, exp.duration)
    check_output_dir(args.out, force=args.force)
    robot = load_robot(exp.robot)
    check_gravity(args, robot)
    _checks.animation(args, robot, exp.duration)
    out = Path(args.out)
    with staged_outputs() as stage:  # the report appears whole, or not at all
        staging = stage.directory(out, force=args.force)  # claimed before computing: one run per --out
        with phase_bars(args, robot.name) as update:
            bounds = study_bounds(
                robot,
                gravity=args.gravity,
                samples=args.samples,
                seed=args.seed,
                refine=not args.no_refine,
                progress=update,
            )
        with steps_bar(args, steps, len(exp.methods), f"reproducing {exp.name}") as update:
            result = reproduce(
                exp.name,
                dt=args.dt,
                scheme=args.scheme,
                gravity=args.gravity,
                samples=args.samples,
                seed=args.seed,
                refine=not args.no_refine,
                bounds=bounds,
                progress=update,
            )
        report = write_reproduction(staging, result)
        html = write_run_animations(args, result.robot, result.comparison, staging, exp.qd) if args.html else []
    if not args.json:
        print(f"wrote {', '.join(report['files'] + html)} to {out}")
        for c in result.claims:
            print(f"  [{'holds' if c.holds else 'FAILS'}] {c.claim.says}: {c.measured}")
    failure = run_failures(result.comparison, result.robot, out)
    return Outcome(
        {"experiment": exp.name, "robot": result.robot.name, "out": str(out), **report, "html": html}, failure=failure
    )
