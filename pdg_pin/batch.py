"""Many closed-loop runs at once: :func:`simulate_batch`.

Sweeps over starts, set points or gains of one open chain, same scheme as
:func:`pdg_pin.simulation.simulate` (``"semi-implicit"``): each step of all rollouts is one
call of Pinocchio's ``abaInParallel`` over a ``ModelPool``. A closed chain's step is a
Newton projection per rollout (no parallel algorithm for it), so its batch runs
:func:`pdg_pin.simulation.simulate` once per rollout.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any, cast

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from .controller import Controller
from .dynamics import default_threads
from .exceptions import InputError, SimulationDiverged
from .limits import DEFAULT_BATCH_MEMORY, check_batch_memory
from .robot import Robot
from .simulation import (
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
from .steppers import CHECK_EVERY, DEFAULT_SCHEME, is_vector_space, stepping_model
from .trajectory import Trajectory
from .tuning import Gains
from .validation import (
    count,
    gain_vectors,
    joint_target,
    progress_argument,
    real_array,
    robot_argument,
    time_grid,
)

#: simulate_batch measures both of its thread counts (see :class:`_ThreadChoice`) with
#: probes this many steps long (6-15 ms of a 64-rollout ur5 batch: longer than the
#: scheduler's time slice, so one preemption does not decide) ...
PROBE_STEPS = 64
#: ... and re-measures the one it is not using every this many chunks: probes are ~3 %
#: of the steps, and a change of the machine's load is followed within ~2000 steps.
REPROBE_EVERY = 8
#: Most threads a caller may ask of simulate_batch (each holds a model and data copy).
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
    :func:`simulate` (``"semi-implicit"``), each step of all rollouts in one call of
    Pinocchio's ``abaInParallel`` over a ``ModelPool``.

    Args:
        robot: a :class:`pdg_pin.robot.Robot`.
        gains: one Gains for every rollout, or a sequence of B Gains.
        qd, q0, qdot0: shape (n,) (shared) or (B, n) (one row per rollout).
        duration, dt: as in :func:`simulate`.
        num_threads: most threads of ``abaInParallel`` (default None: the machine's
            cores, at most 8); the run measures this many against one and steps with
            the faster (see :class:`_ThreadChoice`), and the torque traces use it.
        progress: called with the number of steps done (of the whole batch).
        max_memory: most bytes the batch's trajectories may take (default
            :data:`pdg_pin.limits.DEFAULT_BATCH_MEMORY`, 4 GiB), estimated before
            anything is allocated (:func:`pdg_pin.limits.batch_memory`).

    Raises:
        InputError: bad arguments, or trajectories that would need more than
            ``max_memory``.

    Returns:
        B trajectories, identical (to rounding) to B calls of :func:`simulate`; each
        one's ``tau`` is computed when first read (:class:`Trajectory`).

    Rollouts sharing the same Kd share one stepping model (the implicit damping sits in
    its armature); rollouts with different Kd are stepped in one parallel call per
    distinct Kd.
    """
    robot_argument(robot)
    progress_argument(progress)
    steps = time_grid(dt, duration)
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
            raise InputError(f"{{parameter}} has {array.shape[0]} rows but the batch has {batch}; give 1 or {batch}",
                             parameter=what, expected=batch, got=array.shape[0])
        return np.array([check(robot, row, what) for row in np.broadcast_to(array, (batch, array.shape[1]))])

    # Targets and starts get simulate's checks (magnitude, a warning outside the limits).
    x_d, x_0 = per_rollout("qd", joint_target), per_rollout("q0", joint_target)
    v_0 = per_rollout("qdot0", lambda r, row, what: r.vector(row, what))
    if gain_list is not None and len(gain_list) != batch:
        raise InputError(f"{len(gain_list)} gains for a batch of {batch}; give one Gains or {batch}",
                         parameter="gains", expected=batch, got=len(gain_list))
    rollout_gains: list[Gains] = gain_list if gain_list is not None else [cast(Gains, gains)] * batch
    if robot.is_closed_chain:  # no parallel step for a projection: one run after the other
        return _one_by_one(robot, rollout_gains, x_d, x_0, v_0, duration=duration, dt=dt,
                           progress=progress, check_stability=check_stability)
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

    # Rollouts grouped by Kd and stored group after group (``order``), so that each
    # group's rows of a step are one contiguous block the stepper reads and writes in place.
    groups: dict[bytes, list[int]] = {}
    for b in range(batch):
        groups.setdefault(kd[b].tobytes(), []).append(b)
    order = np.array([b for idx in groups.values() for b in idx])
    q_traj = np.empty((steps + 1, batch, model.nq))
    w_traj = np.empty((steps + 1, batch, model.nv))  # w = dt qdot, divided by dt at the end
    q_traj[0], w_traj[0] = q_conf[order], v_0[order] * dt
    steppers, start = [], 0
    for idx in groups.values():
        rows = slice(start, start + len(idx))
        steppers.append((rows, _BatchStepper(model, kp[idx], kd[idx[0]], qd_conf[idx], dt, threads)))
        start += len(idx)
    choice = _ThreadChoice(threads)
    done = 0
    with np.errstate(over="ignore", invalid="ignore"):
        while done < steps:
            n_threads, longest = choice.next()
            chunk = min(longest, steps - done)
            began = time.perf_counter()
            for k in range(done, done + chunk):
                for rows, stepper in steppers:
                    stepper.step(q_traj[k, rows], w_traj[k, rows], q_traj[k + 1, rows], w_traj[k + 1, rows],
                                 n_threads)
            choice.record(n_threads, chunk, time.perf_counter() - began)
            first, done = done + 1, done + chunk
            bad = _first_bad_row(q_traj[first : done + 1].reshape(chunk * batch, -1),
                                 w_traj[first : done + 1].reshape(chunk * batch, -1), dt)
            if bad is not None:
                row, slot = divmod(bad, batch)
                b = int(order[slot])
                c = controllers[b]
                when = (first + row) * dt
                exc = diverged(when, dt, _advice(robot, c, x_0[b], v_0[b], duration=min(steps * dt, 2 * when)))
                raise SimulationDiverged(f"rollout {b}: {exc}", time=exc.time, suggested_dt=exc.suggested_dt)
            if progress is not None:
                progress(chunk)
    plant = model.copy()  # the torque traces are computed later, from the model as it is now
    slot_of = np.argsort(order)
    result = []
    for b, c in enumerate(controllers):
        # one contiguous copy per rollout: keeping one trajectory does not keep the batch
        q_b = _owned_readonly(q_traj[:, slot_of[b]])
        v_b = _owned_readonly(w_traj[:, slot_of[b]] / dt)
        result.append(trajectory_of(robot, c, q_b, v_b, dt=dt, scheme=DEFAULT_SCHEME, x_0=x_0[b],
                                    threads=threads, gravity_source=plant))
    return result


