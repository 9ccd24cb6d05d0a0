"""``pdg check``: every check of a set of gains in one report (exit 0 when it passes)."""

from __future__ import annotations

import argparse
import warnings
from typing import Any

from ..analysis.gate import Check, CheckReport, check
from ..bounds.compute import DynamicsBounds, compute_bounds
from ..exceptions import InputError, PdgError, PdgWarning
from ..exporters import read_gains, recorded_control_period
from ..model.robot import Robot
from ..simulation.driver import DEFAULT_STEPS_PER_PERIOD, control_hold
from ..tuning.gains import Gains, tune
from ..validation import shown
from . import _checks
from ._options import (
    Outcome,
    UsageError,
    add_actuators,
    add_bounds,
    add_common,
    add_robot,
    add_task,
    add_tuning,
    auto_ramp,
    certify_options,
    check_gravity,
    load,
    phase_bars,
    rule_of,
    time_step,
    warn_ignored_options,
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_robot(p)
    p.add_argument(
        "--gains",
        metavar="FILE.json",
        help="the gains to check: what 'pdg tune --json' prints or 'pdg export --format json' writes "
        "(instead of --method; its control_period is used when --control-period is not given)",
    )
    add_tuning(p, method_required=False)
    add_task(p, required=False, sampled=True)
    add_actuators(p, saturate=False)
    add_bounds(p)
    add_common(p)


def run(args: argparse.Namespace) -> Outcome:
    if (args.gains is None) == (args.method is None):
        raise UsageError("give the gains to check: either --gains FILE.json or --method M (see 'pdg check --help')")
    dt = time_step(args)
    control_hold(args.control_period, dt)
    if args.method is not None:
        warn_ignored_options(args)
    robot = load(args)
    check_gravity(args, robot)
    qd, q0 = _checks.targets(args, robot) if args.qd is not None else (None, None)
    if args.qd is None and (args.q0 is not None or args.ramp is not None):
        warnings.warn(
            PdgWarning("--q0 and --ramp describe a task: without --qd there is none, and they are ignored"),
            stacklevel=2,
        )
    gains = read_gains(args.gains, robot) if args.gains is not None else None
    if gains is not None and args.control_period is None:
        args.control_period = recorded_control_period(args.gains)
        dt = time_step(args)  # without --dt: the file's period / DEFAULT_STEPS_PER_PERIOD, as with --control-period
        _recorded_hold(args, dt)
    rule = rule_of(args, robot, args.method) if gains is None else None
    bounds = certified_bounds(args, robot)
    if gains is None:
        gains = tune(robot, rule, bounds=bounds)  # type: ignore[arg-type]
    ramp, search = args.ramp if qd is not None else None, None
    if ramp == "auto":
        try:
            search = auto_ramp(args, robot, gains, qd, q0, dt, bounds)
            ramp = search.duration if search.duration > 0 else None
        except InputError as exc:  # no ramp fits: a verdict on the gains and the task, not bad input
            warnings.warn(
                PdgWarning(
                    f"--ramp auto found no ramp within the effort limits ({exc}); checked with the step instead"
                ),
                stacklevel=2,
            )
            ramp = None
    report = check(
        robot,
        gains,
        bounds=bounds,
        qd=qd,
        q0=q0,
        control_period=args.control_period,
        effort_limit=args.effort_limit,
        ramp=search if search is not None else ramp,
        duration=args.duration,
        dt=dt,
        scheme=args.scheme,
    )
    result: dict[str, Any] = {
        **report.to_dict(),
        "gains": _gains_summary(gains, args.gains),
        "ramp_duration": search.duration if search is not None else ramp,
        "certified_bounds": bounds.k_gi_upper is not None,
    }
    result["checks"] = [{**c.to_dict(), "detail": worded(c), "needs": _flag(c.needs)} for c in report.checks]
    if not args.json:
        print_report(report, gains, args.gains, result["ramp_duration"])
    return Outcome(result, exit_code=0 if report.passed else 1)


def _recorded_hold(args: argparse.Namespace, dt: float) -> None:
    """The period a gains file records, against --dt: refused naming where it came from."""
    try:
        control_hold(args.control_period, dt)
    except InputError as exc:
        raise UsageError(
            f"the control_period {args.control_period:g} s recorded in '{shown(args.gains)}' is not a "
            f"whole multiple of --dt {dt:g} s; give --control-period, or a --dt that divides it "
            f"(e.g. {args.control_period / DEFAULT_STEPS_PER_PERIOD:g} s)"
        ) from exc


def certified_bounds(args: argparse.Namespace, robot: Robot) -> DynamicsBounds:
    """The bounds with --samples, --seed, --no-refine, and the certified k_gi_upper of an
    open chain (``certify=True``; a robot the certificate refuses gets a warning)."""
    options: dict[str, Any] = {"samples": args.samples, "seed": args.seed, "refine": not args.no_refine}
    certify = certify_options(args)  # (a bad flag is an error, not a certificate refused)
    with phase_bars(args, robot.name) as update:
        if not robot.is_closed_chain:  # (a closed chain's k_gi are not certified: they stay estimates)
            try:
                return compute_bounds(robot, progress=update, **{**options, "certify": certify})
            except PdgError as exc:  # the certificate refuses this robot (e.g. too many joints)
                warnings.warn(
                    PdgWarning(f"no certified k_gi: {exc}; the certified check is not computed"), stacklevel=2
                )
        return compute_bounds(robot, progress=update, **options)


def _flag(parameter: str | None) -> str | None:
    """The option of this command that gives a parameter of :func:`pdg_pin.check`."""
    return None if parameter is None else "--" + parameter.replace("_", "-")


def worded(c: Check) -> str:
    """A check's detail as the command words it: the parameter it needs as its option."""
    if c.needs is None or not c.detail.endswith(c.needs):
        return c.detail
    return c.detail.removesuffix(c.needs) + str(_flag(c.needs))


def _gains_summary(gains: Gains, source: str | None) -> dict[str, Any]:
    return {
        "source": source,
        "method": gains.method,
        "equation": gains.equation,
        "kp": gains.kp.tolist(),
        "kd": gains.kd.tolist(),
        "joint_names": list(gains.joint_names),
    }


def print_report(report: CheckReport, gains: Gains, source: str | None, ramp: float | None) -> None:
    """The verdict first (every check, the set that shows stability, passed), then the gains."""
    origin = f"from {source}" if source is not None else "tuned"
    print(f"{report.robot}: Method {gains.method} ({gains.equation}) gains, {origin}")
    print("Checks:")
    for c in report.checks:
        mark = {True: "ok", False: "NO", None: "--"}[c.holds]
        numbers = "" if c.value is None or c.limit is None else f" (value {c.value:.6g}, limit {c.limit:.6g})"
        print(f"  [{mark}] {c.name}{numbers}: {worded(c)}")
    if ramp:
        print(f"  task ramp: {ramp:.4g} s")
    shown = report.stability_shown_by or "none of the sufficient sets holds wholly"
    print(f"stability shown by: {shown}")
    print(f"passed: {'yes' if report.passed else 'no'}")
    width = max(len(name) for name in gains.joint_names)
    print(f"  {'joint':{width}s}  {'kp':>12s}  {'kd':>12s}")
    for name, kp, kd in zip(gains.joint_names, gains.kp, gains.kd):
        print(f"  {name:{width}s}  {kp:12.6g}  {kd:12.6g}")
