"""The dynamics of a robot's tuned coordinates: the :class:`Mechanism` protocol, and
:class:`TreeMechanism`, the open chain's.

pdg_pin tunes, bounds and simulates a robot in its *tuned coordinates* ``x`` (shape
(n,)): angles [rad] of revolute joints and positions [m] of prismatic ones. For an open
chain they are the coordinates of every joint of the Pinocchio tree model (the identity
case, :class:`TreeMechanism`); for a closed chain, the actuated joints' coordinates, the
passive joints following from the loop closure
(:class:`pdg_pin.model.closed_chain_mechanism.ClosedChainMechanism`).

A mechanism gives, at joint coordinates ``x``:

- the inertia matrix ``M(x)`` (n, n) [kg m^2], the gravity torque ``G(x)`` (n,) [N m],
  its Jacobian ``dG/dx`` (n, n) (row i = dG_i/dx), and the Christoffel symbols of the first
  kind, ``christoffel_column(x, i)[k, j] = c_ijk`` with
  ``C(x, xdot)[k, j] = sum_i c_ijk xdot_i`` (paper Section II);
- the maps between ``x`` and the tree's configuration ``q`` (nq,) and velocity ``v`` (nv,);
- along a run, G at every recorded configuration (the applied torque is computed from it
  on first read). The simulation picks the step that advances the closed loop from the
  mechanism's kind (:func:`pdg_pin.simulation.steppers.stepper_for`): the model knows
  nothing of controllers.

``lower``/``upper``/``periodic`` are the box the paper's bounds are taken over (the joint
limits; a full turn [-pi, pi] on periodic joints).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..intake.joints import JointSet
from ..kernels.dynamics import gravity_trajectory, is_vector_space, mass_matrix


class Dynamics(Protocol):
    """What the bounds need: the box and M, dG/dx and the Christoffel symbols on it."""

    joint_names: tuple[str, ...]
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    periodic: NDArray[np.bool_]

    def mass_matrix(self, x: NDArray[np.float64]) -> NDArray[np.float64]: ...

    def gravity_jacobian(self, x: NDArray[np.float64]) -> NDArray[np.float64]: ...

    def christoffel_column(self, x: NDArray[np.float64], i: int) -> NDArray[np.float64]: ...


class Mechanism(Dynamics, Protocol):
    """What bounds, tuning and simulation need of a robot's dynamics (module docstring)."""

    model: pin.Model
    continuous: NDArray[np.bool_]

    @property
    def n(self) -> int: ...

    def configuration(self, x: NDArray[np.float64]) -> NDArray[np.float64]: ...

    def coordinates(self, q: NDArray[np.float64]) -> NDArray[np.float64]: ...

    def coordinate_trajectory(self, q: NDArray[np.float64]) -> NDArray[np.float64]: ...

    def velocity(self, q: NDArray[np.float64], xdot: NDArray[np.float64]) -> NDArray[np.float64]: ...

    def tuned_velocity(self, v: NDArray[np.float64]) -> NDArray[np.float64]: ...

    def gravity(self, x: NDArray[np.float64]) -> NDArray[np.float64]: ...

    def gravity_trajectory(
        self, q: NDArray[np.float64], *, model: pin.Model | None = None, threads: int | None = None
    ) -> NDArray[np.float64]: ...

    def closure_error_trajectory(self, q: NDArray[np.float64]) -> NDArray[np.float64] | None: ...


class TreeMechanism:
    """An open chain: every joint of the Pinocchio model is tuned.

    Args:
        model: the Pinocchio model (fixed base, one coordinate per joint).
        joints: its joints (:func:`pdg_pin.intake.joints.model_joints`).
    """

    def __init__(self, model: pin.Model, joints: JointSet) -> None:
        self.model = model
        self._data = model.createData()
        self.joints = joints
        self.joint_names: tuple[str, ...] = joints.names
        self.lower = joints.sample_lower
        self.upper = joints.sample_upper
        self.periodic = joints.periodic
        self.continuous = joints.continuous
        self.neutral = pin.neutral(model)
        self._vector = is_vector_space(model)
        self._neutral_is_zero = self._vector and not np.any(self.neutral)
        self._zero = np.zeros(model.nv)

    @property
    def n(self) -> int:
        return int(self.model.nv)

    # -- coordinates

    def configuration(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Pinocchio configuration q (nq,) of joint coordinates x (n,)."""
        return pin.integrate(self.model, self.neutral, np.asarray(x, dtype=float))

    def coordinates(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Joint coordinates x (n,) of a configuration q (nq,)."""
        return pin.difference(self.model, self.neutral, np.asarray(q, dtype=float))

    def coordinate_trajectory(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Joint coordinates (N, n) of configurations q (N, nq); ``q`` itself when they are
        equal (no continuous joint, neutral 0: results keep read-only views, so sharing is
        safe and saves a copy of the run)."""
        if self._neutral_is_zero:
            return q
        if self._vector:
            return q - self.neutral
        return np.array([self.coordinates(qk) for qk in q])

    def velocity(self, q: NDArray[np.float64], xdot: NDArray[np.float64]) -> NDArray[np.float64]:
        """The tree velocity v (nv,) of joint velocities xdot (n,): the same numbers."""
        return np.array(xdot, dtype=float)

    def tuned_velocity(self, v: NDArray[np.float64]) -> NDArray[np.float64]:
        """Joint velocities of tree velocities v (..., nv): ``v`` itself."""
        return v

    # -- dynamics at x

    def mass_matrix(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """M(x), shape (n, n) [kg m^2 / kg], symmetric."""
        return mass_matrix(self.model, self._data, self.configuration(x))

    def gravity(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """G(x), shape (n,) [N m or N]."""
        return pin.computeGeneralizedGravity(self.model, self._data, self.configuration(x)).copy()

    def gravity_jacobian(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """dG/dx, shape (n, n): entry [i, j] = dG_i/dx_j."""
        return pin.computeGeneralizedGravityDerivatives(self.model, self._data, self.configuration(x)).copy()

    def christoffel_column(self, x: NDArray[np.float64], i: int) -> NDArray[np.float64]:
        """C(x, e_i), shape (n, n): entry [k, j] = c_ijk(x) (``computeCoriolisMatrix`` is
        the Christoffel-form C)."""
        e_i = self._zero.copy()
        e_i[i] = 1.0
        return pin.computeCoriolisMatrix(self.model, self._data, self.configuration(x), e_i).copy()

    def christoffel(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """All Christoffel symbols, shape (n, n, n): entry [i, j, k] = c_ijk(x)."""
        return np.stack([self.christoffel_column(x, i).T for i in range(self.n)])

    # -- along a run

    def gravity_trajectory(
        self, q: NDArray[np.float64], *, model: pin.Model | None = None, threads: int | None = None
    ) -> NDArray[np.float64]:
        """G at every configuration q (N, nq) -> (N, n), from ``model`` (default: this one)."""
        return gravity_trajectory(self.model if model is None else model, q, threads)

    def closure_error_trajectory(self, q: NDArray[np.float64]) -> None:
        """An open chain has no closure."""
        return None
