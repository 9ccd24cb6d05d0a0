"""The PD+G law of eq. (9) on a robot's tuned coordinates: :class:`Controller`.

    tau = sat( Kp (x_r(t) - x) - Kd xdot + G_c(x) )

with ``x`` the tuned coordinates (every joint of an open chain, the actuated joints of a
closed chain), the error wrapped to (-pi, pi] on continuous joints, and ``G_c`` the gravity
torque of the *controller's* model: the plant's own by default (then it cancels exactly in
the closed loop), or another model's (a payload or a mass error the controller does not
know about).

Three options make it a law a real drive can run (docs/real-arm.md):

- ``x_r(t)``: the set point, ``x_d`` itself (a step, the paper's case) or a minimum-jerk
  ramp to it (:class:`pdg_pin.simulation.setpoints.MinimumJerk`); the damping stays on the joint
  velocity, ``-Kd xdot``, as in eq. (9): the ramp moves the set point, it adds no velocity
  feed-forward;
- ``sat``: each component clamped to ``[-effort_limit_i, effort_limit_i]`` (inf:
  unlimited), like a drive at its current limit; no clamp when ``effort_limit`` is None;
- a sampled controller: the law evaluated every ``hold`` plant steps and held in between
  (zero-order hold); ``hold=None`` is the continuous-time law.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..spatial import wrap_angle
from .setpoints import MinimumJerk


@dataclass(frozen=True, eq=False)
class Controller:
    """PD+G for one robot, ready to be stepped.

    Attributes:
        kp, kd: diagonal gains, shape (n,) [N m/rad, N m s/rad (or N/m, N s/m)].
        x_d: the final set point, tuned coordinates, shape (n,) [rad or m].
        q_d: the final set point as a Pinocchio configuration of the tree, shape (nq,).
        continuous: per tuned joint, True where the error wraps, shape (n,).
        gravity_model: the tree model the controller's G comes from, or None when it is
            the plant's (then G cancels exactly, unless the torque is clamped or held).
        effort_limit: the clamp per joint [N m or N], shape (n,), inf where unlimited;
            None: no clamp.
        ramp: the set point's path to ``x_d`` (then ``x_r(t) = ramp.position(t)``), or
            None for a step.
        hold: plant steps per control period (the law is evaluated at steps 0, hold,
            2 hold, ... and held in between), or None for a continuous-time controller.
    """

    kp: NDArray[np.float64]
    kd: NDArray[np.float64]
    x_d: NDArray[np.float64]
    q_d: NDArray[np.float64]
    continuous: NDArray[np.bool_]
    gravity_model: pin.Model | None = None
    effort_limit: NDArray[np.float64] | None = None
    ramp: MinimumJerk | None = None
    hold: int | None = None

    @property
    def cancels_gravity(self) -> bool:
        """True when the plant's G and the controller's cancel exactly in the closed loop:
        the plant's own G, applied continuously and unclamped."""
        return self.gravity_model is None and self.effort_limit is None and self.hold is None

    def target(self, t: float | NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """x_r(t) [rad or m]: (n,) for a scalar t, (N, n) for times (N,); x_d when t is None
        or there is no ramp."""
        if self.ramp is None or t is None:
            return self.x_d
        return self.ramp.position(t)

    def error(self, x: NDArray[np.float64], t: float | NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """x_r(t) - x [rad or m], wrapped on continuous joints; x shape (..., n)."""
        e = self.target(t) - x
        if not self.continuous.any():
            return e
        wrapped = wrap_angle(e)
        return np.where(self.continuous, wrapped, e)

    def clamp(self, tau: NDArray[np.float64]) -> NDArray[np.float64]:
        """tau clamped to the effort limits (tau itself when there is no clamp)."""
        if self.effort_limit is None:
            return tau
        return np.clip(tau, -self.effort_limit, self.effort_limit)

    def command(
        self,
        x: NDArray[np.float64],
        xdot: NDArray[np.float64],
        gravity: NDArray[np.float64],
        t: float | NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """The law before the clamp at states x, xdot (shape (..., n)) at times t."""
        return self.kp * self.error(x, t) - self.kd * xdot + gravity

    def torque(
        self,
        x: NDArray[np.float64],
        xdot: NDArray[np.float64],
        gravity: NDArray[np.float64],
        t: float | NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """The applied law (clamped) at states x, xdot (shape (..., n)) at times t."""
        return self.clamp(self.command(x, xdot, gravity, t))

    def applied_torque(
        self, t: NDArray[np.float64], x: NDArray[np.float64], xdot: NDArray[np.float64], gravity: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """The torque applied along a recorded run (samples t (N,), x and xdot (N, n), the
        controller's G there (N, n)): the law at each sample, or with a zero-order hold
        the law at the last control instant (every ``hold`` samples), clamped."""
        if self.hold is None or self.hold == 1:
            return self.torque(x, xdot, gravity, t)
        instants = (np.arange(t.shape[0]) // self.hold) * self.hold
        held = np.unique(instants)
        values = self.torque(x[held], xdot[held], gravity[held], t[held])
        return values[np.searchsorted(held, instants)]
