"""Running the cells of a sweep through a ``concurrent.futures.Executor``: :func:`sweep`.

The request is checked and the nominal bounds computed once, here; each cell then runs
anywhere (:func:`pdg_pin.sweeps.cells.run_cell`). Executors:

- default: a ``ProcessPoolExecutor`` of ``workers`` processes (the usable cores, at most
  :func:`worker_limit`), started with ``forkserver``, each ending itself when the sweep's
  process is gone (:func:`watch_parent`). Not ``fork``: a child forked after its parent ran one of
  Pinocchio's parallel algorithms (OpenMP, GNU libgomp) hangs in its first one
  (``rneaInParallel`` in a forked pool worker never returns), and every cell reads its
  torque through one. Like every non-fork pool, it needs a script to start the sweep
  under ``if __name__ == "__main__":``, since each worker imports the main module;
- Dask: ``distributed.Client(address).get_executor(pure=False)`` (a cell's call is never
  repeated, so Dask's ``pure=True`` default would only spend time hashing it); run the
  workers with ``processes=True, threads_per_worker=1``, the cells are GIL-bound Python
  loops;
- anything else with ``submit`` returning ``concurrent.futures.Future`` (Ray through a
  small adapter, a cluster's executor).

The results come back in cell order whatever order the cells finish in.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import multiprocessing
import os
import threading
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..bounds.compute import DynamicsBounds, compute_bounds
from ..drives.actuators import effort_limits
from ..exceptions import InputError, PdgError, PdgWarning
from ..model.robot import Robot, load_robot
from ..simulation.driver import DEFAULT_DT, DEFAULT_DURATION
from ..simulation.steppers import DEFAULT_SCHEME, SCHEMES
from ..tuning.gains import tune
from ..tuning.rules import Method4, Rule, rule_for
from ..validation import count, joint_target, time_grid
from .cells import CellResult, Task, run_cell, urdf_digest
from .parameters import PARAMETERS, Grid, grid
from .plant import attachment_frame
from .result import SweepResult

#: Most processes of the default pool (each holds a robot and runs one cell at a time): far
#: above any machine's cores, so a typo (``workers=100000``) fails instead of forking thousands.
MAX_WORKERS = 1024
#: Most workers per core of the default pool: a cell is CPU-bound Python, so more
#: processes than cores only share them (and each one costs its memory).
WORKERS_PER_CORE = 2
#: Memory set aside per worker of the default pool [bytes]: a Python process with NumPy,
#: Pinocchio and one robot loaded, with room for its cell's trajectory.
WORKER_MEMORY = 200 * 2**20
#: How often a worker looks whether the process that started the sweep still lives [s].
PARENT_POLL = 0.5
#: The int form's tuning options (:func:`pdg_pin.tuning.rules.rule_for`).
TUNING_OPTIONS = ("kp", "kd", "alpha", "eq45", "per_joint", "min_bandwidth", "floor_damping", "certified")


def sweep(
    robot: str | os.PathLike[str],
    rule: Rule | int,
    *,
    params: Mapping[str, Sequence[float]],
    qd: Sequence[float],
    q0: Sequence[float] | None = None,
    duration: float = DEFAULT_DURATION,
    dt: float = DEFAULT_DT,
    scheme: str = DEFAULT_SCHEME,
    tuning: Mapping[str, Any] | None = None,
    lock: Sequence[str] | dict[str, float] = (),
    package_dirs: Sequence[str] = (),
    allow_mesh_dirs: Sequence[str] = (),
    bounds: DynamicsBounds | None = None,
    payload_frame: str | None = None,
    effort_limit: Sequence[float] | NDArray[np.float64] | None = None,
    executor: concurrent.futures.Executor | None = None,
    workers: int | None = None,
    progress: Callable[[int], None] | None = None,
) -> SweepResult:
    """Simulate ``robot`` tuned by ``rule`` once per cell of the grid ``params``: the
    controller uses the nominal model, the plant a perturbed one.

    Args:
        robot: the robot's spec (a name or a URDF path, as :func:`pdg_pin.load_robot`):
            each worker loads it itself.
        rule: a rule object (``Method4(alpha=1.2)``, ...) or Table 2's method number 1-4
            with the ``tuning`` options, as :func:`pdg_pin.tune`.
        params: {parameter name: values} (:data:`pdg_pin.sweeps.PARAMETERS`: ``alpha``,
            ``kp_scale``, ``mass_scale``, ``payload``, ``gravity_scale``); the cells are
            the full grid in C order.
        qd: set point, joint coordinates [rad or m], shape (n,).
        q0: start, shape (n,) (zeros by default).
        duration, dt, scheme: of each cell's run, as :func:`pdg_pin.simulate`.
        tuning: the int form's options (``kp``, ``kd``, ``alpha``, ``eq45``, ``per_joint``,
            ``min_bandwidth``, ``floor_damping``, ``certified``: see
            :func:`pdg_pin.tuning.rules.rule_for`); refused with a rule object. A swept ``alpha``
            replaces the rule's.
        lock, package_dirs, allow_mesh_dirs: as :func:`pdg_pin.load_robot` (the workers
            get the locked joints with their values, the directories made absolute).
        bounds: the nominal robot's :class:`pdg_pin.DynamicsBounds` (computed with the
            defaults when None).
        payload_frame: the frame a ``payload`` is attached to (default: the last link).
        effort_limit: the actuator limit per tuned joint [N m or N], shape (n,), that the
            cells' ``effort_excess`` is measured against, as
            :func:`pdg_pin.drives.actuators.effort_limits` takes it (None: the URDF's
            ``<limit effort>``; 0: none). It only measures: the cells' torque is not clamped.
        executor: where the cells run (not shut down here); default: a process pool of
            ``workers`` processes, made and shut down by this call.
        workers: the default pool's size (default: the cores this process may use, fewer when
            the memory available is short); only without ``executor``; at most
            :func:`worker_limit` (:data:`WORKERS_PER_CORE` per core, :data:`WORKER_MEMORY` each).
        progress: called with the number of cells finished since the previous call.

    Returns:
        the :class:`SweepResult`, cells in grid order.

    Raises:
        InputError: a bad parameter, value, target, time grid or tuning request (before
            any cell runs); ``alpha`` swept for a rule other than Method 4; a plant
            parameter on a closed chain; both ``executor`` and ``workers``; effort
            limits not one number >= 0 per joint; more workers than :func:`worker_limit`.
        TuningError: the rule lacks a gain it needs.
    """
    time_grid(dt, duration)
    if scheme not in SCHEMES:
        raise InputError(
            f"{{parameter}}: unknown scheme '{scheme}'; choose one of {', '.join(SCHEMES)}",
            parameter="scheme",
            expected=SCHEMES,
            got=scheme,
        )
    if executor is not None and workers is not None:
        raise InputError("{parameter}: give an executor or a number of workers, not both", parameter="workers")
    pool_size = min(usable_cores(), worker_limit()[0]) if workers is None else check_workers(workers)
    spec = _spec(robot)
    dirs = tuple(str(Path(d).expanduser().resolve()) for d in package_dirs)
    mesh_dirs = tuple(str(Path(d).expanduser().resolve()) for d in allow_mesh_dirs)
    nominal = load_robot(spec, lock=lock, package_dirs=dirs, allow_mesh_dirs=mesh_dirs)
    request = check_sweep(nominal, rule, params=params, tuning=tuning, payload_frame=payload_frame)
    limits = effort_limits(nominal, effort_limit)
    cells_grid = request.grid
    x_d = joint_target(nominal, qd, "qd")
    x_0 = np.zeros(len(nominal.actuated_joints)) if q0 is None else joint_target(nominal, q0, "q0")
    if bounds is None:
        bounds = compute_bounds(nominal)
    for cell_rule in _distinct_rules(request.rule, cells_grid):  # the rule's warnings, once each
        tune(nominal, cell_rule, bounds=bounds)
    task = Task(
        robot=spec,
        urdf_sha256=urdf_digest(nominal),
        lock=tuple(nominal.locked.items()),
        package_dirs=dirs,
        allow_mesh_dirs=mesh_dirs,
        rule=request.rule,
        bounds=bounds,
        parameters=cells_grid.names,
        qd=tuple(x_d.tolist()),
        q0=tuple(x_0.tolist()),
        duration=float(duration),
        dt=float(dt),
        scheme=scheme,
        payload_frame=request.payload_frame,
    )
    cells = cells_grid.cells()
    began = time.perf_counter()
    if executor is None:
        context = multiprocessing.get_context("forkserver")
        try:
            with concurrent.futures.ProcessPoolExecutor(
                max_workers=min(pool_size, cells_grid.size),
                mp_context=context,
                initializer=watch_parent,
                initargs=(os.getpid(), PARENT_POLL),
            ) as pool:
                try:
                    results = run_all(pool, task, cells, progress, cancel=False)
                except BaseException:
                    _stop_workers(pool)  # a signal, Ctrl-C, a cell's bug: no waiting for the running cells
                    raise
        except BrokenProcessPool:
            raise PdgError(
                "a worker process of the sweep ended abruptly; a script that runs a sweep must do it "
                'under `if __name__ == "__main__":` (each worker imports the main module), and a '
                "worker may have run out of memory"
            ) from None
        where = f"process pool, {pool_size} worker{'s' if pool_size != 1 else ''}"
    else:
        results = run_all(executor, task, cells, progress)
        where = type(executor).__name__
    elapsed = time.perf_counter() - began
    return _collect(results, task, limits, nominal, cells_grid, cells, elapsed, where)


@dataclass(frozen=True)
class SweepRequest:
    """A sweep's request, checked (:func:`check_sweep`).

    Attributes:
        grid: the cells' :class:`~pdg_pin.sweeps.parameters.Grid`.
        rule: the rule every cell is tuned by (a swept ``alpha`` replaces its own).
        payload_frame: the frame a payload is attached to.
    """

    grid: Grid
    rule: Rule
    payload_frame: str


def check_sweep(
    robot: Robot,
    rule: Rule | int,
    *,
    params: Mapping[str, Sequence[float]],
    tuning: Mapping[str, Any] | None = None,
    payload_frame: str | None = None,
) -> SweepRequest:
    """Check what :func:`sweep` checks of the parameters and the rule, on a loaded robot,
    without computing bounds (a command line checks its whole request first).

    Raises:
        InputError, TuningError: as :func:`sweep`.
    """
    cells_grid = grid(params)
    chosen = _rule(robot, rule, tuning)
    if "alpha" in cells_grid.names and not isinstance(chosen, Method4):
        raise InputError(
            f"{{parameter}}: alpha is Method 4's factor; it does not change the gains of "
            f"{_rule_name(chosen)} (sweep kp_scale instead)",
            parameter="params",
            got="alpha",
        )
    plant_params = [n for n in cells_grid.names if PARAMETERS[n].acts_on == "plant"]
    if robot.is_closed_chain and plant_params:
        raise InputError(
            f"{{parameter}}: {robot.name} is a closed chain; the perturbed plant and its static "
            f"prediction are for open chains: sweep only alpha and kp_scale on it (not "
            f"{', '.join(plant_params)})",
            parameter="params",
            got=tuple(plant_params),
        )
    frame = attachment_frame(robot.model, payload_frame)
    return SweepRequest(cells_grid, chosen, frame)


def _rule(robot: Robot, rule: Rule | int, tuning: Mapping[str, Any] | None) -> Rule:
    """The rule object of ``rule`` (an int with the ``tuning`` options), checked against ``robot``."""
    if isinstance(rule, bool) or not isinstance(rule, (Rule, int, np.integer)):
        raise InputError(
            f"{{parameter}} must be a rule (Method1 ... Method4, Manual) or a method number 1-4, got {rule!r}",
            parameter="rule",
            got=repr(rule),
        )
    if isinstance(rule, (int, np.integer)):
        options = dict(tuning or {})
        unknown = sorted(set(options) - set(TUNING_OPTIONS))
        if unknown:
            raise InputError(
                f"{{parameter}}: unknown option(s) {', '.join(unknown)}; choose from {', '.join(TUNING_OPTIONS)}",
                parameter="tuning",
                got=tuple(unknown),
            )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", PdgWarning)  # tune warns when the sweep starts
            return rule_for(int(rule), robot=robot, **options)
    if tuning:
        raise InputError(
            "{parameter}: options go into the rule object itself (Method4(alpha=...)); give "
            "tuning= only with a method number",
            parameter="tuning",
        )
    rule.check(robot)
    return rule


def _rule_name(rule: Rule) -> str:
    return f"Method {rule.method}" if rule.method is not None else "manual gains"


def _distinct_rules(rule: Rule, cells_grid: Grid) -> list[Rule]:
    """The rule of each distinct swept alpha (the rule itself when alpha is not swept)."""
    alphas = dict(zip(cells_grid.names, cells_grid.axes)).get("alpha")
    if alphas is None:
        return [rule]
    return [dataclasses.replace(rule, alpha=a) for a in sorted(set(alphas))]  # type: ignore[type-var]


def run_all(
    executor: concurrent.futures.Executor,
    task: Task,
    cells: np.ndarray,
    progress: Callable[[int], None] | None = None,
    *,
    cancel: bool = True,
) -> list[CellResult]:
    """Every cell of ``cells`` (C, P) run on ``executor``, in cell order; ``progress(1)``
    as each finishes. The first cell that raises (a bug, not a divergence) cancels the rest
    (``cancel=False``: the caller stops the executor itself; a ``ProcessPoolExecutor``
    whose workers die while its futures are being cancelled fails in its own thread)."""
    futures = [executor.submit(run_cell, task, tuple(row.tolist())) for row in cells]
    position = {future: i for i, future in enumerate(futures)}
    results: list[CellResult | None] = [None] * len(futures)
    try:
        for future in concurrent.futures.as_completed(futures):
            results[position[future]] = future.result()
            if progress is not None:
                progress(1)
    except BaseException:
        if cancel:
            for future in futures:
                future.cancel()
        raise
    return results  # type: ignore[return-value]


def _stop_workers(pool: concurrent.futures.ProcessPoolExecutor) -> None:
    """End the pool's worker processes now: the pool then fails its pending cells itself
    (BrokenProcessPool, not raised here) and shuts down without waiting for a cell."""
    processes = getattr(pool, "_processes", None) or {}
    for process in list(processes.values()):
        try:
            process.terminate()
        except (OSError, AttributeError, ValueError):
            continue


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity, else the CPU count)."""
    try:
        return len(os.sched_getaffinity(0)) or 1
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def worker_limit() -> tuple[int, str]:
    """The most workers the default pool may have on this machine, and why: at most
    :data:`WORKERS_PER_CORE` per core this process may run on, and :data:`WORKER_MEMORY`
    each of the memory available (when the system says how much is)."""
    cores = usable_cores()
    by_cores = max(1, WORKERS_PER_CORE * cores)
    available = _available_memory()
    if available is None:
        return by_cores, f"{cores} core{'s' if cores != 1 else ''}, {WORKERS_PER_CORE} workers per core"
    by_memory = max(1, available // WORKER_MEMORY)
    why = (
        f"{cores} core{'s' if cores != 1 else ''} ({WORKERS_PER_CORE} workers per core) and "
        f"{available / 2**30:.3g} GiB of memory available ({WORKER_MEMORY // 2**20} MiB per worker)"
    )
    return int(min(by_cores, by_memory)), why


def _available_memory() -> int | None:
    """Bytes of memory available to new processes (Linux: MemAvailable), or None."""
    try:
        with open("/proc/meminfo", encoding="ascii") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, ValueError, OSError):
        return None


