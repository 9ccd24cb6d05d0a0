"""A certified upper bound of k_gi = n max_{j,q} |dG_i/dq_j(q)|: :func:`certify_gravity`.

Sampling and local refinement (:mod:`pdg_pin.bounds.compute`) find *lower* estimates of the
suprema. This module proves an upper bound, for open chains (trees) of revolute,
continuous and prismatic joints, over the joint box, by branch and bound.

**An exact expansion on a cell.** ``H = dG/dq`` is the Hessian of the potential V (see
:mod:`pdg_pin.kernels.tree`). The forward kinematics, hence V and each of its derivatives,
is in every revolute coordinate a combination of 1, cos q_l and sin q_l, and affine in
every prismatic one. A function a + b cos t + c sin t equals
f(0) + f'(0) sin t + f''(0) (1 - cos t); applied in every coordinate at once, on a cell
with centre c and half-widths r, for q = c + t:

    H_ij(c + t) = sum over disjoint sets S, E of joints of
                  D_ij[S, 2E](c) prod_{l in S} s_l prod_{l in E} e_l,

exactly, with s_l = sin t_l (t_l for a prismatic joint), e_l = 1 - cos t_l, and
D_ij[S, 2E] the derivative of H_ij once by every joint of S and twice by every joint of E.
The terms of weight |S| + 2|E| <= 2 are evaluated exactly at c: H, the third
derivatives T_ijl and the fourth derivatives F_ijlm of V (nested cross products). Their
maximum over the cell is bounded one coordinate at a time: the off-diagonal products are
moved onto the diagonal with |s_l s_m| <= (s_l^2 rho_m / rho_l + s_m^2 rho_l / rho_m) / 2
and s_l^2 <= 2 e_l (revolute), and the maximum of T sin t + f (1 - cos t) over |t| <= r is
exact. Every derivative of V with its joints sorted root-first, a <= ... <= e on one
path, is ``w . (z_a x (z_b x ... u_e))``, so ``|D| <= |w x z_a(c)| |u_e(c)|``; the
terms of weight >= 3 are bounded by that times prod rho_l (rho = sup |s|) prod eps_l
(eps = sup e), summed in closed form along the chain (weight polynomials, no
enumeration).

**Branch and bound, each row on its own.** Every row i is a task with its own cells,
starting as the whole box with the closed-form bound. A cell of row i is closed when its
bound (the largest over the row's entries, and at most its parent's) is at most the row's
threshold: ``best_i / (1 - tolerance)``, or ``best_i + tolerance * floor * k_g`` for a row
below ``floor`` k_g (:func:`allowed_upper`); the best values improve on the way from the
exact values at the cell centres. The others are halved along the coordinate that weighs
most in that row's entries above its threshold (a coordinate on which nothing depends,
such as a vertical base axis, is never split). Cells are taken largest ratio of bound to
their row's threshold first, so the budget goes to the row whose gap is largest relative
to its own value. Beside the rows, the norms of :mod:`pdg_pin.bounds.levers` are refined
(``|H_ab| <= min(sup|g_a| sup|u_b|, |w| sup|z_a x u_b|)``, each over the few
coordinates it depends on: :class:`_NormRows`), a share of the cells, while they can close
a row; a row they close drops its cells, and the rows they may close wait while other rows
have cells. The certified sup of row i is the smallest of its closed form, its norm bound
and the largest bound of any of its cells closed or still open when the budget runs out
(an unevaluated cell has its parent's bound): every point of the box lies in one of those
cells, so the bound is a proof, complete or not; only its gap depends on the budget.

**Rounding.** The bounds are computed in double precision from sums of at most a few
hundred products of terms bounded by the closed-form scale g max_a sup|u_a|
(:func:`closed_form_levers`): their rounding error is below 1e-13 of that scale. Every
cell bound is widened by ``ROUNDING_MARGIN`` (1e-9) times that scale, and every
half-width by 1e-12 (so that the two halves of a split, rounded, still cover their
parent). Cos and sin are accurate to 1 ulp, which the same margins cover. The model's
numbers (masses, placements, axes) are taken as exact.

**Mimic couplings** (:class:`pdg_pin.kernels.coupled.CoupledBatch`: tuned coordinates x
(n,), tree coordinates ``q = S x + b`` with S constant). The reduced Jacobian is
``(H_a)_ij(x) = sum_w a_w H_w(S x + b)``, a fixed combination of the tree's entries
w = (p, q) with ``a_w = S_pi S_qj + S_qi S_pj`` (``S_pi S_pj`` when p = q)
(:meth:`CoupledBatch.pair_combination`). A cell of x (centre c, half-widths r) is mapped
into the tree cell with centre ``S c + b`` and half-widths ``|S| r``: every q = S x + b of
the x cell lies in it (``|(S t)_p| <= sum_k |S_pk| r_k``), so a bound over the tree cell,
where the tree coordinates vary independently, holds on the x cell (it may be looser:
it forgets that the follower moves with its master). On the tree cell the expansion above
is exact for every H_w, and it is linear in the function: the combination's expansion has
the combined coefficients ``sum_w a_w D_w[S, 2E](c)``. So H, T and F are combined first
(exactly, at the centre) and the one-coordinate bounds applied to the combined
coefficients, as for a tree entry; so are the weight-3 coefficients (fifth derivatives),
and the heavier terms, bounded per tree entry by norms, add up with ``|a_w|`` (triangle
inequality). The value at the cell centre is the exact
``H_a(c)``. Rounding: the combination adds at most ``sum_w |a_w|`` times the tree's
rounding, so the margin is multiplied by the largest such sum; mapping c and r to the
tree cell rounds by a few ulp of |q| (< 1e-15 rad for |q| < 10), covered by the 1e-12
half-width margin. The closed form becomes ``|S|^T B |S|`` (B the tree's entrywise closed
form, over the box that holds ``S x + b``). A master whose followers do not repeat with it
(prismatic, or a non-integer multiplier) is bounded over its one-turn box, as the search.

Not certified here: the inertia bounds (lambda_min, beta, inertia_max) and k_c; closed
chains, whose reduced gravity Jacobian comes from an assembled loop.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._frozen import ReadOnlyArrays
from ..kernels.coupled import CoupledBatch
from ..kernels.tree import Frames, TreeBatch
from ..spatial import cross
from .cell_queue import CellQueue
from .levers import NormSearch, NormTasks

#: Default target: each row's gap (upper - best) / upper at most 0.9 % (the goal is 1 %;
#: 0.1 % is left to the rounding margin and to taste).
DEFAULT_TOLERANCE = 9e-3
#: Rows whose best k_gi is below this fraction of k_g are certified to an absolute slack,
#: ``tolerance * DEFAULT_FLOOR * k_g`` (that of a row at the floor): a relative gap of a
#: row that carries no load (a vertical base axis, a gripper's opposed fingers) would ask
#: for a proof of zero.
DEFAULT_FLOOR = 1e-3
#: Default budget of cell evaluations, shared by the rows (benchmarks/certificate.py
#: prints the cells each arm needs).
DEFAULT_MAX_CELLS = 400_000
#: Widening of every cell bound, relative to the closed-form scale (see the docstring).
ROUNDING_MARGIN = 1e-9
#: Widening of every half-width [rad or m]: covers the rounding of split points.
_WIDTH_MARGIN = 1e-12
#: Rows whose certified bound is below this fraction of max_i k_gi are done: a bound of
#: 1e-9 k_g proves the joint carries no gravity load worth a gain.
_NEGLIGIBLE = 1e-9
#: Cells evaluated per vectorised batch: about this many (cell, pair, l, m) entries
#: (~100 MB of temporaries), within [_MIN_BATCH, _MAX_BATCH] cells.
_BATCH_ENTRIES = 500_000
_MIN_BATCH, _MAX_BATCH = 16, 1024
#: Cells of the norms' branch and bound evaluated between two batches of the rows', and
#: the norms' cells before they are held to half of the rows'.
_NORM_BATCH = 256
#: Norms of at most this many coordinates are refined (the others keep their first bound).
_NORM_COORDINATES = 5
_NORM_FREE = 4096


@dataclass(frozen=True)
class CertifyOptions:
    """How far :func:`certify_gravity` goes: ``compute_bounds(robot, certify=CertifyOptions(...))``.

    Attributes:
        tolerance: a row is done when its gap (upper - best) / upper is at most this, in
            (0, 0.5).
        floor: a row whose best k_gi is below ``floor * k_g`` is done when upper - best
            is at most ``tolerance * floor * k_g`` [N m/rad] (an absolute slack: a relative
            one would ask a proof of zero of a row that carries no load), in [0, 1).
        max_cells: budget of cell evaluations, shared by the rows and the norms; a row
            still open when it is spent keeps a proven bound with a larger gap
            (``DynamicsBounds.k_gi_open`` says by how much).
    """

    tolerance: float = DEFAULT_TOLERANCE
    floor: float = DEFAULT_FLOOR
    max_cells: int = DEFAULT_MAX_CELLS

    def __post_init__(self) -> None:
        from ..exceptions import InputError

        for name, low, high in (("tolerance", 0.0, 0.5), ("floor", 0.0, 1.0)):
            value = getattr(self, name)
            if (
                isinstance(value, bool)
                or not isinstance(value, (int, float, np.floating, np.integer))
                or not (low <= float(value) < high)
                or (name == "tolerance" and float(value) == 0.0)
            ):
                interval = f"({low:g}, {high:g})" if name == "tolerance" else f"[{low:g}, {high:g})"
                raise InputError(
                    f"{{parameter}} must be a number in {interval}, got {value!r}",
                    parameter=f"certify.{name}",
                    got=value,
                )
            object.__setattr__(self, name, float(value))
        cells = self.max_cells
        if isinstance(cells, bool) or not isinstance(cells, (int, np.integer)) or cells < 1:
            raise InputError(
                f"{{parameter}} must be a positive integer, got {cells!r}", parameter="certify.max_cells", got=cells
            )
        object.__setattr__(self, "max_cells", int(cells))


@dataclass(frozen=True, eq=False)
class GravityCertificate(ReadOnlyArrays):
    """A proven upper bound of k_gi over the joint box, and the best value found.

    Attributes:
        k_gi_upper: n sup_{q, j} |dG_i/dq_j|, certified (>= the true value), shape (n,) [N m/rad].
        k_gi_best: the best value found (a lower estimate), shape (n,) [N m/rad].
        q_best: where each k_gi_best was reached, shape (n, n) (row i).
        cells: cells evaluated.
        row_complete: per row, whether it reached its tolerance, shape (n,) (False: the
            budget ran out first; its bound still holds, with a larger gap).
        complete: every row reached its tolerance.
        tolerance: the relative gap asked for.
        floor: the fraction of k_g below which a row's slack is absolute,
            ``tolerance * floor * k_g``.
        seconds: wall time of the certificate [s].
    """

    k_gi_upper: NDArray[np.float64]
    k_gi_best: NDArray[np.float64]
    q_best: NDArray[np.float64]
    cells: int
    row_complete: NDArray[np.bool_]
    complete: bool
    tolerance: float
    floor: float
    seconds: float

    @property
    def k_g_upper(self) -> float:
        return float(self.k_gi_upper.max())

    @property
    def gap(self) -> NDArray[np.float64]:
        """Relative gap (upper - best) / upper per joint (0 where both are 0)."""
        upper = self.k_gi_upper
        return np.where(upper > 0, (upper - self.k_gi_best) / np.where(upper > 0, upper, 1.0), 0.0)

    def to_dict(self) -> dict[str, Any]:
        return {
            "k_gi_upper": self.k_gi_upper.tolist(),
            "k_g_upper": self.k_g_upper,
            "cells": self.cells,
            "row_complete": self.row_complete.tolist(),
            "complete": self.complete,
            "tolerance": self.tolerance,
            "floor": self.floor,
            "seconds": self.seconds,
        }


def closed_form_levers(tree: TreeBatch, lower: NDArray[np.float64], upper: NDArray[np.float64]) -> NDArray[np.float64]:
    """Configuration-free bound of |u_a| per joint [kg m or kg], shape (n,): the sum over
    the bodies k after joint a of m_k times a bound of their centre of mass's distance
    from a's axis (the triangle inequality along the chain, prismatic joints at their
    farthest). Prismatic a: the subtree mass, exactly."""
    n = tree.n
    reach = np.abs(np.stack([lower, upper])).max(axis=0) * ~tree.revolute  # prismatic travel
    levers = np.empty(n)
    for a in range(n):
        if not tree.revolute[a]:
            levers[a] = tree.subtree_mass[a]
            continue
        total = 0.0
        for k in np.flatnonzero(tree.ancestor[a]):
            distance, e = float(np.linalg.norm(tree.body_com[k])), k
            while e != a:  # from k up to a: e's placement in its parent, and its travel
                distance += float(np.linalg.norm(tree.placement_translation[e])) + reach[e]
                e = tree.parent[e]
            total += tree.mass[k] * (distance + reach[a])
        levers[a] = total
    return levers


def closed_form_entries(tree: TreeBatch, lower: NDArray[np.float64], upper: NDArray[np.float64]) -> NDArray[np.float64]:
    """The closed-form bound ``|dG_i/dq_j| <= g sum_k m_k r_k`` per entry (the masses beyond
    the deeper of joints i and j times their distance from its axis; 0 when the shallower
    is prismatic or the two are on different branches), shape (n, n) [N m/rad]."""
    levers = closed_form_levers(tree, lower, upper)
    g = float(np.linalg.norm(tree.w))
    deeper = np.where(tree.ancestor, levers[None, :], 0.0) * tree.revolute[:, None]  # [i, j], i <= j
    return g * np.maximum(deeper, deeper.T)


def closed_form_k_gi(tree: TreeBatch, lower: NDArray[np.float64], upper: NDArray[np.float64]) -> NDArray[np.float64]:
    """The closed-form bound (:func:`closed_form_entries`) as k_gi = n max_j, shape (n,) [N m/rad]."""
    return tree.n * closed_form_entries(tree, lower, upper).max(axis=1)


class _Tables:
    """Index tables of the cell bounds (static per tree).

    ``pairs``: the entries bounded, (i, j) with i <= j on one path (H is symmetric and 0
    across branches); ``incidence[p, i]``: pair p lies in row i. The derivatives of V are
    computed once per tuple sorted root-first on a path (``tuples[k]``, k = 2, 3, 4
    joints; ``prefix[k]``: the position of a tuple's first k - 1 joints in
    ``tuples[k - 1]``). ``third[p, l]``, ``diagonal[p, l]`` and ``coupled[p, l, m]``
    (l != m) give the position of sorted(i, j, l), (i, j, l, l) and (i, j, l, m) there
    (one past the end where the joints are not on one path: a zero).
    """

    def __init__(self, tree: TreeBatch) -> None:
        n = tree.n
        self.tuples: dict[int, NDArray[np.intp]] = {1: np.arange(n)[:, None]}
        self.prefix: dict[int, NDArray[np.intp]] = {}
        position: dict[tuple[int, ...], int] = {(a,): a for a in range(n)}
        for k in (2, 3, 4, 5):
            grown = [
                (*t, d)
                for t in map(tuple, self.tuples[k - 1].tolist())
                for d in range(t[-1], n)
                if tree.ancestor[t[-1], d]
            ]
            self.tuples[k] = np.array(grown, dtype=np.intp).reshape(-1, k)
            self.prefix[k] = np.array([position[t[:-1]] for t in grown], dtype=np.intp)
            position.update({t: index for index, t in enumerate(grown)})
        # a 4-tuple (a, b, c, d) as the pair (a, b) and the pair (c, d); a 5-tuple as the
        # triple (a, b, c) and the pair (d, e)
        self.split = {
            4: (
                np.array([position[t[:2]] for t in map(tuple, self.tuples[4].tolist())], dtype=np.intp).reshape(-1),
                np.array([position[t[2:]] for t in map(tuple, self.tuples[4].tolist())], dtype=np.intp).reshape(-1),
            ),
            5: (
                np.array([position[t[:3]] for t in map(tuple, self.tuples[5].tolist())], dtype=np.intp).reshape(-1),
                np.array([position[t[3:]] for t in map(tuple, self.tuples[5].tolist())], dtype=np.intp).reshape(-1),
            ),
        }
        self.pairs = self.tuples[2]
        count = len(self.pairs)
        self.incidence = np.zeros((count, n), dtype=bool)
        self.incidence[np.arange(count), self.pairs[:, 0]] = True
        self.incidence[np.arange(count), self.pairs[:, 1]] = True

        def find(extra: list[int], pair: NDArray[np.intp]) -> int:
            key = tuple(sorted([int(pair[0]), int(pair[1]), *extra]))
            return position.get(key, len(self.tuples[len(key)]))

        joints = range(n)
        self.third = np.array([[find([a], p) for a in joints] for p in self.pairs], dtype=np.intp).reshape(count, n)
        self.diagonal = np.array([[find([a, a], p) for a in joints] for p in self.pairs], dtype=np.intp).reshape(
            count, n
        )
        misses = len(self.tuples[4])
        self.coupled = np.array(
            [[[find([a, b], p) if a != b else misses for b in joints] for a in joints] for p in self.pairs],
            dtype=np.intp,
        ).reshape(count, n, n)
        # weight-3 terms: S = {a, b, c} (distinct) and S = {a}, E = {b}: their joints and
        # the position of the fifth derivative (i, j, a, b, c) / (i, j, a, b, b)
        trios = [(a, b, c) for a in joints for b in range(a + 1, n) for c in range(b + 1, n)]
        duos = [(a, b) for a in joints for b in joints if a != b]
        self.trios = np.array(trios, dtype=np.intp).reshape(-1, 3)
        self.duos = np.array(duos, dtype=np.intp).reshape(-1, 2)
        self.fifth = np.array(
            [[find(list(t), p) for t in trios] + [find([a, b, b], p) for a, b in duos] for p in self.pairs],
            dtype=np.intp,
        ).reshape(count, len(trios) + len(duos))


#: Coefficients kept of a weight polynomial: x^0 .. x^(_DEGREE - 1), then the sum of the
#: higher ones (the terms of weight >= _DEGREE, bounded by the product of norms).
_DEGREE = 4


#: The products of a weight polynomial's slots: (k, m, slot of x^k x^m).
_PRODUCTS = [(k, m, min(k + m, _DEGREE)) for k in range(_DEGREE + 1) for m in range(_DEGREE + 1)]


def _times(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Product of weight polynomials stored as (_DEGREE + 1, ...): the coefficients of
    x^0 .. x^(_DEGREE - 1) and the sum of all higher ones (all non-negative: no
    cancellation)."""
    out = np.zeros(np.broadcast_shapes(a.shape, b.shape))
    for k, m, slot in _PRODUCTS:
        out[slot] += a[k] * b[m]
    return out


