"""Many closed-loop runs at once: :func:`simulate_batch`.

Sweeps over starts, set points or gains of one open chain, same scheme as
:func:`pdg_pin.simulation.driver.simulate` (``"semi-implicit"``). The batch is cut into contiguous
shares of rollouts, one per process (the caller's and forked workers, ``num_threads`` in
all), and each process steps its share from start to end: per step, the rollouts of one Kd
are one call of Pinocchio's ``abaInParallel`` on one thread. Whole rollouts per process,
as ``mujoco.rollout`` gives whole rollouts to each thread: no process waits for another
at each step (a barrier per step made 2 threads slower than 1 when another job held a
core), and Pinocchio's bindings hold the GIL, so threads could not step in parallel.
A closed chain's step is a Newton projection per rollout (no parallel algorithm for it),
and a mimic coupling's is the reduced step on its independent joints, so the batch of
any mechanism but a plain tree runs :func:`pdg_pin.simulation.driver.simulate` once per rollout.
"""

from __future__ import annotations

import itertools
import mmap
import multiprocessing
import signal
import sys
import warnings
from collections.abc import Callable, Sequence
from multiprocessing.process import BaseProcess
from typing import Any, cast

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..exceptions import InputError, SimulationDiverged
from ..kernels.dynamics import default_threads, is_vector_space
from ..model.mechanism import TreeMechanism
from ..model.robot import Robot, robot_argument
from ..resources import DEFAULT_BATCH_MEMORY, check_batch_memory
from ..tuning.gains import Gains, gain_vectors
from ..validation import (
    count,
    joint_target,
    progress_argument,
    real_array,
    time_grid,
)
from .controller import Controller
from .driver import (
    DEFAULT_DT,
    DEFAULT_DURATION,
    EXPLODING_COORDINATE,
    EXPLODING_VELOCITY,
    Advice,
    diverged,
    finite_rows,
    simulate,
    stays_finite,
    trajectory_of,
    warn_if_unstable,
)
from .steppers import CHECK_EVERY, DEFAULT_SCHEME, stepping_model
from .trajectory import Trajectory

#: A worker process is forked only for a share of at least this many rollout steps:
#: below it, forking costs what the second core gains (docs/benchmarks.md,
#: ``simulation_vs_mujoco.py (b)``).
MIN_SHARE = 10_000
#: Most rollouts of the workers' shares that get a memory map each (their arrays are then
#: the results, not copied at the end); Linux allows 65530 maps per process by default.
_MAX_MAPS = 8192
#: How often [s] the parent, done with its own share, reports the workers' progress.
_POLL = 0.05
#: The columns of the shared status array: steps done, first diverged step (steps + 1:
#: none) and its slot.
_DONE, _BAD_STEP, _BAD_SLOT = 0, 1, 2
#: Worker processes are forked (cheap, and the batch's buffers are shared memory mapped
#: before the fork) where the platform forks safely: Linux. A forked child must not start
#: an OpenMP team when the parent has one (libgomp's thread pool is not fork-safe: a
#: 2-thread abaInParallel in such a child hangs); a 1-thread call never touches
#: the pool (libgomp's gomp_team_start returns before it), and the workers make only those.
_FORK = multiprocessing.get_context("fork") if sys.platform == "linux" else None
#: Most processes (and torque-trace threads) a caller may ask of simulate_batch.
_MAX_POOL = 256


