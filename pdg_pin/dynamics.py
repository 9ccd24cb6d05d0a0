"""The dynamics quantities the paper's bounds are taken of, at one configuration.

:class:`TreeDynamics` evaluates, from Pinocchio, at joint coordinates ``x`` (shape (n,)):

- the inertia matrix ``M(q)`` (CRBA, symmetrised: :func:`mass_matrix`), shape (n, n) [kg m^2];
- the gravity torque ``G(q)`` (RNEA at zero velocity), shape (n,) [N m];
- its Jacobian ``dG/dq`` (``computeGeneralizedGravityDerivatives``), shape (n, n),
  row i = dG_i/dq [N m/rad];
- the Christoffel symbols of the first kind ``c[i, j, k] = c_ijk(q)`` with
  ``C(q, qdot)[k, j] = sum_i c_ijk qdot_i`` (paper Section II), from
  ``computeCoriolisMatrix`` at unit velocities: ``c_ijk = C(q, e_i)[k, j]``.

Anything with the same methods (a closed chain's reduced dynamics, say) can be given to
:func:`pdg_pin.bounds.compute_bounds` instead.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray


class Dynamics(Protocol):
    """What :func:`pdg_pin.bounds.compute_bounds` needs of a robot's dynamics."""

    joint_names: tuple[str, ...]
    lower: NDArray[np.float64]  # box the bounds are taken over, shape (n,)
    upper: NDArray[np.float64]
    periodic: NDArray[np.bool_]  # True where the quantities repeat with period 2 pi

    def mass_matrix(self, x: NDArray[np.float64]) -> NDArray[np.float64]: ...

    def gravity_jacobian(self, x: NDArray[np.float64]) -> NDArray[np.float64]: ...

    def christoffel_column(self, x: NDArray[np.float64], i: int) -> NDArray[np.float64]: ...


def mass_matrix(model: pin.Model, data: pin.Data, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """M(q), shape (nv, nv) [kg m^2 / kg], symmetric: Pinocchio's CRBA fills only the
    upper triangle, mirrored here."""
    upper = pin.crba(model, data, q)
    return np.triu(upper) + np.triu(upper, 1).T


class TreeDynamics:
    """Pinocchio dynamics of an open-chain robot as functions of joint coordinates.

    Args:
        robot: a :class:`pdg_pin.robot.Robot`.
    """

    def __init__(self, robot) -> None:
        self._robot = robot
        self._model = robot.model
        self._data = robot.model.createData()
        self.joint_names: tuple[str, ...] = robot.joint_names
        self.lower = robot.sample_lower
        self.upper = robot.sample_upper
        self.periodic = robot.periodic
        self._zero = np.zeros(robot.n)

    @property
    def n(self) -> int:
        return self._model.nv

    def _q(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        return pin.integrate(self._model, self._robot.neutral, x)

    def mass_matrix(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """M(q), shape (n, n) [kg m^2 / kg], symmetric."""
        return mass_matrix(self._model, self._data, self._q(x))

    def gravity(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """G(q), shape (n,) [N m or N]."""
        return pin.computeGeneralizedGravity(self._model, self._data, self._q(x)).copy()

    def gravity_jacobian(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """dG/dq, shape (n, n): entry [i, j] = dG_i/dq_j."""
        return pin.computeGeneralizedGravityDerivatives(self._model, self._data, self._q(x)).copy()

    def christoffel_column(self, x: NDArray[np.float64], i: int) -> NDArray[np.float64]:
        """C(q, e_i), shape (n, n): entry [k, j] = c_ijk(q)."""
        e_i = self._zero.copy()
        e_i[i] = 1.0
        return pin.computeCoriolisMatrix(self._model, self._data, self._q(x), e_i).copy()

    def christoffel(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """All Christoffel symbols, shape (n, n, n): entry [i, j, k] = c_ijk(q)."""
        return np.stack([self.christoffel_column(x, i).T for i in range(self.n)])
