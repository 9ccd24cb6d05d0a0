"""A closed chain as a :class:`pdg_pin.model.mechanism.Mechanism` on its actuated joints.

The tuned coordinates are the actuated joints' ``x_a`` (n_a,); a configuration of the tree
is the mechanism assembled there (:meth:`pdg_pin.model.closed_chain.ClosedChain.assemble`), a
velocity ``v = S(q) xdot_a``. ``mass_matrix`` is ``M_a = S^T M S``, ``gravity`` is
``G_a = S^T G``, and their derivatives along the manifold are analytic, at the one
assembled q (with ``T = dS/dx_a``, :meth:`pdg_pin.model.closed_chain.ClosedChain.basis_derivative`,
the implicit-function derivative of the closure):

- ``dG_a/dx_j = T[:, :, j]^T G + S^T (dG/dq) S e_j`` (Pinocchio's
  ``computeGeneralizedGravityDerivatives`` on the tree);
- ``dM_a/dx_k = T_k^T M S + S^T M T_k + S^T DM[s_k] S``, ``DM[s_k] s_i`` from
  ``computeRNEADerivatives`` at v = 0, a = s_i on a gravity-free copy of the tree
  (``d(M a)/dq``).

The central finite differences of G_a and M_a (step :data:`FD_STEP`, an assembly per
point) are kept as the slow, independent reference (:meth:`ClosedChainMechanism.gravity_jacobian_fd`,
:meth:`ClosedChainMechanism.mass_derivatives_fd`). Assembly starts Newton from the nearest
assembled state already known: the last one, or an *anchor* (the first state assembled in each
cell of a grid of spacing :data:`ANCHOR_SPACING` over the actuated coordinates), predicted to
first order (``q (+) S dx``). The box is the actuated joints' limits (the declared working
range), where the mechanism must assemble. The stepper is :class:`pdg_pin.simulation.steppers.ReducedStepper`.

:meth:`ClosedChainMechanism.batch_terms` gives M_a, dG_a/dx_a and the Christoffel symbols
at many x_a at once (the bounds' sampling, :mod:`pdg_pin.model.closed_chain_batch`), and the
batch's assemblies become anchors as one-at-a-time assemblies do.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from .closed_chain import CONTINUATION_STEP, ClosedChain

#: Central finite-difference step on the actuated coordinates [rad] of the reference
#: derivatives: truncation ~h^2 ~ 1e-8 relative, round-off ~eps/h ~ 1e-11.
FD_STEP = 1e-4
#: Assembled states kept by their x (bounds ask M_a, dG_a and c_ijk at one x; a central
#: difference visits x and its 2 n_a neighbours).
_STATE_CACHE = 8
#: Cell size of the anchor grid [rad or m]: a sample starts Newton from an anchor at most
#: two cells away (first-order prediction error ~ |dS| (2 h)^2 / 2 ~ 0.03 rad on the
#: four-bar: 3-4 Newton steps), well inside :data:`CONTINUATION_STEP`.
ANCHOR_SPACING = CONTINUATION_STEP / 4
#: Anchors kept at most (memory: one q and one S each); a cell beyond them has none.
_MAX_ANCHORS = 20_000
#: Up to this many actuated joints the 3^n neighbouring cells are searched for an anchor;
#: above, the sample's own cell only.
_NEIGHBOUR_DIMS = 3


def central_difference(
    fun: Callable[[NDArray[np.float64]], NDArray[np.float64]], x: NDArray[np.float64], i: int, step: float
) -> NDArray[np.float64]:
    """``d fun / d x_i`` at x (shape (n,)) by the central difference with ``step``:
    ``(fun(x + h e_i) - fun(x - h e_i)) / (2 h)``, shaped like ``fun(x)``."""
    e = np.zeros(x.size)
    e[i] = step
    return (fun(x + e) - fun(x - e)) / (2 * step)


def _distance(x: list[float], y: NDArray[np.float64]) -> float:
    """max_i |x_i - y_i| of coordinates x (as floats) and y (n,)."""
    return max(abs(a - b) for a, b in zip(x, y.tolist()))


@dataclass(eq=False)
class _State:
    """An assembled configuration and what has been computed there (filled on demand)."""

    x: NDArray[np.float64]  # actuated coordinates (n_a,)
    q: NDArray[np.float64]  # configuration (nq,)
    s: NDArray[np.float64]  # basis S (nv, n_a)
    jac: NDArray[np.float64]  # closure Jacobian (m_active, nv)
    tree_mass: NDArray[np.float64] | None = None  # M (nv, nv)
    mass: NDArray[np.float64] | None = None  # M_a (n_a, n_a)
    ds: NDArray[np.float64] | None = None  # dS/dx_a (nv, n_a, n_a)
    dg: NDArray[np.float64] | None = None  # dG_a/dx_a (n_a, n_a)
    dm: NDArray[np.float64] | None = None  # dM_a/dx_a (n_a, n_a, n_a), [k] = dM_a/dx_k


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
        # d(M a)/dq from the RNEA derivatives of a gravity-free copy at v = 0
        self._inertial = pin.Model(chain.model)
        self._inertial.gravity = pin.Motion.Zero()
        self._inertial_data = self._inertial.createData()
        self._zero_v = np.zeros(chain.nv)
        self._lower_triangle = np.tril_indices(chain.nv, -1)
        self._cache: dict[bytes, _State] = {}
        self._anchors: dict[tuple[int, ...], _State] = {}
        self._anchor_list: list[_State] = []  # the same, in order, with their x as rows of:
        self._anchor_x = np.empty((64, self.n))
        self._batch: Any = False  # the ClosedChainBatch, None if unsupported; built on first use
        self._offsets = list(itertools.product((-1, 0, 1), repeat=self.n)) if self.n <= _NEIGHBOUR_DIMS else []
        q, jac = chain.reference_q, chain.jacobian(chain.reference_q)
        self._last = _State(chain.reference_x.copy(), q, chain.basis(q, jac), jac)
        self._add_anchor(self._cell(self._last.x.tolist()), self._last)

    @property
    def n(self) -> int:
        return self.chain.na

    # -- coordinates

    def configuration(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Assembled q (nq,) at x_a, Newton from the nearest known assembly (the last one or
        an anchor, module docstring), continuation when none is within CONTINUATION_STEP.

        Raises:
            ModelError: the mechanism does not assemble at x_a within the passive limits.
        """
        return self._state(x).q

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

    @staticmethod
    def _cell(x: list[float]) -> tuple[int, ...]:
        return tuple(math.floor(v / ANCHOR_SPACING) for v in x)

    def _nearest(self, x: NDArray[np.float64]) -> tuple[_State, float, tuple[int, ...]]:
        """A known assembly near x, its distance (max-norm) and x's cell: the last one if
        within a cell, else the anchor of x's cell, else the nearest of the neighbouring
        cells' anchors and the last one; the nearest of all anchors when none is within
        CONTINUATION_STEP. (Distances of these few coordinates in Python floats: numpy's
        per-call overhead dominates on 2-vectors, and the values are the same.)"""
        xl = x.tolist()
        cell = self._cell(xl)
        dist = _distance(xl, self._last.x)
        if dist <= ANCHOR_SPACING:
            return self._last, dist, cell
        anchor = self._anchors.get(cell)
        if anchor is not None:
            return anchor, _distance(xl, anchor.x), cell
        best = self._last
        for offset in self._offsets:
            anchor = self._anchors.get(tuple(c + o for c, o in zip(cell, offset)))
            if anchor is not None:
                d = _distance(xl, anchor.x)
                if d < dist:
                    best, dist = anchor, d
        if dist > CONTINUATION_STEP:
            far = np.abs(self._anchor_x[: len(self._anchor_list)] - x).max(axis=1)
            k = int(np.argmin(far))
            if far[k] < dist:
                best, dist = self._anchor_list[k], float(far[k])
        return best, dist, cell

    def _add_anchor(self, cell: tuple[int, ...], state: _State) -> None:
        k = len(self._anchor_list)
        if k == len(self._anchor_x):
            self._anchor_x = np.vstack([self._anchor_x, np.empty_like(self._anchor_x)])
        self._anchor_x[k] = state.x
        self._anchor_list.append(state)
        self._anchors[cell] = state

    def _state(self, x_a: NDArray[np.float64]) -> _State:
        """The assembled state at x_a; the last few are cached by x."""
        x_a = np.asarray(x_a, dtype=float)
        key = x_a.tobytes()
        state = self._cache.get(key)
        if state is not None:
            return state
        start, dist, cell = self._nearest(x_a)
        guess = start.q
        if dist <= CONTINUATION_STEP:
            guess = pin.integrate(self.chain.model, start.q, start.s @ (x_a - start.x))
        q, jac = self.chain.assemble_with_jacobian(x_a, guess=guess)
        state = _State(x_a.copy(), q, self.chain.basis(q, jac), jac)
        self._last = state
        if cell not in self._anchors and len(self._anchor_list) < _MAX_ANCHORS:
            self._add_anchor(cell, state)
        if len(self._cache) >= _STATE_CACHE:
            self._cache.pop(next(iter(self._cache)))
        self._cache[key] = state
        return state

    # -- many x at once (the bounds' sampling)

    def batch_terms(
        self, xs: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """M_a (N, n_a, n_a), dG_a/dx_a (N, n_a, n_a) and the Christoffel symbols
        c[:, i, j, k] = c_ijk (N, n_a, n_a, n_a) at actuated coordinates xs (N, n_a): the
        values of :meth:`mass_matrix`, :meth:`gravity_jacobian` and :meth:`christoffel`,
        vectorised (:mod:`pdg_pin.model.closed_chain_batch`) where the chain allows it; a
        configuration the batch cannot settle (not converged, singular, outside the
        passive limits) is done one at a time. The first assembly in each anchor cell
        becomes that cell's anchor, as one at a time.

        Raises:
            ModelError: the mechanism does not assemble at some x_a within the passive limits.
        """
        xs = np.asarray(xs, dtype=float).reshape(-1, self.n)
        if self._batch is False:
            from .closed_chain_batch import ClosedChainBatch

            self._batch = ClosedChainBatch.build(self.chain)
        batch = self._batch
        mass = np.empty((len(xs), self.n, self.n))
        gravity = np.empty((len(xs), self.n, self.n))
        symbols = np.empty((len(xs), self.n, self.n, self.n))
        settled = np.zeros(len(xs), dtype=bool)
        if batch is not None and len(xs):
            # start from the anchor of each sample's cell where there is one (a short,
            # one-step continuation), else from the reference assembly
            cells = [self._cell(x_a) for x_a in xs.tolist()]
            anchors = [self._anchors.get(cell) for cell in cells]
            start = np.array([batch.reference_x if a is None else self.chain.tree_coordinates(a.q) for a in anchors])
            try:
                x, ok = batch.assemble(xs, start)
                terms = batch.terms(x)
            except np.linalg.LinAlgError:  # a non-finite configuration: one at a time
                terms = None
            if terms is not None:
                settled = ok & terms.regular
                for values in (terms.mass, terms.gravity_jacobian, terms.christoffel):
                    settled &= np.isfinite(values).reshape(len(xs), -1).all(axis=1)
                mass[settled] = terms.mass[settled]
                gravity[settled] = terms.gravity_jacobian[settled]
                symbols[settled] = terms.christoffel[settled]
        for k in range(len(xs)):
            if not settled[k]:
                mass[k], gravity[k], symbols[k] = (
                    self.mass_matrix(xs[k]),
                    self.gravity_jacobian(xs[k]),
                    self.christoffel(xs[k]),
                )
                continue
            state = None
            cell = cells[k]
            if cell not in self._anchors and len(self._anchor_list) < _MAX_ANCHORS:
                state = self._batch_state(xs[k], x[k], terms, k)
                self._add_anchor(cell, state)
            if k == len(xs) - 1:
                self._last = state or self._batch_state(xs[k], x[k], terms, k)
        return mass, gravity, symbols

    def _batch_state(self, x_a: NDArray[np.float64], x: NDArray[np.float64], terms, k: int) -> _State:
        return _State(x_a.copy(), self.chain.tree_configuration(x), terms.basis[k].copy(), terms.jacobian[k].copy())

    # -- dynamics at x

    def _tree_mass(self, state: _State) -> NDArray[np.float64]:
        if state.tree_mass is None:
            m = pin.crba(self.chain.model, self.chain.data, state.q).copy()  # upper triangle
            m[self._lower_triangle] = m.T[self._lower_triangle]
            state.tree_mass = m
        return state.tree_mass

    def mass_matrix(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """M_a(x_a), shape (n_a, n_a) [kg m^2], symmetric."""
        state = self._state(x)
        if state.mass is None:
            m = state.s.T @ self._tree_mass(state) @ state.s
            state.mass = (m + m.T) / 2
        return state.mass.copy()

    def gravity(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """G_a(x_a), shape (n_a,) [N m]."""
        state = self._state(x)
        return self.chain.gravity(state.q, basis=state.s)

    def _basis_derivative(self, state: _State) -> NDArray[np.float64]:
        if state.ds is None:
            state.ds = self.chain.basis_derivative(state.q, state.s, state.jac)
        return state.ds

    def gravity_jacobian(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """dG_a/dx_a, shape (n_a, n_a): entry [i, j] = dG_a,i/dx_j (module docstring),
        symmetric (the Hessian of the potential along the manifold)."""
        state = self._state(x)
        if state.dg is None:
            ds, s, model, data = self._basis_derivative(state), state.s, self.chain.model, self.chain.data
            g = pin.computeGeneralizedGravity(model, data, state.q)
            dg = pin.computeGeneralizedGravityDerivatives(model, data, state.q)
            state.dg = (ds.T @ g).T + s.T @ dg @ s  # (ds.T @ g)[j, i] = sum_v ds[v, i, j] G[v]
        return state.dg.copy()

    def mass_derivatives(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """dM_a/dx_i, shape (n_a, n_a, n_a): entry [i] = dM_a/dx_i (module docstring)."""
        return self._mass_derivatives(self._state(x)).copy()

    def _mass_derivatives(self, state: _State) -> NDArray[np.float64]:
        if state.dm is None:
            ds, s = self._basis_derivative(state), state.s
            # dms[:, i, k] = DM[s_k] s_i = d(M s_i)/dq s_k
            dms = np.empty((self.chain.nv, self.n, self.n))
            for i in range(self.n):
                dq = pin.computeRNEADerivatives(self._inertial, self._inertial_data, state.q, self._zero_v, s[:, i])[0]
                dms[:, i, :] = dq @ s
            half = ds.T @ (self._tree_mass(state) @ s)  # [k] = T_k^T M S
            state.dm = half + half.transpose(0, 2, 1) + (dms.T @ s).transpose(0, 2, 1)  # [k] += S^T DM[s_k] S
        return state.dm

    def christoffel_column(self, x: NDArray[np.float64], i: int) -> NDArray[np.float64]:
        """C_a(x, e_i), shape (n_a, n_a): entry [k, j] = c_ijk of M_a,
        c_ijk = (dM_kj/dx_i + dM_ki/dx_j - dM_ij/dx_k) / 2."""
        return self._christoffel_column(self._mass_derivatives(self._state(x)), i)

    @staticmethod
    def _christoffel_column(d: NDArray[np.float64], i: int) -> NDArray[np.float64]:
        # d[i][k, j] = dM_kj/dx_i; d[:, :, i].T[k, j] = dM_ki/dx_j; d[:, i, :][k, j] = dM_ij/dx_k
        return 0.5 * (d[i] + d[:, :, i].T - d[:, i, :])

    def christoffel(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """All Christoffel symbols of M_a, shape (n, n, n): entry [i, j, k] = c_ijk, the
        same sums as :meth:`christoffel_column` in one expression."""
        d = self._mass_derivatives(self._state(x))  # d[i, k, j] = dM_kj/dx_i
        return 0.5 * (d.transpose(0, 2, 1) + d.transpose(2, 0, 1) - d.transpose(1, 2, 0))

    # -- the slow reference: central finite differences, an assembly per point

    def gravity_jacobian_fd(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """dG_a/dx_a by central differences of G_a (step :data:`FD_STEP`), like
        :meth:`gravity_jacobian`."""
        x = np.asarray(x, dtype=float)
        return np.stack([central_difference(self.gravity, x, j, FD_STEP) for j in range(self.n)], axis=1)

    def mass_derivatives_fd(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """dM_a/dx_a by central differences of M_a (step :data:`FD_STEP`), like
        :meth:`mass_derivatives`."""
        x = np.asarray(x, dtype=float)
        return np.stack([central_difference(self.mass_matrix, x, i, FD_STEP) for i in range(self.n)])

    # -- along a run

    def gravity_trajectory(
        self, q: NDArray[np.float64], *, model: pin.Model | None = None, threads: int | None = None
    ) -> NDArray[np.float64]:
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
