"""The functions the bounds are extrema of, to sample and to refine: :class:`TreeObjectives`
(an open chain, vectorised over configurations, exact gradients) and
:class:`PointObjectives` (any :class:`pdg_pin.kernels.dynamics.Dynamics`, one configuration per
call, finite-difference gradients).

Both evaluate, for a batch of joint coordinates ``xs`` (N, n), the requested groups:

- ``eig``: (N, 2), the smallest and largest eigenvalue of M(q);
- ``diag``: (N, n), the diagonal of M(q);
- ``grav``: (N, n, n), |dG_i/dq_j|;
- ``chris``: (N, n^3), |c_ijk| at index (i, j, k) row-major (the most expensive: O(n^3)
  per configuration).

and, for the local refinement: :class:`TreeObjectives` ``batch(kind, entries, signs)``,
``sign * value`` and its exact gradient for many starts at once (:mod:`pdg_pin.kernels.ascent`);
:class:`PointObjectives` ``objective(kind, index, sign)``, a function of x to *minimise*
(``-sign * value``) for SciPy's L-BFGS-B with finite differences.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from ..kernels.coupled import CoupledBatch
from ..kernels.tree import TreeBatch
from ..model.mechanism import Dynamics

Objective = Callable[[NDArray[np.float64]], float]


class TreeObjectives:
    """The groups of an open chain, from :class:`pdg_pin.kernels.tree.TreeBatch`, or of one
    under a constant coupling (mimic joints), from :class:`pdg_pin.kernels.coupled.CoupledBatch`.

    Args:
        tree: the chain's batched dynamics terms.
    """

    def __init__(self, tree: TreeBatch | CoupledBatch) -> None:
        self.tree = tree
        self.n = tree.n

    def evaluate(self, xs: NDArray[np.float64], groups: set[str]) -> dict[str, NDArray[np.float64]]:
        tree = self.tree
        frames = tree.frames(xs)
        out: dict[str, NDArray[np.float64]] = {}
        if "chris" in groups:
            M, c = tree.christoffel(frames)
            out["chris"] = np.abs(c, out=c).reshape(len(xs), -1)
        elif groups & {"eig", "diag"}:
            M = tree.mass_matrix(frames)
        if "eig" in groups:
            out["eig"] = np.asarray(np.linalg.eigvalsh(M)[:, [0, -1]], dtype=float)
        if "diag" in groups:
            out["diag"] = np.diagonal(M, axis1=1, axis2=2).copy()
        if "grav" in groups:
            out["grav"] = np.abs(tree.gravity_jacobian(frames))
        return out

    def batch(self, kind: str, entries: list[tuple[int, ...]], signs: NDArray[np.float64]):
        """For :func:`pdg_pin.kernels.ascent.quasi_newton_ascent`: ``evaluate(x, which)`` returns
        ``sign * value`` and its gradient for the tasks ``which`` at the points x, each
        task t being ``kind`` at ``entries[t]`` (a joint for inertia_max, (i, j, k) for
        k_c, none for the eigenvalues)."""
        tree, n = self.tree, self.n
        signs = np.asarray(signs, dtype=float)
        if kind in ("lambda_min", "beta"):
            pick = 0 if kind == "lambda_min" else -1

            def eigen(x, which):
                frames = tree.frames(x)
                values, vectors = np.linalg.eigh(tree.mass_matrix(frames))
                s = signs[which]
                return s * values[:, pick], s[:, None] * tree.quadratic_form_gradient(frames, vectors[:, :, pick])

            return eigen
        if kind == "inertia_max":
            joints = np.array([e[0] for e in entries], dtype=np.intp)

            def inertia(x, which):
                frames = tree.frames(x)
                i = joints[which]
                value = tree.mass_matrix(frames)[np.arange(len(which)), i, i]
                s = signs[which]
                return s * value, s[:, None] * tree.quadratic_form_gradient(frames, np.eye(n)[i])

            return inertia
        if kind == "k_c":
            # c_ijk = (dM_kj/dq_i + dM_ki/dq_j - dM_ij/dq_k) / 2: three entries per task
            ijk = np.array(entries, dtype=np.intp).reshape(-1, 3)
            i, j, k = ijk.T
            ks, as_, bs = np.stack([i, j, k], 1), np.stack([k, k, i], 1), np.stack([j, i, j], 1)
            weights = np.array([0.5, 0.5, -0.5])

            def symbol(x, which):
                values, gradients = tree.mass_derivative_entries_gradient(
                    tree.frames(x), ks[which], as_[which], bs[which]
                )
                s = signs[which]
                return s * (values @ weights), s[:, None] * np.einsum("tel,e->tl", gradients, weights)

            return symbol
        raise ValueError(kind)


class PointObjectives:
    """The groups of any :class:`pdg_pin.kernels.dynamics.Dynamics` (a closed chain's reduced
    dynamics, the four-bar's printed gravity), one configuration per call, or a whole
    chunk at once where the dynamics have ``batch_terms`` (a closed chain,
    :meth:`pdg_pin.model.closed_chain_mechanism.ClosedChainMechanism.batch_terms`); the
    refinement takes finite-difference gradients."""

    def __init__(self, dynamics: Dynamics) -> None:
        self.dyn = dynamics
        self.n = len(dynamics.joint_names)

    def evaluate(self, xs: NDArray[np.float64], groups: set[str]) -> dict[str, NDArray[np.float64]]:
        """Every requested group, configuration by configuration (a closed chain keeps its
        assembly at the last configuration: all of one configuration's terms reuse it), or
        the chunk at once through ``batch_terms``."""
        n, dyn = self.n, self.dyn
        masses = np.empty((len(xs), n, n))
        gravity = np.empty((len(xs), n, n))
        symbols = np.empty((len(xs), n, n, n))
        # christoffel(x)[i, j, k] = c_ijk where the dynamics have it (all at once), else
        # christoffel_column(x, i)[k, j] = c_ijk stacked
        christoffel = getattr(dyn, "christoffel", None) or (
            lambda x: np.stack([dyn.christoffel_column(x, i).T for i in range(n)])
        )
        batch = getattr(dyn, "batch_terms", None)  # all of a batch at once (a closed chain)
        for s, x in enumerate(xs if batch is None else ()):
            if groups & {"eig", "diag"}:
                masses[s] = dyn.mass_matrix(x)
            if "grav" in groups:
                gravity[s] = dyn.gravity_jacobian(x)
            if "chris" in groups:
                symbols[s] = christoffel(x)
        if batch is not None and groups:
            masses, gravity, symbols = batch(xs)
        out: dict[str, NDArray[np.float64]] = {}
        if "eig" in groups:
            out["eig"] = np.asarray(np.linalg.eigvalsh(masses)[:, [0, -1]], dtype=float)
        if "diag" in groups:
            out["diag"] = np.diagonal(masses, axis1=1, axis2=2).copy()
        if "grav" in groups:
            out["grav"] = np.abs(gravity)
        if "chris" in groups:
            out["chris"] = np.abs(symbols).reshape(len(xs), n**3)
        return out

    def objective(self, kind: str, index: tuple[int, ...], sign: float) -> Objective:
        dyn = self.dyn
        if kind == "lambda_min":
            return lambda x: -sign * float(np.linalg.eigvalsh(dyn.mass_matrix(x))[0])
        if kind == "beta":
            return lambda x: -sign * float(np.linalg.eigvalsh(dyn.mass_matrix(x))[-1])
        if kind == "inertia_max":
            (i,) = index
            return lambda x: -sign * float(dyn.mass_matrix(x)[i, i])
        if kind == "k_g":
            i, j = index
            return lambda x: -sign * float(dyn.gravity_jacobian(x)[i, j])
        if kind == "k_c":
            i, j, k = index
            return lambda x: -sign * float(dyn.christoffel_column(x, i)[k, j])
        raise ValueError(kind)