class _CellBounds:
    """Rigorous bounds of |H_ij| on cells (centres c, half-widths r, shape (N, n)), in the
    tree's coordinates or, for a :class:`pdg_pin.kernels.coupled.CoupledBatch`, in the
    coupled ones (module docstring, "Mimic couplings")."""

    def __init__(self, tree: TreeBatch | CoupledBatch, lower: NDArray[np.float64], upper: NDArray[np.float64]) -> None:
        self.coupling = tree if isinstance(tree, CoupledBatch) else None
        self.lower, self.upper = lower, upper  # the (tuned) box
        base = tree.tree if isinstance(tree, CoupledBatch) else tree
        n = base.n
        self.tree = base
        self.tables = _Tables(base)
        self.combination: NDArray[np.float64] | None
        if self.coupling is not None:
            lower, upper = self.coupling.tree_box(lower, upper)
        self.tree_lower, self.tree_upper = lower, upper
        if self.coupling is not None:
            self.pairs, self.combination = self.coupling.pair_combination(self.tables.pairs)
            self.spread = np.abs(self.coupling.s).T  # (n, nv): |S|^T, tuned half-widths -> tree ones
            self.depends = (self.coupling.s != 0).astype(float)  # (nv, n): tree coordinate -> tuned
            weight = float(np.abs(self.combination).sum(axis=1).max(initial=1.0))
            self.incidence = np.zeros((len(self.pairs), self.coupling.n), dtype=bool)  # pair p in row i
            self.incidence[np.arange(len(self.pairs)), self.pairs[:, 0]] = True
            self.incidence[np.arange(len(self.pairs)), self.pairs[:, 1]] = True
        else:
            self.pairs, self.combination, weight = self.tables.pairs, None, 1.0
            self.incidence = self.tables.incidence
        self.norm_entries = np.full(len(self.pairs), np.inf)  # set by norm_rows
        self._need_cache: dict[bytes, tuple[NDArray[np.intp], ...]] = {}
        self._closed_form = closed_form_entries(base, lower, upper)
        self.margin = (
            weight
            * ROUNDING_MARGIN
            * float(np.linalg.norm(base.w))
            * float(closed_form_levers(base, lower, upper).max(initial=0.0))
        )
        self.strict = base.ancestor & ~np.eye(n, dtype=bool)  # [a, d]: a strict ancestor of d
        self.parents_first = [np.flatnonzero(self.strict[:, d]) for d in range(n)]  # strict ancestors

    def closed_form_rows(self) -> NDArray[np.float64]:
        """The closed-form bound of max_j |H_ij| per (tuned) row, shape (n,): for a coupling,
        that of |S^T H S| <= |S|^T |H| |S| entrywise."""
        entries = self._closed_form
        if self.coupling is not None:
            spread = np.abs(self.coupling.s)
            entries = spread.T @ entries @ spread
        return entries.max(axis=1)

    def evaluate(self, c: NDArray[np.float64], r: NDArray[np.float64], pairs: NDArray[np.intp]):
        """For the pairs ``pairs`` (positions in ``self.pairs``), shape (P,): H at the
        centres (N, P), the bounds of |H| on the cells (N, P) (module docstring), and the
        weight of each coordinate in them (N, P, n), for choosing where to split."""
        tree, tb = self.tree, self.tables
        combine = None
        if self.coupling is not None and self.combination is not None:  # to the tree cell holding the image
            combine = self.combination[pairs]
            support = np.flatnonzero((combine != 0).any(axis=0))
            combine, pairs = combine[:, support], support
            c, r = self.coupling.tree_coordinates(c), r @ self.spread
        r = r + _WIDTH_MARGIN
        frames = tree.frames(c)
        second, third, fourth, fifth, sh, dp = self._derivatives(frames, pairs)
        H = second[:, pairs]
        T = third[:, tb.third[pairs]]  # (N, P, n)
        diagonal = fourth[:, tb.diagonal[pairs]]  # (N, P, n)
        rev = tree.revolute
        turn = np.minimum(r, np.pi)
        rho = np.where(rev, np.sin(np.minimum(r, np.pi / 2)), r)  # sup |s_l| on the cell
        eps = np.where(rev, 1.0 - np.cos(turn), 0.0)  # sup e_l
        # off-diagonal terms onto the diagonal: coupling_l = sum_m |F_lm| rho_m / rho_l / 2
        mixed = fourth[:, tb.coupled[pairs]]  # (N, P, n, n)
        if combine is not None:  # the coupled entries' coefficients: combinations of the tree's
            count, width = len(H), self.tree.n
            H, T, diagonal = H @ combine.T, combine @ T, combine @ diagonal
            mixed = (combine @ mixed.reshape(count, -1, width * width)).reshape(count, -1, width, width)
        coupling = 0.5 * (np.abs(mixed) @ rho[:, None, :, None])[..., 0] / rho[:, None, :]
        rl, tl = r[:, None, :], turn[:, None, :]
        plus = _coordinate_max(T, diagonal + 2 * coupling, coupling, rl, tl, rev)
        minus = _coordinate_max(-T, 2 * coupling - diagonal, coupling, rl, tl, rev)
        # weight-3 terms at their exact coefficients, the higher ones by the product of norms
        trio, duo = tb.trios, tb.duos
        factors = np.concatenate(
            [rho[:, trio[:, 0]] * rho[:, trio[:, 1]] * rho[:, trio[:, 2]], rho[:, duo[:, 0]] * eps[:, duo[:, 1]]],
            axis=1,
        )
        exact = fifth[:, tb.fifth[pairs]]  # (N, P, K)
        tail = self._tail(sh, dp, rho, eps)[:, pairs]
        if combine is not None:  # the weight-3 coefficients combined exactly, the tail by |a_w|
            exact = combine @ exact
            tail = tail @ np.abs(combine).T  # |sum a_w X_w| <= sum |a_w| |X_w|
        higher = np.einsum("spk,sk->sp", np.abs(exact), factors) + tail
        bound = np.maximum(H + plus.sum(-1), -H + minus.sum(-1)) + higher + self.margin
        # weight of coordinate l: what its terms add to the bound (the higher ones shared
        # in proportion to rho_l)
        weights = np.abs(T) * rho[:, None, :] + (np.abs(diagonal) + 2 * coupling) * eps[:, None, :]
        weights += higher[..., None] * (rho / rho.sum(axis=-1, keepdims=True))[:, None, :]
        if combine is not None:  # a tuned coordinate weighs what the tree coordinates it moves weigh
            weights = weights @ self.depends
        return H, bound, weights

    def _needed(self, pairs: NDArray[np.intp]) -> tuple[NDArray[np.intp], ...]:
        """The tuples of orders 2 to 5 that the bounds of ``pairs`` (tree pairs) read, and
        the triples whose v3 they need (cached per set of pairs: a row's)."""
        key = pairs.tobytes()
        if key not in self._need_cache:
            tb = self.tables

            def used(index: NDArray[np.intp], k: int) -> NDArray[np.intp]:
                index = np.unique(index)
                return index[index < len(tb.tuples[k])]  # one past the end: a zero

            second = used(pairs, 2)
            third = used(tb.third[pairs], 3)
            fourth = used(np.concatenate([tb.diagonal[pairs].ravel(), tb.coupled[pairs].ravel()]), 4)
            fifth = used(tb.fifth[pairs], 5)
            triples = np.unique(tb.split[5][0][fifth])
            self._need_cache[key] = (second, third, fourth, fifth, triples)
        return self._need_cache[key]

    def _derivatives(self, frames: Frames, pairs: NDArray[np.intp]):
        """The derivatives of V of orders 2 to 5 at the sorted tuples on a path that the
        bounds of ``pairs`` read (the others 0), each of shape (N, K + 1) (a zero
        appended), and |w x z_a|, |u_a| per joint (N, n)."""
        tree, tb = self.tree, self.tables
        need2, need3, need4, need5, triples = self._needed(pairs)
        # component-first (3, N, k) arrays: cross products on contiguous slices
        zeta = np.ascontiguousarray(np.moveaxis(frames.z * tree.revolute[:, None], -1, 0))
        v = np.ascontiguousarray(np.moveaxis(tree.gravity_arm(frames), -1, 0))
        sh = np.sqrt((v**2).sum(axis=0))
        dp = np.sqrt((frames.lever**2).sum(axis=-1))
        u = np.ascontiguousarray(np.moveaxis(frames.lever, -1, 0))
        t2, t3 = tb.tuples[2], tb.tuples[3]
        count = v.shape[1]
        v2 = cross(v[:, :, t2[:, 0]], zeta[:, :, t2[:, 1]], axis=0)  # (w x z_a) x z_b per sorted pair
        v3 = np.zeros((3, count, len(t3)))
        v3[:, :, triples] = cross(v2[:, :, tb.prefix[3][triples]], zeta[:, :, t3[triples, 2]], axis=0)
        # (X x z_c) . u_d = X . (z_c x u_d): the pairs (c, d) closing every tuple, once
        closing = cross(zeta[:, :, t2[:, 0]], u[:, :, t2[:, 1]], axis=0)
        out = []
        for k, need, head, tail in (
            (2, need2, lambda i: v[:, :, t2[i, 0]], lambda i: u[:, :, t2[i, 1]]),
            (3, need3, lambda i: v2[:, :, tb.prefix[3][i]], lambda i: u[:, :, t3[i, 2]]),
            (4, need4, lambda i: v2[:, :, tb.split[4][0][i]], lambda i: closing[:, :, tb.split[4][1][i]]),
            (5, need5, lambda i: v3[:, :, tb.split[5][0][i]], lambda i: closing[:, :, tb.split[5][1][i]]),
        ):
            values = np.zeros((count, len(tb.tuples[k]) + 1))
            a, b = head(need), tail(need)
            values[:, need] = a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
            out.append(values)
        return (*out, sh, dp)

    def _tail(self, sh, dp, rho, eps) -> NDArray[np.float64]:
        """Per pair (i, j), shape (N, pairs): the sum over the terms of weight >= 3 of
        sh[first] dp[last] prod rho prod eps (module docstring). With w_l(x) = rho_l x +
        eps_l x^2, it is the weight >= 3 part of Below(i) Between(i, j) Above(j), where
        Below sums over the shallowest chosen joint (i or a strict ancestor a, sh[a] w_a
        times (1 + w) for every joint between), Between is prod (1 + w) over the path
        i..j, Above likewise over the deepest chosen joint below j."""
        tree, tb = self.tree, self.tables
        n, count = tree.n, len(sh)
        w = np.zeros((_DEGREE + 1, count, n))
        w[1], w[2] = rho, eps
        opw = w.copy()  # 1 + w
        opw[0] = 1.0
        below = np.zeros((_DEGREE + 1, count, n))  # sum over the shallowest chosen joint
        above = np.zeros((_DEGREE + 1, count, n))  # sum over the deepest chosen joint
        between = np.zeros((_DEGREE + 1, count, n, n))  # [i, j]: prod (1 + w) over the path i..j
        rising = np.zeros((_DEGREE + 1, count, n))  # strict ancestors only
        for d in range(n):  # parents first
            p = tree.parent[d]
            if p >= 0:
                rising[:, :, d] = _times(rising[:, :, p], opw[:, :, p]) + sh[:, p] * w[:, :, p]
                up = self.parents_first[d]
                between[:, :, up, d] = _times(between[:, :, up, p], opw[:, :, d, None])
            between[:, :, d, d] = opw[:, :, d]
        below = rising.copy()
        below[0] += sh
        falling = np.zeros((_DEGREE + 1, count, n))  # strict descendants only
        for d in range(n - 1, -1, -1):  # children first
            p = tree.parent[d]
            if p >= 0:
                falling[:, :, p] += dp[:, d] * w[:, :, d] + _times(opw[:, :, d], falling[:, :, d])
        above = falling
        above[0] += dp
        i, j = tb.pairs[:, 0], tb.pairs[:, 1]
        out = np.zeros((count, len(tb.pairs) + 1))
        out[:, :-1] = _times(_times(below[:, :, i], between[:, :, i, j]), above[:, :, j])[_DEGREE]
        return out


