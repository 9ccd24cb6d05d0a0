"""``pdg sweep``: many runs over a grid of model errors and gains, on local processes or Dask."""

from __future__ import annotations

import argparse
import threading
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from ..drives.actuators import effort_limits
from ..exceptions import InputError, PdgWarning, SimulationDiverged
from ..model.robot import Robot
from ..outputs.writing import check_output_dir, staged_outputs
from ..simulation.driver import DEFAULT_DURATION
from ..sweeps import PARAMETERS, SweepResult, check_sweep, grid, parse_params, sweep, write_sweep
from ..sweeps.runner import check_workers
from ..validation import shown, time_grid
from . import _checks
from ._options import (
    Outcome,
    UsageError,
    add_bounds,
    add_common,
    add_effort_limit,
    add_numerics,
    add_out,
    add_robot,
    add_tuning,
    bounds_of,
    check_gravity,
    integer,
    load,
    number,
    positive,
    progress_bar,
    rule_of,
    warn_ignored_options,
)

#: Default of --dask-timeout [s]: how long to wait for a Dask scheduler to answer, and then
#: for its first worker, before giving up (a wrong address otherwise hangs for
#: distributed's default 30 s, a port that accepts but never answers and a scheduler
#: without workers for ever).
DASK_CONNECT_TIMEOUT_S = 10.0
#: Seconds beyond --dask-timeout given to distributed's own timeout before the connection
#: counts as unanswered.
CONNECT_GRACE_S = 2.0
#: A two-parameter grid is printed as a table up to this many columns (wider: see sweep.csv).
TABLE_COLUMNS = 12
#: A final error below this [rad] prints as "<1e-9": what is left of the transient at the
#: end of a run on the exact model (~1e-13 rad after 10 s on planar6), whose digits are
#: rounding and would differ between machines.
AT_REST = 1e-9


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.description = (
        "The controller keeps the nominal model; each cell perturbs the plant or the gains. Parameters: "
        + "; ".join(f"{q.name} ({q.acts_on}: {q.meaning})" for q in PARAMETERS.values())
    )
    add_robot(p)
    add_tuning(p)
    p.add_argument(
        "--param",
        action="append",
        required=True,
        metavar="NAME=START:STOP:COUNT",
        help=f"a swept parameter ({', '.join(PARAMETERS)}): COUNT values from START to STOP, or "
        "NAME=VALUE; repeat for a grid",
    )
    p.add_argument(
        "--qd",
        type=number,
        nargs="+",
        metavar="V",
        help="set point, one value per joint [rad or m] (default: the paper's for its robots)",
    )
    p.add_argument("--q0", type=number, nargs="+", metavar="V", help="start, one value per joint (default zeros)")
    p.add_argument(
        "--duration", type=number, default=DEFAULT_DURATION, help="simulated time per cell [s] (default %(default)s)"
    )
    add_numerics(p)
    p.add_argument("--payload-frame", metavar="FRAME", help="where a payload is attached (default: the last link)")
    add_effort_limit(p, "what effort_excess is measured against (the torque is not clamped)")
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=integer,
        metavar="N",
        help="processes of the local pool (default: the usable cores; at most 2 per core and "
        "200 MiB of available memory each)",
    )
    where.add_argument(
        "--dask-scheduler",
        metavar="ADDRESS",
        help="run the cells on a Dask cluster (tcp://host:8786; needs pdg_pin[dask])",
    )
    p.add_argument(
        "--dask-timeout",
        type=positive,
        default=DASK_CONNECT_TIMEOUT_S,
        metavar="S",
        help="with --dask-scheduler: seconds to wait for the scheduler to answer, then for a worker "
        "(default %(default)g)",
    )
    add_out(p)
    add_bounds(p)
    add_common(p)


@contextmanager
def _as_flags() -> Iterator[None]:
    """The library names the grid ``params``; this command's flag is ``--param``."""
    try:
        yield
    except InputError as exc:
        if exc.parameter != "params":
            raise
        raise UsageError(exc.render(lambda _: "--param")) from None