def _advice(robot: Robot, controller: Controller, x_0: NDArray[np.float64], v_0: NDArray[np.float64], *,
            duration: float) -> Advice:
    """The advice of a rollout's divergence: a suggested dt checked by a run of ``duration``."""
    return Advice(robot.mechanism, controller, (x_0, controller.x_d), DEFAULT_SCHEME,
                  check=lambda candidate: stays_finite(robot, controller, x_0, v_0, scheme=DEFAULT_SCHEME,
                                                       dt=candidate, duration=duration))


def _one_by_one(robot: Robot, gains: Sequence[Gains], x_d: NDArray[np.float64], x_0: NDArray[np.float64],
                v_0: NDArray[np.float64], *, duration: float, dt: float, progress: Callable[[int], None] | None,
                check_stability: bool) -> list[Trajectory]:
    """The batch as one :func:`simulate` per rollout (closed chains)."""
    runs = []
    for b, g in enumerate(gains):
        try:
            runs.append(simulate(robot, g, qd=x_d[b], q0=x_0[b], qdot0=v_0[b], duration=duration, dt=dt,
                                 progress=progress, check_stability=check_stability))
        except SimulationDiverged as exc:
            raise SimulationDiverged(f"rollout {b}: {exc}", time=exc.time, suggested_dt=exc.suggested_dt) from None
    return runs



