"""The ``pdg`` command: a thin layer over the Python API.

Every command accepts ``--json`` (one JSON object on stdout, nothing else) and
``--quiet`` (no progress bar). Errors are one line on stderr, ``pdg: error: ...``, with
exit code 2 for bad input and 1 for run-time failures; ``--debug`` shows the traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import warnings
from collections.abc import Callable, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

from .exceptions import PdgError, PdgWarning
from .outputs import jsonable
from .validation import time_grid

PROG = "pdg"


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as one line and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise _UsageError(f"{message} (see '{self.prog} --help')")


class _UsageError(PdgError):
    pass


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout, nothing else")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--debug", action="store_true", help="show tracebacks of errors")


def _add_robot(p: argparse.ArgumentParser) -> None:
    p.add_argument("robot", help="shipped model (planar2), example-robot-data name (ur5) or path to a .urdf")
    p.add_argument(
        "--lock",
        nargs="+",
        default=[],
        metavar="J[=VALUE]",
        help="joints not to tune, locked at VALUE (rad or m, default 0)",
    )


def _add_bounds(p: argparse.ArgumentParser) -> None:
    from .bounds import DEFAULT_SAMPLES, DEFAULT_SEED

    p.add_argument("--samples", type=int, default=DEFAULT_SAMPLES, help="random configurations (default %(default)s)")
    p.add_argument("--seed", type=int, default=DEFAULT_SEED, help="random seed (default %(default)s)")
    p.add_argument("--no-refine", action="store_true", help="skip the local refinement of the samples")
    p.add_argument(
        "--certify",
        action="store_true",
        help="also prove upper bounds of k_gi and k_g (branch and bound; open chains only)",
    )
    p.add_argument(
        "--gravity",
        choices=("model", "paper"),
        default="model",
        help="gravity of the bounds: the URDF model's (default) or, for fourbar only, the "
        "paper's printed G(q) of Section V (comparison only; M and C stay the model's)",
    )


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None


def _non_negative(text: str) -> float:
    """--min-bandwidth: a finite number >= 0 (0 disables the floor)."""
    value = _number(text)
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"must be a number >= 0 (0 disables the floor), got {text}")
    return value


def _positive(text: str) -> float:
    """--floor-damping: a finite number > 0."""
    value = _number(text)
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a number > 0 (1 = critical damping), got {text}")
    return value


def _add_tuning(p: argparse.ArgumentParser, *, all_methods: bool = False) -> None:
    """Tuning options; ``all_methods`` (pdg compare): no --method, Methods 1/2's gains required.

    The options of Methods 3/4 default to None here, so that :func:`_tuning_options`
    can tell a given one from a default (and warn when the method ignores it).
    """
    from .tuning import DEFAULT_ALPHA, DEFAULT_FLOOR_DAMPING

    if not all_methods:
        p.add_argument("--method", type=int, required=True, choices=(1, 2, 3, 4), help="rule of Table 2")
    p.add_argument("--kp", type=float, nargs="+", required=all_methods, help="Method 1: proportional gains, one per joint")
    p.add_argument("--kd", type=float, nargs="+", required=all_methods, help="Method 2: derivative gains, one per joint")
    p.add_argument("--alpha", type=float, help=f"Method 4: kp = alpha k_gi (default {DEFAULT_ALPHA:g})")
    p.add_argument("--eq45", action="store_true", help="Method 1 with kd = sqrt(kp) (eq. 45)")
    share = p.add_mutually_exclusive_group()
    share.add_argument(
        "--uniform",
        action="store_true",
        help="Methods 3/4: one gain for every joint from k_g (default for closed chains)",
    )
    share.add_argument(
        "--per-joint",
        action="store_true",
        help="Methods 3/4: k_gi per joint (default for open chains)",
    )
    p.add_argument(
        "--min-bandwidth",
        type=_non_negative,
        metavar="OMEGA",
        help="Methods 3/4: bandwidth floor [rad/s] for joints with k_gi ~ 0 (default pi; 0 disables)",
    )
    p.add_argument(
        "--floor-damping",
        type=_positive,
        metavar="ZETA",
        help=f"Methods 3/4: damping ratio of floored joints (default {DEFAULT_FLOOR_DAMPING:g})",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog=PROG, description="Tune PD + gravity compensation controllers from URDF.")
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser("robots", help="list the shipped and example-robot-data arms")
    _add_common(p)

    p = sub.add_parser("bounds", help="the paper's dynamics bounds of a robot")
    _add_robot(p)
    _add_bounds(p)
    _add_common(p)

    p = sub.add_parser("tune", help="PD gains by one of the paper's rules")
    _add_robot(p)
    _add_tuning(p)
    _add_bounds(p)
    _add_common(p)

    p = sub.add_parser("simulate", help="simulate the PD+G closed loop under tuned gains")
    _add_robot(p)
    _add_tuning(p)
    _add_task(p)
    p.add_argument("--plot", metavar="FILE.png",
                   help="write a figure of the run (positions and torques): .png, .pdf or .svg")
    _add_view(p, per_method=False)
    _add_bounds(p)
    _add_common(p)

    p = sub.add_parser("compare", help="the four rules on one task: report.json, figures, report.md")
    _add_robot(p)
    _add_tuning(p, all_methods=True)
    _add_task(p)
    _add_out(p)
    _add_view(p, per_method=True)
    _add_bounds(p)
    _add_common(p)

    from .experiments import EXPERIMENTS

    p = sub.add_parser("reproduce", help="the paper's simulation studies (Sections IV and V), with its claims checked")
    p.add_argument("experiment", choices=sorted(EXPERIMENTS), help="which study")
    _add_sim_numerics(p)
    _add_out(p)
    _add_view(p, per_method=True)
    _add_bounds(p)
    _add_common(p)
    return parser


def _speed(text: str) -> float:
    """--speed: a positive, finite factor (checked before any run starts)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number (1 = real time), got {text}")
    return value