def simulate_batch(
    robot: Robot,
    gains: Gains | Sequence[Gains],
    *,
    qd: Sequence[float] | NDArray[np.float64],
    q0: Sequence[float] | NDArray[np.float64] | None = None,
    qdot0: Sequence[float] | NDArray[np.float64] | None = None,
    duration: float = DEFAULT_DURATION,
    dt: float = DEFAULT_DT,
    num_threads: int | None = None,
    progress: Callable[[int], None] | None = None,
    check_stability: bool = True,
    max_memory: int = DEFAULT_BATCH_MEMORY,
) -> list[Trajectory]:
    """Many rollouts at once (sweeps over starts, set points or gains), same scheme as
    :func:`simulate` (``"semi-implicit"``), whole rollouts stepped by each of
    ``num_threads`` processes (module docstring).

    Args:
        robot: a :class:`pdg_pin.model.robot.Robot`.
        gains: one Gains for every rollout, or a sequence of B Gains.
        qd, q0, qdot0: shape (n,) (shared) or (B, n) (one row per rollout).
        duration, dt: as in :func:`simulate`.
        num_threads: most processes stepping the batch (default None: the machine's
            cores, at most 8), the caller's included; fewer when a share would be shorter
            than :data:`MIN_SHARE` rollout steps, one off Linux. The torque traces use
            this many threads.
        progress: called with the number of steps done (that every rollout has done)
            since the previous call.
        max_memory: most bytes the batch's trajectories may take (default
            :data:`pdg_pin.resources.DEFAULT_BATCH_MEMORY`, 4 GiB), estimated before
            anything is allocated (:func:`pdg_pin.resources.batch_memory`).

    Returns:
        B trajectories, identical (to rounding) to B calls of :func:`simulate` and
        bitwise identical for any ``num_threads``; each one's ``tau`` is computed when
        first read (:class:`Trajectory`).

    Raises:
        InputError: bad arguments, or trajectories that would need more than
            ``max_memory``.
        SimulationDiverged: naming the first rollout (caller's index) that diverged.

    Rollouts sharing the same Kd share one stepping model (the implicit damping sits in
    its armature); rollouts with different Kd are stepped in one ABA call per distinct Kd.
    """
    robot_argument(robot)
    progress_argument(progress)
    steps = time_grid(dt, duration)
    dt = float(dt)  # checked: a real number (a NumPy float32 would reach Pinocchio as itself)
    model = robot.model
    threads = default_threads() if num_threads is None else count(num_threads, "num_threads", high=_MAX_POOL)
    gain_list = None if isinstance(gains, Gains) else _gain_sequence(gains)
    given = {"qd": _rows(qd, "qd")} | {k: _rows(v, k) for k, v in (("q0", q0), ("qdot0", qdot0)) if v is not None}
    batch = max([r.shape[0] for r in given.values()] + [len(gain_list) if gain_list else 1])
    check_batch_memory(batch, steps, model.nq, model.nv, max_memory=max_memory)  # before any allocation

    def per_rollout(what: str, check: Callable[[Robot, Any, str], NDArray[np.float64]]) -> NDArray[np.float64]:
        if what not in given:
            return np.zeros((batch, robot.n))
        array = given[what]
        if array.shape[0] not in (1, batch):
            raise InputError(
                f"{{parameter}} has {array.shape[0]} rows but the batch has {batch}; give 1 or {batch}",
                parameter=what,
                expected=batch,
                got=array.shape[0],
            )
        return np.array([check(robot, row, what) for row in np.broadcast_to(array, (batch, array.shape[1]))])

    # Targets and starts get simulate's checks (magnitude, a warning outside the limits).
    x_d, x_0 = per_rollout("qd", joint_target), per_rollout("q0", joint_target)
    v_0 = per_rollout("qdot0", lambda r, row, what: r.vector(row, what))
    if gain_list is not None and len(gain_list) != batch:
        raise InputError(
            f"{len(gain_list)} gains for a batch of {batch}; give one Gains or {batch}",
            parameter="gains",
            expected=batch,
            got=len(gain_list),
        )
    rollout_gains: list[Gains] = gain_list if gain_list is not None else [cast(Gains, gains)] * batch
    if not isinstance(robot.mechanism, TreeMechanism):
        # A loop closure's projection or a mimic coupling's reduced step has no parallel
        # ABA form: one run after the other, each by simulate's own stepper.
        return _one_by_one(
            robot,
            rollout_gains,
            x_d,
            x_0,
            v_0,
            duration=duration,
            dt=dt,
            progress=progress,
            check_stability=check_stability,
        )
    vectors = [gain_vectors(robot, g) for g in (gain_list or [gains])]
    kp = np.array([v[0] for v in vectors]) * np.ones((batch, 1))
    kd = np.array([v[1] for v in vectors]) * np.ones((batch, 1))
    mech = robot.mechanism
    qd_conf = np.array([mech.configuration(x) for x in x_d])
    q_conf = np.array([mech.configuration(x) for x in x_0])
    controllers = [Controller(kp[b], kd[b], x_d[b], qd_conf[b], mech.continuous) for b in range(batch)]
    if check_stability:
        for b, c in enumerate(controllers):
            warn_if_unstable(mech, c, (x_0[b], x_d[b]), dt, DEFAULT_SCHEME)

    # Rollouts grouped by Kd and stored group after group (``order``): each group's rows of a
    # step are one contiguous block that one ABA call steps in place.
    groups: dict[bytes, list[int]] = {}
    for b in range(batch):
        groups.setdefault(kd[b].tobytes(), []).append(b)
    order = np.array([b for idx in groups.values() for b in idx])
    spans = list(itertools.pairwise(np.cumsum([0] + [len(idx) for idx in groups.values()])))
    cuts = np.linspace(0, batch, _processes(threads, batch, steps) + 1).round().astype(int)
    shares = [
        _Share(model, lo, hi, spans, kp[order], kd[order], qd_conf[order], dt) for lo, hi in itertools.pairwise(cuts)
    ]
    arrays = _RolloutArrays(int(cuts[1]), batch - int(cuts[1]), steps + 1, model.nq, model.nv)
    q_rows, v_rows = arrays.q, arrays.v
    for slot, b in enumerate(order):
        q_rows[slot][0], v_rows[slot][0] = q_conf[b], v_0[b]
    status = _buffer((len(shares), 3), np.int64, shared=len(shares) > 1)
    status[:, _DONE], status[:, _BAD_STEP], status[:, _BAD_SLOT] = 0, steps + 1, 0
    _run(shares, q_rows, v_rows, status, steps, dt, progress)
    step, slot = min((int(s), int(r)) for s, r in status[:, _BAD_STEP : _BAD_SLOT + 1])
    if step <= steps:
        b = int(order[slot])
        c = controllers[b]
        when = step * dt
        exc = diverged(when, dt, _advice(robot, c, x_0[b], v_0[b], duration=min(steps * dt, 2 * when)))
        raise SimulationDiverged(f"rollout {b}: {exc}", time=exc.time, suggested_dt=exc.suggested_dt)
    plant = model.copy()  # the torque traces are computed later, from the model as it is now
    slot_of = np.argsort(order)
    result = []
    for b, c in enumerate(controllers):
        q_b, v_b = arrays.result(int(slot_of[b]))
        result.append(
            trajectory_of(
                robot, c, q_b, v_b, dt=dt, scheme=DEFAULT_SCHEME, x_0=x_0[b], threads=threads, gravity_source=plant
            )
        )
    return result


