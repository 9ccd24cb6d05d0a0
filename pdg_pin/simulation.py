"""Closed-loop PD+G simulation on Pinocchio's ABA: :func:`simulate`, :func:`simulate_batch`.

The plant is the robot's rigid-body dynamics ``M(q) qddot + C(q, qdot) qdot + G(q) = tau``
(eq. 1), solved for ``qddot`` by Pinocchio's articulated-body algorithm (ABA). The
controller is the PD+G law of eq. (9)::

    tau = Kp (qd - q) - Kd qdot + G_c(q)

with ``qd - q`` computed by ``pin.difference`` (continuous joints wrap) and ``G_c`` the
gravity torque of the *controller's* model: the plant's own by default, or another model
(``gravity_model=``: a payload or a mass error the controller does not know about).

Integration schemes (``scheme=``)
---------------------------------
``"semi-implicit"`` (default): semi-implicit Euler with the damping treated implicitly,
one ABA call per step::

    (M(q_k) + dt Kd) a_k = Kp (qd - q_k) - Kd qdot_k - C(q_k, qdot_k) qdot_k + G_c(q_k) - G(q_k)
    qdot_{k+1} = qdot_k + dt a_k,    q_{k+1} = q_k (+) dt qdot_{k+1}

Pinocchio's ABA solves ``(M + diag(armature)) a = tau - h``, so a model copy whose
armature is raised by ``dt Kd`` does the implicit solve in the same single call. The
damping part is unconditionally stable (Method 1 with eq. 29 gives Kd in the thousands on
planar6); the stiffness part is stable for ``dt sqrt(lambda_max(M^-1 Kp)) < 2``.
To spend one Python call per step on the dynamics and little else, the step runs in
scaled variables: ``w = dt qdot`` (the position increment of a step), on a model copy
whose inertias are divided by ``dt^2`` (armature ``Kd / dt``, gravity multiplied by
``dt^2``): the ABA of that model returns ``w_{k+1} - w_k`` directly, with ``tau`` in
true units. When the controller's G is the plant's, ``G_c - G = 0`` exactly and the
model copy is gravity-free (no gravity call at all in the loop).
Measured against a DOP853 reference (tests/test_simulation.py, README): the metrics of
the paper's 8 runs are within 0.1 % at dt = 1e-3.

``"rk4"``: classical Runge-Kutta 4 on (q, qdot), four ABA calls per step, more
accurate (< 0.01 %) but 4-5x slower, and explicit in the damping too (stable for
``dt lambda_max(M^-1 Kd) < 2.78`` and ``dt sqrt(lambda_max(M^-1 Kp)) < 2.83``).

Closed chains
-------------
A robot with loop closures (``robot.is_closed_chain``, e.g. the four-bar) is dispatched
at the top of :func:`simulate` to :func:`pdg_pin.closed_chain.simulate_closed_chain`:
PD+G on the actuated joints in reduced coordinates with a Newton projection of the
passive joints onto the closure every step (same schemes), returned as a
:class:`Trajectory` whose ``x``, ``tau``, ``qd``, ``q0`` list the actuated joints and
whose ``q``, ``qdot`` are the full assembled configurations. Open trees get their
plant step from :func:`_plant_for` (one of the schemes above).
"""

from __future__ import annotations

import math
import os
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any, Protocol

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ._frozen import ReadOnlyArrays, readonly
from .dynamics import mass_matrix
from .exceptions import InputError, PdgWarning, SimulationDiverged
from .validation import MAX_COORDINATE, count, gain_vectors, joint_target, time_grid