def _add_view(p: argparse.ArgumentParser, *, per_method: bool) -> None:
    """3-D views of the run(s): HTML animations, and (one run) the live meshcat view."""
    shown = "the --html animations" if per_method else "--view and --html"
    p.add_argument("--speed", type=_speed, default=1.0, metavar="S",
                   help=f"playback speed of {shown} (1 = real time, default %(default)s)")
    if per_method:
        p.add_argument("--html", action="store_true",
                       help="also write a self-contained 3-D animation per method, DIR/method<k>.html")
        return
    p.add_argument("--html", metavar="FILE.html", help="write a self-contained 3-D animation of the run")
    p.add_argument("--view", action="store_true",
                   help="play the run in a live meshcat view (prints its URL; replays on Enter in a terminal)")


def _add_sim_numerics(p: argparse.ArgumentParser) -> None:
    from .simulation import DEFAULT_DT, DEFAULT_SCHEME, SCHEMES

    p.add_argument("--dt", type=float, default=DEFAULT_DT, help="time step [s] (default %(default)s)")
    p.add_argument("--scheme", choices=SCHEMES, default=DEFAULT_SCHEME, help="integrator (default %(default)s)")


def _add_task(p: argparse.ArgumentParser) -> None:
    from .simulation import DEFAULT_DURATION

    p.add_argument("--qd", type=float, nargs="+", required=True, metavar="V", help="set point, one value per joint [rad or m]")
    p.add_argument("--q0", type=float, nargs="+", metavar="V", help="start, one value per joint (default zeros)")
    p.add_argument("--duration", type=float, default=DEFAULT_DURATION, help="simulated time [s] (default %(default)s)")
    _add_sim_numerics(p)


def _add_out(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, metavar="DIR", help="directory for the report (must be empty or new)")
    p.add_argument("--force", action="store_true", help="write into a non-empty --out")


# ----------------------------------------------------------------------------- commands


def _cmd_robots(args: argparse.Namespace) -> dict[str, Any]:
    from .robot import example_robot_data_arms, shipped_models

    shipped = {name: str(path) for name, path in shipped_models().items()}
    erd = example_robot_data_arms()
    result = {"shipped": shipped, "example_robot_data": erd}
    if not args.json:
        print("Shipped models:")
        for name, path in shipped.items():
            print(f"  {name:12s} {path}")
        print("example-robot-data (fixed base):")
        print("  " + ", ".join(erd))
        print("Or give a path to any .urdf file.")
    return result


def _load(args: argparse.Namespace):
    from .robot import load_robot

    return load_robot(args.robot, lock=args.lock)


def _check_gravity(args: argparse.Namespace, robot) -> None:
    """--gravity paper only on the four-bar (checked before anything is computed or created)."""
    if getattr(args, "gravity", "model") == "paper" and robot.name != "fourbar":
        raise _UsageError(f"--gravity paper is the paper's four-bar G(q); it does not apply to {robot.name}")