def check_workers(workers: object, what: str = "workers") -> int:
    """``workers`` as the default pool's size: an integer from 1 to :func:`worker_limit`.

    Raises:
        InputError: not an integer, < 1, or more than the machine's cores and memory allow.
    """
    number = count(workers, what, high=MAX_WORKERS)
    limit, why = worker_limit()
    if number > limit:
        raise InputError(
            f"{{parameter}} {number} is more than this machine runs usefully: {why} make room for at "
            f"most {limit}; give {{parameter}} {limit} or fewer (or run on a cluster)",
            parameter=what,
            expected=limit,
            got=number,
        )
    return number


def watch_parent(parent: int, period: float = PARENT_POLL) -> None:
    """A pool worker's initializer: a thread that ends the worker when process ``parent``
    (the one that started the sweep) is gone, so that no worker outlives a killed sweep."""
    watcher = threading.Thread(target=_watch, args=(parent, float(period)), name="pdg-parent-watch", daemon=True)
    watcher.start()


def _watch(parent: int, period: float) -> None:
    while True:
        time.sleep(period)
        if not _running(parent):
            os._exit(1)


def _running(pid: int) -> bool:
    """Whether process ``pid`` exists and is not a zombie (a dead parent not yet reaped)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True  # it exists (EPERM)
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as stat:
            state = stat.read().rpartition(")")[2].split()[0]
    except (OSError, IndexError):
        return True
    return state not in ("Z", "X")


def _spec(robot: str | os.PathLike[str]) -> str:
    """The robot's spec as a worker elsewhere can read it: a URDF path made absolute."""
    if not isinstance(robot, (str, os.PathLike)):
        raise InputError(
            f"{{parameter}} must be a robot's name or URDF path (each worker loads it), got a "
            f"{type(robot).__name__}; pass the name or path it was loaded from, and lock=",
            parameter="robot",
            got=type(robot).__name__,
        )
    text = os.fspath(robot)
    path = Path(text).expanduser()
    looks_like_path = text.endswith(".urdf") or os.sep in text or "/" in text
    return str(path.resolve()) if looks_like_path or path.is_file() else text


def _collect(
    results: list[CellResult],
    task: Task,
    limits: np.ndarray,
    nominal: Robot,
    cells_grid: Grid,
    cells: np.ndarray,
    elapsed: float,
    where: str,
) -> SweepResult:
    def stacked(field: str) -> np.ndarray:
        return np.array([getattr(r, field) for r in results], dtype=float)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return SweepResult(
            robot=nominal.name,
            rule=task.rule,
            joint_names=tuple(nominal.actuated_joints),
            parameters=cells_grid.names,
            axes=cells_grid.axes,
            values=cells,
            qd=np.array(task.qd),
            q0=np.array(task.q0),
            duration=task.duration,
            dt=task.dt,
            scheme=task.scheme,
            payload_frame=task.payload_frame,
            effort_limit=limits,
            diverged=np.array([r.diverged for r in results], dtype=bool),
            divergence_time=stacked("divergence_time"),
            final_error=stacked("final_error"),
            predicted_error=stacked("predicted_error"),
            l2_error=stacked("l2_error"),
            overshoot=stacked("overshoot"),
            peak_tau=stacked("peak_tau"),
            kp=stacked("kp"),
            kd=stacked("kd"),
            elapsed=elapsed,
            workers=where,
        )
