"""``pdg compare``: the four rules on one task, with a report."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..analysis.comparison import compare
from ..analysis.report import write_report
from ..outputs.writing import check_output_dir, staged_outputs
from ..validation import time_grid
from . import _checks
from ._options import (
    Outcome,
    add_bounds,
    add_common,
    add_out,
    add_robot,
    add_task,
    add_tuning,
    add_view,
    bounds_of,
    check_gravity,
    load,
    rule_of,
    steps_bar,
)
from ._reports import run_failures, write_run_animations


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_robot(p)
    add_tuning(p, all_methods=True)
    add_task(p)
    add_out(p)
    add_view(p, per_method=True)
    add_bounds(p)
    add_common(p)


def run(args: argparse.Namespace) -> Outcome:
    # every input and the output directory checked before anything is computed or created
    steps = time_grid(args.dt, args.duration)
    check_output_dir(args.out, force=args.force)
    robot = load(args)
    check_gravity(args, robot)
    qd, q0 = _checks.targets(args, robot)
    rules = [rule_of(args, robot, method) for method in (1, 2, 3, 4)]
    _checks.animation(args, robot, steps * args.dt)
    out = Path(args.out)
    with staged_outputs() as stage:  # the report appears whole, or not at all
        staging = stage.directory(out, force=args.force)  # claimed before computing: one run per --out
        bounds = bounds_of(args, robot)
        with steps_bar(args, steps, len(rules), f"simulating {robot.name}") as update:
            comparison = compare(
                robot,
                rules,
                bounds=bounds,
                qd=qd,
                q0=q0,
                duration=args.duration,
                dt=args.dt,
                scheme=args.scheme,
                progress=update,
            )
        report = write_report(staging, comparison, title=f"{robot.name}: the four tuning rules")
        html = write_run_animations(args, robot, comparison, staging, qd) if args.html else []
    if not args.json:
        print(f"wrote {', '.join(report['files'] + html)} to {out}")
    failure = run_failures(comparison, robot, out)
    return Outcome({"robot": robot.name, "out": str(out), **report, "html": html}, failure=failure)