def _advice(
    robot: Robot, controller: Controller, x_0: NDArray[np.float64], v_0: NDArray[np.float64], *, duration: float
) -> Advice:
    """The advice of a rollout's divergence: a suggested dt checked by a run of ``duration``."""
    return Advice(
        robot.mechanism,
        controller,
        (x_0, controller.x_d),
        DEFAULT_SCHEME,
        check=lambda candidate: stays_finite(
            robot, controller, x_0, v_0, scheme=DEFAULT_SCHEME, dt=candidate, duration=duration
        ),
    )


def _one_by_one(
    robot: Robot,
    gains: Sequence[Gains],
    x_d: NDArray[np.float64],
    x_0: NDArray[np.float64],
    v_0: NDArray[np.float64],
    *,
    duration: float,
    dt: float,
    progress: Callable[[int], None] | None,
    check_stability: bool,
) -> list[Trajectory]:
    """The batch as one :func:`simulate` per rollout (closed chains, mimic couplings)."""
    runs = []
    for b, g in enumerate(gains):
        try:
            runs.append(
                simulate(
                    robot,
                    g,
                    qd=x_d[b],
                    q0=x_0[b],
                    qdot0=v_0[b],
                    duration=duration,
                    dt=dt,
                    progress=progress,
                    check_stability=check_stability,
                )
            )
        except SimulationDiverged as exc:
            raise SimulationDiverged(f"rollout {b}: {exc}", time=exc.time, suggested_dt=exc.suggested_dt) from None
    return runs


