"""The integration steps of the PD+G closed loop, one per mechanism and scheme.

Every stepper advances the full tree state (q (nq,), v (nv,)) and writes the state after
each step into ``q_out[k]``, ``v_out[k]``; every :data:`CHECK_EVERY` steps it calls
``keep_going(rows written)``, which checks the new rows (and reports progress) and may stop
the run. :func:`pdg_pin.simulation.simulate` is the one driver around them.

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

Closed chains (:class:`ReducedStepper`)
---------------------------------------
PD+G on the actuated joints in reduced coordinates: the reduced Lagrange equations at the
assembled q (:meth:`pdg_pin.closed_chain.ClosedChain.bias`), then the new actuated
coordinates, then a Newton projection of the passive coordinates onto the closure,
warm-started from the first-order prediction ``q (+) dt S v``. ``semi-implicit``:
``(M_a + dt Kd) dv = dt (tau - b_a)`` (``b_a`` includes the plant's G_a); ``rk4``: RK4 on
(x_a, xdot_a) with the closure projected at each stage.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from .closed_chain import ClosedChain
from .controller import Controller
from .exceptions import ModelError, SimulationDiverged

SCHEMES = ("semi-implicit", "rk4")
DEFAULT_SCHEME = "semi-implicit"
#: Steps between two divergence checks (and progress reports): cheap enough to be
#: invisible (one vectorised check per chunk), early enough to stop within 0.25 s at 1 kHz.
CHECK_EVERY = 256
#: A closure violation above this [m] after a step's projection means the mechanism left
#: the range where it assembles: the run is stopped as diverged.
PROJECTION_FAIL = 1e-9

KeepGoing = Callable[[int], bool]


class Stepper(Protocol):
    """Advances a closed loop from (q, v), writing ``q_out.shape[0]`` steps at most."""

    def run(self, q: NDArray[np.float64], v: NDArray[np.float64], q_out: NDArray[np.float64],
            v_out: NDArray[np.float64], keep_going: KeepGoing) -> int:
        """Rows written (fewer when ``keep_going`` returned False)."""
        ...


def is_vector_space(model: pin.Model) -> bool:
    """True when every joint's configuration is its coordinate (nq == nv): there
    pin.integrate(q, w) is exactly q + w."""
    return bool(model.nq == model.nv)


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


class TreeSemiImplicit:
    """Semi-implicit Euler with implicit damping, one ABA call per step (module docstring)."""

    def __init__(self, model: pin.Model, controller: Controller, dt: float) -> None:
        c = controller
        self._plant, self._c, self._dt = model, c, dt
        self._cancel = c.gravity_model is None
        self._model = stepping_model(model, dt, c.kd, gravity=not self._cancel)
        self._data = self._model.createData()
        self._vector = is_vector_space(model)
        self._g_data = None if c.gravity_model is None else c.gravity_model.createData()

    def run(self, q: NDArray[np.float64], v: NDArray[np.float64], q_out: NDArray[np.float64],
            v_out: NDArray[np.float64], keep_going: KeepGoing) -> int:
        if self._vector and self._cancel:
            return self._run_fast(q, v, q_out, v_out, keep_going)
        c, dt = self._c, self._dt
        model, data, plant = self._model, self._data, self._plant
        kd_dt = c.kd / dt
        w = v * dt
        for k in range(q_out.shape[0]):
            tau = c.kp * pin.difference(plant, q, c.q_d) - kd_dt * w
            if c.gravity_model is not None:
                tau += pin.computeGeneralizedGravity(c.gravity_model, self._g_data, q)
            w = w + pin.aba(model, data, q, w, tau)
            q = pin.integrate(plant, q, w)
            q_out[k], v_out[k] = q, w / dt
            if (k + 1) % CHECK_EVERY == 0 and not keep_going(k + 1):
                return k + 1
        return int(q_out.shape[0])

    def _run_fast(self, q: NDArray[np.float64], v: NDArray[np.float64], q_out: NDArray[np.float64],
                  v_out: NDArray[np.float64], keep_going: KeepGoing) -> int:
        """Vector-space configuration (q (+) w = q + w exactly) and G cancelling.

        Row k of ``history`` is z_k = [q_k, w_k, 1]: the law is one matrix product
        ``tau = gain @ z_k`` and the step writes z_{k+1} in place through views of its
        row (each made once, then carried to the next step), so a step is four calls
        (law, ABA, two additions) and no copy.
        """
        c, dt, n = self._c, self._dt, self._plant.nv
        gain = np.zeros((n, 2 * n + 1))
        gain[:, :n] = -np.diag(c.kp)
        gain[:, n : 2 * n] = -np.diag(c.kd) / dt
        gain[:, 2 * n] = c.kp * c.q_d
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
        return int(total)


class TreeRK4:
    """Classical RK4 on (q, qdot) with pin.integrate, four ABA calls per step."""

    def __init__(self, model: pin.Model, controller: Controller, dt: float) -> None:
        self._plant, self._c, self._dt = model, controller, dt
        self._model = model.copy()
        if controller.gravity_model is None:
            self._model.gravity = pin.Motion.Zero()  # G cancels exactly
            self._g_data = None
        else:
            self._g_data = controller.gravity_model.createData()
        self._data = self._model.createData()

    def _accel(self, q: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
        c = self._c
        tau = c.kp * pin.difference(self._plant, q, c.q_d) - c.kd * v
        if c.gravity_model is not None:
            tau = tau + pin.computeGeneralizedGravity(c.gravity_model, self._g_data, q)
        return pin.aba(self._model, self._data, q, v, tau)

    def run(self, q: NDArray[np.float64], v: NDArray[np.float64], q_out: NDArray[np.float64],
            v_out: NDArray[np.float64], keep_going: KeepGoing) -> int:
        model, dt, h = self._plant, self._dt, self._dt / 2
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
        return int(q_out.shape[0])


class ReducedStepper:
    """PD+G on the actuated joints of a closed chain, in reduced coordinates (module
    docstring). The terms (S, M_a, b_a, G_a) and the torque at the current state are
    computed once per step and reused by the next step (the semi-implicit solve, RK4's
    first stage).
    """

    def __init__(self, chain: ClosedChain, controller: Controller, dt: float, scheme: str) -> None:
        self.c, self.ctl, self.dt, self.scheme = chain, controller, dt, scheme
        g = controller.gravity_model
        self._g_data = None if g is None else g.createData()

    def _project(self, q_guess: NDArray[np.float64], x_a: NDArray[np.float64],
                 t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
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

    def _torque(self, x_a, v_a, g_c):
        return self.ctl.torque(x_a, v_a, g_c)

    def run(self, q: NDArray[np.float64], v: NDArray[np.float64], q_out: NDArray[np.float64],
            v_out: NDArray[np.float64], keep_going: KeepGoing) -> int:
        c, dt = self.c, self.dt
        damping = dt * np.diag(self.ctl.kd)
        x_a, v_a = c.actuated(q), v[c.ia].copy()
        q, jac = self._project(q, x_a, 0.0)
        s, m_a, b_a, g_c = self._terms(q, jac, v_a)
        tau = self._torque(x_a, v_a, g_c)
        for k in range(q_out.shape[0]):
            t = (k + 1) * dt
            if self.scheme == "rk4":
                a1 = np.linalg.solve(m_a, tau - b_a)
                q, jac, x_a, v_a = self._rk4(q, s, a1, x_a, v_a, t)
            else:
                v_a = v_a + np.linalg.solve(m_a + damping, dt * (tau - b_a))
                x_a = x_a + dt * v_a
                q, jac = self._project(pin.integrate(c.model, q, dt * (s @ v_a)), x_a, t)
            s, m_a, b_a, g_c = self._terms(q, jac, v_a)
            tau = self._torque(x_a, v_a, g_c)
            q_out[k], v_out[k] = q, s @ v_a
            if (k + 1) % CHECK_EVERY == 0 and not keep_going(k + 1):
                return k + 1
        return int(q_out.shape[0])

    def _accel(self, q_guess, x_a, v_a, t):
        q, jac = self._project(q_guess, x_a, t)
        s, m_a, b_a, g_c = self._terms(q, jac, v_a)
        return q, np.linalg.solve(m_a, self._torque(x_a, v_a, g_c) - b_a)

    def _rk4(self, q, s, a1, x, v, t):
        """One RK4 step from the assembled q with basis s and first-stage acceleration a1:
        three more reduced-dynamics evaluations, then the projection of the result."""
        dt, h, model = self.dt, self.dt / 2, self.c.model
        v2 = v + h * a1
        _, a2 = self._accel(pin.integrate(model, q, h * (s @ v)), x + h * v, v2, t)
        v3 = v + h * a2
        _, a3 = self._accel(pin.integrate(model, q, h * (s @ v2)), x + h * v2, v3, t)
        v4 = v + dt * a3
        q4, a4 = self._accel(pin.integrate(model, q, dt * (s @ v3)), x + dt * v3, v4, t)
        x_new = x + dt / 6 * (v + 2 * v2 + 2 * v3 + v4)
        v_new = v + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        q_new, jac_new = self._project(q4, x_new, t)
        return q_new, jac_new, x_new, v_new
