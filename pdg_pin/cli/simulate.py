"""``pdg simulate``: one closed-loop run under tuned gains."""

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np

from ..exceptions import SimulationDiverged
from ..metrics import effort_limit_exceeded, evaluate
from ..outputs import staged_outputs
from ..robot import Robot
from ..simulation import simulate
from ..trajectory import Trajectory
from ..tuning import tune
from ..validation import time_grid
from . import _checks
from ._options import (
    Outcome,
    add_bounds,
    add_common,
    add_robot,
    add_task,
    add_tuning,
    add_view,
    bounds_of,
    check_gravity,
    load,
    rule_of,
    steps_bar,
    warn_ignored_options,
)
from ._render import print_gains, print_metrics

NAME = "simulate"
HELP = "simulate the PD+G closed loop under tuned gains"


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_robot(p)
    add_tuning(p)
    add_task(p)
    p.add_argument("--plot", metavar="FILE.png",
                   help="write a figure of the run (positions and torques): .png, .pdf or .svg")
    add_view(p, per_method=False)
    add_bounds(p)
    add_common(p)


def run(args: argparse.Namespace) -> Outcome:
    # every input and output checked before the bounds are computed (seconds on big arms)
    steps = time_grid(args.dt, args.duration)
    warn_ignored_options(args)
    _checks.plot_and_html(args)
    robot = load(args)
    check_gravity(args, robot)
    qd, q0 = _checks.targets(args, robot)
    rule = rule_of(args, robot, args.method)
    _checks.animation(args, robot, steps * args.dt)
    bounds = bounds_of(args, robot)
    gains = tune(robot, rule, bounds=bounds)
    result: dict[str, Any] = {
        "robot": robot.name, "method": args.method, "kp": gains.kp.tolist(), "kd": gains.kd.tolist(),
        "qd": qd, "q0": [0.0] * len(qd) if q0 is None else q0,
        "duration": steps * args.dt,  # as simulated: a whole number of steps (the time reached, if diverged)
        "duration_requested": steps * args.dt,
        "dt": args.dt, "scheme": args.scheme,
    }
    with staged_outputs() as stage:  # --plot and --html: both written, or neither
        try:
            with steps_bar(args, steps, 1, f"simulating {robot.name}") as update:
                traj = simulate(robot, gains, qd=qd, q0=q0, duration=args.duration, dt=args.dt,
                                scheme=args.scheme, progress=update)
        except SimulationDiverged as exc:
            if not args.json:
                raise
            result.update(duration=exc.time, steps=round(exc.time / args.dt), q_final=None, diverged=True,
                          metrics=None, effort_limit_exceeded=None,
                          divergence={"time": exc.time, "suggested_dt": exc.suggested_dt, "message": str(exc)})
            return Outcome(result, failure=exc)
        metrics = evaluate(traj)
        effort = effort_limit_exceeded(robot, traj, metrics)
        _checks.warn_effort(effort, robot)
        result.update(steps=traj.steps, q_final=traj.x[-1].tolist(), diverged=False, metrics=metrics.to_dict(),
                      effort_limit_exceeded=[e.joint for e in effort], divergence=None)
        if robot.is_closed_chain:
            result.update(closure_summary(robot, traj))
        if args.plot:
            from ..figures import run_figure, save_figure

            save_figure(run_figure(traj, title=f"{robot.name}, Method {args.method} ({gains.equation})"),
                        stage.file(args.plot))
        if args.html:
            from ..views import export_html

            export_html(stage.file(args.html), robot, traj.t, traj.q, qd=qd, speed=args.speed,
                        title=f"{robot.name}, Method {args.method}")
            result["html"] = str(args.html)
    if not args.json:
        print_gains(gains)
        print_metrics(traj, metrics)
        if robot.is_closed_chain:
            print(f"  closed chain: largest closure error {result['closure_error_max']:.3g} m; final "
                  + ", ".join(f"{n} = {v:.5g}" for n, v in zip(result["joint_names_full"], result["q_final_full"])))
        if args.plot:
            print(f"figure: {args.plot}")
        if args.html:
            print(f"animation: {args.html}")
    if args.view:
        _view_live(args, robot, traj, qd)
    return Outcome(result)


def closure_summary(robot: Robot, trajectory: Trajectory) -> dict[str, Any]:
    """``q_final_full`` (every tree joint's final coordinate), ``joint_names_full`` and
    ``closure_error_max`` (the largest closure violation over the run [m])."""
    errors = trajectory.closure_error
    return {
        "q_final_full": robot.tree_coordinates(trajectory.q[-1]).tolist(),
        "joint_names_full": list(robot.tree.names),
        "closure_error_max": float(np.max(errors)) if errors is not None else 0.0,
    }


def _interactive() -> bool:
    try:
        return sys.stdin.isatty()
    except (AttributeError, ValueError, OSError):
        return False


def _view_live(args: argparse.Namespace, robot: Robot, traj: Trajectory, qd: list[float]) -> None:
    """Play ``traj`` in a live meshcat view; in a terminal, replay on Enter until 'q'.

    Prompts and the URL go to stderr under --json (stdout holds the one JSON object).
    The server is stopped when this returns, also on Ctrl-C.
    """
    from ..views import LiveView

    out = sys.stderr if args.json else sys.stdout
    interactive = _interactive()
    with LiveView(robot, qd=qd) as view:
        print(f"meshcat: open {view.url} in a browser", file=out, flush=True)
        if interactive:
            print("press Enter to play ", end="", file=out, flush=True)
            sys.stdin.readline()
        while True:
            view.play(traj.t, traj.q, speed=args.speed)
            if not interactive:
                break
            print("Enter: replay, q + Enter: quit ", end="", file=out, flush=True)
            answer = sys.stdin.readline()
            if not answer or answer.strip().lower().startswith("q"):
                break