def _set_point(args: argparse.Namespace, robot: Robot) -> list[float]:
    """--qd, or the paper's set point for the paper's robots (the robustness claim's task)."""
    if args.qd is not None:
        return list(args.qd)
    from ..paper import EXPERIMENTS

    for exp in EXPERIMENTS.values():
        if exp.robot == args.robot and not robot.locked:
            return list(exp.qd)
    paper = sorted({exp.robot for exp in EXPERIMENTS.values()})
    raise UsageError(
        f"--qd is required for {robot.name} (only the paper's robots, {', '.join(paper)}, have a default "
        "set point); give one value per joint"
    )


@contextmanager
def _executor(args: argparse.Namespace) -> Iterator[Any]:
    """The Dask executor of --dask-scheduler (closed afterwards), or None: the local pool."""
    if not args.dask_scheduler:
        yield None
        return
    try:
        from distributed import Client
    except ImportError:
        raise UsageError("--dask-scheduler needs Dask: pip install 'pdg_pin[dask]'") from None
    address, timeout = args.dask_scheduler, float(args.dask_timeout)
    client = _connect(Client, address, timeout)
    with client:
        try:
            client.wait_for_workers(1, timeout=timeout)
        except (TimeoutError, OSError):
            raise UsageError(
                f"the Dask scheduler at {shown(address)} has no workers after {timeout:g} s; start "
                f"some ('dask worker {shown(address)}') or raise --dask-timeout"
            ) from None
        yield client.get_executor(pure=False)  # a cell never repeats: no hashing of its arguments


def _connect(client_class: Any, address: str, timeout: float) -> Any:
    """A Dask client of the scheduler at ``address``, within ``timeout`` seconds. Made in a
    thread of its own: a port that accepts the connection but never answers keeps
    distributed's handshake waiting whatever its own timeout."""
    made: dict[str, Any] = {}

    def attempt() -> None:
        try:
            made["client"] = client_class(address, timeout=timeout)
        except BaseException as exc:  # handed to the caller's thread
            made["error"] = exc

    worker = threading.Thread(target=attempt, name="pdg-dask-connect", daemon=True)
    worker.start()
    worker.join(timeout + CONNECT_GRACE_S)
    if worker.is_alive():
        raise UsageError(
            f"the Dask scheduler at {shown(address)} accepted the connection but did not answer in "
            f"{timeout:g} s; is a Dask scheduler listening there (tcp://host:8786)?"
        )
    error = made.get("error")
    if error is not None:
        if isinstance(error, (OSError, TimeoutError, ValueError)):
            raise UsageError(
                f"cannot reach the Dask scheduler at {shown(address)} ({shown(str(error))}); check "
                "the address or start one with 'dask scheduler'"
            ) from None
        raise error
    return made["client"]


def run(args: argparse.Namespace) -> Outcome:
    # every input and the output directory checked before the bounds are computed
    with _as_flags():
        params = parse_params(args.param)
        cells = grid(params).size
    if args.alpha is not None and "alpha" in params:
        raise UsageError("--alpha and --param alpha=... are both given; give alpha once")
    time_grid(args.dt, args.duration)
    if args.workers is not None:
        check_workers(args.workers, "--workers")
    warn_ignored_options(args)
    check_output_dir(args.out, force=args.force)
    robot = load(args)
    check_gravity(args, robot)
    args.qd = _set_point(args, robot)
    qd, q0 = _checks.targets(args, robot)
    effort_limits(robot, args.effort_limit)  # checked before the bounds
    rule = rule_of(args, robot, args.method)
    with _as_flags():
        check_sweep(robot, rule, params=params, payload_frame=args.payload_frame)
    out = Path(args.out)
    with staged_outputs() as stage:  # the files appear together, or not at all
        staging = stage.directory(out, force=args.force)  # claimed before computing: one run per --out
        bounds = bounds_of(args, robot)
        with (
            _executor(args) as executor,
            progress_bar(args, total=cells, desc=f"sweeping {robot.name}", unit="cell") as update,
            _as_flags(),
        ):
            result = sweep(
                args.robot,
                rule,
                params=params,
                qd=qd,
                q0=q0,
                duration=args.duration,
                dt=args.dt,
                scheme=args.scheme,
                lock=robot.locked,
                allow_mesh_dirs=args.allow_mesh_dir,
                bounds=bounds,
                payload_frame=args.payload_frame,
                effort_limit=args.effort_limit,
                executor=executor,
                workers=args.workers,
                progress=update,
            )
        files = write_sweep(result, staging)
    summary = result.summary()
    if summary["diverged"]:
        warnings.warn(
            PdgWarning(f"{summary['diverged']} of {result.size} cells diverged (diverged = 1 in sweep.csv)"),
            stacklevel=2,
        )
    if summary["effort_exceeded"]:
        warnings.warn(
            PdgWarning(
                f"{summary['effort_exceeded']} of {result.size} cells exceed the effort limits "
                "(effort_excess > 0 in sweep.csv)"
            ),
            stacklevel=2,
        )
    if not args.json:
        print_sweep(result, files, out)
    data: dict[str, Any] = {
        "robot": result.robot,
        "method": result.method,
        "out": str(out),
        "files": files,
        "parameters": {name: list(axis) for name, axis in zip(result.parameters, result.axes)},
        "shape": list(result.shape),
        "summary": summary,
        "elapsed": result.elapsed,
        "workers": result.workers,
    }
    failure = None
    if summary["diverged"] == result.size:
        failure = SimulationDiverged(
            f"every cell diverged; the files were still written to {out}: lower --dt",
            time=float(np.nanmin(result.divergence_time)),
        )
    return Outcome(data, failure=failure)


