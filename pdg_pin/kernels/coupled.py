"""A tree under a constant linear coupling, vectorised over configurations: :class:`CoupledBatch`.

A mimic coupling (:mod:`pdg_pin.model.coupling`) maps the tuned coordinates x (n,) to the
tree's, ``q = S x + b``, with a constant ``S`` (nv, n) and offset ``b`` (nv,). Because S
does not depend on x, every term the bounds need is the tree's (:class:`pdg_pin.kernels.tree.TreeBatch`)
contracted with S, exactly (chain rule, no dS/dx term):

- ``M_a = S^T M S`` and ``dG_a/dx = S^T (dG/dq) S``;
- ``dM_a/dx_k = S^T (sum_l S_lk dM/dq_l) S``, hence the Christoffel symbols of M_a
  (the same formula from dM_a);
- a gradient in x is the gradient in q times S, a Hessian ``S^T (.) S``: for
  ``u^T M_a u = (S u)^T M (S u)`` and for each entry of dG_a and dM_a, which is a fixed
  linear combination of the tree's entries, ``(dG_a)_ij = sum_pq S_pi S_qj (dG)_pq``
  (at most ``|col i| |col j|`` terms: 4 for a gripper whose two fingers share a master).

:class:`CoupledBatch` has the interface of ``TreeBatch`` that :class:`pdg_pin.bounds.objectives.TreeObjectives`
and :class:`pdg_pin.bounds.search.Search` use, so a coupled arm takes the vectorised path with
exact gradients; the tests check it against :class:`pdg_pin.model.coupling.CoupledMechanism`
(Pinocchio, one configuration at a time) and Pinocchio's own mimic model.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .tree import EntryIndex, Frames, TreeBatch, christoffel

#: Expansions kept between calls (:meth:`CoupledBatch._expand`; a refinement asks for the
#: same entries at every step) at most.
_KEPT_EXPANSIONS = 256


@dataclass(frozen=True, eq=False)
class CoupledEntryIndex:
    """One reduced entry (dG_a)_ij per configuration as its terms: per term slot, the
    tree's entry index and the weight S_pi S_qj (N,) (0 where the entry has fewer terms)."""

    slots: tuple[tuple[EntryIndex, NDArray[np.float64]], ...]

    def take(self, which: NDArray[np.intp]) -> CoupledEntryIndex:
        """The entries ``which`` only."""
        return CoupledEntryIndex(tuple((index.take(which), weight[which]) for index, weight in self.slots))