def _rows(values: Any, what: str) -> NDArray[np.float64]:
    """A batch argument as a (B, n) matrix: a vector (n,) is one row shared by all rollouts."""
    array = real_array(values, what)
    array = array.reshape(1, -1) if array.ndim <= 1 else array  # a scalar: one joint
    if array.ndim != 2 or array.shape[0] == 0:
        raise InputError(f"{what} has shape {array.shape}; give a vector (n,) or a matrix (B, n) with B >= 1")
    return array


def _gain_sequence(gains: Any) -> list:
    """simulate_batch's gains when not one Gains: a non-empty sequence of them."""
    try:
        listed = list(gains)
    except TypeError:
        raise InputError(f"gains must be a Gains or a sequence of Gains, got {type(gains).__name__}") from None
    if not listed:
        raise InputError("gains is an empty sequence; give one Gains or one per rollout")
    return listed


def _first_bad_row(q: NDArray, w: NDArray, dt: float) -> int | None:
    """Index of the first row of (q, w = dt qdot) that is not finite or is exploding, or
    None; one reduction per array when every row is fine (the usual case)."""
    if np.abs(q).max() < EXPLODING_COORDINATE and np.abs(w).max() < EXPLODING_VELOCITY * dt:  # False on NaN
        return None
    ok = finite_rows(q, w / dt)
    return None if ok.all() else int(np.argmax(~ok))


class _BatchStepper:
    """Semi-implicit steps of rollouts sharing one Kd, all in one ``abaInParallel`` call on
    one thread.

    State blocks (one row per rollout): ``q`` (B, nq), ``w = dt qdot`` (B, nv),
    C-contiguous, so that their transposes are the column-major (nq, B) matrices
    Pinocchio reads in place.
    """

    def __init__(self, model: pin.Model, kp: NDArray, kd: NDArray, qd: NDArray, dt: float) -> None:
        self._plant = model
        self._model = stepping_model(model, dt, kd, gravity=False)
        self._pool = pin.ModelPool(self._model, 1)
        # Gains as full (B, nv) blocks: a same-shape product is cheaper than a broadcast one.
        self._kp, self._kd_dt, self._qd = kp, np.tile(kd / dt, (len(kp), 1)), qd
        self._vector = is_vector_space(model)
        self._error, self._tau, self._tmp, self._dw = (np.empty((len(kp), model.nv)) for _ in range(4))

    def step(self, q: NDArray, w: NDArray, q_next: NDArray, w_next: NDArray) -> None:
        """Write the states after one step from (q, w) into (q_next, w_next)."""
        e, tau, tmp, dw = self._error, self._tau, self._tmp, self._dw
        if self._vector:
            np.subtract(self._qd, q, out=e)
        else:
            e[:] = [pin.difference(self._plant, qb, qdb) for qb, qdb in zip(q, self._qd)]
        np.multiply(self._kp, e, out=tau)
        np.multiply(self._kd_dt, w, out=tmp)
        np.subtract(tau, tmp, out=tau)
        pin.abaInParallel(1, self._pool, q.T, w.T, tau.T, dw.T)
        np.add(w, dw, out=w_next)
        if self._vector:
            np.add(q, w_next, out=q_next)
        else:
            q_next[:] = [pin.integrate(self._plant, qb, wb) for qb, wb in zip(q, w_next)]


