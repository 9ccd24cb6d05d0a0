"""A closed chain as a :class:`pdg_pin.mechanism.Mechanism` on its actuated joints.

The tuned coordinates are the actuated joints' ``x_a`` (n_a,); a configuration of the tree
is the mechanism assembled there (:meth:`pdg_pin.closed_chain.ClosedChain.assemble`), a
velocity ``v = S(q) xdot_a``. ``mass_matrix`` is ``M_a = S^T M S``; ``gravity_jacobian``
is ``dG_a/dx_a`` by central finite differences of ``G_a = S^T G`` along the manifold (step
:data:`FD_STEP`); ``christoffel_column`` is c_ijk of M_a from central differences of M_a.
The box is the actuated joints' limits (the declared working range), where the mechanism
must assemble. The stepper is :class:`pdg_pin.steppers.ReducedStepper`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from .closed_chain import CONTINUATION_STEP, ClosedChain
from .controller import Controller
from .steppers import ReducedStepper, Stepper

#: Central finite-difference step on the actuated coordinates [rad] for dG_a/dx_a and
#: dM_a/dx_a: truncation ~h^2 ~ 1e-8 relative, round-off ~eps/h ~ 1e-11.
FD_STEP = 1e-4
#: Assembled states kept: a sample and its 2 n_a neighbours of a central difference.
_STATE_CACHE = 8


def central_difference(fun: Callable[[NDArray[np.float64]], NDArray[np.float64]], x: NDArray[np.float64],
                       i: int, step: float) -> NDArray[np.float64]:
    """``d fun / d x_i`` at x (shape (n,)) by the central difference with ``step``:
    ``(fun(x + h e_i) - fun(x - h e_i)) / (2 h)``, shaped like ``fun(x)``."""
    e = np.zeros(x.size)
    e[i] = step
    return (fun(x + e) - fun(x - e)) / (2 * step)


class ClosedChainMechanism:
    """The reduced dynamics of a closed chain on its actuated joints (module docstring).

    Args:
        chain: the chain's kinematics.
    """

    def __init__(self, chain: ClosedChain) -> None:
        self.chain = chain
        self.model = chain.model
        self.joint_names: tuple[str, ...] = chain.actuated_joints
        self.lower = chain.lower
        self.upper = chain.upper
        self.periodic = chain.periodic
        self.continuous = chain.tree.continuous[chain.ia]
        self._last_q: NDArray[np.float64] | None = None
        self._last_x: NDArray[np.float64] | None = None
        self._last_s: NDArray[np.float64] | None = None
        self._cache: dict[bytes, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}
        self._dm_x: NDArray[np.float64] | None = None  # christoffel_column(x, i) for all i
        self._dm: NDArray[np.float64] | None = None  # reuses dM_a/dx at the same x

    @property
    def n(self) -> int:
        return self.chain.na

    # -- coordinates

    def configuration(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Assembled q (nq,) at x_a, from the last call's assembly: first-order prediction
        q (+) S dx when close (Newton then needs ~2 iterations), continuation otherwise.

        Raises:
            ModelError: the mechanism does not assemble at x_a within the passive limits.
        """
        return self._state(x)[0]

    def coordinates(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Actuated coordinates x_a (n_a,) of a configuration q (nq,)."""
        return self.chain.actuated(np.asarray(q, dtype=float))

    def coordinate_trajectory(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Actuated coordinates (N, n_a) of configurations q (N, nq)."""
        return np.array([self.coordinates(qk) for qk in q]).reshape(len(q), self.n)

    def velocity(self, q: NDArray[np.float64], xdot: NDArray[np.float64]) -> NDArray[np.float64]:
        """Tree velocity v = S(q) xdot_a (nv,) at an assembled q."""
        return self.chain.basis(q) @ np.asarray(xdot, dtype=float)

    def tuned_velocity(self, v: NDArray[np.float64]) -> NDArray[np.float64]:
        """Actuated velocities (..., n_a) of tree velocities v (..., nv) (S_a = I)."""
        return v[..., self.chain.ia]

    def _state(self, x_a: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(q, S) at x_a; the last few are cached (the finite differences of M_a and G_a
        visit the same points x +- h e_j)."""
        x_a = np.asarray(x_a, dtype=float)
        key = x_a.tobytes()
        if key in self._cache:
            return self._cache[key]
        guess = self._last_q
        if guess is not None and self._last_x is not None and self._last_s is not None \
                and np.max(np.abs(x_a - self._last_x)) <= CONTINUATION_STEP:
            guess = pin.integrate(self.chain.model, guess, self._last_s @ (x_a - self._last_x))
        q = self.chain.assemble(x_a, guess=guess)
        s = self.chain.basis(q)
        self._last_x, self._last_q, self._last_s = x_a.copy(), q, s
        if len(self._cache) >= _STATE_CACHE:
            self._cache.pop(next(iter(self._cache)))
        self._cache[key] = (q, s)
        return q, s

    # -- dynamics at x

    def mass_matrix(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """M_a(x_a), shape (n_a, n_a) [kg m^2], symmetric."""
        q, s = self._state(x)
        m = self.chain.mass_matrix(q, basis=s)
        return (m + m.T) / 2

    def gravity(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """G_a(x_a), shape (n_a,) [N m]."""
        q, s = self._state(x)
        return self.chain.gravity(q, basis=s)

    def _central(self, fun: Callable[[NDArray[np.float64]], NDArray[np.float64]], x: NDArray[np.float64],
                 i: int) -> NDArray[np.float64]:
        return central_difference(fun, x, i, FD_STEP)

    def gravity_jacobian(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """dG_a/dx_a, shape (n_a, n_a): entry [i, j] = dG_a,i/dx_j (central differences)."""
        x = np.asarray(x, dtype=float)
        return np.stack([self._central(self.gravity, x, j) for j in range(self.n)], axis=1)

    def mass_derivatives(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """dM_a/dx_i, shape (n_a, n_a, n_a): entry [i] = dM_a/dx_i (central differences)."""
        x = np.asarray(x, dtype=float)
        return np.stack([self._central(self.mass_matrix, x, i) for i in range(self.n)])

    def christoffel_column(self, x: NDArray[np.float64], i: int) -> NDArray[np.float64]:
        """C_a(x, e_i), shape (n_a, n_a): entry [k, j] = c_ijk of M_a,
        c_ijk = (dM_kj/dx_i + dM_ki/dx_j - dM_ij/dx_k) / 2."""
        x = np.asarray(x, dtype=float)
        if self._dm is None or self._dm_x is None or not np.array_equal(x, self._dm_x):
            self._dm, self._dm_x = self.mass_derivatives(x), x.copy()
        return self._christoffel_column(self._dm, i)

    @staticmethod
    def _christoffel_column(d: NDArray[np.float64], i: int) -> NDArray[np.float64]:
        # d[i][k, j] = dM_kj/dx_i; d[:, :, i].T[k, j] = dM_ki/dx_j; d[:, i, :][k, j] = dM_ij/dx_k
        return 0.5 * (d[i] + d[:, :, i].T - d[:, i, :])

    def christoffel(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """All Christoffel symbols of M_a, shape (n, n, n): entry [i, j, k] = c_ijk."""
        d = self.mass_derivatives(x)
        return np.stack([self._christoffel_column(d, i).T for i in range(self.n)])

    # -- along a run

    def gravity_trajectory(self, q: NDArray[np.float64], *, model: pin.Model | None = None,
                           threads: int | None = None) -> NDArray[np.float64]:
        """G_a = S^T G at every assembled configuration q (N, nq) -> (N, n_a), with G from
        ``model`` (a tree model with the same joints; default: the chain's own)."""
        source = self.chain.model if model is None else model
        data = source.createData()
        out = np.empty((len(q), self.n))
        for k, qk in enumerate(q):
            out[k] = self.chain.basis(qk).T @ pin.computeGeneralizedGravity(source, data, qk)
        return out

    def closure_error_trajectory(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """The largest point-closure violation [m] at every configuration q (N, nq) -> (N,)."""
        return np.array([self.chain.closure_error(qk) for qk in q])

    def stepper(self, controller: Controller, dt: float, scheme: str) -> Stepper:
        """Reduced coordinates with a Newton projection every step (:mod:`pdg_pin.steppers`)."""
        return ReducedStepper(self.chain, controller, dt, scheme)
