"""The options several ``pdg`` commands share, and their translation into library calls.

Each ``add_*`` function adds one group of options to a command's parser; the functions
below them read the parsed options back into what the library takes (a robot, a rule,
bounds). Values are checked by the library (the error names the parameter; the command
line shows it as its flag).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

from ..analysis.ramp import RampSearch
from ..bounds.certify import DEFAULT_FLOOR, DEFAULT_MAX_CELLS, DEFAULT_TOLERANCE, CertifyOptions
from ..bounds.compute import DEFAULT_SAMPLES, DEFAULT_SEED, DynamicsBounds, compute_bounds
from ..exceptions import PdgError, PdgWarning
from ..model.robot import Robot, load_robot, moving_joint_names
from ..simulation.driver import DEFAULT_DT, DEFAULT_DURATION, DEFAULT_STEPS_PER_PERIOD, period_step
from ..simulation.steppers import DEFAULT_SCHEME, SCHEMES
from ..tuning.gains import Gains
from ..tuning.rules import (
    DEFAULT_ALPHA,
    DEFAULT_FLOOR_DAMPING,
    DEFAULT_MIN_BANDWIDTH,
    Rule,
    rule_for,
)
from ..validation import number_text, shown

Progress = Callable[[int], None] | None


class UsageError(Exception):
    """A command line that argparse refuses, or that makes no sense (exit 2)."""


@dataclass
class Outcome:
    """What a command gives back to ``main``: the JSON object (printed with --json) and,
    for a run-time failure that still has a result (a diverged ``simulate --json``, every
    run of a report diverged), the error to print and exit with."""

    data: dict[str, Any] = field(default_factory=dict)
    failure: PdgError | None = None
    #: the exit code when nothing failed but a check the command makes did not pass
    #: (``pdg crosscheck``: the engines disagree), 0 otherwise.
    exit_code: int = 0


def number(text: str) -> float:
    """A number option: what ``float`` reads, but no ``_`` between digits (as URDF numbers)."""
    try:
        return number_text(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{shown(text)}' is not a number") from None


def integer(text: str) -> int:
    """A whole-number option (``--samples``, ``--workers``): digits, no ``_`` between them."""
    try:
        if "_" in text:
            raise ValueError(text)
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{shown(text)}' is not a whole number") from None


def non_negative(text: str) -> float:
    """--min-bandwidth: a finite number >= 0 (0 disables the floor)."""
    value = number(text)
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"must be a number >= 0 (0 disables the floor), got {shown(text)}")
    return value


def positive(text: str) -> float:
    """--floor-damping, --speed: a finite number > 0."""
    value = number(text)
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {shown(text)}")
    return value


def add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout, nothing else")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--debug", action="store_true", help="show tracebacks of errors")


def add_robot(p: argparse.ArgumentParser) -> None:
    p.add_argument("robot", help="shipped model (planar2), example-robot-data name (ur5) or path to a .urdf")
    p.add_argument(
        "--lock",
        nargs="+",
        default=[],
        metavar="J[=VALUE]",
        help="joints not to tune, locked at VALUE (rad or m, default 0)",
    )
    p.add_argument(
        "--tune",
        nargs="+",
        metavar="JOINT",
        help="tune only these joints (in model order); lock the others at their --q0 value "
        "(give --q0 one value per joint of the URDF) or at their --lock value or 0",
    )
    p.add_argument(
        "--allow-mesh-dir",
        action="append",
        default=[],
        metavar="DIR",
        help="a directory mesh files may also be in, besides the URDF's folder and package directories",
    )


def add_bounds(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--samples", type=integer, default=DEFAULT_SAMPLES, help="random configurations (default %(default)s)"
    )
    p.add_argument("--seed", type=integer, default=DEFAULT_SEED, help="random seed (default %(default)s)")
    p.add_argument("--no-refine", action="store_true", help="skip the local refinement of the samples")
    p.add_argument(
        "--certify",
        action="store_true",
        help="also prove upper bounds of k_gi and k_g (branch and bound; open chains only)",
    )
    p.add_argument(
        "--certify-tolerance",
        type=float,
        default=DEFAULT_TOLERANCE,
        metavar="GAP",
        help="certificate: each row's gap (upper - best) / upper at most GAP (default %(default)g)",
    )
    p.add_argument(
        "--certify-floor",
        type=float,
        default=DEFAULT_FLOOR,
        metavar="FRACTION",
        help="certificate: rows below FRACTION k_g are held to upper - best <= GAP FRACTION k_g "
        "instead (default %(default)g)",
    )
    p.add_argument(
        "--certify-max-cells",
        type=int,
        default=DEFAULT_MAX_CELLS,
        metavar="CELLS",
        help="certificate: budget of cell evaluations (default %(default)s); a row still open when "
        "it is spent keeps a proven, looser bound",
    )
    p.add_argument(
        "--gravity",
        choices=("model", "paper"),
        default="model",
        help="gravity of the bounds: the URDF model's (default) or, for fourbar only, the "
        "paper's printed G(q) of Section V (comparison only; M and C stay the model's)",
    )


def add_tuning(p: argparse.ArgumentParser, *, all_methods: bool = False, method_required: bool = True) -> None:
    """Tuning options; ``all_methods`` (pdg compare): no --method, Methods 1/2's gains required;
    ``method_required=False`` (pdg check): --method may be left out (the gains come from a file).

    The options of Methods 3/4 default to None here, so that :func:`tuning_options` can
    tell a given one from a default (and warn when the method ignores it).
    """
    if not all_methods:
        p.add_argument("--method", type=integer, required=method_required, choices=(1, 2, 3, 4), help="rule of Table 2")
    p.add_argument(
        "--kp", type=number, nargs="+", required=all_methods, help="Method 1: proportional gains, one per joint"
    )
    p.add_argument(
        "--kd", type=number, nargs="+", required=all_methods, help="Method 2: derivative gains, one per joint"
    )
    p.add_argument("--alpha", type=number, help=f"Method 4: kp = alpha k_gi (default {DEFAULT_ALPHA:g})")
    p.add_argument("--eq45", action="store_true", help="Method 1 with kd = sqrt(kp) (eq. 45)")
    share = p.add_mutually_exclusive_group()
    share.add_argument(
        "--uniform",
        action="store_true",
        help="Methods 3/4: one gain for every joint from k_g (default for closed chains)",
    )
    share.add_argument("--per-joint", action="store_true", help="Methods 3/4: k_gi per joint (default for open chains)")
    p.add_argument(
        "--min-bandwidth",
        type=non_negative,
        metavar="OMEGA",
        help="Methods 3/4: bandwidth floor [rad/s] for joints with k_gi ~ 0 (default pi; 0 disables)",
    )
    p.add_argument(
        "--floor-damping",
        type=positive,
        metavar="ZETA",
        help=f"Methods 3/4: damping ratio of floored joints (default {DEFAULT_FLOOR_DAMPING:g})",
    )
    p.add_argument(
        "--certified",
        action="store_true",
        help="Methods 3/4: from the certified upper bounds k_gi_upper (implies --certify), so that "
        "kp_i > k_gi is proven, not estimated",
    )


def add_numerics(p: argparse.ArgumentParser, *, sampled: bool = False) -> None:
    """--dt and --scheme; ``sampled``: the command has --control-period, and --dt defaults
    to the period / DEFAULT_STEPS_PER_PERIOD when that is given (resolved by :func:`time_step`)."""
    if sampled:
        p.add_argument(
            "--dt",
            type=number,
            default=None,
            help=f"time step of the plant [s] (default {DEFAULT_DT:g}, or the control period / "
            f"{DEFAULT_STEPS_PER_PERIOD} with --control-period)",
        )
    else:
        p.add_argument("--dt", type=number, default=DEFAULT_DT, help="time step [s] (default %(default)s)")
    p.add_argument("--scheme", choices=SCHEMES, default=DEFAULT_SCHEME, help="integrator (default %(default)s)")


def add_task(p: argparse.ArgumentParser, *, required: bool = True, sampled: bool = False) -> None:
    p.add_argument(
        "--qd", type=number, nargs="+", required=required, metavar="V", help="set point, one value per joint [rad or m]"
    )
    p.add_argument("--q0", type=number, nargs="+", metavar="V", help="start, one value per joint (default zeros)")
    p.add_argument("--duration", type=number, default=DEFAULT_DURATION, help="simulated time [s] (default %(default)s)")
    add_numerics(p, sampled=sampled)


def ramp_value(text: str) -> float | str:
    """--ramp: 'auto' or a duration > 0 [s]."""
    if text.strip().lower() == "auto":
        return "auto"
    value = number(text)
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be 'auto' or a duration > 0 in s, got {text}")
    return value


def add_effort_limit(p: argparse.ArgumentParser, purpose: str = "") -> None:
    """--effort-limit V ...: one limit per tuned joint, as
    :func:`pdg_pin.drives.actuators.effort_limits` takes it (None: the URDF's, 0: none)."""
    p.add_argument(
        "--effort-limit",
        type=number,
        nargs="+",
        metavar="V",
        help="actuator limit per tuned joint [N m or N] (0: none), instead of the URDF's <limit effort>"
        + (f"; {purpose}" if purpose else ""),
    )


def add_actuators(p: argparse.ArgumentParser, *, ramp: bool = True, saturate: bool = True) -> None:
    """What the drives can do: --effort-limit, --saturate, --ramp, --control-period."""
    add_effort_limit(p)
    if saturate:
        p.add_argument(
            "--saturate", action="store_true", help="clamp the applied torque at the effort limits, like a real drive"
        )
    if ramp:
        p.add_argument(
            "--ramp",
            type=ramp_value,
            metavar="T|auto",
            help="move the set point along a minimum-jerk path over T s (auto: the shortest within "
            "the effort limits, to 1 %%)",
        )
    p.add_argument(
        "--control-period",
        type=positive,
        metavar="T",
        help="compute the torque every T s and hold it (zero-order hold; a multiple of --dt)",
    )


def time_step(args: argparse.Namespace) -> float:
    """--dt, or with --control-period and no --dt the period / DEFAULT_STEPS_PER_PERIOD
    (checked against --duration and refused naming --control-period, the flag given)."""
    if args.dt is not None:
        return float(args.dt)
    period = getattr(args, "control_period", None)
    if period is None:
        return DEFAULT_DT
    duration = getattr(args, "duration", None)
    return period_step(period, duration) if duration is not None else period / DEFAULT_STEPS_PER_PERIOD


def add_out(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, metavar="DIR", help="directory for the report (must be empty or new)")
    p.add_argument("--force", action="store_true", help="write into a non-empty --out")


def add_view(p: argparse.ArgumentParser, *, per_method: bool) -> None:
    """3-D views of the run(s): HTML animations, and (one run) the live meshcat view."""
    shown = "the --html animations" if per_method else "--view and --html"
    p.add_argument(
        "--speed",
        type=positive,
        default=1.0,
        metavar="S",
        help=f"playback speed of {shown} (1 = real time, default %(default)s)",
    )
    if per_method:
        p.add_argument(
            "--html",
            action="store_true",
            help="also write DIR/report.html: the report with the methods' 3-D animations side by side "
            "on one clock (self-contained, offline)",
        )
        return
    p.add_argument("--html", metavar="FILE.html", help="write a self-contained 3-D animation of the run")
    p.add_argument(
        "--view",
        action="store_true",
        help="play the run in a live meshcat view (prints its URL; replays on Enter in a terminal)",
    )


# ----------------------------------------------------------------------------- reading them back


def load(args: argparse.Namespace) -> Robot:
    """The robot of ``args``; with --tune and a whole-arm --q0, the other joints are
    locked at their --q0 value and ``args.q0`` becomes the tuned joints' start."""
    tune, q0, lock = args.tune, getattr(args, "q0", None), list(args.lock)
    options: dict[str, Any] = {"tune": tune, "allow_mesh_dirs": args.allow_mesh_dir}
    if tune is None or q0 is None or len(q0) == len(tune):
        return load_robot(args.robot, lock=lock, **options)
    names = moving_joint_names(args.robot, allow_mesh_dirs=args.allow_mesh_dir)
    if len(q0) != len(names):
        raise UsageError(
            f"--q0 has {len(q0)} value(s); with --tune give one per tuned joint ({len(tune)}) or one per "
            f"joint of the URDF ({len(names)}: {shown(', '.join(names))})"
        )
    start = dict(zip(names, q0))
    given = set()
    for entry in lock:
        name, _, value = entry.partition("=")
        given.add(name)
        try:
            differs = name in start and name not in tune and (number_text(value) if value else 0.0) != start[name]
        except ValueError:
            continue  # load_robot says what is wrong with it
        if differs:
            raise UsageError(
                f"joint '{shown(name)}' is locked at {shown(value or 0)} by --lock but at {start[name]:g} by --q0; "
                "give one value"
            )
    lock += [f"{n}={start[n]!r}" for n in names if n not in tune and n not in given]
    robot = load_robot(args.robot, lock=lock, **options)
    args.q0 = [start[n] for n in robot.joint_names]
    return robot


#: Options of Methods 3/4 only: (option, attribute, the methods it applies to).
_METHOD_OPTIONS = (
    ("--alpha", "alpha", (4,)),
    ("--uniform", "uniform", (3, 4)),
    ("--per-joint", "per_joint", (3, 4)),
    ("--min-bandwidth", "min_bandwidth", (3, 4)),
    ("--floor-damping", "floor_damping", (3, 4)),
    ("--certified", "certified", (3, 4)),
)


def warn_ignored_options(args: argparse.Namespace) -> None:
    """A warning for the options given to a method that ignores them (``--method 1 --alpha 2``)."""
    method = getattr(args, "method", None)  # None: pdg compare, every method runs
    if method is None:
        return
    ignored = [
        f"{flag} (Method{'s' if len(methods) > 1 else ''} {'/'.join(map(str, methods))} only)"
        for flag, name, methods in _METHOD_OPTIONS
        if getattr(args, name) not in (None, False) and method not in methods
    ]
    if ignored:
        warnings.warn(
            PdgWarning(
                f"{', '.join(ignored)} {'does' if len(ignored) == 1 else 'do'} not apply to Method {method}; ignored"
            ),
            stacklevel=2,
        )


def sharing(args: argparse.Namespace) -> bool | None:
    """--per-joint / --uniform, or None: the robot's default (per joint unless closed chain)."""
    if getattr(args, "per_joint", False):
        return True
    return False if args.uniform else None


def rule_of(args: argparse.Namespace, robot: Robot, method: int) -> Rule:
    """The rule ``method`` with the command's options (checked against ``robot``)."""
    rule = rule_for(
        method,
        kp=args.kp if method == 1 or getattr(args, "method", None) is not None else None,
        kd=args.kd if method == 2 or getattr(args, "method", None) is not None else None,
        alpha=DEFAULT_ALPHA if args.alpha is None else args.alpha,
        eq45=args.eq45 if method == 1 or getattr(args, "method", None) is not None else False,
        per_joint=sharing(args),
        min_bandwidth=DEFAULT_MIN_BANDWIDTH if args.min_bandwidth is None else args.min_bandwidth,
        floor_damping=DEFAULT_FLOOR_DAMPING if args.floor_damping is None else args.floor_damping,
        certified=getattr(args, "certified", False) and method in (3, 4),
        robot=robot,
    )
    rule.check(robot)
    return rule


def check_gravity(args: argparse.Namespace, robot: Robot) -> None:
    """--gravity paper only where the paper printed a G (checked before anything runs)."""
    if getattr(args, "gravity", "model") == "paper":
        from ..paper import printed_gravity

        printed_gravity(robot)


def bounds_of(args: argparse.Namespace, robot: Robot) -> DynamicsBounds:
    """The robot's bounds with the command's --samples, --seed, --no-refine, --gravity,
    --certify (or --certified, which needs the certificate)."""
    dynamics = None
    if getattr(args, "gravity", "model") == "paper":
        from ..paper import printed_gravity

        dynamics = printed_gravity(robot)
    with phase_bars(args, robot.name) as update:
        certify = getattr(args, "certify", False) or getattr(args, "certified", False)
        return compute_bounds(
            robot,
            samples=args.samples,
            seed=args.seed,
            refine=not args.no_refine,
            progress=update,
            dynamics=dynamics,
            certify=certify_options(args) if certify else False,
        )


def certify_options(args: argparse.Namespace) -> CertifyOptions:
    """The certificate's --certify-tolerance, --certify-floor and --certify-max-cells."""
    return CertifyOptions(
        tolerance=getattr(args, "certify_tolerance", DEFAULT_TOLERANCE),
        floor=getattr(args, "certify_floor", DEFAULT_FLOOR),
        max_cells=getattr(args, "certify_max_cells", DEFAULT_MAX_CELLS),
    )


#: Units of compute_bounds' progress phases in the bars.
_PHASE_UNITS = {"sampling": "conf", "refining": "start", "certifying": "cell"}


@contextmanager
def phase_bars(args: argparse.Namespace, name: str) -> Iterator[Callable[[str, int, int], None] | None]:
    """One bar per phase of compute_bounds (sampling, refining, certifying) on stderr,
    unless --json or --quiet; each shown only past one second (:func:`_bar`)."""
    if args.json or args.quiet:
        yield None
        return
    bars: dict[str, Any] = {}

    def update(phase: str, done: int, total: int) -> None:
        if phase not in bars:
            for bar in bars.values():
                bar.close()
            bars[phase] = _bar(total=total, desc=f"{phase} {name}", unit=_PHASE_UNITS.get(phase, "it"))
        bar = bars[phase]
        bar.total = total  # the certificate's budget shrinks to what it took at the end
        bar.update(done - bar.n)

    try:
        yield update
    finally:
        for bar in bars.values():
            bar.close()


@contextmanager
def progress_bar(
    args: argparse.Namespace, *, total: int, desc: str, unit: str = "conf", grows: bool = False
) -> Iterator[Progress]:
    """A bar on stderr, unless --json or --quiet; shown only past one second (:func:`_bar`).
    ``grows``: ``total`` is the usual count, not the most: more moves the bar's end with it
    (a bar never shows more done than its total)."""
    if args.json or args.quiet:
        yield None
        return
    bar = _bar(total=total, desc=desc, unit=unit)

    def update(count: int) -> None:
        if bar.n + count > bar.total:
            bar.total = bar.n + count
            if hasattr(bar, "refresh"):  # a tqdm bar redraws; plain lines show the total next time
                bar.refresh()
        bar.update(count)

    try:
        yield update if grows else bar.update
    finally:
        bar.close()


#: Seconds before progress is shown at all (a quick command shows none).
PROGRESS_DELAY = 1.0
#: Seconds between two plain progress lines (stderr not a terminal: a log, a pipe).
PLAIN_INTERVAL = 10.0


def _bar(*, total: int, desc: str, unit: str) -> Any:
    """A tqdm bar when stderr is a terminal; else :class:`PlainProgress` lines, since a
    bar's carriage-return updates would fill a log with one line per redraw."""
    isatty = getattr(sys.stderr, "isatty", None)
    if callable(isatty) and isatty():
        from tqdm import tqdm

        return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, delay=PROGRESS_DELAY, leave=False)
    return PlainProgress(total=total, desc=desc, unit=unit)