#: Options of Methods 3/4 only: (option, attribute, the methods it applies to).
_METHOD_OPTIONS = (
    ("--alpha", "alpha", (4,)),
    ("--uniform", "uniform", (3, 4)),
    ("--per-joint", "per_joint", (3, 4)),
    ("--min-bandwidth", "min_bandwidth", (3, 4)),
    ("--floor-damping", "floor_damping", (3, 4)),
)


def _tuning_options(args: argparse.Namespace) -> dict[str, Any]:
    """The Methods 3/4 options with their defaults filled in; a warning for those given to
    a method that ignores them (``pdg tune/simulate --method 1 --alpha 2``)."""
    from .tuning import DEFAULT_ALPHA, DEFAULT_FLOOR_DAMPING, DEFAULT_MIN_BANDWIDTH

    method = getattr(args, "method", None)  # None: pdg compare, every method runs
    if method is not None:
        ignored = [f"{flag} (Method{'s' if len(methods) > 1 else ''} {'/'.join(map(str, methods))} only)"
                   for flag, name, methods in _METHOD_OPTIONS
                   if getattr(args, name) not in (None, False) and method not in methods]
        if ignored:
            warnings.warn(PdgWarning(
                f"{', '.join(ignored)} {'does' if len(ignored) == 1 else 'do'} not apply to Method {method}; ignored"
            ))
    return {
        "alpha": DEFAULT_ALPHA if args.alpha is None else args.alpha,
        "per_joint": _per_joint(args),
        "min_bandwidth": DEFAULT_MIN_BANDWIDTH if args.min_bandwidth is None else args.min_bandwidth,
        "floor_damping": DEFAULT_FLOOR_DAMPING if args.floor_damping is None else args.floor_damping,
    }


def _check_gains(args: argparse.Namespace, robot) -> None:
    """--kp / --kd: one positive finite number per joint, before the bounds are computed."""
    from .validation import positive_vector

    for flag, values in (("--kp", args.kp), ("--kd", args.kd)):
        if values is not None:
            positive_vector(robot, values, flag)


def _check_request(args: argparse.Namespace, robot, options: dict[str, Any]) -> None:
    """The whole tuning request of ``pdg tune/simulate`` (the method's gains given or
    missing, --kp/--kd values, Method 4's options), before the bounds are computed."""
    from .tuning import check_tuning

    _check_gains(args, robot)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)  # tune itself warns, once
        check_tuning(robot, args.method, kp=args.kp, kd=args.kd, eq45=args.eq45,
                     **{k: v for k, v in options.items() if k != "per_joint"})


def _check_targets(args: argparse.Namespace, robot) -> tuple[list[float], list[float] | None]:
    """--qd and --q0 (length, finite, magnitude) before the bounds are computed.

    Returns qd and q0, None when --q0 was not given (the runs start at the default zeros).
    The limit warnings about a given qd/q0 come from the simulation itself (once); the
    default start gets its own warning here, which does not blame a --q0 nobody gave.
    """
    import numpy as np

    from .validation import joint_target, outside_limits

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)  # the simulation warns about the limits
        qd = joint_target(robot, args.qd, "--qd").tolist()
        q0 = None if args.q0 is None else joint_target(robot, args.q0, "--q0").tolist()
    if q0 is None:
        outside = outside_limits(robot, np.zeros(len(robot.actuated_joints)))
        if outside:
            listed = ", ".join(f"{name}: [{lo:.4g}, {hi:.4g}]" for name, _, lo, hi in outside)
            warnings.warn(PdgWarning(
                f"the default start q0 = 0 (no --q0 given) is outside the joint limits of {listed}; "
                "the bounds do not cover it: give a start inside the limits with --q0"
            ))
    return qd, q0


def _check_plot_html(args: argparse.Namespace) -> None:
    """--plot and --html (pdg simulate): suffix, not a directory, a writable place."""
    from .figures import PLOT_SUFFIXES
    from .outputs import check_output_file

    if args.plot:
        check_output_file(args.plot, what="--plot", suffixes=tuple(PLOT_SUFFIXES))
    if args.html:
        check_output_file(args.html, what="--html", suffixes=_HTML_SUFFIXES)


#: File name endings accepted for --html.
_HTML_SUFFIXES = (".html", ".htm")


def _bounds(args: argparse.Namespace, robot):
    from .bounds import compute_bounds

    dynamics = None
    _check_gravity(args, robot)
    if getattr(args, "gravity", "model") == "paper":
        from .fourbar import PaperGravityDynamics

        dynamics = PaperGravityDynamics(robot.dynamics())
    with _phase_progress(args, robot.name) as update:
        return compute_bounds(
            robot,
            samples=args.samples,
            seed=args.seed,
            refine=not args.no_refine,
            progress=update,
            dynamics=dynamics,
            certify=getattr(args, "certify", False),
        )


