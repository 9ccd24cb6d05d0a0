"""The PD+G law of eq. (9) on a robot's tuned coordinates: :class:`Controller`.

    tau = Kp (x_d - x) - Kd xdot + G_c(x)

with ``x`` the tuned coordinates (every joint of an open chain, the actuated joints of a
closed chain), the error wrapped to (-pi, pi] on continuous joints, and ``G_c`` the gravity
torque of the *controller's* model: the plant's own by default (then it cancels exactly in
the closed loop), or another model's (a payload or a mass error the controller does not
know about).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray


@dataclass(frozen=True, eq=False)
class Controller:
    """PD+G for one robot, ready to be stepped.

    Attributes:
        kp, kd: diagonal gains, shape (n,) [N m/rad, N m s/rad (or N/m, N s/m)].
        x_d: set point, tuned coordinates, shape (n,) [rad or m].
        q_d: the set point as a Pinocchio configuration of the tree, shape (nq,).
        continuous: per tuned joint, True where the error wraps, shape (n,).
        gravity_model: the tree model the controller's G comes from, or None when it is
            the plant's (then G cancels exactly).
    """

    kp: NDArray[np.float64]
    kd: NDArray[np.float64]
    x_d: NDArray[np.float64]
    q_d: NDArray[np.float64]
    continuous: NDArray[np.bool_]
    gravity_model: pin.Model | None = None

    def error(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """x_d - x [rad or m], wrapped on continuous joints; x shape (..., n)."""
        e = self.x_d - x
        if not self.continuous.any():
            return e
        wrapped = (e + math.pi) % (2 * math.pi) - math.pi
        return np.where(self.continuous, wrapped, e)

    def torque(self, x: NDArray[np.float64], xdot: NDArray[np.float64],
               gravity: NDArray[np.float64]) -> NDArray[np.float64]:
        """The law at states x, xdot (shape (..., n)) with the controller's G there."""
        return self.kp * self.error(x) - self.kd * xdot + gravity