class PlainProgress:
    """Progress as plain lines on stderr (``sweeping planar2: 40/99 cell (40 %)``): the
    first after :data:`PROGRESS_DELAY`, then at most one per :data:`PLAIN_INTERVAL`, and a
    last one when the work completes after any was shown. ``n`` and ``total`` as tqdm's."""

    def __init__(self, *, total: int, desc: str, unit: str) -> None:
        self.total, self.n, self.desc, self.unit = total, 0, desc, unit
        self._began = time.monotonic()
        self._last: float | None = None
        self._finished = False

    def update(self, count: int = 1) -> None:
        self.n += count
        now = time.monotonic()
        due = now - self._began >= PROGRESS_DELAY and (self._last is None or now - self._last >= PLAIN_INTERVAL)
        finished = self._last is not None and self.total and self.n >= self.total and not self._finished
        if due or finished:
            self._finished = bool(self.total) and self.n >= self.total
            self._line(now)

    def _line(self, now: float) -> None:
        self._last = now
        share = f" ({100 * self.n / self.total:.0f} %)" if self.total else ""
        print(f"{self.desc}: {self.n}/{self.total} {self.unit}{share}", file=sys.stderr, flush=True)

    def close(self) -> None:
        """Nothing left to draw: the lines are already in the log."""