class _Share:
    """The rollouts in slots ``lo:hi`` of the batch (slots: the rollouts in stepping order),
    stepped from start to end by one process.

    The steps run in a ring of :data:`CHECK_EVERY` + 1 states of these rollouts (small
    enough to stay in cache); after each chunk the new rows are copied into each rollout's
    arrays (velocities divided by dt on the way) and checked (one reduction).
    """

    def __init__(
        self,
        model: pin.Model,
        lo: int,
        hi: int,
        spans: Sequence[tuple[int, int]],
        kp: NDArray,
        kd: NDArray,
        qd: NDArray,
        dt: float,
    ) -> None:
        self.lo, self.hi = lo, hi
        size = hi - lo
        self._ring_q = np.empty((CHECK_EVERY + 1, size, model.nq))
        self._ring_w = np.empty((CHECK_EVERY + 1, size, model.nv))
        self._groups = []  # (stepper, its rows of each ring state: q views, w views)
        for start, end in spans:  # each Kd group's slots, cut to this share
            a, b = max(start, lo), min(end, hi)
            if a < b:
                rows = slice(a - lo, b - lo)
                stepper = _BatchStepper(model, kp[a:b], kd[a], qd[a:b], dt)
                self._groups.append((stepper, [r[rows] for r in self._ring_q], [r[rows] for r in self._ring_w]))

    def run(
        self,
        q_rows: Sequence[NDArray],
        v_rows: Sequence[NDArray],
        status: NDArray[np.int64],
        index: int,
        steps: int,
        dt: float,
        report: Callable[[], None] | None = None,
    ) -> None:
        """Step every rollout of the share to the end, or to its first divergence (written
        into ``status[index]``), or until another share's divergence is earlier than
        the steps done here (nothing later can come first). ``q_rows[slot]``,
        ``v_rows[slot]``: a rollout's (N, nq) / (N, nv) arrays, row 0 its start."""
        lo, hi, ring_q, ring_w = self.lo, self.hi, self._ring_q, self._ring_w
        q_mine, v_mine = q_rows[lo:hi], v_rows[lo:hi]
        ring_q[0] = [q[0] for q in q_mine]
        ring_w[0] = [v[0] * dt for v in v_mine]
        done = 0
        with np.errstate(over="ignore", invalid="ignore"):  # divergence is detected, not warned
            while done < steps:
                chunk = min(CHECK_EVERY, steps - done)
                for k in range(chunk):
                    for stepper, qs, ws in self._groups:
                        stepper.step(qs[k], ws[k], qs[k + 1], ws[k + 1])
                new_q, new_w = ring_q[1 : chunk + 1], ring_w[1 : chunk + 1]
                rows = slice(done + 1, done + chunk + 1)
                for j, (q, v) in enumerate(zip(q_mine, v_mine)):
                    q[rows] = new_q[:, j]
                    np.divide(new_w[:, j], dt, out=v[rows])
                bad = _first_bad_row(new_q.reshape(-1, new_q.shape[2]), new_w.reshape(-1, new_w.shape[2]), dt)
                if bad is not None:
                    row, slot = divmod(bad, hi - lo)
                    status[index, _BAD_SLOT] = lo + slot
                    status[index, _BAD_STEP] = done + 1 + row
                    return
                ring_q[0], ring_w[0] = ring_q[chunk], ring_w[chunk]
                done += chunk
                status[index, _DONE] = done
                if status[:, _BAD_STEP].min() <= done:
                    return
                if report is not None:
                    report()