#: Units of compute_bounds' progress phases in the bars.
_PHASE_UNITS = {"sampling": "conf", "refining": "start", "certifying": "cell"}


@contextmanager
def _phase_progress(args: argparse.Namespace, name: str) -> Iterator[Callable[[str, int, int], None] | None]:
    """One tqdm bar per phase of compute_bounds (sampling, refining, certifying), unless
    --json or --quiet; each shown only past one second."""
    if args.json or args.quiet:
        yield None
        return
    from tqdm import tqdm

    bars: dict[str, Any] = {}

    def update(phase: str, done: int, total: int) -> None:
        if phase not in bars:
            for bar in bars.values():
                bar.close()
            bars[phase] = tqdm(total=total, desc=f"{phase} {name}", unit=_PHASE_UNITS.get(phase, "it"),
                               file=sys.stderr, delay=1.0, leave=False)
        bars[phase].update(done - bars[phase].n)

    try:
        yield update
    finally:
        for bar in bars.values():
            bar.close()


def _cmd_bounds(args: argparse.Namespace) -> dict[str, Any]:
    robot = _load(args)
    bounds = _bounds(args, robot)
    result = bounds.to_dict()
    if robot.is_closed_chain:
        result["closed_chain"] = _closed_chain_info(robot, args)
    if not args.json:
        _print_bounds(bounds)
        if robot.is_closed_chain:
            print(f"  closed chain: {result['closed_chain']['note']}")
    return result


def _closed_chain_info(robot, args: argparse.Namespace) -> dict[str, Any]:
    """What the bounds of a closed chain are taken over (for ``pdg bounds``)."""
    import numpy as np

    index = [robot.joint_names.index(name) for name in robot.actuated_joints]
    lower, upper = robot.sample_lower[index], robot.sample_upper[index]
    box = ", ".join(f"{n} in [{lo:.4g}, {hi:.4g}]" for n, lo, hi in zip(robot.actuated_joints, lower, upper))
    gravity = "the paper's printed G(q)" if getattr(args, "gravity", "model") == "paper" else "G_a = S^T G"
    return {
        "actuated": list(robot.actuated_joints),
        "passive": list(robot.passive_joints),
        "closures": [c.name for c in robot.closures],
        "box_lower": np.asarray(lower).tolist(),
        "box_upper": np.asarray(upper).tolist(),
        "gravity": getattr(args, "gravity", "model"),
        "note": (
            f"reduced dynamics on the actuated joints (M_a = S^T M S; k_c from finite differences "
            f"of M_a; k_g from finite differences of {gravity}) over the declared working range "
            f"{box}, where the mechanism assembles"
        ),
    }


def _cmd_tune(args: argparse.Namespace) -> dict[str, Any]:
    from .tuning import tune

    options = _tuning_options(args)
    robot = _load(args)
    _check_gravity(args, robot)
    _check_request(args, robot, options)
    bounds = _bounds(args, robot)
    gains = tune(robot, args.method, bounds=bounds, kp=args.kp, kd=args.kd, eq45=args.eq45, **options)
    if not args.json:
        _print_bounds(bounds)
        _print_gains(gains)
    return {"robot": robot.name, **gains.to_dict(), "bounds": bounds.to_dict()}


def _per_joint(args: argparse.Namespace) -> bool | None:
    """--per-joint / --uniform, or None: the robot's default (per joint unless closed chain)."""
    if getattr(args, "per_joint", False):
        return True
    return False if args.uniform else None


def _steps_bar(args: argparse.Namespace, steps: int, runs: int, desc: str):
    return _progress(args, total=runs * steps, desc=desc, unit="step")


