"""The integration steps of the PD+G closed loop, one per mechanism and scheme.

Every stepper advances the full tree state (q (nq,), v (nv,)) and writes the state after
each step into ``q_out[k]``, ``v_out[k]``; every :data:`CHECK_EVERY` steps it calls
``keep_going(rows written)``, which checks the new rows (and reports progress) and may stop
the run. :func:`pdg_pin.simulation.driver.simulate` is the one driver around them.

Open trees (:class:`TreeSemiImplicit`, :class:`TreeRK4`)
-------------------------------------------------------
``"semi-implicit"``: semi-implicit Euler with the damping treated implicitly, one ABA call
per step::

    (M(q_k) + dt Kd) a_k = Kp (qd - q_k) - Kd qdot_k - C(q_k, qdot_k) qdot_k + G_c(q_k) - G(q_k)
    qdot_{k+1} = qdot_k + dt a_k,    q_{k+1} = q_k (+) dt qdot_{k+1}

Pinocchio's ABA solves ``(M + diag(armature)) a = tau - h``, so a model copy whose
armature is raised by ``dt Kd`` does the implicit solve in the same single call. The
damping part is unconditionally stable; the stiffness part is stable for
``dt sqrt(lambda_max(M^-1 Kp)) < 2``. The step runs in scaled variables ``w = dt qdot``
on a model copy whose inertias are divided by ``dt^2`` (:func:`stepping_model`): its ABA
returns ``w_{k+1} - w_k`` directly. When the controller's G is the plant's, ``G_c - G = 0``
exactly and the copy is gravity-free.

``"rk4"``: classical Runge-Kutta 4 on (q, qdot), four ABA calls per step, explicit in the
damping too (stable for ``dt lambda_max(M^-1 Kd) < 2.78`` and
``dt sqrt(lambda_max(M^-1 Kp)) < 2.83``).

Closed chains and mimic couplings (:class:`ReducedStepper`)
-----------------------------------------------------------
PD+G on the actuated joints in reduced coordinates: the reduced Lagrange equations at the
assembled q (:meth:`pdg_pin.model.closed_chain.ClosedChain.bias`), then the new actuated
coordinates, then a Newton projection of the passive coordinates onto the closure,
warm-started from the first-order prediction ``q (+) dt S v``. ``semi-implicit``:
``(M_a + dt Kd) dv = dt (tau - b_a)`` (``b_a`` includes the plant's G_a); ``rk4``: RK4 on
(x_a, xdot_a) with the closure projected at each stage. Mimic couplings are the linear
case: S is constant and the "projection" is exact (:class:`pdg_pin.model.coupling.LinearCoupling`).

What the controller adds (:class:`pdg_pin.simulation.controller.Controller`), on every mechanism
-------------------------------------------------------------------------------------
- A ramp: the target of step k is ``x_r(k dt)`` (RK4: at each stage's time). The tree's
  fast path writes the targets into its history matrix beforehand, so it stays four calls
  a step.
- A clamp (``effort_limit``): G no longer cancels (the clamp acts on ``Kp e - Kd v + G_c``),
  so the plant keeps its gravity and the law its G_c. The semi-implicit step keeps its
  implicit damping on the joints within their limits and gives the clamped ones their limit
  (:func:`clamped_step`, an active set): when no joint reaches its limit it is the
  unclamped step, to rounding. RK4 clamps the law at each stage.
- A zero-order hold (``hold`` steps per control period): the law is evaluated from the
  sampled state at steps 0, hold, 2 hold, ... (clamped, if asked) and held; the plant steps
  at dt under it with its own dynamics only (explicit: a sampled controller cannot damp
  with the velocity of the next step). ``hold = 1`` is a controller sampled every dt.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..exceptions import ModelError, SimulationDiverged
from ..kernels.dynamics import is_vector_space
from ..model.closed_chain_mechanism import ClosedChainMechanism
from ..model.coupling import CoupledMechanism
from ..model.mechanism import Mechanism
from .controller import Controller

SCHEMES = ("semi-implicit", "rk4")
DEFAULT_SCHEME = "semi-implicit"
#: Steps between two divergence checks (and progress reports): cheap enough to be
#: invisible (one vectorised check per chunk), early enough to stop within 0.25 s at 1 kHz.
CHECK_EVERY = 256
#: A closure violation above this [m] after a step's projection means the mechanism left
#: the range where it assembles: the run is stopped as diverged.
PROJECTION_FAIL = 1e-9

#: Most corrections of the set of clamped joints in one clamped step: each correction
#: follows the joints whose torque crossed its limit; a step of a physical run needs one
#: or two. Past this the last solve is kept (its torques are within a step's change of
#: the limits).
_ACTIVE_SET_ITERATIONS = 8

KeepGoing = Callable[[int], bool]


class ReducedKinematics(Protocol):
    """What :class:`ReducedStepper` needs of a coupling between a tree and its actuated
    coordinates: a closed chain's loop closure (:class:`pdg_pin.model.closed_chain.ClosedChain`)
    or mimic couplings (:class:`pdg_pin.model.coupling.LinearCoupling`)."""

    model: pin.Model
    data: pin.Data
    ia: NDArray[np.intp]

    def actuated(self, q: NDArray[np.float64]) -> NDArray[np.float64]: ...

    def with_actuated(self, q: NDArray[np.float64], x_a: NDArray[np.float64]) -> NDArray[np.float64]: ...

    def project(self, q: NDArray[np.float64]) -> tuple[NDArray[np.float64], float, Any]: ...

    def bias(
        self, q: NDArray[np.float64], v_a: NDArray[np.float64], *, jacobian: Any = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]: ...

    def describe(self, x_a: NDArray[np.float64]) -> str: ...


class Stepper(Protocol):
    """Advances a closed loop from (q, v), writing ``q_out.shape[0]`` steps at most."""

    def run(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        q_out: NDArray[np.float64],
        v_out: NDArray[np.float64],
        keep_going: KeepGoing,
    ) -> int:
        """Rows written (fewer when ``keep_going`` returned False)."""
        ...


def stepping_model(model: pin.Model, dt: float, kd: NDArray[np.float64], *, gravity: bool) -> pin.Model:
    """The model copy whose ABA returns ``w_{k+1} - w_k`` of the semi-implicit step.

    Inertias divided by dt^2, armature ``(model.armature + dt Kd) / dt^2`` (the implicit
    damping ``dt Kd`` at the same 1/dt^2 scale), gravity times dt^2 (so that the gravity
    torque comes out in true units) or zero when G cancels (``gravity=False``).
    """
    scaled = model.copy()
    scale = 1.0 / dt**2
    for i in range(scaled.njoints):
        inertia = scaled.inertias[i]
        mass, rotational = inertia.mass * scale, inertia.inertia * scale
        if not (np.isfinite(mass) and np.all(np.isfinite(rotational))):
            raise ModelError(
                f"the inertia of the body of joint '{model.names[i]}' (mass {inertia.mass:.3g} kg, largest "
                f"{float(np.max(np.abs(inertia.inertia))):.3g} kg m^2) overflows the semi-implicit step at dt = "
                f"{dt:g} s; no real arm has such values: check the URDF's values and units (kg, kg m^2)",
                joint=model.names[i],
            )
        scaled.inertias[i] = pin.Inertia(mass, inertia.lever, rotational)
    scaled.armature = (np.asarray(model.armature) + dt * kd) * scale
    if gravity:
        scaled.gravity = pin.Motion(np.asarray(model.gravity.linear) * dt**2, np.zeros(3))
    else:
        scaled.gravity = pin.Motion.Zero()
    return scaled


def tree_stepper(model: pin.Model, controller: Controller, dt: float, scheme: str) -> Stepper:
    """The step of an open tree (``model``: the plant) for ``scheme``."""
    if scheme == "rk4":
        return TreeRK4(model, controller, dt)
    return TreeSemiImplicit(model, controller, dt)


def stepper_for(mechanism: Mechanism, controller: Controller, dt: float, scheme: str) -> Stepper:
    """The step that advances ``mechanism`` under ``controller``, chosen by its kind: a
    closed chain's reduced coordinates with a Newton projection every step, a mimic
    coupling's reduced coordinates on its exact affine map, else the tree's own step."""
    if isinstance(mechanism, ClosedChainMechanism):
        return ReducedStepper(mechanism.chain, controller, dt, scheme)
    if isinstance(mechanism, CoupledMechanism):
        return ReducedStepper(mechanism.coupling, controller, dt, scheme)
    return tree_stepper(mechanism.model, controller, dt, scheme)


def clamped_step(
    solve: Callable[[NDArray[np.bool_], NDArray[np.float64]], NDArray[np.float64]],
    command: NDArray[np.float64],
    damping: NDArray[np.float64],
    limit: NDArray[np.float64],
    state: NDArray[np.int8],
) -> NDArray[np.float64]:
    """One implicit-damping step with the applied torque clamped at ``limit``, by active set.

    The step solves ``(M + dt Kd_free) dv = dt (tau - b)`` where a free joint's torque is
    ``command - Kd dv`` (the law with the damping at the new velocity, as in the unclamped
    step) and a clamped joint's is ``+-limit`` (no damping term: a saturated drive gives
    its limit whatever the velocity). ``solve(free, tau)`` returns ``d`` (dv, or a scaled
    dv: then ``damping`` is scaled alike, so that ``command - damping * d`` is the free
    joints' torque). The set of clamped joints ``state`` (-1, 0 free, +1 per joint) is
    kept from the previous step and corrected until every free joint's torque is within
    its limit and every clamped joint's unclamped torque beyond it (one solve when the set
    does not change, the usual case); it is updated in place. When no joint reaches its
    limit the step is exactly the unclamped one.
    """
    d = solve(state == 0, np.where(state != 0, state * limit, command))
    for _ in range(_ACTIVE_SET_ITERATIONS):
        applied = command - damping * d
        new = np.where(applied > limit, 1, np.where(applied < -limit, -1, 0)).astype(np.int8)
        if np.array_equal(new, state):
            break
        state[:] = new
        d = solve(state == 0, np.where(state != 0, state * limit, command))
    return d


class _TreeLaw:
    """The controller's law on a tree's configurations: error, G_c, the (clamped) torque."""

    def __init__(self, plant: pin.Model, controller: Controller) -> None:
        c = controller
        self.c, self.plant = c, plant
        self.neutral = pin.neutral(plant)
        #: the model of the controller's G; None when it cancels with the plant's exactly
        self.g_model = c.gravity_model if c.gravity_model is not None else (None if c.cancels_gravity else plant)
        self.g_data = None if self.g_model is None else self.g_model.createData()

    def error(self, q: NDArray[np.float64], t: float) -> NDArray[np.float64]:
        """x_r(t) - x of a configuration q, wrapped on continuous joints (pin.difference)."""
        c = self.c
        target = c.q_d if c.ramp is None else pin.integrate(self.plant, self.neutral, c.ramp.position(t))
        return pin.difference(self.plant, q, target)

    def gravity(self, q: NDArray[np.float64]) -> NDArray[np.float64] | float:
        """G_c(q), or 0.0 when it cancels."""
        if self.g_model is None:
            return 0.0
        return pin.computeGeneralizedGravity(self.g_model, self.g_data, q)

    def command(self, q: NDArray[np.float64], v: NDArray[np.float64], t: float) -> NDArray[np.float64]:
        """The law before the clamp at (q, v) at time t."""
        return self.c.kp * self.error(q, t) - self.c.kd * v + self.gravity(q)


class TreeSemiImplicit:
    """Semi-implicit Euler with implicit damping, one ABA call per step (module docstring).

    Paths: the fast one (vector space, G cancelling: a step or a ramp); the general one
    (continuous joints or another gravity model); clamped (:func:`clamped_step` on the
    stepping model, the damping of clamped joints taken out of its armature); sampled
    (the law evaluated every ``hold`` steps from the state and held, explicit: the
    stepping model has no damping and the plant's gravity).
    """

    def __init__(self, model: pin.Model, controller: Controller, dt: float) -> None:
        c = controller
        self._plant, self._c, self._dt = model, c, dt
        self._law = _TreeLaw(model, c)
        self._cancel = c.cancels_gravity
        implicit_kd = c.kd if c.hold is None else np.zeros_like(c.kd)  # a sampled law has no v_{k+1}
        self._model = stepping_model(model, dt, implicit_kd, gravity=not self._cancel)
        self._data = self._model.createData()
        self._vector = is_vector_space(model)

    def run(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        q_out: NDArray[np.float64],
        v_out: NDArray[np.float64],
        keep_going: KeepGoing,
    ) -> int:
        c = self._c
        if c.hold is not None:
            return self._run_sampled(q, v, q_out, v_out, keep_going)
        if c.effort_limit is not None:
            return self._run_clamped(q, v, q_out, v_out, keep_going)
        if self._vector and self._cancel:
            return self._run_fast(q, v, q_out, v_out, keep_going)
        dt, law, model, data = self._dt, self._law, self._model, self._data
        kd_dt = c.kd / dt

        def increment(k: int, q: NDArray[np.float64], w: NDArray[np.float64]) -> NDArray[np.float64]:
            return pin.aba(model, data, q, w, c.kp * law.error(q, k * dt) - kd_dt * w + law.gravity(q))

        return self._loop(q, v, q_out, v_out, keep_going, increment)

    def _loop(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        q_out: NDArray[np.float64],
        v_out: NDArray[np.float64],
        keep_going: KeepGoing,
        increment: Callable[[int, NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]],
    ) -> int:
        """The step loop in scaled variables w = dt v: w += increment(k, q_k, w_k), then
        q_{k+1} = q_k (+) w_{k+1}; each new state written, the checks every CHECK_EVERY."""
        dt, plant = self._dt, self._plant
        w = v * dt
        for k in range(q_out.shape[0]):
            w = w + increment(k, q, w)
            q = pin.integrate(plant, q, w)
            q_out[k], v_out[k] = q, w / dt
            if (k + 1) % CHECK_EVERY == 0 and not keep_going(k + 1):
                return k + 1
        return int(q_out.shape[0])

    def _run_clamped(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        q_out: NDArray[np.float64],
        v_out: NDArray[np.float64],
        keep_going: KeepGoing,
    ) -> int:
        """The implicit step with the torque clamped (:func:`clamped_step`, scaled w = dt v)."""
        c, dt, law, model, data = self._c, self._dt, self._law, self._model, self._data
        assert c.effort_limit is not None
        damped = np.array(model.armature, dtype=float)
        plain = damped - c.kd / dt  # (armature + dt Kd) / dt^2 without the dt Kd / dt^2
        kd_dt, limit = c.kd / dt, c.effort_limit
        state = np.zeros(c.kd.size, dtype=np.int8)
        armature_free = np.ones(c.kd.size, dtype=bool)

        def increment(k: int, q: NDArray[np.float64], w: NDArray[np.float64]) -> NDArray[np.float64]:
            def solve(free: NDArray[np.bool_], tau: NDArray[np.float64]) -> NDArray[np.float64]:
                nonlocal armature_free
                if not np.array_equal(free, armature_free):
                    model.armature = np.where(free, damped, plain)
                    armature_free = free.copy()
                return pin.aba(model, data, q, w, tau)

            command = c.kp * law.error(q, k * dt) - kd_dt * w + law.gravity(q)
            return clamped_step(solve, command, kd_dt, limit, state)

        try:
            return self._loop(q, v, q_out, v_out, keep_going, increment)
        finally:
            model.armature = damped

    def _run_sampled(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        q_out: NDArray[np.float64],
        v_out: NDArray[np.float64],
        keep_going: KeepGoing,
    ) -> int:
        """Zero-order hold: the clamped law from the state every ``hold`` steps, held."""
        c, dt, law, model, data = self._c, self._dt, self._law, self._model, self._data
        hold = c.hold
        assert hold is not None
        if self._vector:
            return self._run_sampled_vector(q, v, q_out, v_out, keep_going)
        tau = np.zeros(c.kd.size)

        def increment(k: int, q: NDArray[np.float64], w: NDArray[np.float64]) -> NDArray[np.float64]:
            nonlocal tau
            if k % hold == 0:
                tau = c.clamp(law.command(q, w / dt, k * dt))
            return pin.aba(model, data, q, w, tau)

        return self._loop(q, v, q_out, v_out, keep_going, increment)

    def _run_sampled_vector(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        q_out: NDArray[np.float64],
        v_out: NDArray[np.float64],
        keep_going: KeepGoing,
    ) -> int:
        """The zero-order hold on a vector-space configuration (q (+) w = q + w exactly):
        the same steps as the general loop, written in place into the output rows (no
        copy per step)."""
        c, dt, law, model, data = self._c, self._dt, self._law, self._model, self._data
        hold = c.hold
        assert hold is not None
        total = q_out.shape[0]
        ws = np.empty((total + 1, v.size))  # w = dt v, the scaled velocities
        ws[0] = v * dt
        q_k, w_k = q, ws[0]
        tau = np.zeros(c.kd.size)
        add, aba = np.add, pin.aba
        done = 0
        while done < total:
            chunk = min(CHECK_EVERY, total - done)
            for k in range(done, done + chunk):
                if k % hold == 0:
                    tau = c.clamp(law.command(q_k, w_k / dt, k * dt))
                q_next, w_next = q_out[k], ws[k + 1]
                add(w_k, aba(model, data, q_k, w_k, tau), out=w_next)
                add(q_k, w_next, out=q_next)
                q_k, w_k = q_next, w_next
            np.divide(ws[done + 1 : done + chunk + 1], dt, out=v_out[done : done + chunk])
            done += chunk
            if done % CHECK_EVERY == 0 and not keep_going(done):
                return done
        return int(total)

    def _run_fast(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        q_out: NDArray[np.float64],
        v_out: NDArray[np.float64],
        keep_going: KeepGoing,
    ) -> int:
        """Vector-space configuration (q (+) w = q + w exactly) and G cancelling.

        Row k of ``history`` is z_k = [q_k, w_k, 1] (a step) or [q_k, w_k, q_r(t_k)] (a
        ramp, its targets written beforehand): the law is one matrix product
        ``tau = gain @ z_k`` and the step writes z_{k+1} in place through views of its
        row (each made once, then carried to the next step), so a step is four calls
        (law, ABA, two additions) and no copy.
        """
        c, dt, n = self._c, self._dt, self._plant.nv
        total = q_out.shape[0]
        width = 3 * n if c.ramp is not None else 2 * n + 1
        gain = np.zeros((n, width))
        gain[:, :n] = -np.diag(c.kp)
        gain[:, n : 2 * n] = -np.diag(c.kd) / dt
        history = np.empty((total + 1, width))
        if c.ramp is None:
            gain[:, 2 * n] = c.kp * c.q_d
            history[:, 2 * n] = 1.0
        else:
            gain[:, 2 * n :] = np.diag(c.kp)
            history[:, 2 * n :] = self._law.neutral + c.ramp.position(np.arange(total + 1) * dt)
        history[0, :n], history[0, n : 2 * n] = q, v * dt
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
        return int(total)


class TreeRK4:
    """Classical RK4 on (q, qdot) with pin.integrate, four ABA calls per step; the law at
    each stage's time (clamped), or held over the control period."""

    def __init__(self, model: pin.Model, controller: Controller, dt: float) -> None:
        self._plant, self._c, self._dt = model, controller, dt
        self._law = _TreeLaw(model, controller)
        self._model = model.copy()
        if controller.cancels_gravity:
            self._model.gravity = pin.Motion.Zero()  # G cancels exactly
        self._data = self._model.createData()

    def _accel(
        self, q: NDArray[np.float64], v: NDArray[np.float64], t: float, held: NDArray[np.float64] | None
    ) -> NDArray[np.float64]:
        tau = held if held is not None else self._c.clamp(self._law.command(q, v, t))
        return pin.aba(self._model, self._data, q, v, tau)

    def run(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        q_out: NDArray[np.float64],
        v_out: NDArray[np.float64],
        keep_going: KeepGoing,
    ) -> int:
        model, dt, h, c = self._plant, self._dt, self._dt / 2, self._c
        held = None
        for k in range(q_out.shape[0]):
            t = k * dt
            if c.hold is not None and k % c.hold == 0:
                held = c.clamp(self._law.command(q, v, t))
            a1 = self._accel(q, v, t, held)
            v2 = v + h * a1
            a2 = self._accel(pin.integrate(model, q, h * v), v2, t + h, held)
            v3 = v + h * a2
            a3 = self._accel(pin.integrate(model, q, h * v2), v3, t + h, held)
            v4 = v + dt * a3
            a4 = self._accel(pin.integrate(model, q, dt * v3), v4, t + dt, held)
            q = pin.integrate(model, q, dt / 6 * (v + 2 * v2 + 2 * v3 + v4))
            v = v + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
            q_out[k], v_out[k] = q, v
            if (k + 1) % CHECK_EVERY == 0 and not keep_going(k + 1):
                return k + 1
        return int(q_out.shape[0])


class ReducedStepper:
    """PD+G on the actuated joints of a closed chain, in reduced coordinates (module
    docstring). The terms (S, M_a, b_a, G_a) at the current state are computed once per
    step and reused by the next step (the semi-implicit solve, RK4's first stage). A
    clamped law uses :func:`clamped_step`; a sampled law (zero-order hold) is explicit.
    """

    def __init__(self, chain: ReducedKinematics, controller: Controller, dt: float, scheme: str) -> None:
        self.c, self.ctl, self.dt, self.scheme = chain, controller, dt, scheme
        g = controller.gravity_model
        self._g_data = None if g is None else g.createData()

    def _project(
        self, q_guess: NDArray[np.float64], x_a: NDArray[np.float64], t: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        q, err, jac = self.c.project(self.c.with_actuated(q_guess, x_a))
        if not err < PROJECTION_FAIL:
            raise SimulationDiverged(
                f"the closed chain left the range where it assembles at t = {t:.4g} s (closure "
                f"residual {err:.2g} m at {self.c.describe(x_a)}); lower the gains or the step",
                time=t,
                suggested_dt=self.dt / 2,
            )
        return q, jac

    def _terms(self, q: NDArray[np.float64], jac: NDArray[np.float64], v_a: NDArray[np.float64]):
        """(S, M_a, b_a (with the plant's gravity), the controller's G_a) at the assembled q."""
        s, m_a, b_a = self.c.bias(q, v_a, jacobian=jac)
        g = self.ctl.gravity_model
        if g is None:
            g_c = s.T @ pin.computeGeneralizedGravity(self.c.model, self.c.data, q)
        else:
            g_c = s.T @ pin.computeGeneralizedGravity(g, self._g_data, q)
        return s, m_a, b_a, g_c

    def run(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        q_out: NDArray[np.float64],
        v_out: NDArray[np.float64],
        keep_going: KeepGoing,
    ) -> int:
        c, ctl, dt = self.c, self.ctl, self.dt
        kd = ctl.kd
        damping = dt * np.diag(kd)
        state = np.zeros(kd.size, dtype=np.int8)
        x_a, v_a = c.actuated(q), v[c.ia].copy()
        q, jac = self._project(q, x_a, 0.0)
        s, m_a, b_a, g_c = self._terms(q, jac, v_a)
        held = None
        for k in range(q_out.shape[0]):
            t = k * dt
            command = ctl.command(x_a, v_a, g_c, t)
            if ctl.hold is not None and k % ctl.hold == 0:
                held = ctl.clamp(command)
            tau = held if held is not None else ctl.clamp(command)
            if self.scheme == "rk4":
                a1 = np.linalg.solve(m_a, tau - b_a)
                q, jac, x_a, v_a = self._rk4(q, s, a1, x_a, v_a, t, held)
            else:
                if held is not None:  # explicit: the held torque does not see v_{k+1}
                    v_a = v_a + np.linalg.solve(m_a, dt * (tau - b_a))
                elif ctl.effort_limit is not None:

                    def solve(
                        free: NDArray[np.bool_],
                        torque: NDArray[np.float64],
                        m: NDArray[np.float64] = m_a,
                        b: NDArray[np.float64] = b_a,
                    ) -> NDArray[np.float64]:
                        return np.asarray(np.linalg.solve(m + dt * np.diag(kd * free), dt * (torque - b)), dtype=float)

                    v_a = v_a + clamped_step(solve, command, kd, ctl.effort_limit, state)
                else:
                    v_a = v_a + np.linalg.solve(m_a + damping, dt * (command - b_a))
                x_a = x_a + dt * v_a
                q, jac = self._project(pin.integrate(c.model, q, dt * (s @ v_a)), x_a, t + dt)
            s, m_a, b_a, g_c = self._terms(q, jac, v_a)
            q_out[k], v_out[k] = q, s @ v_a
            if (k + 1) % CHECK_EVERY == 0 and not keep_going(k + 1):
                return k + 1
        return int(q_out.shape[0])

    def _accel(self, q_guess, x_a, v_a, t, held):
        q, jac = self._project(q_guess, x_a, t)
        _, m_a, b_a, g_c = self._terms(q, jac, v_a)
        tau = held if held is not None else self.ctl.torque(x_a, v_a, g_c, t)
        return q, np.linalg.solve(m_a, tau - b_a)

    def _rk4(self, q, s, a1, x, v, t, held):
        """One RK4 step from the assembled q at time t with basis s and first-stage
        acceleration a1: three more reduced-dynamics evaluations (the law at each stage's
        time, or ``held``), then the projection of the result."""
        dt, h, model = self.dt, self.dt / 2, self.c.model
        v2 = v + h * a1
        _, a2 = self._accel(pin.integrate(model, q, h * (s @ v)), x + h * v, v2, t + h, held)
        v3 = v + h * a2
        _, a3 = self._accel(pin.integrate(model, q, h * (s @ v2)), x + h * v2, v3, t + h, held)
        v4 = v + dt * a3
        q4, a4 = self._accel(pin.integrate(model, q, dt * (s @ v3)), x + dt * v3, v4, t + dt, held)
        x_new = x + dt / 6 * (v + 2 * v2 + 2 * v3 + v4)
        v_new = v + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        q_new, jac_new = self._project(q4, x_new, t + dt)
        return q_new, jac_new, x_new, v_new
