"""Mimic joints: an open tree whose mimic joints follow their masters, as a
:class:`pdg_pin.model.mechanism.Mechanism` on the independent joints.

A URDF ``<mimic>`` couples a joint to its master, ``q_mimic = multiplier * q_master +
offset`` (:class:`pdg_pin.intake.urdf.Mimic`). The tuned coordinates ``x`` (n,) are the
independent joints' (the masters' and every joint that mimics none); the tree's joint
coordinates are the affine map ``x_tree = S x + b`` with a constant ``S`` (nv, n) and
offset ``b`` (nv,). Because S is constant, the reduced dynamics are the tree's projected
(Lagrange with a linear constraint, no Jdot term):

- ``M_a = S^T M S``, ``G_a = S^T G``, ``dG_a/dx = S^T (dG/dq) S``;
- the Christoffel symbols of M_a are the tree's contracted with S:
  ``C_a(x, e_i) = S^T C(q, S e_i) S`` (``computeCoriolisMatrix`` is the Christoffel form);
- ``M_a xdd + S^T (C(q, v) v + G) = tau_a`` with ``v = S xdot``: a gripper's master joint
  is driven by one actuator that moves both fingers.

This is built on the model *without* Pinocchio's own mimic joints (``mimic=True``), whose
ABA, gravity derivatives and Coriolis matrix Pinocchio 4.1 does not support or gets wrong
(docs/urdf.md); Pinocchio's mimic CRBA and RNEA (exact there) are the tests' independent
reference. The closed-loop step is :class:`pdg_pin.simulation.steppers.ReducedStepper` on
:class:`LinearCoupling`, whose "projection" is the exact affine map.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..exceptions import ModelError
from ..intake.joints import JointSet
from ..intake.structure import Mimic
from ..kernels.dynamics import gravity_trajectory, mass_matrix


class LinearCoupling:
    """The kinematics of mimic couplings: ``x_tree = S x + b`` on a tree model.

    Args:
        model: the tree model (every joint independent, one coordinate each).
        tree: its joints.
        couplings: the mimic joints left in the model, each with its master in the model.
        name: the robot's name, for messages.

    Raises:
        ModelError: a master that is itself a mimic joint (a chain of mimics), or a mimic
            joint whose master is not in the model.
    """

    def __init__(self, model: pin.Model, tree: JointSet, couplings: Sequence[Mimic], name: str) -> None:
        self.model, self.data, self.name = model, model.createData(), name
        self.tree = tree
        by_joint = {m.joint: m for m in couplings}
        for m in couplings:
            if m.master in by_joint:
                raise ModelError(
                    f"'{name}': joint '{m.joint}' mimics '{m.master}', which mimics another joint; "
                    "pdg_pin couples a mimic joint to an independent master only",
                    joint=m.joint,
                )
            if m.master not in tree.names:
                raise ModelError(
                    f"'{name}': joint '{m.joint}' mimics '{m.master}', which is not in the model "
                    "(locked?); lock the mimic joint too",
                    joint=m.joint,
                )
        self.actuated_joints = tuple(n for n in tree.names if n not in by_joint)
        self.ia = tree.index(self.actuated_joints)
        self.na = len(self.ia)
        self.neutral = pin.neutral(model)
        column = {name: k for k, name in enumerate(self.actuated_joints)}
        self.s = np.zeros((model.nv, self.na))
        self.b = np.zeros(model.nv)
        for i, joint in enumerate(tree.names):
            if joint in by_joint:
                m = by_joint[joint]
                self.s[i, column[m.master]] = m.multiplier
                self.b[i] = m.offset
            else:
                self.s[i, column[joint]] = 1.0
        self.s.flags.writeable = False
        self.b.flags.writeable = False

    # -- the interface ReducedStepper uses (that of ClosedChain)

    def configuration(self, x_a: NDArray[np.float64]) -> NDArray[np.float64]:
        """The tree configuration q (nq,) of independent coordinates x_a (n,)."""
        return pin.integrate(self.model, self.neutral, self.s @ np.asarray(x_a, dtype=float) + self.b)

    def actuated(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Independent coordinates x_a (n,) of a configuration q (nq,)."""
        return pin.difference(self.model, self.neutral, q)[self.ia]

    def with_actuated(self, q: NDArray[np.float64], x_a: NDArray[np.float64]) -> NDArray[np.float64]:
        """The coupled configuration at x_a (the guess q is not needed: the map is exact)."""
        return self.configuration(x_a)

    def project(self, q: NDArray[np.float64]) -> tuple[NDArray[np.float64], float, None]:
        """Nothing to project: (q, 0 residual, no Jacobian)."""
        return q, 0.0, None

    def basis(self, q: NDArray[np.float64] | None = None, jacobian: object = None) -> NDArray[np.float64]:
        """S = dq/dx_a, shape (nv, n), constant."""
        return self.s

    def bias(
        self, q: NDArray[np.float64], v_a: NDArray[np.float64], *, jacobian: object = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """(S, M_a, b_a) at q with independent velocities v_a: b_a = S^T (C(q, v) v + G), v = S v_a."""
        m_a = self.s.T @ mass_matrix(self.model, self.data, q) @ self.s
        h = pin.rnea(self.model, self.data, q, self.s @ v_a, np.zeros(self.model.nv))
        return self.s, m_a, self.s.T @ h

    def describe(self, x_a: NDArray[np.float64]) -> str:
        return ", ".join(f"{n} = {v:.6g}" for n, v in zip(self.actuated_joints, x_a))


def coupled_periodic(coupling: LinearCoupling, periodic: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Per independent joint, shape (n,): periodic (``periodic``, its own range a full
    turn) and every follower repeats with it: a revolute or continuous follower with an
    integer multiplier. A master with a prismatic follower, or a multiplier such as 0.5,
    is bounded over its one-turn box [-pi, pi] instead: x + 2 pi is not the same posture."""
    out = np.array(periodic, dtype=bool)
    types = dict(zip(coupling.tree.names, coupling.tree.types))
    for row, joint in enumerate(coupling.tree.names):
        column = np.flatnonzero(coupling.s[row])
        if joint in coupling.actuated_joints or not len(column):
            continue
        multiplier = float(coupling.s[row, column[0]])
        if types[joint] == "prismatic" or not multiplier.is_integer():
            out[column[0]] = False
    return out


class CoupledMechanism:
    """An open tree with mimic couplings, on its independent joints (module docstring)."""

    def __init__(self, coupling: LinearCoupling) -> None:
        c = coupling
        self.coupling, self.model = c, c.model
        self._data = c.model.createData()
        tuned = c.tree.subset(c.actuated_joints)
        self.joint_names: tuple[str, ...] = tuned.names
        self.lower, self.upper = tuned.sample_lower, tuned.sample_upper
        self.periodic, self.continuous = coupled_periodic(c, tuned.periodic), tuned.continuous
        self._s = c.s

    @property
    def n(self) -> int:
        return self.coupling.na

    def configuration(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        return self.coupling.configuration(x)

    def coordinates(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        return self.coupling.actuated(np.asarray(q, dtype=float))

    def coordinate_trajectory(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        if self.model.nq == self.model.nv and not np.any(self.coupling.neutral):
            return np.ascontiguousarray(q[:, self.coupling.ia])
        return np.array([self.coordinates(qk) for qk in q]).reshape(len(q), self.n)

    def velocity(self, q: NDArray[np.float64], xdot: NDArray[np.float64]) -> NDArray[np.float64]:
        return self._s @ np.asarray(xdot, dtype=float)

    def tuned_velocity(self, v: NDArray[np.float64]) -> NDArray[np.float64]:
        return v[..., self.coupling.ia]

    def mass_matrix(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """M_a = S^T M S, shape (n, n), symmetric."""
        return self._s.T @ mass_matrix(self.model, self._data, self.configuration(x)) @ self._s

    def gravity(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """G_a = S^T G, shape (n,)."""
        return self._s.T @ pin.computeGeneralizedGravity(self.model, self._data, self.configuration(x))

    def gravity_jacobian(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """dG_a/dx = S^T (dG/dq) S, shape (n, n)."""
        dg = pin.computeGeneralizedGravityDerivatives(self.model, self._data, self.configuration(x))
        return self._s.T @ dg @ self._s

    def christoffel_column(self, x: NDArray[np.float64], i: int) -> NDArray[np.float64]:
        """C_a(x, e_i) = S^T C(q, S e_i) S, shape (n, n): entry [k, j] = c_ijk of M_a."""
        c = pin.computeCoriolisMatrix(self.model, self._data, self.configuration(x), self._s[:, i].copy())
        return self._s.T @ c @ self._s

    def gravity_trajectory(
        self, q: NDArray[np.float64], *, model: pin.Model | None = None, threads: int | None = None
    ) -> NDArray[np.float64]:
        """G_a = S^T G at every configuration q (N, nq) -> (N, n)."""
        return gravity_trajectory(self.model if model is None else model, q, threads) @ self._s

    def closure_error_trajectory(self, q: NDArray[np.float64]) -> None:
        return None