def _cmd_simulate(args: argparse.Namespace) -> dict[str, Any]:
    from .exceptions import SimulationDiverged
    from .metrics import effort_limit_exceeded, evaluate
    from .outputs import staged_outputs
    from .simulation import simulate
    from .tuning import tune

    # every input and output checked before the bounds are computed (seconds on big arms)
    steps = time_grid(args.dt, args.duration)
    options = _tuning_options(args)
    _check_plot_html(args)
    robot = _load(args)
    _check_gravity(args, robot)
    qd, q0 = _check_targets(args, robot)
    _check_request(args, robot, options)
    bounds = _bounds(args, robot)
    gains = tune(robot, args.method, bounds=bounds, kp=args.kp, kd=args.kd, eq45=args.eq45, **options)
    result: dict[str, Any] = {
        "robot": robot.name, "method": args.method, "kp": gains.kp.tolist(), "kd": gains.kd.tolist(),
        "qd": qd, "q0": [0.0] * len(qd) if q0 is None else q0,
        "duration": steps * args.dt,  # as simulated: a whole number of steps (the time reached, if diverged)
        "duration_requested": steps * args.dt,
        "dt": args.dt, "scheme": args.scheme,
    }
    with staged_outputs() as stage:  # --plot and --html: both written, or neither
        try:
            with _steps_bar(args, steps, 1, f"simulating {robot.name}") as update:
                traj = simulate(robot, gains, qd=qd, q0=q0, duration=args.duration, dt=args.dt,
                                scheme=args.scheme, progress=update)
        except SimulationDiverged as exc:
            if not args.json:
                raise
            return {**result, "duration": exc.time, "steps": round(exc.time / args.dt), "q_final": None,
                    "diverged": True, "metrics": None, "effort_limit_exceeded": None,
                    "divergence": {"time": exc.time, "suggested_dt": exc.suggested_dt, "message": str(exc)},
                    "_error": exc}
        metrics = evaluate(traj)
        effort = effort_limit_exceeded(robot, traj, metrics)
        _warn_effort(effort, robot)
        result.update(steps=traj.steps, q_final=traj.x[-1].tolist(), diverged=False, metrics=metrics.to_dict(),
                      effort_limit_exceeded=[e.joint for e in effort], divergence=None)
        if robot.is_closed_chain:
            from .closed_chain import closure_summary

            result.update(closure_summary(robot, traj))
        if args.plot:
            from .figures import plot_run

            plot_run(traj, stage.file(args.plot), title=f"{robot.name}, Method {args.method} ({gains.equation})")
        if args.html:
            from .visualization import export_html

            export_html(stage.file(args.html), robot, traj.t, traj.q, qd=qd, speed=args.speed,
                        title=f"{robot.name}, Method {args.method}")
            result["html"] = str(args.html)
    if not args.json:
        _print_gains(gains)
        _print_metrics(traj.joint_names, traj, metrics)
        if robot.is_closed_chain:
            print(f"  closed chain: largest closure error {result['closure_error_max']:.3g} m; final "
                  + ", ".join(f"{n} = {v:.5g}" for n, v in zip(result["joint_names_full"], result["q_final_full"])))
        if args.plot:
            print(f"figure: {args.plot}")
        if args.html:
            print(f"animation: {args.html}")
    if args.view:
        _view_live(args, robot, traj, qd)
    return result


def _warn_effort(effort, robot, label: str = "") -> None:
    """A warning naming the joints whose peak |tau| exceeds the URDF effort limit."""
    if not effort:
        return
    units = dict(zip(robot.joint_names, ("N" if kind == "prismatic" else "N m" for kind in robot.joint_types)))
    listed = ", ".join(f"{e.joint} (peak {e.peak:.4g} {units.get(e.joint, 'N m')}, limit {e.limit:.4g})" for e in effort)
    warnings.warn(PdgWarning(
        f"{label + ': ' if label else ''}peak |tau| exceeds the URDF effort limit on {listed}; "
        "the actuators cannot follow this run: lower the gains or the step"
    ))


def _interactive() -> bool:
    try:
        return sys.stdin.isatty()
    except (AttributeError, ValueError, OSError):
        return False


def _view_live(args: argparse.Namespace, robot, traj, qd) -> None:
    """Play ``traj`` in a live meshcat view; in a terminal, replay on Enter until 'q'.

    Prompts and the URL go to stderr under --json (stdout holds the one JSON object).
    The server is stopped when this returns, also on Ctrl-C.
    """
    from .visualization import LiveView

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


