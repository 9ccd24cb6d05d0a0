"""``pdg simulate``: one closed-loop run under tuned gains."""

from __future__ import annotations

import argparse
import sys
import warnings
from typing import Any

import numpy as np

from ..analysis.metrics import effort_limit_exceeded, evaluate
from ..drives.actuators import effort_limits
from ..drives.control_rate import max_control_period
from ..exceptions import PdgWarning, SimulationDiverged
from ..model.robot import Robot
from ..outputs.writing import staged_outputs
from ..simulation.driver import control_hold, simulate
from ..simulation.trajectory import Trajectory
from ..tuning.gains import Gains, tune
from ..validation import time_grid
from . import _checks
from ._options import (
    Outcome,
    add_actuators,
    add_bounds,
    add_common,
    add_robot,
    add_task,
    add_tuning,
    add_view,
    auto_ramp,
    bounds_of,
    check_gravity,
    fmt_vec,
    load,
    rule_of,
    steps_bar,
    time_step,
    warn_ignored_options,
)
from ._render import print_gains, print_metrics


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_robot(p)
    add_tuning(p)
    add_task(p, sampled=True)
    add_actuators(p)
    p.add_argument(
        "--plot", metavar="FILE.png", help="write a figure of the run (positions and torques): .png, .pdf or .svg"
    )
    add_view(p, per_method=False)
    add_bounds(p)
    add_common(p)


def run(args: argparse.Namespace) -> Outcome:
    # every input and output checked before the bounds are computed (seconds on big arms)
    dt = time_step(args)
    steps = time_grid(dt, args.duration)
    control_hold(args.control_period, dt)
    warn_ignored_options(args)
    _checks.plot_and_html(args)
    robot = load(args)
    check_gravity(args, robot)
    qd, q0 = _checks.targets(args, robot)
    limits = effort_limits(robot, args.effort_limit)
    rule = rule_of(args, robot, args.method)
    _checks.animation(args, robot, steps * dt)
    bounds = bounds_of(args, robot)
    gains = tune(robot, rule, bounds=bounds)
    result: dict[str, Any] = {
        "robot": robot.name,
        "method": args.method,
        "kp": gains.kp.tolist(),
        "kd": gains.kd.tolist(),
        "qd": qd,
        "q0": [0.0] * len(qd) if q0 is None else q0,
        "duration": steps * dt,  # as simulated: a whole number of steps (the time reached, if diverged)
        "duration_requested": steps * dt,
        "dt": dt,
        "scheme": args.scheme,
        "effort_limit": limits.tolist(),
        "saturate": args.saturate,
        "control_period": args.control_period,
        "max_control_period": None,
        "ramp_duration": None,
        "ramp_search": None,
    }
    if args.control_period is not None:
        result["max_control_period"] = _warn_period(args.control_period, robot, gains, args.seed)
    ramp = args.ramp
    if ramp == "auto":
        search = auto_ramp(args, robot, gains, qd, q0, dt, bounds)
        ramp = search.duration if search.duration > 0 else None
        result["ramp_duration"] = search.duration
        result["ramp_search"] = {
            "runs": search.runs,
            "lower": search.lower,
            "peak_tau": search.peak_tau.tolist(),
            "simulated": search.run.simulated if search.run is not None else None,
            "gravity_peak": search.gravity_peak.tolist(),
        }
    elif ramp is not None:
        result["ramp_duration"] = ramp
    with staged_outputs() as stage:  # --plot and --html: both written, or neither
        try:
            with steps_bar(args, steps, 1, f"simulating {robot.name}") as update:
                traj = simulate(
                    robot,
                    gains,
                    qd=qd,
                    q0=q0,
                    duration=args.duration,
                    dt=dt,
                    scheme=args.scheme,
                    progress=update,
                    effort_limit=args.effort_limit,
                    saturate=args.saturate,
                    ramp=ramp,
                    control_period=args.control_period,
                )
        except SimulationDiverged as exc:
            if not args.json:
                raise
            result.update(
                duration=exc.time,
                steps=round(exc.time / dt),
                q_final=None,
                diverged=True,
                metrics=None,
                effort_limit_exceeded=None,
                divergence={"time": exc.time, "suggested_dt": exc.suggested_dt, "message": str(exc)},
            )
            return Outcome(result, failure=exc)
        metrics = evaluate(traj)
        effort = effort_limit_exceeded(robot, traj, metrics)
        _checks.warn_effort(effort, robot)
        result.update(
            steps=traj.steps,
            q_final=traj.x[-1].tolist(),
            diverged=False,
            metrics=metrics.to_dict(),
            effort_limit_exceeded=[e.joint for e in effort],
            divergence=None,
        )
        if robot.is_closed_chain:
            result.update(closure_summary(robot, traj))
        if args.plot:
            from ..analysis.figures import run_figure, save_figure

            save_figure(
                run_figure(traj, title=f"{robot.name}, Method {args.method} ({gains.equation})"), stage.file(args.plot)
            )
        if args.html:
            from ..views import export_html

            export_html(
                robot,
                traj.t,
                traj.q,
                stage.file(args.html),
                qd=qd,
                speed=args.speed,
                title=f"{robot.name}, Method {args.method}",
            )
            result["html"] = str(args.html)
    if not args.json:
        print_gains(gains)
        _print_drive(result, robot)
        print_metrics(traj, metrics)
        if robot.is_closed_chain:
            print(
                f"  closed chain: largest closure error {result['closure_error_max']:.3g} m; final "
                + ", ".join(f"{n} = {v:.5g}" for n, v in zip(result["joint_names_full"], result["q_final_full"]))
            )
        if args.plot:
            print(f"figure: {args.plot}")
        if args.html:
            print(f"animation: {args.html}")
    if args.view:
        _view_live(args, robot, traj, qd)
    return Outcome(result)


def _warn_period(period: float, robot: Robot, gains: Gains, seed: int) -> float:
    """max_control_period of the gains, with a warning when ``period`` is beyond it."""
    limit = gains.max_control_period
    if limit is None:  # tuned here: computed with the seed of the bounds
        limit = max_control_period(robot, gains, seed=seed)
    if period > limit:
        warnings.warn(
            PdgWarning(
                f"--control-period {period:g} s is beyond max_control_period = {limit:.4g} s of these gains (the "
                "sampled loop linearised at the worst-case inertia of the joint box is unstable there): the loop "
                "may not converge at some postures; use a shorter period or lower gains"
            ),
            stacklevel=2,
        )
    return limit


def _print_drive(result: dict[str, Any], robot: Robot) -> None:
    """The lines about the drives: ramp, clamp, control period."""
    search = result["ramp_search"]
    if search is not None:
        found = result["ramp_duration"]
        what = f"{found:.4g} s" if found > 0 else "none needed (the step fits)"
        print(
            f"Ramp (auto): {what}, the shortest minimum-jerk ramp within the effort limits "
            f"({search['runs']} simulations)"
        )
    elif result["ramp_duration"] is not None:
        print(f"Ramp: minimum-jerk, {result['ramp_duration']:g} s")
    if result["saturate"]:
        print("Torque clamped at the effort limits: " + fmt_vec(result["effort_limit"]))
    if result["control_period"] is not None:
        print(
            f"Control period {result['control_period']:g} s (zero-order hold, plant at dt = {result['dt']:g} s); "
            f"max_control_period = {result['max_control_period']:.4g} s"
        )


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