class CoupledBatch:
    """The dynamics terms of a tree in coupled coordinates x, ``q = S x + b`` (module docstring).

    Args:
        tree: the tree's batched terms (nv joints).
        s: the constant coupling matrix S, shape (nv, n).
        b: the offset b [rad or m], shape (nv,).
    """

    def __init__(self, tree: TreeBatch, s: NDArray[np.float64], b: NDArray[np.float64]) -> None:
        self.tree = tree
        self.s = np.array(s, dtype=float).reshape(tree.n, -1)
        self.b = np.array(b, dtype=float).reshape(tree.n)
        self.n = self.s.shape[1]
        # per tuned coordinate k: the tree rows p with S_pk != 0 and S_pk, padded with (0, 0)
        rows = [np.flatnonzero(self.s[:, k]) for k in range(self.n)]
        width = max((len(r) for r in rows), default=1)
        self._rows = np.zeros((self.n, width), dtype=np.intp)
        self._weights = np.zeros((self.n, width))
        for k, r in enumerate(rows):
            self._rows[k, : len(r)] = r
            self._weights[k, : len(r)] = self.s[r, k]
        self._expanded: dict[tuple[Any, ...], tuple[list[NDArray[np.intp]], NDArray[np.float64]]] = {}

    # ------------------------------------------------------------------ kinematics

    def frames(self, x: NDArray[np.float64]) -> Frames:
        """The tree's kinematics at q = S x + b, x of shape (N, n)."""
        x = np.asarray(x, dtype=float).reshape(-1, self.n)
        return self.tree.frames(x @ self.s.T + self.b)

    def tree_coordinates(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """q = S x + b, shape (N, n) -> (N, nv)."""
        return np.asarray(x, dtype=float).reshape(-1, self.n) @ self.s.T + self.b

    def tree_box(
        self, lower: NDArray[np.float64], upper: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The smallest box of tree coordinates (nv,) that holds S x + b for every x in
        [lower, upper] (n,)."""
        positive, negative = np.maximum(self.s, 0.0), np.minimum(self.s, 0.0)
        lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        return positive @ lower + negative @ upper + self.b, positive @ upper + negative @ lower + self.b

    def pair_combination(self, tree_pairs: NDArray[np.intp]) -> tuple[NDArray[np.intp], NDArray[np.float64]]:
        """The entries (i, j), i <= j, of dG_a = S^T (dG/dq) S as combinations of the tree's
        entries ``tree_pairs`` (P, 2) (each (p, q) standing for (q, p) too; the others 0):
        the pairs (A, 2) that have a term, and the coefficients (A, P), with
        ``(dG_a)_ij = sum_w coefficient[., w] (dG/dq)_{tree_pairs[w]}``."""
        s = self.s
        p, q = np.asarray(tree_pairs, dtype=np.intp).T
        i, j = np.triu_indices(self.n)
        # S_pi S_qj + S_qi S_pj for p != q, S_pi S_pj for p == q
        coefficient = (s[p][:, i] * s[q][:, j] + np.where((p != q)[:, None], s[q][:, i] * s[p][:, j], 0.0)).T
        keep = (coefficient != 0).any(axis=1)
        return np.column_stack([i, j])[keep], coefficient[keep]

    # ------------------------------------------------------------------ terms

    def _project(self, a: NDArray[np.float64]) -> NDArray[np.float64]:
        """S^T A S for A of shape (..., nv, nv) (matrix products: einsum's path search
        costs more than the products on these small arrays)."""
        return self.s.T @ a @ self.s

    def gravity(self, frames: Frames) -> NDArray[np.float64]:
        """G_a = S^T G [N m or N], shape (N, n)."""
        return self.tree.gravity(frames) @ self.s

    def gravity_jacobian(self, frames: Frames) -> NDArray[np.float64]:
        """dG_a/dx = S^T (dG/dq) S [N m/rad], shape (N, n, n), symmetric."""
        return self._project(self.tree.gravity_jacobian(frames))

    def mass_matrix(self, frames: Frames) -> NDArray[np.float64]:
        """M_a = S^T M S, shape (N, n, n), symmetric."""
        return self._project(self.tree.mass_matrix(frames))

    def mass_matrix_and_derivative(self, frames: Frames) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """M_a, shape (N, n, n), and dM_a/dx, shape (N, n, n, n): [s, k, a, b] = d(M_a)_ab/dx_k.

        From the tree's factors (:meth:`TreeBatch.mass_derivative_factors`), their a and b
        columns projected by S before their product, then ``sum_l S_lk E[l]``."""
        left, right = self.tree.mass_derivative_factors(frames)
        half = np.swapaxes(left @ self.s, 2, 3) @ (right @ self.s)  # (N, nv, n, n)
        count = len(half)
        half = (self.s.T @ half.reshape(count, self.tree.n, -1)).reshape(count, self.n, self.n, self.n)
        return self._project(self.tree.mass_matrix(frames)), half + np.swapaxes(half, 2, 3)

    def christoffel(self, frames: Frames) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """M_a, shape (N, n, n), and its Christoffel symbols, shape (N, n, n, n) (as
        :meth:`TreeBatch.christoffel`, from dM_a)."""
        M, dM = self.mass_matrix_and_derivative(frames)
        return M, christoffel(dM)

    def quadratic_form_gradient(self, frames: Frames, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """d(u^T M_a u)/dx = (gradient of (S u)^T M (S u) in q) S, shape (N, n) -> (N, n)."""
        u = np.asarray(u, dtype=float).reshape(-1, self.n)
        return self.tree.quadratic_form_gradient(frames, u @ self.s.T) @ self.s

    def _expand(self, *indices: NDArray[np.intp]) -> tuple[list[NDArray[np.intp]], NDArray[np.float64]]:
        """The tree entries of reduced entries (index arrays of equal shape (..., E)): per
        index its tree rows, shape (..., E, W), and the weights, the product of the S
        entries, shape (..., E, W); W is the most terms any of the entries has (at most
        the product of the columns' widths), an entry with fewer padded with weight 0."""
        key = tuple((np.shape(index), index.tobytes()) for index in indices)
        if key not in self._expanded:
            if len(self._expanded) >= _KEPT_EXPANSIONS:
                self._expanded.clear()
            self._expanded[key] = self._expand_new(*indices)
        return self._expanded[key]

    def _expand_new(self, *indices: NDArray[np.intp]) -> tuple[list[NDArray[np.intp]], NDArray[np.float64]]:
        width = self._rows.shape[1]
        count = len(indices)
        rows, weight = [], np.ones(())
        for position, index in enumerate(indices):
            shape = [1] * count
            shape[position] = width
            r = self._rows[index].reshape(*np.shape(index), *shape)
            w = self._weights[index].reshape(*np.shape(index), *shape)
            rows.append(r)
            weight = weight * w
        full = np.broadcast_shapes(*(r.shape for r in rows))
        flat = (*full[:-count], width**count)
        weight = np.broadcast_to(weight, full).reshape(flat)
        # the terms first, the padding after, cut to the most terms any entry has
        order = np.argsort(weight == 0, axis=-1, kind="stable")
        terms = max(1, int((weight != 0).sum(axis=-1).max(initial=1)))
        order = order[..., :terms]
        return (
            [np.take_along_axis(np.broadcast_to(r, full).reshape(flat), order, axis=-1) for r in rows],
            np.take_along_axis(weight, order, axis=-1),
        )

    def mass_derivative_entries_gradient(
        self, frames: Frames, k: NDArray[np.intp], a: NDArray[np.intp], b: NDArray[np.intp]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """d(M_a)_ab/dx_k for index arrays (k, a, b) of shape (E,) or (N, E), shape (N, E),
        and its gradient in x, shape (N, E, n): the weighted sum of the tree's entries."""
        (tk, ta, tb), weight = self._expand(*(np.asarray(v, dtype=np.intp) for v in (k, a, b)))
        shape = tk.shape  # (..., E, W)
        flat = (*shape[:-2], shape[-2] * shape[-1])
        values, gradients = self.tree.mass_derivative_entries_gradient(
            frames, tk.reshape(flat), ta.reshape(flat), tb.reshape(flat)
        )
        count = len(values)
        w = np.broadcast_to(weight, (count, *shape[-2:]))
        values = (values.reshape(count, *shape[-2:]) * w).sum(-1)
        gradients = np.einsum("sewl,sew->sel", gradients.reshape(count, *shape[-2:], -1), w) @ self.s
        return values, gradients

    def entry_index(self, i: NDArray[np.intp], j: NDArray[np.intp]) -> CoupledEntryIndex:
        """The terms of the reduced entries (i[s], j[s]) for :meth:`gravity_entry_derivatives`."""
        (p, q), weight = self._expand(np.asarray(i, dtype=np.intp), np.asarray(j, dtype=np.intp))
        return CoupledEntryIndex(
            tuple((self.tree.entry_index(p[:, w], q[:, w]), weight[:, w]) for w in range(p.shape[1]))
        )

    def gravity_entry_derivatives(
        self, frames: Frames, index: CoupledEntryIndex, *, hessian: bool = True
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64] | None]:
        """One reduced entry (dG_a)_ij per configuration: value (N,), gradient (N, n) and
        Hessian (N, n, n) in x, from the tree's terms of its expansion (only where a term's
        weight is not 0)."""
        count, nv = len(frames.z), self.tree.n
        value = np.zeros(count)
        gradient = np.zeros((count, nv))
        full = np.zeros((count, nv, nv)) if hessian else None
        for tree_index, weight in index.slots:
            rows = np.flatnonzero(weight)
            if not len(rows):
                continue
            every = len(rows) == count
            part = frames if every else _take(frames, rows)
            v, g, h = self.tree.gravity_entry_derivatives(
                part, tree_index if every else tree_index.take(rows), hessian=hessian
            )
            w = weight[rows]
            value[rows] += w * v
            gradient[rows] += w[:, None] * g
            if full is not None and h is not None:
                full[rows] += w[:, None, None] * h
        return value, gradient @ self.s, None if full is None else self._project(full)


def _take(frames: Frames, rows: NDArray[np.intp]) -> Frames:
    """The kinematics of the configurations ``rows`` only (the spatial terms recomputed on use)."""
    return Frames(
        z=frames.z[rows],
        o=frames.o[rows],
        h=frames.h[rows],
        lever=frames.lever[rows],
        rotation=frames.rotation[rows],
        com=frames.com[rows],
    )