SCHEMES = ("semi-implicit", "rk4")
DEFAULT_SCHEME = "semi-implicit"
DEFAULT_DURATION = 10.0  # [s], the paper's runs (Section IV)
DEFAULT_DT = 1e-3  # [s], 1 kHz, a usual joint-control rate
#: Steps between two divergence checks (and progress reports): cheap enough to be
#: invisible (one vectorised check per chunk), early enough to stop within 0.25 s at 1 kHz.
CHECK_EVERY = 256
#: A joint velocity beyond this [rad/s or m/s] is an exploding state, not a motion: no
#: arm joint exceeds ~50 rad/s, and a numerical instability grows exponentially, so it
#: crosses any such threshold within a few steps of leaving the physical range.
EXPLODING_VELOCITY = 1e4
#: A configuration coordinate beyond this [rad or m] is an exploding state as well: ten
#: times the largest target or start accepted (validation.MAX_COORDINATE).
EXPLODING_COORDINATE = 10 * MAX_COORDINATE
#: Stability limits of the schemes on the linearised loop (eigenvalues of M^-1 K):
#: symplectic Euler is stable for dt omega < 2; RK4's region reaches 2.785 on the
#: negative real axis and 2.828 on the imaginary axis.
_STIFFNESS_LIMIT = {"semi-implicit": 2.0, "rk4": 2.828}
_DAMPING_LIMIT = {"semi-implicit": math.inf, "rk4": 2.785}
#: The suggested dt keeps this fraction of the stability limit, for the variation of
#: M(q) along the motion that the check at q0 and qd does not see.
_DT_SAFETY = 0.5
#: Threads of Pinocchio's parallel algorithms (the machine's cores, at most this many).
_MAX_THREADS = 8
#: simulate_batch measures both of its thread counts (see :class:`_ThreadChoice`) with
#: probes this many steps long (6-15 ms of a 64-rollout ur5 batch: longer than the
#: scheduler's time slice, so one preemption does not decide) ...
PROBE_STEPS = 64
#: ... and re-measures the one it is not using every this many chunks: probes are ~3 %
#: of the steps, and a change of the machine's load is followed within ~2000 steps.
REPROBE_EVERY = 8
#: Most threads a caller may ask of simulate_batch (each holds a model and data copy).
_MAX_POOL = 256


#: Trajectory's pickled state says so instead of storing ``x`` when it is ``q``'s array.
_X_IS_Q = "same array as q"


def _owned_readonly(array: NDArray) -> NDArray[np.float64]:
    """A C-contiguous copy of ``array`` that cannot be made writable again (it owns its
    memory and is marked read-only), for the simulators' own results."""
    owned = np.array(array, order="C")
    owned.flags.writeable = False
    return owned


def _same_memory(a: NDArray, b: NDArray) -> bool:
    """True when ``a`` and ``b`` view the very same elements (same start, shape, strides)."""
    return (a.shape == b.shape and a.strides == b.strides
            and a.__array_interface__["data"][0] == b.__array_interface__["data"][0])


class _ComputedOnRead:
    """A dataclass field that may be given as a zero-argument callable: the callable is
    called on the first read and its result kept in place of it (the instance stays
    frozen to its users: assigning the attribute still raises).

    Until then ``vars(instance)`` holds the callable. Threads reading it at once may
    each compute it (equal values); the class itself has no such attribute (a required
    dataclass field has no default).
    """

    def __set_name__(self, owner, name: str) -> None:
        self._name = name

    def __get__(self, obj, objtype=None):
        if obj is None:  # the class attribute: no default, the field is required
            raise AttributeError(self._name)
        value = obj.__dict__[self._name]
        if callable(value):
            value = readonly(value())
            obj.__dict__[self._name] = value
        return value

    def __set__(self, obj, value) -> None:  # reached only from the dataclass __init__
        obj.__dict__[self._name] = readonly(value)