def print_sweep(result: SweepResult, files: list[str], out: Path) -> None:
    """The final error over the grid (rows: the first varied parameter) and the static
    prediction beside it, or a line per value of one varied parameter; where the files are."""
    print(
        f"{result.robot}, Method {result.method}: {result.size} cells "
        f"({' x '.join(f'{n} {len(a)}' for n, a in zip(result.parameters, result.axes))}), "
        f"{result.duration:g} s each at dt = {result.dt:g} s"
    )
    varied = [i for i, size in enumerate(result.shape) if size > 1]
    if len(varied) == 1:
        _print_line(result, varied[0])
    elif len(varied) == 2 and result.shape[varied[1]] <= TABLE_COLUMNS:
        _print_grid(result, *varied)
    summary = result.summary()
    print(
        f"  diverged: {summary['diverged']} of {result.size}; over the effort limits: {summary['effort_exceeded']}; "
        f"largest |simulated - predicted| error: {summary['prediction_gap_max']:.3g} rad"
    )
    print(f"  ran on {result.workers} in {result.elapsed:.3g} s")
    print(f"wrote {', '.join(files)} to {out}")


def _print_line(result: SweepResult, p: int) -> None:
    print(
        f"  {result.parameters[p]:>14s}  {'||q~(t_f)||':>11s}  {'||e*||':>11s}  {'overshoot %':>11s}  "
        f"{'peak |tau|':>10s}"
    )
    for i, value in enumerate(result.axes[p]):
        index = np.ravel_multi_index(tuple(i if k == p else 0 for k in range(len(result.shape))), result.shape)
        cell = result.cell(int(index))
        error = cell["final_error"]
        shown = "diverged" if cell["diverged"] else "<1e-9" if 0 < error < AT_REST else f"{error:.4g}"
        print(
            f"  {value:14.4g}  {shown:>11s}  {cell['predicted_error']:11.4g}  "
            f"{cell['overshoot_percent']:11.3g}  {cell['peak_tau']:10.4g}"
        )


def _print_grid(result: SweepResult, rows: int, cols: int) -> None:
    simulated = np.where(result.diverged, np.nan, result.final_error_norm)
    tables = (
        ("final error ||q~(t_f)|| [rad]", simulated),
        ("static prediction ||e*|| [rad]", result.predicted_error_norm),
    )
    for title, values in tables:
        table = values.reshape([s for s in result.shape if s > 1])
        print(f"  {title}, rows {result.parameters[rows]}, columns {result.parameters[cols]}:")
        print("  " + f"{'':>8s}" + "".join(f"{c:>9.4g}" for c in result.axes[cols]))
        for value, row in zip(result.axes[rows], table):
            print("  " + f"{value:>8.4g}" + "".join(_entry(v) for v in row))


def _entry(value: float) -> str:
    """One cell of a printed grid, 9 characters."""
    if np.isnan(value):
        return "      div"
    return f"{'<1e-9':>9s}" if 0 < value < AT_REST else f"{value:9.3g}"