def _coordinate_max(t, f, coupling, r, turn, revolute) -> NDArray[np.float64]:
    """max over |d| <= r of t sin d + f (1 - cos d) for revolute coordinates (the maximum
    of f - A cos(d + psi), A = hypot(t, f), is at (cos d, sin d) = (-f, t) / A when that
    lies within the cell), of t d + coupling d^2 for prismatic ones."""
    amplitude = np.hypot(t, f)
    inside = -f >= amplitude * np.cos(turn)
    turning = np.where(inside, f + amplitude, np.abs(t) * np.sin(turn) + f * (1.0 - np.cos(turn)))
    return np.where(revolute, turning, np.abs(t) * r + coupling * r * r)


class _NormRows:
    """The bound of every reduced entry by the certified norms of the gravity arms and
    lever combinations (:mod:`pdg_pin.bounds.levers`), refined a batch at a time: entry
    (i, j) is ``sum_p g_p . W_p`` (its tree entries grouped by their shallower joint p),
    so ``|H_ij| <= sum_p sup|g_p| sup|W_p|``.

    Only the norms that can close an open row are refined: those of the rows
    (``open_rows()``, (n,)) whose product of the norms' best values found is below the
    row's threshold (``thresholds()``, (n,)); the norms are asked for a third of the rows'
    ``tolerance``, and an absolute slack of a third of the smallest row slack."""

    def __init__(
        self,
        bounds: _CellBounds,
        tolerance: float,
        thresholds: Callable[[], NDArray[np.float64]],
        open_rows: Callable[[], NDArray[np.bool_]],
        slack: float,
    ) -> None:
        tree = bounds.tree
        n = tree.n
        pairs = bounds.tables.pairs
        combination = np.eye(len(pairs)) if bounds.combination is None else bounds.combination
        self.count, self.margin, self.incidence = len(bounds.pairs), bounds.margin, bounds.incidence
        # W_p of every reduced entry, normalised (largest coefficient 1) so that
        # proportional combinations share a norm
        combos: dict[tuple[int, tuple[float, ...]], int] = {}  # (axis or -1, normalised W) -> norm
        terms: list[tuple[int, int, int, int, float]] = []  # (reduced pair, p, |W|, |z_p x W|, scale)
        for k, row in enumerate(combination):
            for p in np.unique(pairs[row != 0, 0]):
                if not tree.revolute[p]:
                    continue  # g_p = 0: a prismatic joint turns nothing
                c = np.zeros(n)
                on = (pairs[:, 0] == p) & (row != 0)
                np.add.at(c, pairs[on, 1], row[on])
                scale = float(np.abs(c).max())
                if scale > 0.0:
                    key = tuple(np.round(c / scale, 12).tolist())
                    lever = combos.setdefault((-1, key), len(combos))
                    turned = combos.setdefault((int(p), key), len(combos))  # |z_p x W_p|
                    terms.append((k, int(p), lever, turned, scale))
        self.search: NormSearch | None = None
        if not terms:
            return
        self.k_of, self.p_of, lever_of, turned_of, self.scale_of = (np.array(column) for column in zip(*terms))
        self.task_of, self.turned_of = lever_of + n, turned_of + n  # the levers follow the n gravity arms
        self.g = float(np.linalg.norm(tree.w))
        self.tolerance = tolerance

        self._open_rows, self._thresholds = open_rows, thresholds

        def wanted(best: NDArray[np.float64]) -> NDArray[np.bool_]:
            rows = np.asarray(self._hopeful(best), dtype=bool)
            useful = np.asarray(self.incidence[:, rows].any(axis=1), dtype=bool)[
                self.k_of
            ]  # terms of entries of such rows
            chosen = np.zeros(len(best), dtype=bool)
            chosen[self.p_of[useful]] = chosen[self.task_of[useful]] = chosen[self.turned_of[useful]] = True
            return chosen & self._few

        keys = list(combos)
        tasks = NormTasks(
            tree,
            np.array([key for _, key in keys], dtype=float).reshape(-1, n),
            closed_form_levers(tree, bounds.tree_lower, bounds.tree_upper),
            axes=np.array([axis for axis, _ in keys], dtype=np.intp),
        )
        # a norm of most of the arm's coordinates has ridges of its own: its row is
        # proven sooner by the row's branch and bound
        self._few = tasks.coordinates.sum(axis=1) <= _NORM_COORDINATES
        per_norm = np.full(tasks.count, slack / (3 * max(self.g, 1e-300) * max(1.0, float(self.scale_of.max()))))
        self.search = NormSearch(
            tasks,
            bounds.lower,
            bounds.upper,
            coupling=bounds.coupling,
            tolerance=tolerance / 3,
            slack=per_norm,
            wanted=wanted,
            margin=ROUNDING_MARGIN * tasks.scale,
            width_margin=_WIDTH_MARGIN,
        )

    def _hopeful(self, best: NDArray[np.float64]) -> NDArray[np.bool_]:
        """The open rows that the norms refined, at their best values found, would close, (n,)."""
        now = best if self.search is None else self.search.bound()
        potential = self._rows(np.where(self._few, best, now))
        return self._open_rows() & (potential * (1 + self.tolerance / 3) <= self._thresholds())

    def hopeful(self) -> NDArray[np.bool_]:
        """The open rows the norms still work on, shape (n,)."""
        if self.search is None or not self.search.active:
            return np.zeros(self.incidence.shape[1], dtype=bool)
        return self._hopeful(self.search.best)

    def _entries(self, values: NDArray[np.float64]) -> NDArray[np.float64]:
        # |g_p . W_p| <= |g_p| |W_p|, and = |w . (z_p x W_p)| <= |w| |z_p x W_p|
        arm, lever = np.minimum(values[self.p_of], self.g), values[self.task_of]
        product = np.where((arm == 0) | (lever == 0), 0.0, arm * lever)
        product = np.minimum(product, self.g * values[self.turned_of]) * self.scale_of
        return np.asarray(np.bincount(self.k_of, weights=product, minlength=self.count) + self.margin, dtype=float)

    def _rows(self, values: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.where(self.incidence, self._entries(values)[:, None], 0.0).max(axis=0)

    @property
    def active(self) -> bool:
        return self.search is not None and self.search.active

    def step(self, count: int) -> int:
        return 0 if self.search is None else self.search.step(count)

    def entries(self) -> NDArray[np.float64]:
        """The certified bound of every reduced entry's |H| [N m/rad], shape (P,)."""
        if self.search is None:
            return np.full(self.count, self.margin)
        return self._entries(self.search.bound())

    def rows(self) -> NDArray[np.float64]:
        """The certified bound of every row's max_j |H_ij|, shape (n,)."""
        return np.where(self.incidence, self.entries()[:, None], 0.0).max(axis=0)


def certify_gravity(
    tree: TreeBatch | CoupledBatch,
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    best: NDArray[np.float64],
    q_best: NDArray[np.float64],
    *,
    tolerance: float = DEFAULT_TOLERANCE,
    floor: float = DEFAULT_FLOOR,
    max_cells: int = DEFAULT_MAX_CELLS,
    progress: Callable[[int, int], None] | None = None,
) -> GravityCertificate:
    """Prove an upper bound of every k_gi over the box [lower, upper] (module docstring).

    Args:
        tree: the open chain's dynamics terms.
        lower, upper: the joint box, shape (n,) [rad or m] (finite).
        best: k_gi already found (lower estimates), shape (n,); improved on the way.
        q_best: where they were found, shape (n, n).
        tolerance: a row is done when its gap (upper - best) / upper is at most this, or,
            for a row whose best is below ``floor`` k_g, when upper - best is at most
            ``tolerance * floor * k_g`` (the slack of a row at the floor).
        floor: the fraction of k_g below which a row's tolerance is absolute.
        max_cells: budget of cell evaluations, shared by the rows.
        progress: called with (cells evaluated, budget) after each batch, and with
            (cells, cells) at the end.
    """
    start_time = time.perf_counter()
    n = tree.n
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    best_row = np.asarray(best, float) / n  # max_j |H_ij| found
    where = np.array(q_best, dtype=float).reshape(n, n)
    bounds = _CellBounds(tree, lower, upper)

    def thresholds() -> NDArray[np.float64]:
        return allowed_upper(best_row, tolerance, floor)

    # A row's cheap proofs: the closed form, and the product of the certified norms
    # (:class:`_NormRows`, refined between the rows' batches while it can close a row);
    # the branch and bound only has to beat the smaller.
    closed_form = bounds.closed_form_rows() + bounds.margin
    row_pairs = [np.flatnonzero(bounds.incidence[:, i]) for i in range(n)]
    has_pairs = np.array([len(p) > 0 for p in row_pairs])
    closed = np.where(has_pairs, closed_form, 0.0)  # per row, the largest bound of a cell closed
    row_open = has_pairs & (closed_form > thresholds())
    norms = _NormRows(bounds, tolerance, thresholds, lambda: row_open, tolerance * floor * best_row.max(initial=0.0))
    queue = CellQueue(n, n)
    for i in np.flatnonzero(row_open):
        closed[i] = 0.0
        queue.push(((lower + upper) / 2)[None], ((upper - lower) / 2)[None], np.array([i]), closed_form[i : i + 1])
    entries = norms.entries()
    cells = norm_cells = 0
    while row_open.any() and cells < max_cells:
        threshold = thresholds()
        batch = _NORM_BATCH if norms.active else _batch_size(bounds)  # small while the norms may close rows
        # the rows the norms may close wait while others are left
        waiting = norms.hopeful()
        active = ~waiting if (queue.counts()[~waiting] > 0).any() else None
        c, r, task, inherited = queue.pop(min(batch, max_cells - cells), threshold, active)
        done = inherited <= threshold[task]  # the best value rose since they were split
        np.maximum.at(closed, task[done], inherited[done])
        c, r, task, inherited = c[~done], r[~done], task[~done], inherited[~done]
        cells += len(task)
        row_bound = np.empty(len(task))
        axis = np.empty(len(task), dtype=np.intp)
        for i in np.unique(task):  # (none when every popped cell was done)
            group = np.flatnonzero(task == i)
            H, pair_bound, weights = bounds.evaluate(c[group], r[group], row_pairs[i])
            value = np.abs(H).max(axis=1)  # exact at the centres
            s = int(np.argmax(value))
            if value[s] > best_row[i]:
                best_row[i], where[i] = value[s], c[group][s]
            pair_bound = np.minimum(pair_bound, entries[row_pairs[i]])
            row_bound[group] = np.minimum(pair_bound.max(axis=1), inherited[group])  # the parent's bound holds too
            # split along the coordinate that weighs most in the pairs still above the threshold
            above = pair_bound > thresholds()[i]
            axis[group] = np.argmax(np.where(above[:, :, None], weights, 0.0).max(axis=1), axis=1)
        still = row_bound > thresholds()[task]
        np.maximum.at(closed, task[~still], row_bound[~still])
        queue.split(c[still], r[still], axis[still], task[still], row_bound[still])
        row_open &= queue.pending()
        # the norms get a share of the cells (they may close rows the branch and bound
        # would take long over, or never): _NORM_FREE, then half of the rows' own
        if norms.active and cells < max_cells and norm_cells <= _NORM_FREE + (cells - norm_cells) / 2:
            spent = norms.step(min(_NORM_BATCH, max_cells - cells))
            cells, norm_cells = cells + spent, norm_cells + spent
            entries = norms.entries()
            by_norms = np.where(bounds.incidence, entries[:, None], 0.0).max(axis=0)
            done_rows = row_open & (by_norms <= thresholds())
            if done_rows.any():  # their cells' bounds kept: with the norms' bound, a proof of the row
                closed = np.maximum(closed, queue.drop(done_rows))
                row_open &= ~done_rows
        if progress is not None:
            progress(cells, max_cells)
    if progress is not None:  # done: the budget was what it took
        progress(cells, cells)
    cheap = np.minimum(closed_form, norms.rows())
    row_upper = np.maximum(np.minimum(np.maximum(closed, queue.bound()), cheap), best_row)
    row_done = row_upper <= thresholds() * (1 + 1e-12)
    return GravityCertificate(
        k_gi_upper=n * row_upper,
        k_gi_best=n * best_row,
        q_best=where,
        cells=int(cells),
        row_complete=row_done,
        complete=bool(row_done.all()),
        tolerance=float(tolerance),
        floor=float(floor),
        seconds=time.perf_counter() - start_time,
    )


def allowed_upper(best: NDArray[np.float64], tolerance: float, floor: float) -> NDArray[np.float64]:
    """The largest upper bound of each row that its tolerance accepts, shape (n,) (units of
    ``best``): ``best / (1 - tolerance)`` (a gap of ``tolerance``), or ``best + tolerance *
    floor * max(best)`` where that is larger (the rows below the floor)."""
    best = np.asarray(best, dtype=float)
    slack = np.maximum(best * tolerance / (1.0 - tolerance), tolerance * floor * best.max(initial=0.0))
    return np.asarray(best + slack, dtype=float)


def _batch_size(bounds: _CellBounds) -> int:
    """Cells per batch: about _BATCH_ENTRIES (cell, pair, l, m) entries for a row's pairs."""
    n = bounds.tree.n
    return int(np.clip(_BATCH_ENTRIES // (n * n * n), _MIN_BATCH, _MAX_BATCH))
