"""Smooth set points: :class:`MinimumJerk`, the quintic path from a start to a goal.

A step set point asks the controller for ``Kp (qd - q0)`` at once, which on real arms is
several times what the actuators have (docs/real-arm.md). A ramp moves the target along

    x_r(t) = x_0 + (x_goal - x_0) s(t / T),   s(u) = 10 u^3 - 15 u^4 + 6 u^5  (0 <= u <= 1)

and holds ``x_goal`` after ``T``: the minimum-jerk path between two rests (Flash and Hogan,
1985): zero velocity and acceleration at both ends, peak velocity ``1.875 |x_goal - x_0| / T``
at ``T / 2``, peak acceleration ``5.77 |x_goal - x_0| / T^2``. In joint space it is the
straight segment from x_0 to x_goal, run through with the profile s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .._frozen import ReadOnlyArrays

__all__ = ["MinimumJerk", "minimum_jerk_profile"]

#: Peak of ds/du of the quintic profile (at u = 1/2): the peak velocity is this times
#: |x_goal - x_0| / T.
PEAK_VELOCITY_FACTOR = 1.875
#: Peak of |d^2s/du^2| (at u = 1/2 -+ sqrt(3)/6): the peak acceleration is this times
#: |x_goal - x_0| / T^2.
PEAK_ACCELERATION_FACTOR = 10.0 / math.sqrt(3.0)


def minimum_jerk_profile(u: NDArray[np.float64] | float) -> NDArray[np.float64]:
    """s(u) = 10 u^3 - 15 u^4 + 6 u^5 with u clipped to [0, 1] (0 before, 1 after)."""
    v = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
    return np.asarray(v**3 * (10.0 + v * (-15.0 + 6.0 * v)), dtype=float)


@dataclass(frozen=True, eq=False)
class MinimumJerk(ReadOnlyArrays):
    """The minimum-jerk path from ``start`` to ``goal`` in ``duration`` seconds, then hold.

    Attributes:
        start: x_0, tuned coordinates at t = 0 [rad or m], shape (n,).
        goal: x_goal, held from t = duration on, shape (n,).
        duration: T [s], > 0.
    """

    start: NDArray[np.float64]
    goal: NDArray[np.float64]
    duration: float

    def position(self, t: NDArray[np.float64] | float) -> NDArray[np.float64]:
        """x_r(t): shape (n,) for a scalar t [s], (N, n) for times of shape (N,)."""
        s = minimum_jerk_profile(np.asarray(t, dtype=float) / self.duration)
        return self.start + np.multiply.outer(s, self.goal - self.start)

    def path(self, fractions: NDArray[np.float64]) -> NDArray[np.float64]:
        """Points of the path at ``fractions`` in [0, 1] of the way (N,) -> (N, n)."""
        return self.start + np.multiply.outer(np.asarray(fractions, dtype=float), self.goal - self.start)
