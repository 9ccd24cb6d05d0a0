"""A closed chain's reduced terms at many actuated configurations at once: :class:`ClosedChainBatch`.

The bounds sample thousands of actuated configurations ``x_a``; one at a time, each costs an
assembly (Newton on the closure) and some forty Pinocchio calls.
This module does the same for a batch (shape (N, n_a)) in NumPy, on the tree's batched
kinematics and dynamics (:class:`pdg_pin.kernels.tree.TreeBatch`), in the tree joint
coordinates ``x`` (N, nv) (every joint has one coordinate: a flat chart):

- assembly: Newton on the passive coordinates, by continuation along the straight path from
  the reference assembly in steps of at most :data:`pdg_pin.model.closed_chain.CONTINUATION_STEP`
  (as :meth:`pdg_pin.model.closed_chain.ClosedChain.assemble` without a guess), to the same
  tolerance; a configuration that does not converge, is singular or leaves the passive
  limits is reported (``ok`` false) for the caller to do one at a time;
- closure (point rows only; a closure whose axis-alignment rows are active is not
  supported: :func:`ClosedChainBatch.build` returns None): a frame's origin ``p`` moves with
  ``dp/dq_a = z_a x (p - o_a)`` (revolute a) or ``z_a`` (prismatic a) for a on its path, and
  ``d2p/dq_a dq_b = z_a x dp/dq_b`` for a revolute a at or above b (0 for a prismatic a);
- reduced terms: ``S`` and ``T = dS/dx_a`` (``J_p T_p[:, i, j] = -H(s_i, s_j)``), then
  ``M_a = S^T M S``, ``dG_a/dx_j = T_j^T G + S^T (dG/dq) S e_j`` and
  ``dM_a/dx_k = T_k^T M S + S^T M T_k + S^T (dM/dq . s_k) S``, the Christoffel symbols of
  M_a: the formulas of :mod:`pdg_pin.model.closed_chain_mechanism`, whose one-at-a-time values the
  tests compare with these.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..exceptions import ModelError
from ..kernels.tree import TreeBatch
from ..spatial import cross
from .closed_chain import ASSEMBLY_FAIL, ASSEMBLY_TOL, CONTINUATION_STEP, MAX_NEWTON, SINGULAR_RTOL, ClosedChain


@dataclass(frozen=True, eq=False)
class BatchTerms:
    """The reduced terms at N assembled configurations (:meth:`ClosedChainBatch.terms`).

    Attributes:
        mass: M_a [kg m^2], shape (N, n_a, n_a), symmetric.
        gravity_jacobian: dG_a/dx_a [N m/rad], shape (N, n_a, n_a): [s, i, j] = dG_a,i/dx_j.
        christoffel: Christoffel symbols of M_a, shape (N, n_a, n_a, n_a): [s, i, j, k] = c_ijk.
        basis: S = dq/dx_a, shape (N, nv, n_a).
        jacobian: the closure Jacobian on the active rows, shape (N, m_active, nv).
        regular: J_p has full column rank (the terms are valid), shape (N,).
    """

    mass: NDArray[np.float64]
    gravity_jacobian: NDArray[np.float64]
    christoffel: NDArray[np.float64]
    basis: NDArray[np.float64]
    jacobian: NDArray[np.float64]
    regular: NDArray[np.bool_]


class ClosedChainBatch:
    """Assembly and reduced terms of a closed chain for a batch of actuated configurations
    (module docstring). Build with :meth:`build`."""

    def __init__(
        self,
        chain: ClosedChain,
        tree: TreeBatch,
        frames: list[tuple[int, NDArray[np.float64], int, NDArray[np.float64], NDArray[np.intp]]],
    ) -> None:
        self.chain = chain
        self.tree = tree
        self._frames = frames  # per closure: parent joint, offset, child joint, offset, point rows
        self.nv, self.na = chain.nv, chain.na
        self.ia, self.ip = chain.ia, chain.ip
        self.reference_x = chain.tree_coordinates(chain.reference_q)  # tree coordinates (nv,)
        self._lower, self._upper = chain.passive_box
        self._off_diagonal = ~np.eye(self.nv, dtype=bool)

    @classmethod
    def build(cls, chain: ClosedChain) -> ClosedChainBatch | None:
        """The batch of ``chain``, or None where it is not supported (a joint with more
        than one coordinate, an active axis-alignment row)."""
        try:
            tree = TreeBatch(chain.model)
        except ModelError:
            return None
        frames = []
        model = chain.model
        for fp, fc, _, point, rows in chain.layout:
            if rows is not None:
                return None
            if point is None:
                continue
            rows_index = np.arange(3)[point]
            parent, child = model.frames[fp], model.frames[fc]
            frames.append(
                (
                    parent.parentJoint - 1,
                    np.array(parent.placement.translation, dtype=float),
                    child.parentJoint - 1,
                    np.array(child.placement.translation, dtype=float),
                    rows_index,
                )
            )
        return cls(chain, tree, frames)

    # -- closure

    def _point(self, joint: int, offset: NDArray[np.float64], rotation, origin, count: int):
        """World position (N, 3) of a point fixed to ``joint`` (-1: the world)."""
        if joint < 0:
            return np.broadcast_to(offset, (count, 3))
        return origin[:, joint] + rotation[:, joint] @ offset

    def _rates(self, joint: int, p: NDArray[np.float64], z, o) -> NDArray[np.float64]:
        """dp/dq (N, nv, 3) of a point p (N, 3) fixed to ``joint``: zero off its path."""
        tree = self.tree
        count = len(p)
        if joint < 0:
            return np.zeros((count, self.nv, 3))
        arm = cross(z, p[:, None, :] - o)
        rate = np.where(tree.revolute[:, None], arm, z)
        return rate * tree.ancestor[:, joint][None, :, None]

    def closure(self, x: NDArray[np.float64], *, second: bool = False):
        """Residual (N, m), Jacobian dr/dx (N, m, nv) and, with ``second``, the second
        derivative (N, m, nv, nv) of the active point rows at tree coordinates x (N, nv)."""
        tree = self.tree
        count = len(x)
        if second:
            frames = tree.frames(x)
            z, o, rotation = frames.z, frames.o, frames.rotation
        else:  # the placements only (frames() adds the bodies' terms, ~half its cost, unused here)
            frames = None
            rotation, o = tree.placements(x)
            z = rotation @ tree.axis[:, :, None]
            z = z[..., 0]
        residuals, jacobians, hessians = [], [], []
        for jp, tp, jc, tc, rows in self._frames:
            pp = self._point(jp, tp, rotation, o, count)
            pc = self._point(jc, tc, rotation, o, count)
            dp, dc = self._rates(jp, pp, z, o), self._rates(jc, pc, z, o)
            residuals.append((pc - pp)[:, rows])
            jacobians.append(np.swapaxes(dc - dp, 1, 2)[:, rows])
            if second:
                hessians.append(self._second(jc, dc, z)[:, rows] - self._second(jp, dp, z)[:, rows])
        r = np.concatenate(residuals, axis=1)
        jac = np.concatenate(jacobians, axis=1)
        return r, jac, (np.concatenate(hessians, axis=1) if second else None), frames

    def _second(self, joint: int, rate: NDArray[np.float64], z) -> NDArray[np.float64]:
        """d2p/dq_a dq_b (N, 3, nv, nv) of a point with rates ``rate`` (N, nv, 3)."""
        tree = self.tree
        count = len(rate)
        if joint < 0:
            return np.zeros((count, 3, self.nv, self.nv))
        # upper[a, b] = z_a x dp/dq_b for a revolute a at or above b (b on the point's path)
        upper = cross(z[:, :, None, :], rate[:, None, :, :])
        upper *= (tree.revolute[:, None] & tree.ancestor)[None, :, :, None]
        full = upper + np.swapaxes(upper, 1, 2) * self._off_diagonal[None, :, :, None]
        return np.moveaxis(full, 3, 1)

    # -- assembly

    def assemble(
        self, x_a: NDArray[np.float64], start: NDArray[np.float64] | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Tree coordinates (N, nv) of the assemblies at actuated coordinates x_a (N, n_a),
        and which of them converged within the passive limits (N,). Each configuration
        starts from its row of ``start`` (assembled tree coordinates (N, nv); default the
        reference assembly) and takes as many continuation steps as its distance from there
        needs, each predicted to first order (``x_p += S_p dx_a``) before Newton."""
        count = len(x_a)
        if start is None:
            x = np.broadcast_to(self.reference_x, (count, self.nv)).copy()
            jac = self.closure(x[:1])[1]
            jac = np.broadcast_to(jac, (count, *jac.shape[1:])).copy()
        else:
            x = np.array(start, dtype=float)
            jac = self.closure(x)[1]
        origin = x[:, self.ia].copy()
        span = np.abs(x_a - origin).max(axis=1, initial=0.0)
        steps = np.maximum(1, np.ceil(span / CONTINUATION_STEP)).astype(int)
        ok = np.ones(count, dtype=bool)
        for k in range(1, int(steps.max(initial=1)) + 1):
            going = np.flatnonzero(steps >= k)
            target = origin[going] + (x_a[going] - origin[going]) * (k / steps[going])[:, None]
            jp = jac[going][:, :, self.ip]
            delta = target - x[going][:, self.ia]
            predicted = x[going]
            predicted[:, self.ia] = target
            predicted[:, self.ip] -= _least_squares(jp, jac[going][:, :, self.ia] @ delta[:, :, None])[:, :, 0]
            converged, jac[going] = self._newton(predicted)
            x[going] = predicted
            ok[going] &= converged
        inside = ((x[:, self.ip] >= self._lower) & (x[:, self.ip] <= self._upper)).all(axis=1)
        return x, ok & inside

    def _newton(self, x: NDArray[np.float64]) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
        """Newton on the passive coordinates of x (N, nv) in place: which converged, and
        the closure Jacobian at the result (N, m, nv)."""
        active = np.arange(len(x))
        ok = np.zeros(len(x), dtype=bool)
        jacobian = np.zeros((len(x), sum(len(f[4]) for f in self._frames), self.nv))
        for _ in range(MAX_NEWTON + 1):
            r, jac, _, _ = self.closure(x[active])
            jacobian[active] = jac
            err = np.sqrt(np.einsum("sr,sr->s", r, r))
            converged = err < ASSEMBLY_TOL
            ok[active[converged]] = True
            going = ~converged & np.isfinite(err)
            active, r, jac = active[going], r[going], jac[going]
            if not active.size:
                break
            jp = jac[:, :, self.ip]
            x[active[:, None], self.ip[None, :]] -= _least_squares(jp, r[:, :, None])[:, :, 0]
        else:
            r, jac, _, _ = self.closure(x[active])
            jacobian[active] = jac
            ok[active] = np.sqrt(np.einsum("sr,sr->s", r, r)) < ASSEMBLY_FAIL
        return ok, jacobian

    # -- reduced terms

    def terms(self, x: NDArray[np.float64]) -> BatchTerms:
        """The reduced terms at assembled tree coordinates x (N, nv)."""
        count, nv, na = len(x), self.nv, self.na
        _, jac, hess, frames = self.closure(x, second=True)
        jp, ja = jac[:, :, self.ip], jac[:, :, self.ia]
        regular = _regular(jp)
        jp = np.where(regular[:, None, None], jp, np.eye(*jp.shape[1:]))  # irregular: any value, flagged
        s = np.zeros((count, nv, na))
        s[:, self.ia, np.arange(na)] = 1.0
        s[:, self.ip] = -_least_squares(jp, ja)
        h = np.einsum("sai,srab,sbj->srij", s, hess, s)  # H(s_i, s_j)
        t = np.zeros((count, nv, na, na))
        t[:, self.ip] = -_least_squares(jp, h.reshape(count, -1, na * na)).reshape(count, len(self.ip), na, na)
        tree = self.tree
        g = tree.gravity(frames)
        dg = tree.gravity_jacobian(frames)
        m, dm = tree.mass_matrix_and_derivative(frames)  # dm[:, l, a, b] = dM_ab/dq_l
        st = np.swapaxes(s, 1, 2)
        mass = st @ m @ s
        mass = (mass + np.swapaxes(mass, 1, 2)) / 2
        gravity = np.einsum("svij,sv->sij", t, g) + st @ dg @ s  # [i, j] = dG_a,i/dx_j
        ms = m @ s  # (N, nv, na)
        half = np.einsum("svik,svj->skij", t, ms)  # [k] = T_k^T M S
        directional = np.einsum("slab,slk->skab", dm, s)  # [k] = dM/dq . s_k
        dma = half + np.swapaxes(half, 2, 3) + st[:, None] @ directional @ s[:, None]
        symbols = 0.5 * (np.swapaxes(dma, 2, 3) + np.moveaxis(dma, 3, 1) - np.moveaxis(dma, 1, 3))
        return BatchTerms(
            mass=mass, gravity_jacobian=gravity, christoffel=symbols, basis=s, jacobian=jac, regular=regular
        )


def _regular(jp: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Which J_p (N, m, n_p) keep full column rank (smallest singular value at least
    SINGULAR_RTOL of the largest), (N,)."""
    sv = np.linalg.svd(jp, compute_uv=False)
    return np.asarray(sv[:, -1] >= SINGULAR_RTOL * sv[:, 0], dtype=bool) & np.isfinite(sv).all(axis=1)


def _least_squares(jp: NDArray[np.float64], rhs: NDArray[np.float64]) -> NDArray[np.float64]:
    """``J_p^+ rhs`` per configuration, (N, n_p, k): a square J_p solved directly, else the
    normal equations (as :meth:`pdg_pin.model.closed_chain.ClosedChain._solve_passive`).

    Raises:
        numpy.linalg.LinAlgError: some J_p is exactly singular (the caller then goes one
            configuration at a time; a nearly singular one gives a large step and is
            flagged by :func:`_regular` or by Newton not converging).
    """
    if jp.shape[1] == jp.shape[2]:
        return np.asarray(np.linalg.solve(jp, rhs), dtype=np.float64)
    jt = np.swapaxes(jp, 1, 2)
    return np.asarray(np.linalg.solve(jt @ jp, jt @ rhs), dtype=np.float64)