def _owned_readonly(array: NDArray) -> NDArray[np.float64]:
    """A C-contiguous copy of ``array`` that cannot be made writable again (it owns its
    memory and is marked read-only), for the simulators' own results."""
    owned = np.array(array, order="C")
    owned.flags.writeable = False
    return owned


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
    """Semi-implicit steps of the rollouts sharing one Kd, all in one ``abaInParallel`` call.

    State blocks (one row per rollout): ``q`` (B, nq), ``w = dt qdot`` (B, nv),
    C-contiguous, so that their transposes are the column-major (nq, B) matrices
    Pinocchio reads in place.
    """

    def __init__(self, model: pin.Model, kp: NDArray, kd: NDArray, qd: NDArray, dt: float, threads: int) -> None:
        self._plant = model
        self._model = stepping_model(model, dt, kd, gravity=False)
        self._pool = pin.ModelPool(self._model, threads)
        # Gains as full (B, nv) blocks: a same-shape product is ~2x faster than a broadcast one.
        self._kp, self._kd_dt, self._qd = kp, np.tile(kd / dt, (len(kp), 1)), qd
        self._vector = is_vector_space(model)
        self._error, self._tau, self._tmp, self._dw = (np.empty((len(kp), model.nv)) for _ in range(4))

    def step(self, q: NDArray, w: NDArray, q_next: NDArray, w_next: NDArray, threads: int) -> None:
        """Write the states after one step from (q, w) into (q_next, w_next), with
        ``threads`` (<= the pool's) threads."""
        e, tau, tmp, dw = self._error, self._tau, self._tmp, self._dw
        if self._vector:
            np.subtract(self._qd, q, out=e)
        else:
            e[:] = [pin.difference(self._plant, qb, qdb) for qb, qdb in zip(q, self._qd)]
        np.multiply(self._kp, e, out=tau)
        np.multiply(self._kd_dt, w, out=tmp)
        np.subtract(tau, tmp, out=tau)
        pin.abaInParallel(threads, self._pool, q.T, w.T, tau.T, dw.T)
        np.add(w, dw, out=w_next)
        if self._vector:
            np.add(q, w_next, out=q_next)
        else:
            q_next[:] = [pin.integrate(self._plant, qb, wb) for qb, wb in zip(q, w_next)]


class _ThreadChoice:
    """The faster of ``threads`` threads and one thread for simulate_batch's steps, from
    the measured wall time per step of each.

    Pinocchio's ``abaInParallel`` ends every call (one step of the batch) with a barrier
    of its threads. On a quiet 2-core machine 2 threads stepped a 64-rollout ur5 batch
    1.3-1.5x faster than one; when other jobs hold a core, the barrier waits for the
    descheduled thread every step and 2 threads were slower than one
    (benchmarks/batch_threads.py prints both, and this choice, side by side). After an
    untimed first chunk (thread start, first touch of the trajectory's memory), each
    count is probed for :data:`PROBE_STEPS` steps, the faster one runs, and the other is
    probed again every :data:`REPROBE_EVERY` chunks. The results do not depend on the
    choice: every rollout's ABA is the same arithmetic on any thread.
    """

    def __init__(self, threads: int) -> None:
        self.candidates = (threads, 1) if threads > 1 else (1,)
        self.per_step: dict[int, float] = {}
        self._chunks = 0
        self._warm = False

    def next(self) -> tuple[int, int]:
        """(threads, most steps) of the next chunk."""
        if not self._warm:  # the first chunk starts the threads and touches fresh memory: not timed
            return self.candidates[0], PROBE_STEPS
        for c in self.candidates:
            if c not in self.per_step:
                return c, PROBE_STEPS
        best = min(self.candidates, key=self.per_step.__getitem__)
        self._chunks += 1
        if len(self.candidates) > 1 and self._chunks % REPROBE_EVERY == 0:
            return next(c for c in self.candidates if c != best), PROBE_STEPS
        return best, CHECK_EVERY

    def record(self, threads: int, steps: int, seconds: float) -> None:
        """The wall time of a chunk of ``steps`` steps run with ``threads`` threads."""
        if not self._warm:
            self._warm = True
            return
        self.per_step[threads] = seconds / steps