def steps_bar(args: argparse.Namespace, steps: int, runs: int, desc: str) -> Any:
    return progress_bar(args, total=runs * steps, desc=desc, unit="step")


def fmt_vec(values: Any) -> str:
    return "(" + ", ".join(f"{float(v):.5g}" for v in values) + ")"


#: The ramp search's progress bar length: its usual number of runs (the bar grows when it
#: makes more).
_RAMP_RUNS_SHOWN = 6


def auto_ramp(
    args: argparse.Namespace,
    robot: Robot,
    gains: Gains,
    qd: Any,
    q0: Any,
    dt: float,
    bounds: DynamicsBounds | None = None,
) -> RampSearch:
    """--ramp auto: :func:`pdg_pin.analysis.ramp.shortest_ramp` for the command's task, drives and
    numerics (with the robot's bounds: runs that fit end once their tail is bounded), with a
    progress bar of its runs that never passes its total."""
    from ..analysis.ramp import shortest_ramp

    with progress_bar(
        args, total=_RAMP_RUNS_SHOWN, desc=f"ramp search on {robot.name}", unit="run", grows=True
    ) as advance:
        return shortest_ramp(
            robot,
            gains,
            qd=qd,
            q0=q0,
            effort_limit=args.effort_limit,
            duration=args.duration,
            dt=dt,
            scheme=args.scheme,
            control_period=args.control_period,
            progress=advance,
            bounds=bounds,
        )
