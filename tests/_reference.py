"""Slow, obviously-correct twin of the simulator: scipy DOP853 on M^-1 (tau - h)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp

from pdg_pin.trajectory import Trajectory


def reference_trajectory(robot, gains, *, qd, q0, duration, dt, rtol, atol) -> Trajectory:
    """The same closed loop integrated by DOP853, sampled on the simulator's grid.

    Independent of the simulator's path: the full model with gravity, CRBA for M and
    ``nonLinearEffects`` for h = C qdot + G, a dense solve, the controller's G from
    ``computeGeneralizedGravity``. Vector-space robots only (nq == nv).
    """
    model = robot.model
    data = model.createData()
    n = model.nv
    kp, kd, x_d = np.asarray(gains.kp), np.asarray(gains.kd), np.asarray(qd, float)

    def law(q, v):
        return kp * (x_d - q) - kd * v + pin.computeGeneralizedGravity(model, data, q)

    def rhs(_t, y):
        q, v = y[:n], y[n:]
        mass = pin.crba(model, data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        h = pin.nonLinearEffects(model, data, q, v)
        return np.concatenate([v, np.linalg.solve(mass, law(q, v) - h)])

    steps = round(duration / dt)
    t = np.arange(steps + 1) * dt
    y0 = np.concatenate([np.asarray(q0, float), np.zeros(n)])
    sol = solve_ivp(rhs, (0.0, t[-1]), y0, method="DOP853", t_eval=t, rtol=rtol, atol=atol)
    assert sol.success, sol.message
    q, v = sol.y[:n].T.copy(), sol.y[n:].T.copy()
    tau = np.array([law(qk, vk) for qk, vk in zip(q, v)])
    return Trajectory(
        t=t, q=q, qdot=v, tau=tau, x=q.copy(), qd=x_d, q0=np.asarray(q0, float),
        continuous=np.zeros(n, bool), joint_names=robot.joint_names, robot=robot.name, dt=dt, scheme="DOP853",
    )