def _write_run_animations(args: argparse.Namespace, robot, runs, out, qd) -> list[str]:
    """One HTML animation per run that did not diverge, all seen from the same camera."""
    from .visualization import export_html, frame_camera

    done = [run for run in runs if run.trajectory is not None]
    if not done:
        return []
    every = [run.trajectory.q[:: max(1, run.trajectory.q.shape[0] // 200)] for run in done]
    camera = frame_camera(robot, [q for qs in every for q in qs])
    files = []
    for run in done:
        path = export_html(out / f"method{run.setup.method}.html", robot, run.trajectory.t, run.trajectory.q,
                           qd=qd, speed=args.speed, camera=camera, title=f"{robot.name}, {run.label}")
        files.append(path.name)
    return files


def _cmd_compare(args: argparse.Namespace) -> dict[str, Any]:
    from .experiments import MethodSetup
    from .outputs import check_output_dir, staged_outputs
    from .report import run_methods, write_report

    # every input and the output directory checked before anything is computed or created
    steps = time_grid(args.dt, args.duration)
    options = _tuning_options(args)
    check_output_dir(args.out, force=args.force)
    robot = _load(args)
    _check_gravity(args, robot)
    qd, q0 = _check_targets(args, robot)
    _check_gains(args, robot)
    bounds = _bounds(args, robot)
    setups = [
        MethodSetup(1, kp=tuple(args.kp), eq45=args.eq45),
        MethodSetup(2, kd=tuple(args.kd)),
        MethodSetup(3),
        MethodSetup(4, alpha=options.pop("alpha")),
    ]
    with _steps_bar(args, steps, 4, f"simulating {robot.name}") as update:
        runs = run_methods(robot, setups, bounds=bounds, qd=qd, q0=q0, duration=args.duration, dt=args.dt,
                           scheme=args.scheme, tune_options=options, progress=update)
    start = [0.0] * len(qd) if q0 is None else q0
    conditions = _conditions(robot, bounds, qd, start, args.duration, args.dt, args.scheme)
    out = Path(args.out)
    with staged_outputs() as stage:  # the report appears whole, or not at all
        staging = stage.directory(out)
        report = write_report(staging, title=f"{robot.name}: the four tuning rules", runs=runs, conditions=conditions)
        html = _write_run_animations(args, robot, runs, staging, qd) if args.html else []
    if not args.json:
        print(f"wrote {', '.join(report['files'] + html)} to {out}")
    return {"robot": robot.name, "out": str(out), **report, "html": html, **_run_failures(runs, robot, out)}


def _run_failures(runs, robot, out: Path) -> dict[str, Any]:
    """Warnings for the runs that diverged or exceed the effort limits; when every run
    diverged, the command's error (exit 1; the report, written anyway, says how)."""
    from .exceptions import SimulationDiverged

    for run in runs:
        if run.diverged is not None:
            warnings.warn(PdgWarning(f"{run.label} diverged: {run.diverged}"))
        _warn_effort(run.effort, robot, run.label)
    if not runs or any(run.diverged is None for run in runs):
        return {}
    suggested = [run.suggested_dt for run in runs if run.suggested_dt is not None]
    error = SimulationDiverged(
        f"every run diverged ({', '.join(run.label for run in runs)}); the report (report.json, report.md: "
        f"gains and divergence times, no figures) was still written to {out}; lower --dt"
        + (f" to {min(suggested):.3g} s or less" if suggested else ""),
        time=min(run.divergence_time or 0.0 for run in runs),
        suggested_dt=min(suggested) if suggested else None,
    )
    return {"_error": error}


def _cmd_reproduce(args: argparse.Namespace) -> dict[str, Any]:
    from .experiments import EXPERIMENTS
    from .outputs import check_output_dir, staged_outputs
    from .report import check_claims, run_methods, write_report
    from .robot import load_robot

    exp = EXPERIMENTS[args.experiment]
    steps = time_grid(args.dt, exp.duration, names=("--dt", "the experiment's duration"))
    check_output_dir(args.out, force=args.force)
    robot = load_robot(exp.robot)
    _check_gravity(args, robot)
    bounds = _bounds(args, robot)
    with _steps_bar(args, steps, len(exp.methods), f"reproducing {exp.name}") as update:
        runs = run_methods(robot, exp.methods, bounds=bounds, qd=exp.qd, q0=exp.q0, duration=exp.duration,
                           dt=args.dt, scheme=args.scheme, progress=update)
    claims = check_claims(exp.claims, runs)
    conditions = _conditions(robot, bounds, exp.qd, exp.q0, exp.duration, args.dt, args.scheme)
    notes = list(exp.notes) or [
        "The paper does not state the initial state of Section IV; q0 = 0, qdot0 = 0 is used.",
        "The paper's figures come from Matlab/Simulink; the runs here are Pinocchio ABA on the URDF model "
        "(point masses at the link tips, Tables 1 and 4).",
    ]
    out = Path(args.out)
    extra: dict[str, Any] = {}
    with staged_outputs() as stage:  # the report appears whole, or not at all
        staging = stage.directory(out)
        if robot.is_closed_chain:
            from .closed_chain import closure_summary

            errors = [closure_summary(robot, r.trajectory)["closure_error_max"] for r in runs if r.trajectory is not None]
            conditions["closure error max [m]"] = f"{max(errors):.3g}" if errors else "- (every run diverged)"
            if robot.name == "fourbar":
                from .fourbar import write_table6

                # "ours" is the model's gravity; with --gravity paper the runs' bounds are the printed G's
                ours = bounds if getattr(args, "gravity", "model") == "model" else None
                extra = write_table6(staging, robot, ours=ours, samples=args.samples, seed=args.seed)
                notes.append(f"Table 6 from three sources (the paper's, our model's, the paper's printed G): {extra['file']}.")
        report = write_report(staging, title=exp.title, runs=runs, conditions=conditions, claims=claims,
                              paper_figures=exp.figures, notes=notes)
        if extra:
            report["table6"] = extra
            report["files"].append(extra["file"])
        html = _write_run_animations(args, robot, runs, staging, exp.qd) if args.html else []
    report = {**report, "html": html}
    if not args.json:
        print(f"wrote {', '.join(report['files'] + html)} to {out}")
        for c in claims:
            print(f"  [{'holds' if c.holds else 'FAILS'}] {c.claim.says}: {c.measured}")
    return {"experiment": exp.name, "robot": robot.name, "out": str(out), **report, **_run_failures(runs, robot, out)}


def _conditions(robot, bounds, qd, q0, duration, dt, scheme) -> dict[str, Any]:
    return {
        "robot": robot.name,
        "joints": ", ".join(robot.actuated_joints),
        "qd [rad]": _fmt_vec(qd),
        "q0 [rad]": _fmt_vec(q0),
        "qdot0": "0",
        "duration [s]": duration,
        "dt [s]": dt,
        "scheme": scheme,
        "k_gi": _fmt_vec(bounds.k_gi),
        "beta, k_c": f"{bounds.beta:.5g}, {bounds.k_c:.5g}",
    }


def _fmt_vec(values) -> str:
    return "(" + ", ".join(f"{float(v):.5g}" for v in values) + ")"


def _print_metrics(names, traj, m) -> None:
    print(f"Simulated {traj.duration:g} s in {traj.steps} steps of {traj.dt:g} s ({traj.scheme})")
    print(f"  L2[q~] = {m.l2_error:.6g} rad   ||tau|| RMS = {m.tau_rms:.6g}   mean = {m.tau_mean:.6g} N m   "
          f"final ||q~|| = {m.final_error:.3g} rad")
    width = max(len(n) for n in names)
    print(f"  {'joint':{width}s}  {'q_final':>10s}  {'overshoot %':>11s}  {'settling s':>10s}  {'peak |tau|':>10s}")
    for i, name in enumerate(names):
        o, s = m.overshoot_percent[i], m.settling_time[i]
        print(f"  {name:{width}s}  {traj.x[-1, i]:10.5g}  {'-' if o is None else f'{o:.3g}':>11s}  "
              f"{'-' if s is None else f'{s:.4g}':>10s}  {m.peak_tau[i]:10.4g}")


_COMMANDS: dict[str, Callable[[argparse.Namespace], dict[str, Any]]] = {
    "robots": _cmd_robots,
    "bounds": _cmd_bounds,
    "tune": _cmd_tune,
    "simulate": _cmd_simulate,
    "compare": _cmd_compare,
    "reproduce": _cmd_reproduce,
}


# ----------------------------------------------------------------------------- output


def _print_bounds(b) -> None:
    print(f"{b.robot}: {b.n} joints, bounds over the joint range")
    print(f"  ({b.samples} random configurations, seed {b.seed}"
          f"{', refined by L-BFGS-B' if b.refined else ''}; suprema are lower estimates)")
    print(f"  lambda_min = {b.lambda_min:.6g} kg m^2   beta = {b.beta:.6g} kg m^2   "
          f"k_c = {b.k_c:.6g}   k_g = {b.k_g:.6g} N m/rad")
    width = max(len(name) for name in b.joint_names)
    if b.k_gi_upper is None:
        print(f"  {'joint':{width}s}  {'k_gi [N m/rad]':>15s}  {'max M_ii':>10s}")
        for name, kgi, inertia in zip(b.joint_names, b.k_gi, b.inertia_max):
            print(f"  {name:{width}s}  {kgi:15.6g}  {inertia:10.4g}")
        return
    done = "" if b.certificate_complete else ", cell budget spent before the tolerance"
    print(f"  certified: k_g <= {b.k_g_upper:.6g} N m/rad (branch and bound, {b.certify_seconds:.2f} s{done}); "
          f"gap = (certified - best) / certified")
    print(f"  {'joint':{width}s}  {'k_gi best':>12s}  {'certified':>12s}  {'gap':>9s}  {'max M_ii':>10s}")
    for name, kgi, upper, gap, inertia in zip(b.joint_names, b.k_gi, b.k_gi_upper, b.k_gi_gap, b.inertia_max):
        print(f"  {name:{width}s}  {kgi:12.6g}  {upper:12.6g}  {gap:9.3%}  {inertia:10.4g}")


def _print_gains(g) -> None:
    alpha = f", alpha = {g.alpha:g}" if g.alpha is not None else ""
    print(f"Method {g.method} ({g.equation}{alpha})")
    width = max(len(name) for name in g.joint_names)
    print(f"  {'joint':{width}s}  {'kp':>12s}  {'kd':>12s}")
    for name, kp, kd in zip(g.joint_names, g.kp, g.kd):
        mark = "  (floored)" if name in g.floored else ""
        print(f"  {name:{width}s}  {kp:12.6g}  {kd:12.6g}{mark}")
    print("Conditions:")
    for c in g.conditions:
        print(f"  [{'ok' if c.holds else 'NO'}] {c.name}: {c.detail}")


@contextmanager
def _progress(
    args: argparse.Namespace, *, total: int, desc: str, unit: str = "conf"
) -> Iterator[Callable[[int], None] | None]:
    """A tqdm bar on stderr, unless --json or --quiet; shown only past one second."""
    if args.json or args.quiet:
        yield None
        return
    from tqdm import tqdm

    with tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, delay=1.0, leave=False) as bar:
        yield bar.update


def _one_line(message: object) -> str:
    """A message on one line, whatever names from a URDF (``&#10;``) it quotes."""
    return " ".join(str(message).splitlines())


def _print_warnings(caught: list[warnings.WarningMessage]) -> None:
    """Each PdgWarning once, one line each (compare runs four simulations of one task)."""
    shown = dict.fromkeys(_one_line(w.message) for w in caught if issubclass(w.category, PdgWarning))
    for message in shown:
        print(f"{PROG}: warning: {message}", file=sys.stderr)


def _silence_stdout() -> None:
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # no real file descriptor (in-process capture)
        pass


def _exit_code(error: PdgError) -> int:
    """1 for a run-time failure (a diverged simulation), 2 for bad input or usage."""
    from .exceptions import SimulationDiverged

    return 1 if isinstance(error, SimulationDiverged) else 2


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``pdg`` with ``argv`` (default: sys.argv[1:]); return the exit code.

    Warnings go to stderr before the result. When a command fails at run time (exit 1,
    e.g. a diverged simulation) its warnings are printed before the error line, since
    they often explain it (the pre-run stability warning), in every mode (also when
    --json still prints the failed run's JSON object); a bad-input error (exit 2) stays
    a single line. A closed stdout (``pdg ... --json | head -c 100``) ends the command
    quietly with exit code 1.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    parser = build_parser()
    caught: list[warnings.WarningMessage] = []
    try:
        args = parser.parse_args(argv)
        if args.version:
            from importlib.metadata import version

            print(version("pdg_pin"))
            return 0
        if args.command is None:
            parser.print_help()
            return 2
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", PdgWarning)
            result = _COMMANDS[args.command](args)
        # a command's run-time failure that still has a result (diverged simulate --json)
        error: PdgError | None = result.pop("_error", None)
        exit_code = _exit_code(error) if error is not None else int(result.pop("_exit_code", 0))
        _print_warnings(caught)
        if error is not None:
            print(f"{PROG}: error: {_one_line(error)}", file=sys.stderr)
        if args.json:
            print(json.dumps(jsonable(result), allow_nan=False))
        sys.stdout.flush()  # a closed pipe shows here, not at the interpreter's exit
        return exit_code
    except BrokenPipeError:
        # The reader went away (``| head``): nothing more to say to it. Python's recipe:
        # point stdout at devnull so the interpreter's final flush does not fail again.
        _silence_stdout()
        return 1
    except PdgError as exc:
        if debug:
            raise
        if _exit_code(exc) != 2:
            _print_warnings(caught)
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr)
        return _exit_code(exc)
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug of pdg_pin: still one line, unless --debug
        if debug:
            raise
        print(
            f"{PROG}: internal error: {type(exc).__name__}: {exc} "
            "(run again with --debug for the traceback and report it)",
            file=sys.stderr,
        )
        return 1