@dataclass(frozen=True, eq=False)
class Trajectory(ReadOnlyArrays):
    """A simulated closed-loop run, sampled every ``dt`` from t = 0 to ``duration``.

    Attributes:
        t: sample times [s], shape (N,), N = steps + 1.
        q: Pinocchio configurations, shape (N, nq).
        qdot: joint velocities [rad/s or m/s], shape (N, nv).
        tau: applied torque [N m or N], shape (N, nv): the PD+G law including the
            controller's gravity compensation, evaluated at each recorded state
            (q_k, qdot_k), i.e. what a controller sampling every dt outputs. (The
            semi-implicit step takes the damping at qdot_{k+1}; the O(dt) difference is
            inside the accuracy measured against DOP853.) The simulators compute it on
            the first read of ``tau`` (one gravity evaluation per sample, 20-45 % of a
            batch's time), so a sweep that reads only states does not pay for it; the
            constructor takes an array or a zero-argument callable returning one.
        x: joint coordinates of ``q`` [rad or m], shape (N, n) (equal to ``q`` without
            continuous joints).
        qd: the set point, joint coordinates, shape (n,).
        q0: the initial joint coordinates, shape (n,).
        continuous: per joint, True for a continuous joint (errors wrap to (-pi, pi]).
        joint_names: the n joints.
        robot: name of the robot.
        dt: time step [s].
        scheme: integration scheme (see :data:`SCHEMES`).
        closure_error: a closed chain's loop-closure violation after each step [m],
            shape (N,) (see :func:`pdg_pin.closed_chain.simulate_closed_chain`); None for
            an open chain.
    """

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    qdot: NDArray[np.float64]
    tau: NDArray[np.float64] = _ComputedOnRead()
    x: NDArray[np.float64]
    qd: NDArray[np.float64]
    q0: NDArray[np.float64]
    continuous: NDArray[np.bool_]
    joint_names: tuple[str, ...]
    robot: str
    dt: float
    scheme: str
    closure_error: NDArray[np.float64] | None = None

    def __getstate__(self) -> dict[str, Any]:
        """Pickled (and deep-copied) with the torque trace computed, and ``x`` stored once
        when it is ``q``'s array."""
        state = {**self.__dict__, "tau": self.tau}
        if _same_memory(self.x, self.q):
            state["x"] = _X_IS_Q
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        if isinstance(state.get("x"), str) and state["x"] == _X_IS_Q:
            state = {**state, "x": state["q"]}
        super().__setstate__(state)

    @property
    def steps(self) -> int:
        """Number of integration steps (N - 1)."""
        return self.t.size - 1

    @property
    def duration(self) -> float:
        """Simulated time [s]."""
        return float(self.t[-1])

    def error(self, qd: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """Position error qd - x(t) [rad or m], shape (N, n), wrapped on continuous joints.

        Raises:
            InputError: ``qd`` is not n finite numbers.
        """
        target = self.qd if qd is None else _set_point(qd, self.joint_names)
        e = target - self.x
        wrapped = (e + math.pi) % (2 * math.pi) - math.pi
        return np.where(self.continuous, wrapped, e)


@dataclass(frozen=True, eq=False)
class Controller:
    """The PD+G law of eq. (9) for one robot, ready to be evaluated.

    Attributes:
        kp, kd: diagonal gains, shape (nv,).
        qd: set point as a Pinocchio configuration, shape (nq,).
        model: the plant model (for ``pin.difference``).
        gravity_model: the model the controller's G(q) comes from, or None when it is
            the plant's (then G cancels exactly in the closed loop).
    """

    kp: NDArray[np.float64]
    kd: NDArray[np.float64]
    qd: NDArray[np.float64]
    model: pin.Model
    gravity_model: pin.Model | None

    def torque_trajectory(
        self, q: NDArray[np.float64], v: NDArray[np.float64], gravity: NDArray[np.float64] | None = None,
        *, threads: int | None = None,
    ) -> NDArray[np.float64]:
        """tau(t) of the law at recorded states q (N, nq), v (N, nv) -> (N, nv); ``gravity``
        is the controller's G at those states when already computed, else evaluated
        on ``threads`` threads."""
        if _is_vector_space(self.model):
            error = self.qd - q
        else:
            error = np.array([pin.difference(self.model, qk, self.qd) for qk in q])
        if gravity is None:
            gravity = gravity_trajectory(self.gravity_model or self.model, q, threads)
        return self.kp * error - self.kd * v + gravity


class Plant(Protocol):
    """What :func:`simulate` needs of a plant: advance ``steps`` steps from a state.

    ``run`` writes the states after each step into ``q_out[i]``, ``v_out[i]`` (rows
    ``0 .. steps-1``) and may stop early (returning the rows written) if asked by
    ``keep_going`` (called every :data:`CHECK_EVERY` steps with the rows written; it
    raises :class:`SimulationDiverged` itself when the new rows are not finite).
    """

    def run(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        q_out: NDArray[np.float64],
        v_out: NDArray[np.float64],
        keep_going: Callable[[int], bool],
    ) -> int: ...


# ----------------------------------------------------------------------------- public API


def simulate(
    robot,
    gains,
    *,
    qd: Sequence[float] | NDArray[np.float64],
    q0: Sequence[float] | NDArray[np.float64] | None = None,
    qdot0: Sequence[float] | NDArray[np.float64] | None = None,
    duration: float = DEFAULT_DURATION,
    dt: float = DEFAULT_DT,
    scheme: str = DEFAULT_SCHEME,
    gravity_model: Any = None,
    progress: Callable[[int], None] | None = None,
    check_stability: bool = True,
) -> Trajectory:
    """Simulate the PD+G closed loop of ``robot`` under ``gains`` towards ``qd``.

    Args:
        robot: a :class:`pdg_pin.robot.Robot` (closed chains: see the module docstring).
        gains: a :class:`pdg_pin.tuning.Gains` (kp, kd of shape (n,)).
        qd: set point, joint coordinates [rad or m], shape (n,).
        q0: initial joint coordinates, shape (n,); zeros by default.
        qdot0: initial joint velocities, shape (n,); zeros by default.
        duration: simulated time [s] (rounded to a whole number of steps).
        dt: time step [s].
        scheme: ``"semi-implicit"`` (default) or ``"rk4"``.
        gravity_model: the model the controller's G(q) comes from when it is not the
            plant's: a ``pinocchio.Model`` or a Robot with the same joints.
        progress: called with the number of steps done since the previous call.
        check_stability: warn (PdgWarning) before running when dt is outside the
            scheme's stability region on the linearised loop at q0 and qd (open chains
            only: a closed chain's run is not pre-checked, its divergence is still caught).

    Returns:
        the :class:`Trajectory` of N = steps + 1 samples.

    Raises:
        InputError: a vector of the wrong length or non-finite, dt or duration not
            positive, an unknown scheme, a gravity model of another robot.
        SimulationDiverged: the state left the finite range (with the time and a
            suggested dt); no partial result is returned.
    """
    steps = _steps(duration, dt)
    if scheme not in SCHEMES:
        raise InputError(f"unknown scheme '{scheme}'; choose one of {', '.join(SCHEMES)}")
    if getattr(robot, "is_closed_chain", False):  # reduced coordinates + closure projection
        return _simulate_closed_chain(robot, gains, qd=qd, q0=q0, qdot0=qdot0, duration=duration, dt=dt,
                                      scheme=scheme, gravity_model=gravity_model, progress=progress)
    model = robot.model
    x_d = joint_target(robot, qd, "qd")
    x_0 = np.zeros(robot.n) if q0 is None else joint_target(robot, q0, "q0")
    v_0 = np.zeros(robot.n) if qdot0 is None else robot.vector(qdot0, "qdot0")
    kp, kd = gain_vectors(robot, gains)
    controller = Controller(kp, kd, robot.configuration(x_d), model, _gravity_model(gravity_model, model))
    q_start = robot.configuration(x_0)
    if check_stability:
        _warn_if_unstable(model, controller, (q_start, controller.qd), dt, scheme)

    plant = _plant_for(controller, dt=dt, scheme=scheme)
    q_traj = np.empty((steps + 1, model.nq))
    v_traj = np.empty((steps + 1, model.nv))
    q_traj[0], v_traj[0] = q_start, v_0
    checker = _DivergenceCheck(q_traj, v_traj, controller, dt, scheme, progress)
    with np.errstate(over="ignore", invalid="ignore"):  # divergence is detected, not warned
        done = plant.run(q_start.copy(), v_0.copy(), q_traj[1:], v_traj[1:], checker)
    checker(done)  # the last, partial chunk
    q_traj.flags.writeable = v_traj.flags.writeable = False  # the results' own memory, never changed again
    snapshot = replace(controller, model=model.copy(),  # the trace is computed later, from the models as they are now
                       gravity_model=None if controller.gravity_model is None else controller.gravity_model.copy())
    return Trajectory(
        t=np.arange(steps + 1) * dt,
        q=q_traj,
        qdot=v_traj,
        tau=_TorqueTrace(snapshot, q_traj, v_traj),
        x=_coordinates(robot, q_traj),
        qd=x_d,
        q0=x_0,
        continuous=np.array([kind == "continuous" for kind in robot.joint_types]),
        joint_names=tuple(robot.joint_names),
        robot=robot.name,
        dt=float(dt),
        scheme=scheme,
    )


def _simulate_closed_chain(robot, gains, *, qd, q0, qdot0, duration, dt, scheme, gravity_model, progress):
    """A closed chain's run (:func:`pdg_pin.closed_chain.simulate_closed_chain`) as a
    :class:`Trajectory` of its actuated joints (``q``, ``qdot`` full; ``x``, ``tau`` (N, n_a))."""
    from .closed_chain import simulate_closed_chain

    if gravity_model is not None:
        raise InputError(f"{robot.name} is a closed chain: a separate gravity model is not supported")
    x_d = joint_target(robot, qd, "qd")
    q_start = np.zeros(len(robot.actuated_joints)) if q0 is None else joint_target(robot, q0, "q0")
    return simulate_closed_chain(robot, gains, qd=x_d, q0=q_start, qdot0=qdot0, duration=duration, dt=dt,
                                 scheme=scheme, progress=progress)


def simulate_batch(
    robot,
    gains,
    *,
    qd: Sequence[float] | NDArray[np.float64],
    q0: Sequence[float] | NDArray[np.float64] | None = None,
    qdot0: Sequence[float] | NDArray[np.float64] | None = None,
    duration: float = DEFAULT_DURATION,
    dt: float = DEFAULT_DT,
    num_threads: int | None = None,
    progress: Callable[[int], None] | None = None,
    check_stability: bool = True,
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

    Returns:
        B trajectories, identical (to rounding) to B calls of :func:`simulate`; each
        one's ``tau`` is computed when first read (:class:`Trajectory`).

    Rollouts sharing the same Kd share one stepping model (the implicit damping sits in
    its armature); rollouts with different Kd are stepped in one parallel call per
    distinct Kd.
    """
    steps = _steps(duration, dt)
    if getattr(robot, "is_closed_chain", False):
        raise InputError(f"{robot.name} is a closed chain: simulate_batch is for open chains; call simulate per run")
    model = robot.model
    threads = _default_threads() if num_threads is None else count(num_threads, "num_threads", high=_MAX_POOL)
    gain_list = None if hasattr(gains, "kp") else _gain_sequence(gains)
    given = {"qd": _rows(qd, "qd")} | {k: _rows(v, k) for k, v in (("q0", q0), ("qdot0", qdot0)) if v is not None}
    batch = max([r.shape[0] for r in given.values()] + [len(gain_list) if gain_list else 1])

    def per_rollout(what: str, check) -> NDArray[np.float64]:
        if what not in given:
            return np.zeros((batch, robot.n))
        array = given[what]
        if array.shape[0] not in (1, batch):
            raise InputError(f"{what} has {array.shape[0]} rows but the batch has {batch}; give 1 or {batch}")
        return np.array([check(robot, row, what) for row in np.broadcast_to(array, (batch, array.shape[1]))])

    # Targets and starts get simulate's checks (magnitude, a warning outside the limits).
    x_d, x_0 = per_rollout("qd", joint_target), per_rollout("q0", joint_target)
    v_0 = per_rollout("qdot0", lambda r, row, what: r.vector(row, what))
    if gain_list is not None and len(gain_list) != batch:
        raise InputError(f"{len(gain_list)} gains for a batch of {batch}; give one Gains or {batch}")
    vectors = [gain_vectors(robot, g) for g in (gain_list or [gains])]
    kp = np.array([v[0] for v in vectors]) * np.ones((batch, 1))
    kd = np.array([v[1] for v in vectors]) * np.ones((batch, 1))
    qd_conf = np.array([robot.configuration(x) for x in x_d])
    q_conf = np.array([robot.configuration(x) for x in x_0])
    controllers = [Controller(kp[b], kd[b], qd_conf[b], model, None) for b in range(batch)]
    if check_stability:
        for b, c in enumerate(controllers):
            _warn_if_unstable(model, c, (q_conf[b], c.qd), dt, DEFAULT_SCHEME)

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
                exc = _diverged((first + row) * dt, model, controllers[b], (q_conf[b], controllers[b].qd), dt,
                                DEFAULT_SCHEME)
                raise SimulationDiverged(f"rollout {b}: {exc}", time=exc.time, suggested_dt=exc.suggested_dt)
            if progress is not None:
                progress(chunk)
    t = np.arange(steps + 1) * dt
    continuous = np.array([kind == "continuous" for kind in robot.joint_types])
    plant = model.copy()  # the torque traces are computed later, from the model as it is now
    slot_of = np.argsort(order)
    result = []
    for b, c in enumerate(controllers):
        # one contiguous copy per rollout: keeping one trajectory does not keep the batch
        q_b = _owned_readonly(q_traj[:, slot_of[b]])
        v_b = _owned_readonly(w_traj[:, slot_of[b]] / dt)
        result.append(Trajectory(
            t=t, q=q_b, qdot=v_b, tau=_TorqueTrace(replace(c, model=plant), q_b, v_b, threads),
            x=_coordinates(robot, q_b), qd=x_d[b], q0=x_0[b], continuous=continuous,
            joint_names=tuple(robot.joint_names), robot=robot.name, dt=float(dt), scheme=DEFAULT_SCHEME,
        ))
    return result


def stability_numbers(model: pin.Model, kp: NDArray, kd: NDArray, q: NDArray) -> tuple[float, float]:
    """(lambda_max(M^-1 Kd) [1/s], sqrt(lambda_max(M^-1 Kp)) [rad/s]) at configuration q."""
    data = model.createData()
    mass = mass_matrix(model, data, q)
    inv_chol = np.linalg.inv(np.linalg.cholesky(mass))  # M = L L^T: eig(M^-1 K) = eig(L^-1 K L^-T)
    lam_d = np.linalg.eigvalsh(inv_chol @ np.diag(kd) @ inv_chol.T).max()
    lam_p = np.linalg.eigvalsh(inv_chol @ np.diag(kp) @ inv_chol.T).max()
    return float(lam_d), float(math.sqrt(max(lam_p, 0.0)))


def gravity_trajectory(model: pin.Model, q: NDArray[np.float64], threads: int | None = None) -> NDArray[np.float64]:
    """G(q_k) for every row of q (N, nq) -> (N, nv), with ``rneaInParallel`` (RNEA at
    zero velocity and acceleration)."""
    threads = threads or _default_threads()
    pool = pin.ModelPool(model, threads)
    q = np.ascontiguousarray(q)
    zeros = np.zeros((q.shape[0], model.nv))
    out = np.empty((q.shape[0], model.nv))
    pin.rneaInParallel(threads, pool, q.T, zeros.T, zeros.T, out.T)
    return out


def _default_threads() -> int:
    return min(os.cpu_count() or 1, _MAX_THREADS)


# ----------------------------------------------------------------------------- plants


def _plant_for(controller: Controller, *, dt: float, scheme: str) -> Plant:
    """The plant step of an open tree for ``scheme``."""
    if scheme == "rk4":
        return _TreeRK4(controller, dt)
    return _TreeSemiImplicit(controller, dt)


def stepping_model(model: pin.Model, dt: float, kd: NDArray, *, gravity: bool) -> pin.Model:
    """The model copy whose ABA returns ``w_{k+1} - w_k`` of the semi-implicit step.

    Inertias divided by dt^2, armature ``(model.armature + dt Kd) / dt^2`` (the implicit
    damping ``dt Kd`` at the same 1/dt^2 scale), gravity times dt^2 (so that the gravity
    torque comes out in true units) or zero when G cancels (``gravity=False``).
    """
    scaled = model.copy()
    scale = 1.0 / dt**2
    for i in range(scaled.njoints):
        inertia = scaled.inertias[i]
        scaled.inertias[i] = pin.Inertia(inertia.mass * scale, inertia.lever, inertia.inertia * scale)
    scaled.armature = (np.asarray(model.armature) + dt * kd) * scale
    if gravity:
        scaled.gravity = pin.Motion(np.asarray(model.gravity.linear) * dt**2, np.zeros(3))
    else:
        scaled.gravity = pin.Motion.Zero()
    return scaled


class _TreeSemiImplicit:
    """Semi-implicit Euler with implicit damping, one ABA call per step (module docstring)."""

    def __init__(self, controller: Controller, dt: float) -> None:
        c = controller
        self._c, self._dt = c, dt
        self._cancel = c.gravity_model is None
        self._model = stepping_model(c.model, dt, c.kd, gravity=not self._cancel)
        self._data = self._model.createData()
        self._vector = _is_vector_space(c.model)
        if not self._cancel:
            self._g_data = c.gravity_model.createData()

    def run(self, q, v, q_out, v_out, keep_going) -> int:
        if self._vector and self._cancel:
            return self._run_fast(q, v, q_out, v_out, keep_going)
        c, dt = self._c, self._dt
        model, data, plant = self._model, self._data, c.model
        kd_dt = c.kd / dt
        w = v * dt
        for k in range(q_out.shape[0]):
            tau = c.kp * pin.difference(plant, q, c.qd) - kd_dt * w
            if not self._cancel:
                tau += pin.computeGeneralizedGravity(c.gravity_model, self._g_data, q)
            w = w + pin.aba(model, data, q, w, tau)
            q = pin.integrate(plant, q, w)
            q_out[k], v_out[k] = q, w / dt
            if (k + 1) % CHECK_EVERY == 0 and not keep_going(k + 1):
                return k + 1
        return q_out.shape[0]

    def _run_fast(self, q, v, q_out, v_out, keep_going) -> int:
        """Vector-space configuration (q (+) w = q + w exactly) and G cancelling.

        Row k of ``history`` is z_k = [q_k, w_k, 1]: the law is one matrix product
        ``tau = gain @ z_k`` and the step writes z_{k+1} in place through views of its
        row (each made once, then carried to the next step), so a step is four calls
        (law, ABA, two additions) and no copy.
        """
        c, dt, n = self._c, self._dt, self._c.model.nv
        gain = np.zeros((n, 2 * n + 1))
        gain[:, :n] = -np.diag(c.kp)
        gain[:, n : 2 * n] = -np.diag(c.kd) / dt
        gain[:, 2 * n] = c.kp * c.qd
        total = q_out.shape[0]
        history = np.empty((total + 1, 2 * n + 1))
        history[0, :n], history[0, n : 2 * n], history[:, 2 * n] = q, v * dt, 1.0
        qs, ws = history[:, :n], history[:, n : 2 * n]
        tau = np.empty(n)
        dot, add, aba, model, data = np.dot, np.add, pin.aba, self._model, self._data
        z, q_k, w_k = history[0], qs[0], ws[0]
        done = 0
        while done < total:
            chunk = min(CHECK_EVERY, total - done)
            for k in range(done + 1, done + chunk + 1):
                z_next, q_next, w_next = history[k], qs[k], ws[k]
                dot(gain, z, out=tau)
                add(w_k, aba(model, data, q_k, w_k, tau), out=w_next)
                add(q_k, w_next, out=q_next)
                z, q_k, w_k = z_next, q_next, w_next
            q_out[done : done + chunk] = history[done + 1 : done + chunk + 1, :n]
            np.divide(history[done + 1 : done + chunk + 1, n : 2 * n], dt, out=v_out[done : done + chunk])
            done += chunk
            if done < total and not keep_going(done):
                return done
        return total


class _TreeRK4:
    """Classical RK4 on (q, qdot) with pin.integrate, four ABA calls per step."""

    def __init__(self, controller: Controller, dt: float) -> None:
        c = controller
        self._c, self._dt = c, dt
        self._model = c.model.copy()
        if c.gravity_model is None:
            self._model.gravity = pin.Motion.Zero()  # G cancels exactly
            self._g_data = None
        else:
            self._g_data = c.gravity_model.createData()
        self._data = self._model.createData()

    def _accel(self, q, v):
        c = self._c
        tau = c.kp * pin.difference(c.model, q, c.qd) - c.kd * v
        if self._g_data is not None:
            tau = tau + pin.computeGeneralizedGravity(c.gravity_model, self._g_data, q)
        return pin.aba(self._model, self._data, q, v, tau)

    def run(self, q, v, q_out, v_out, keep_going) -> int:
        model, dt, h = self._c.model, self._dt, self._dt / 2
        for k in range(q_out.shape[0]):
            a1 = self._accel(q, v)
            v2 = v + h * a1
            a2 = self._accel(pin.integrate(model, q, h * v), v2)
            v3 = v + h * a2
            a3 = self._accel(pin.integrate(model, q, h * v2), v3)
            v4 = v + dt * a3
            a4 = self._accel(pin.integrate(model, q, dt * v3), v4)
            q = pin.integrate(model, q, dt / 6 * (v + 2 * v2 + 2 * v3 + v4))
            v = v + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
            q_out[k], v_out[k] = q, v
            if (k + 1) % CHECK_EVERY == 0 and not keep_going(k + 1):
                return k + 1
        return q_out.shape[0]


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
        self._vector = _is_vector_space(model)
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


@dataclass(frozen=True, eq=False)
class _TorqueTrace:
    """The applied torque of ``controller`` at recorded states (N, nq), (N, nv), computed
    when called: the lazily computed :attr:`Trajectory.tau`."""

    controller: Controller
    q: NDArray[np.float64]
    v: NDArray[np.float64]
    threads: int | None = None  # of the gravity evaluation (None: the machine's cores)

    def __call__(self) -> NDArray[np.float64]:
        return self.controller.torque_trajectory(self.q, self.v, threads=self.threads)


# ----------------------------------------------------------------------------- helpers


def _steps(duration: float, dt: float) -> int:
    """Number of steps (duration rounded to whole steps); see validation.time_grid."""
    return time_grid(dt, duration, names=("dt", "duration"))


def _is_vector_space(model: pin.Model) -> bool:
    """True when every joint's configuration is its coordinate (nq == nv, revolute or
    prismatic with limits): there pin.integrate(q, w) is exactly q + w."""
    return model.nq == model.nv


def _gravity_model(value: Any, model: pin.Model) -> pin.Model | None:
    if value is None:
        return None
    other = getattr(value, "model", value)
    if not isinstance(other, pin.Model):
        raise InputError(f"gravity_model must be a pinocchio Model or a Robot, got {type(value).__name__}")
    if other.nq != model.nq or other.nv != model.nv or list(other.names) != list(model.names):
        raise InputError("gravity_model has other joints than the robot; give a model of the same robot")
    return other


def _coordinates(robot, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Joint coordinates x (N, n) of configurations q (N, nq); ``q`` itself when they are
    equal (no continuous joint, neutral 0: Trajectory keeps read-only views, so sharing
    is safe and saves a copy of the run)."""
    if _is_vector_space(robot.model):
        return q if not np.any(robot.neutral) else q - robot.neutral
    return np.array([robot.coordinates(qk) for qk in q])


def _rows(values: Any, what: str) -> NDArray[np.float64]:
    """A batch argument as a (B, n) matrix: a vector (n,) is one row shared by all rollouts."""
    try:
        array = np.array(values, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a vector (n,) or a matrix (B, n) of numbers with rows of equal length") from None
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


def _set_point(qd: Any, joint_names: Sequence[str]) -> NDArray[np.float64]:
    """A set point given for an existing run: one finite number per joint of the run."""
    try:
        target = np.array(qd, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"qd must be numbers, got {qd!r}") from None
    if target.shape != (len(joint_names),):
        raise InputError(f"qd has shape {target.shape} but the run has {len(joint_names)} joint(s) "
                         f"({', '.join(joint_names)}); give one value per joint")
    if not np.all(np.isfinite(target)):
        raise InputError(f"qd contains NaN or inf ({target.tolist()}); give finite numbers")
    return target


def _first_bad_row(q: NDArray, w: NDArray, dt: float) -> int | None:
    """Index of the first row of (q, w = dt qdot) that is not finite or is exploding, or
    None; one reduction per array when every row is fine (the usual case)."""
    if np.abs(q).max() < EXPLODING_COORDINATE and np.abs(w).max() < EXPLODING_VELOCITY * dt:  # False on NaN
        return None
    ok = _finite_rows(q, w / dt)
    return None if ok.all() else int(np.argmax(~ok))


def _finite_rows(q: NDArray, v: NDArray) -> NDArray[np.bool_]:
    """Per row: finite and not exploding (see EXPLODING_VELOCITY)."""
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(q).all(axis=1) & np.isfinite(v).all(axis=1)
        ok &= (np.abs(v) < EXPLODING_VELOCITY).all(axis=1) & (np.abs(q) < EXPLODING_COORDINATE).all(axis=1)
    return ok


def _suggested_dt(model: pin.Model, c: Controller, configurations, scheme: str) -> float | None:
    lam_d, omega = 0.0, 0.0
    for q in configurations:
        d, w = stability_numbers(model, c.kp, c.kd, q)
        lam_d, omega = max(lam_d, d), max(omega, w)
    limits = [_STIFFNESS_LIMIT[scheme] / omega if omega > 0 else math.inf]
    if lam_d > 0:
        limits.append(_DAMPING_LIMIT[scheme] / lam_d)
    dt = _DT_SAFETY * min(limits)
    return dt if math.isfinite(dt) else None


def _warn_if_unstable(model: pin.Model, c: Controller, configurations, dt: float, scheme: str) -> None:
    lam_d, omega = 0.0, 0.0
    for q in configurations:
        d, w = stability_numbers(model, c.kp, c.kd, q)
        lam_d, omega = max(lam_d, d), max(omega, w)
    problems = []
    if dt * omega >= _STIFFNESS_LIMIT[scheme]:
        problems.append(f"dt sqrt(lambda_max(M^-1 Kp)) = {dt * omega:.3g} >= {_STIFFNESS_LIMIT[scheme]}")
    if dt * lam_d >= _DAMPING_LIMIT[scheme]:
        problems.append(f"dt lambda_max(M^-1 Kd) = {dt * lam_d:.3g} >= {_DAMPING_LIMIT[scheme]}")
    if problems:
        suggested = _suggested_dt(model, c, configurations, scheme)
        warnings.warn(
            PdgWarning(
                f"dt = {dt:g} s is outside the {scheme} scheme's stability region ({'; '.join(problems)}); "
                f"the run may diverge: use dt <= {suggested:.3g} s"
                + (" or scheme 'semi-implicit' (implicit damping)" if scheme == "rk4" and len(problems) == 1 and "Kd" in problems[0] else "")
            ),
            stacklevel=3,
        )


def _diverged(time: float, model, c: Controller, configurations, dt: float, scheme: str) -> SimulationDiverged:
    suggested = _suggested_dt(model, c, configurations, scheme)
    if suggested is not None and suggested >= dt:
        suggested = dt / 10  # the linearised check said dt was fine: the motion disagrees
    hint = f"use dt <= {suggested:.3g} s or lower gains" if suggested else "use a smaller dt or lower gains"
    return SimulationDiverged(
        f"simulation diverged at t = {time:.4g} s (state not finite, |qdot| > {EXPLODING_VELOCITY:g} or "
        f"|q| > {EXPLODING_COORDINATE:g}); {hint}",
        time=time,
        suggested_dt=suggested,
    )


class _DivergenceCheck:
    """Called by a plant every CHECK_EVERY steps: checks the new rows, reports progress."""

    def __init__(self, q_traj, v_traj, controller: Controller, dt: float, scheme: str, progress) -> None:
        self._q, self._v, self._c, self._dt, self._scheme = q_traj, v_traj, controller, dt, scheme
        self._progress = progress
        self._checked = 0

    def __call__(self, done: int) -> bool:
        start, end = self._checked, done
        if end <= start:
            return True
        rows = _finite_rows(self._q[1 + start : 1 + end], self._v[1 + start : 1 + end])
        if not rows.all():
            first = start + 1 + int(np.argmax(~rows))
            raise _diverged(first * self._dt, self._c.model, self._c, (self._q[0], self._c.qd), self._dt, self._scheme)
        self._checked = end
        if self._progress is not None:
            self._progress(end - start)
        return True