def _run(
    shares: Sequence[_Share],
    q_rows: Sequence[NDArray],
    v_rows: Sequence[NDArray],
    status: NDArray[np.int64],
    steps: int,
    dt: float,
    progress: Callable[[int], None] | None,
) -> None:
    """Every share to its end: the first here, each other one in a forked worker process
    (writing into its rollouts' shared rows and ``status``); progress reported as the
    steps that every share has done."""
    reported = 0

    def report() -> None:
        nonlocal reported
        done = int(status[:, _DONE].min())
        if progress is not None and done > reported:
            progress(done - reported)
            reported = done

    fork = _FORK if len(shares) > 1 else None  # _processes() gave one share where nothing forks
    workers = (
        [
            fork.Process(target=_work, args=(share, q_rows, v_rows, status, i, steps, dt), daemon=True)
            for i, share in enumerate(shares)
            if i > 0
        ]
        if fork is not None
        else []
    )
    started: list[BaseProcess] = []
    try:
        for w in workers:
            with warnings.catch_warnings():
                # Python >= 3.12 warns on any fork with threads alive (numpy's BLAS threads
                # always are); a worker runs only numpy and 1-thread Pinocchio calls (above).
                warnings.filterwarnings("ignore", "This process .* is multi-threaded", DeprecationWarning)
                w.start()
            started.append(w)
        shares[0].run(q_rows, v_rows, status, 0, steps, dt, report)
        for w in workers:
            while w.exitcode is None:
                w.join(_POLL)
                report()
    finally:
        for worker in started:
            if worker.exitcode is None:  # the parent raised (e.g. KeyboardInterrupt, a failed fork)
                worker.terminate()
                worker.join()
    failed = [w.exitcode for w in workers if w.exitcode != 0]
    if failed:
        raise RuntimeError(f"a simulate_batch worker process failed (exit code {failed[0]}); its error is on stderr")


def _work(
    share: _Share,
    q_rows: Sequence[NDArray],
    v_rows: Sequence[NDArray],
    status: NDArray[np.int64],
    index: int,
    steps: int,
    dt: float,
) -> None:
    """A worker process's run of its share (Ctrl-C is the parent's to handle)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    share.run(q_rows, v_rows, status, index, steps, dt)


def _processes(threads: int, batch: int, steps: int) -> int:
    """How many processes step the batch: ``threads``, fewer when a share would be shorter
    than :data:`MIN_SHARE`, one where no worker can be forked."""
    if _FORK is None or multiprocessing.current_process().daemon:
        return 1
    return max(1, min(threads, batch, batch * steps // MIN_SHARE))


class _RolloutArrays:
    """The (N, nq) and (N, nv) arrays of each rollout's states, by slot: ``mine`` arrays of
    their own (the caller's share), then ``theirs`` in memory shared with the workers: a
    map per rollout, or rows of one map beyond :data:`_MAX_MAPS` rollouts (copied out at
    the end: keeping one rollout must not keep the batch)."""

    def __init__(self, mine: int, theirs: int, samples: int, nq: int, nv: int) -> None:
        self.q = [np.empty((samples, nq)) for _ in range(mine)]
        self.v = [np.empty((samples, nv)) for _ in range(mine)]
        self._maps: list[mmap.mmap] = []
        self._mine = mine
        if theirs > _MAX_MAPS:
            self.q += list(_buffer((theirs, samples, nq), np.float64, shared=True))
            self.v += list(_buffer((theirs, samples, nv), np.float64, shared=True))
            return
        for _ in range(theirs):
            self._maps.append(mmap.mmap(-1, samples * (nq + nv) * 8))  # anonymous MAP_SHARED
            self.q.append(np.ndarray((samples, nq), np.float64, self._maps[-1]))
            self.v.append(np.ndarray((samples, nv), np.float64, self._maps[-1], offset=samples * nq * 8))

    def result(self, slot: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(q, v) of a slot, read-only all the way down."""
        q, v = self.q[slot], self.v[slot]
        if slot < self._mine:
            q.flags.writeable = v.flags.writeable = False
            return q, v
        if self._maps:  # arrays over a read-only view of the map: no copy, and no way back to writing
            frozen = memoryview(self._maps[slot - self._mine]).toreadonly()
            return (
                np.frombuffer(frozen, np.float64, q.size).reshape(q.shape),
                np.frombuffer(frozen, np.float64, v.size, q.nbytes).reshape(v.shape),
            )
        q, v = np.array(q), np.array(v)
        q.flags.writeable = v.flags.writeable = False
        return q, v


def _buffer(shape: tuple[int, ...], dtype: type, *, shared: bool) -> NDArray:
    """An uninitialised array; in memory shared with forked processes when ``shared``."""
    if not shared:
        return np.empty(shape, dtype)
    size = int(np.prod(shape)) * np.dtype(dtype).itemsize
    return np.frombuffer(mmap.mmap(-1, size), dtype).reshape(shape)  # anonymous MAP_SHARED
