"""Slow, obviously-correct twin of the simulator: scipy DOP853 on M^-1 (tau - h)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp

from pdg_pin.simulation.trajectory import Trajectory


def reference_trajectory(robot, gains, *, qd, q0, duration, dt, rtol, atol, effort_limit=None, ramp=None) -> Trajectory:
    """The same closed loop integrated by DOP853, sampled on the simulator's grid.

    Independent of the simulator's path: the full model with gravity, CRBA for M and
    ``nonLinearEffects`` for h = C qdot + G, a dense solve, the controller's G from
    ``computeGeneralizedGravity``. Vector-space robots only (nq == nv). ``effort_limit``
    (n,): the law clamped there (``np.clip``); ``ramp`` [s]: the set point moves from q0
    along 10 u^3 - 15 u^4 + 6 u^5, u = t / ramp, written out here from the formula.
    """
    model = robot.model
    data = model.createData()
    n = model.nv
    kp, kd, x_d = np.asarray(gains.kp), np.asarray(gains.kd), np.asarray(qd, float)
    x_0 = np.asarray(q0, float)

    def target(t):
        if ramp is None:
            return x_d
        u = min(max(t / ramp, 0.0), 1.0)
        return x_0 + (x_d - x_0) * (10 * u**3 - 15 * u**4 + 6 * u**5)

    def law(t, q, v):
        tau = kp * (target(t) - q) - kd * v + pin.computeGeneralizedGravity(model, data, q)
        return tau if effort_limit is None else np.clip(tau, -np.asarray(effort_limit), np.asarray(effort_limit))

    def rhs(t, y):
        q, v = y[:n], y[n:]
        mass = pin.crba(model, data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        h = pin.nonLinearEffects(model, data, q, v)
        return np.concatenate([v, np.linalg.solve(mass, law(t, q, v) - h)])

    steps = round(duration / dt)
    t = np.arange(steps + 1) * dt
    y0 = np.concatenate([x_0, np.zeros(n)])
    sol = solve_ivp(rhs, (0.0, t[-1]), y0, method="DOP853", t_eval=t, rtol=rtol, atol=atol)
    assert sol.success, sol.message
    q, v = sol.y[:n].T.copy(), sol.y[n:].T.copy()
    tau = np.array([law(tk, qk, vk) for tk, qk, vk in zip(t, q, v)])
    return Trajectory(
        t=t,
        q=q,
        qdot=v,
        tau=tau,
        x=q.copy(),
        qd=x_d,
        q0=np.asarray(q0, float),
        continuous=np.zeros(n, bool),
        joint_names=robot.joint_names,
        robot=robot.name,
        dt=dt,
        scheme="DOP853",
        effort_limit=None if effort_limit is None else np.asarray(effort_limit, float),
        saturated=effort_limit is not None,
        ramp=ramp,
    )


def sampled_reference(robot, gains, *, qd, q0, period, periods, rtol, atol):
    """A sampled PD+G controller (zero-order hold) on the plant, the plant integrated by
    DOP853 over each period under the torque computed at its start: the states at the
    control instants, shape (periods + 1, n) for q and for v. Vector-space robots only."""
    model = robot.model
    data = model.createData()
    n = model.nv
    kp, kd, x_d = np.asarray(gains.kp), np.asarray(gains.kd), np.asarray(qd, float)
    q, v = np.asarray(q0, float).copy(), np.zeros(n)
    qs, vs = [q.copy()], [v.copy()]
    for _ in range(periods):
        tau = kp * (x_d - q) - kd * v + pin.computeGeneralizedGravity(model, data, q)

        def rhs(_t, y, tau=tau):
            mass = pin.crba(model, data, y[:n])
            mass = np.triu(mass) + np.triu(mass, 1).T
            return np.concatenate([y[n:], np.linalg.solve(mass, tau - pin.nonLinearEffects(model, data, y[:n], y[n:]))])

        sol = solve_ivp(rhs, (0.0, period), np.concatenate([q, v]), method="DOP853", rtol=rtol, atol=atol)
        assert sol.success, sol.message
        q, v = sol.y[:n, -1].copy(), sol.y[n:, -1].copy()
        qs.append(q.copy())
        vs.append(v.copy())
    return np.array(qs), np.array(vs)


#: A pendulum on a continuous joint (its coordinate is (cos, sin): nq = 2, nv = 1), 1 kg at 0.5 m.
CONTINUOUS_PENDULUM = """<robot name="pendulum">
  <link name="base"/>
  <link name="arm"><inertial><origin xyz="0.5 0 0"/><mass value="1"/>
    <inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="spin" type="continuous"><parent link="base"/><child link="arm"/><axis xyz="0 1 0"/>
    <limit effort="50" velocity="10"/></joint>
</robot>
"""
