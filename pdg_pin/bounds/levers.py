"""Certified bounds of the norms of the gravity arms and levers of a tree: :class:`NormTasks`
(their bounds on a cell) and :class:`NormSearch` (their branch and bound), refined beside
the rows of :func:`pdg_pin.bounds.certify.certify_gravity`.

**Why.** Every entry of the gravity Jacobian of an open chain is ``H_ab = g_a . u_b`` for a
an ancestor of (or equal to) b (:mod:`pdg_pin.kernels.tree`: ``g_a = w x z_a``, ``u_b`` the
lever of b's subtree), so ``|H_ab| <= |g_a| |u_b|``. The two norms are invariant under
rigid motions: ``|g_a|`` depends only on a's strict ancestors (the direction of its axis
relative to gravity), ``|u_b|`` only on b's strict descendants (the shape of the subtree).
Their product is a bound of H_ab that no longer depends on how the chain between a and b
points the lever against gravity, and on an arm whose ancestors can turn any lever against
gravity it is the supremum itself: a light wrist row, whose largest entry is g |u_wrist|
reached on a whole family of arm postures (a ridge that a branch and bound over every
coordinate has to cover cell by cell), is proven by a branch and bound over the two or
three wrist coordinates that shape ``u_wrist``. Since ``g_a . u_b = w . (z_a x u_b)``, also
``|H_ab| <= |w| |z_a x u_b|``, whose norm does not depend on a or its ancestors (they turn
both vectors together): an entry whose shallower joint is a wrist joint is bounded over
the joints after it (an *axis* task, ``NormTasks(..., axes=...)``).

**Lever combinations.** Under a mimic coupling (:class:`pdg_pin.kernels.coupled.CoupledBatch`)
a reduced entry is ``sum_w a_w H_w = sum_a g_a . W_a`` with ``W_a = sum_b c_b u_b`` (the
coefficients of the tree entries (a, b) grouped by their shallower joint a); the bound
``sum_a |g_a| |W_a|`` keeps the cancellations inside each W_a (a gripper's two fingers,
moving in opposite directions, have ``W_a = u_1 + u_2 = 0``). A joint that is an ancestor
of (or equal to) every b of W_a turns all its levers together: |W_a| does not depend on it.

**The expansion.** The derivative of a lever u_b by joints L is the nested cross product of
the tuple sorted(b + L), when it lies on one path (0 otherwise): with ``X(m) = u_m`` and
``X(m_1, ..., m_k) = zeta_{m_1} x X(m_2, ..., m_k)`` (zeta the axis of a revolute joint, 0
for a prismatic one, which turns nothing), ``d u_b / dq_L = X(sorted(b + L))``
(``zeta_l x u_b`` for l above b: it turns the lever; ``zeta_b x u_l`` for l below: it
moves the subtree's mass). Likewise ``d z_p / dq_L = Z(sorted(L + p))`` with
``Z(m) = z_m``, for L among p's ancestors. As for the gravity Jacobian
(:mod:`pdg_pin.bounds.certify`), on a cell with centre c and half-widths r every such vector is
exactly ``V(c + t) = sum over disjoint S, E of D[S, 2E](c) prod_S s_l prod_E e_l``, with
``s = sin t, e = 1 - cos t`` (``s = t, e = 0`` for a prismatic coordinate); the
coefficients of weight <= 2 are evaluated at c, every heavier one is at most
``|u_last(c)|`` (``|w|`` for g) in norm.

**The norm bound on a cell.** With ``e0 = V(c) / |V(c)|``, ``X = e0 . V`` (a scalar
expansion, bounded coordinate by coordinate as the entries of H are: the one-coordinate
maximum of ``T sin t + f (1 - cos t)`` is exact, off-diagonal products go onto the diagonal
with ``|s_l s_m| <= (s_l^2 rho_m / rho_l + s_m^2 rho_l / rho_m) / 2`` and
``s^2 <= 2 e``) and ``Y = |V - X e0| <= Y1 + Yr``, ``Y1 = sum_l |P T_l| |s_l|`` (P the
projection off e0) and Yr the perpendicular weight-2 terms and the tail:

- ``|V| <= sqrt(max|X|^2 + max(Y)^2)``, always; and
- where X >= Xmin > 0 on the cell, ``|V| = sqrt(X^2 + Y^2) <= X + Y^2 / (2 Xmin)`` with
  ``Y1^2 <= W sum_l |P T_l| s_l^2 / rho_l`` (Cauchy-Schwarz, ``W = sum_l |P T_l| rho_l``):
  every ``s_l^2`` term joins coordinate l's one-coordinate maximum. A pure turn of V
  (``X = |V| cos t``, ``Y = |V| sin t``) is then bounded by |V| to the second order, where
  the first form gives ``|V| sqrt(1 + sin^2 r)``: the turns that leave the norm unchanged
  cost no cells.

The smaller is kept. A coordinate's weight (where to split) is what its terms add.

**Rounding.** As in :mod:`pdg_pin.bounds.certify`: sums of at most a few hundred products of
terms bounded by the scale (the closed-form lever, |w|), widened by ``ROUNDING_MARGIN`` of
that scale; half-widths are widened by the caller.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from ..kernels.coupled import CoupledBatch
from ..kernels.tree import TreeBatch
from ..spatial import cross


def coordinate_max(t, f, coupling, r, turn, revolute) -> NDArray[np.float64]:
    """max over |d| <= r of t sin d + f (1 - cos d) for revolute coordinates (the maximum
    of f - A cos(d + psi), A = hypot(t, f), is at (cos d, sin d) = (-f, t) / A when that
    lies within the cell), of t d + coupling d^2 for prismatic ones."""
    amplitude = np.hypot(t, f)
    inside = -f >= amplitude * np.cos(turn)
    turning = np.where(inside, f + amplitude, np.abs(t) * np.sin(turn) + f * (1.0 - np.cos(turn)))
    return np.where(revolute, turning, np.abs(t) * r + coupling * r * r)


def heavy_weights(rho: NDArray[np.float64], eps: NDArray[np.float64]) -> NDArray[np.float64]:
    """The sum over disjoint sets S, E of coordinates with |S| + 2|E| >= 3 of prod_S rho_l
    prod_E eps_l, shape (...,) for rho, eps of shape (..., n) (0 where a coordinate is not
    in the set: pass rho = eps = 0): the weight >= 3 part of prod_l (1 + rho_l x + eps_l x^2)
    at x = 1, kept as the coefficients of x^0, x^1, x^2 and the sum of the rest (all terms
    non-negative: no cancellation)."""
    p0 = np.ones(rho.shape[:-1])
    p1, p2, p3 = np.zeros_like(p0), np.zeros_like(p0), np.zeros_like(p0)
    for j in range(rho.shape[-1]):
        a, b = rho[..., j], eps[..., j]
        p3 = p3 * (1.0 + a + b) + a * p2 + b * (p1 + p2)
        p2 = p2 + a * p1 + b * p0
        p1 = p1 + a * p0
    return p3


class NormTasks:
    """Bounds of |g_a| (task a < nv, over a's strict ancestors) and of lever combinations
    |W_k| = |sum_b combos[k, b] u_b| (task nv + k) on cells of tree coordinates (module
    docstring).

    Args:
        tree: the tree (nv joints).
        combos: the lever combinations, shape (K, nv) (a row e_b is u_b itself).

    Attributes:
        count: number of tasks, nv + K.
        coordinates: (count, nv) bool: the coordinates each task's norm depends on.
        scale: (count,) the closed-form bound of each norm (|w|, sum_b |c_b| lever_b) [N/kg or kg m].
    """

    def __init__(
        self,
        tree: TreeBatch,
        combos: NDArray[np.float64],
        levers: NDArray[np.float64],
        axes: NDArray[np.intp] | None = None,
    ) -> None:
        n = tree.n
        self.tree = tree
        combos = np.asarray(combos, dtype=float).reshape(-1, n)
        self.combos = combos
        self.axes = np.full(len(combos), -1, dtype=np.intp) if axes is None else np.asarray(axes, dtype=np.intp)
        self.count = n + len(combos)
        anc = tree.ancestor  # [a, d]: a is d or an ancestor of d
        strict = anc & ~np.eye(n, dtype=bool)
        rev = tree.revolute
        self.g = float(np.linalg.norm(tree.w))
        # tuples sorted root-first on one path, of 1-3 joints, and their positions
        tuples: dict[int, list[tuple[int, ...]]] = {1: [(a,) for a in range(n)]}
        for k in (2, 3):
            tuples[k] = [(*t, d) for t in tuples[k - 1] for d in range(t[-1], n) if anc[t[-1], d]]
        self._t2 = np.array(tuples[2], dtype=np.intp).reshape(-1, 2)
        self._t3 = np.array(tuples[3], dtype=np.intp).reshape(-1, 3)
        position = {t: i for k in (1, 2, 3) for i, t in enumerate(tuples[k])}
        self._suffix3 = np.array([position[t[1:]] for t in tuples[3]], dtype=np.intp)
        sizes = {k: len(tuples[k]) for k in (1, 2, 3)}

        def on_path(joints: list[int]) -> int:
            """Position of sorted(joints) in its tuple list, or one past the end (a zero)."""
            key = tuple(sorted(joints))
            ok = all(anc[key[m], key[m + 1]] for m in range(len(key) - 1))
            return position[key] if ok else sizes[len(key)]

        width = max(1, int((combos != 0).sum(axis=1).max(initial=1)))
        count = self.count
        self.coordinates = np.zeros((count, n), dtype=bool)
        self._v = np.full((count, width), n, dtype=np.intp)  # level-1 positions (n: the zero)
        self._t = np.full((count, n, width), sizes[2], dtype=np.intp)
        self._f = np.full((count, n, n, width), sizes[3], dtype=np.intp)
        self._coef = np.zeros((count, width))
        self._reach = np.zeros((count, width, n), dtype=bool)  # last joints of the heavy terms
        self.scale = np.zeros(count)
        for p in range(n):  # |g_p| = |w x z_p| over p's revolute strict ancestors
            if not rev[p]:
                continue  # g_p = 0: no coordinates, no terms
            d = [int(a) for a in np.flatnonzero(strict[:, p] & rev)]
            self.coordinates[p, d] = True
            self._v[p, 0], self._coef[p, 0] = p, 1.0
            for a in d:
                self._t[p, a, 0] = on_path([a, p])
                for b in d:
                    self._f[p, a, b, 0] = on_path([a, b, p])
            self.scale[p] = self.g
        for k, c in enumerate(combos):
            task = n + k
            terms = np.flatnonzero(c)
            common = np.logical_and.reduce(anc[:, terms], axis=1) if len(terms) else np.zeros(n, bool)
            moved = (strict[terms].any(axis=0) | (anc[:, terms].any(axis=1) & rev)) & ~common
            axis = int(self.axes[k])
            if axis >= 0:  # |z_a x W|: a and its ancestors turn both together, the joints after a do not
                if not anc[axis, terms].all():
                    raise ValueError(f"axis {axis} is not an ancestor of (or equal to) every joint of lever {k}")
                moved = (strict[terms].any(axis=0) | (anc[:, terms].any(axis=1) & rev)) & ~anc[:, axis]
            d = [int(j) for j in np.flatnonzero(moved)]
            self.coordinates[task, d] = True
            for slot, b in enumerate(int(t) for t in terms):
                self._coef[task, slot] = c[b]
                self._v[task, slot] = b
                for j in d:
                    self._t[task, j, slot] = on_path([b, j])
                    for m in d:
                        self._f[task, j, m, slot] = on_path([b, j, m])
                # the deepest joint of a heavy term: one of L below b, or b itself when L can
                # lie above it
                self._reach[task, slot] = strict[b] & moved
                self._reach[task, slot, b] = bool((anc[:, b] & moved).any())
            self.scale[task] = float(np.abs(c) @ levers)
        self._is_g = np.arange(count) < n

    def values(self, x: NDArray[np.float64], tasks: NDArray[np.intp]) -> NDArray[np.float64]:
        """The norm of each task at tree coordinates x (N, nv), shape (N,)."""
        frames = self.tree.frames(x)
        return np.linalg.norm(self._vectors(frames, tasks)[0][np.arange(len(x)), 0], axis=-1) if len(x) else np.zeros(0)

    def _vectors(self, frames, tasks):
        """Per cell: V(c) (N, 1, 3), T (N, n, 3), F (N, n, n, 3) of its task, and the scale
        of its heavy terms (N,)."""
        tree, n = self.tree, self.tree.n
        count = len(tasks)
        zeta = frames.z * tree.revolute[:, None]
        zero = np.zeros((count, 1, 3))
        out_v = np.zeros((count, 1, 3))
        out_t = np.zeros((count, n, 3))
        out_f = np.zeros((count, n, n, 3))
        heavy = np.zeros(count)
        for family in (True, False):
            which = np.flatnonzero(self._is_g[tasks] == family)
            if not len(which):
                continue
            z = zeta[which]
            head = frames.z[which] if family else frames.lever[which]  # Z(m) = z_m, X(m) = u_m
            level2 = cross(z[:, self._t2[:, 0]], head[:, self._t2[:, 1]])
            level3 = cross(z[:, self._t3[:, 0]], level2[:, self._suffix3])
            levels = [np.concatenate([a, zero[: len(which)]], axis=1) for a in (head, level2, level3)]
            if family:  # g = w x Z
                levels = [cross(self.tree.w, a) for a in levels]
            t = tasks[which]
            rows = np.arange(len(which))
            coef = self._coef[t]  # (M, B)
            v = np.einsum("mb,mbk->mk", coef, levels[0][rows[:, None], self._v[t]])
            tt = np.einsum("mb,mlbk->mlk", coef, levels[1][rows[:, None, None], self._t[t]])
            ff = np.einsum("mb,mlpbk->mlpk", coef, levels[2][rows[:, None, None, None], self._f[t]])
            if not family:
                turned = np.flatnonzero(self.axes[t - self.tree.n] >= 0)  # z_a x W: z_a is fixed on the cell's joints
                if len(turned):
                    z = frames.z[which[turned], self.axes[t[turned] - self.tree.n]]  # (M', 3)
                    v[turned] = cross(z, v[turned])
                    tt[turned] = cross(z[:, None], tt[turned])
                    ff[turned] = cross(z[:, None, None], ff[turned])
            out_v[which, 0], out_t[which], out_f[which] = v, tt, ff
            if family:
                heavy[which] = self.g
            else:
                norms = np.linalg.norm(frames.lever[which], axis=-1)  # (M, n)
                reach = np.where(self._reach[t], norms[:, None, :], 0.0).max(axis=-1)  # (M, B)
                heavy[which] = (np.abs(coef) * reach).sum(axis=-1)
        return out_v, out_t, out_f, heavy

    def evaluate(self, frames, r: NDArray[np.float64], tasks: NDArray[np.intp]):
        """For cells with tree frames at their centres and half-widths r (N, nv), each of one
        task: the norm at the centre (N,), its bound on the cell (N,) (without the rounding
        margin) and the weight of every coordinate in it (N, nv)."""
        tree = self.tree
        v, t, f, heavy = self._vectors(frames, tasks)
        mask = self.coordinates[tasks]
        rev = tree.revolute[None, :]
        turn = np.minimum(r, np.pi)
        rho = np.where(mask, np.where(rev, np.sin(np.minimum(r, np.pi / 2)), r), 0.0)
        eps = np.where(mask, np.where(rev, 1.0 - np.cos(turn), 0.0), 0.0)
        a0 = np.linalg.norm(v[:, 0], axis=-1)
        e0 = np.where(a0[:, None] > 0, v[:, 0] / np.where(a0 > 0, a0, 1.0)[:, None], np.array([1.0, 0.0, 0.0]))
        ta = np.einsum("sk,slk->sl", e0, t)
        fa = np.einsum("sk,slmk->slm", e0, f)
        n = tree.n
        off = ~np.eye(n, dtype=bool)
        diagonal = np.einsum("sll->sl", fa)
        safe = np.where(rho > 0, rho, 1.0)
        coupling = np.where(mask, 0.5 * np.einsum("slm,sm->sl", np.abs(fa) * off, rho) / safe, 0.0)
        perp_t = np.linalg.norm(t - ta[..., None] * e0[:, None, :], axis=-1)
        perp_f = np.linalg.norm(f - fa[..., None] * e0[:, None, None, :], axis=-1)
        tail = heavy * heavy_weights(rho, eps)
        rest = (
            (np.einsum("sll->sl", perp_f) * eps).sum(-1)
            + 0.5 * np.einsum("slm,sl,sm->s", perp_f * off, rho, rho)
            + tail
        )
        first = (perp_t * rho).sum(-1)  # W: the largest first-order perpendicular part
        plus = coordinate_max(ta, diagonal + 2 * coupling, coupling, r, turn, rev) * mask
        minus = coordinate_max(-ta, 2 * coupling - diagonal, coupling, r, turn, rev) * mask
        along = np.maximum(a0 + plus.sum(-1), minus.sum(-1) - a0) + tail  # max |X|
        plain = np.hypot(along, first + rest)
        low = a0 - minus.sum(-1) - tail  # X >= low on the cell
        positive = low > 0
        safe_low = np.where(positive, low, 1.0)
        kappa = np.where(mask, first[:, None] * perp_t / (2 * safe_low[:, None] * safe), 0.0)
        joined = coordinate_max(ta, diagonal + 2 * (coupling + kappa), coupling + kappa, r, turn, rev) * mask
        curved = a0 + joined.sum(-1) + tail + (2 * first * rest + rest**2) / (2 * safe_low)
        bound = np.where(positive, np.minimum(plain, curved), plain)
        share = rho / np.where(rho.sum(-1, keepdims=True) > 0, rho.sum(-1, keepdims=True), 1.0)
        weights = np.where(positive[:, None], joined, plus + perp_t * rho) + (tail + rest)[:, None] * share
        bound = np.where(self._is_g[tasks], np.minimum(bound, self.g), bound)  # |g| <= |w|
        return a0, bound, weights * mask


class NormSearch:
    """Certified suprema of every task's norm over the box [lower, upper] (n,), by branch
    and bound over the coordinates each depends on, a batch at a time (:meth:`step`), so
    that the caller can interleave it with other work and stop it when it no longer helps.

    The box is of tree coordinates, or with ``coupling`` of its tuned ones x: a cell of x
    is bounded over the tree cell that holds its image ``q = S x + b`` (centre ``S c + b``,
    half-widths ``|S| r``), which shrinks with it, so that a norm that a coupling keeps
    small (two fingers that move together) is proven small. A task is done when its bound
    is within ``tolerance`` (relative) or ``slack`` (absolute, per task) of the largest
    value found. Each batch is of the tasks that have had the fewest cells so far (weighted
    by 2^d, d its coordinates), as many as fill it, among
    those that ``wanted(best values)`` (count,) chooses (asked again after every batch),
    its cells largest ratio of bound to threshold first: a norm of two coordinates
    settles in a few hundred cells, one of most of the arm may never, and it must not
    hold the others back. A
    task no longer wanted keeps the largest bound of its open cells (a proof, with a
    larger gap). ``margin`` (per task) widens every bound (rounding), ``width_margin``
    every half-width.
    """

    def __init__(
        self,
        tasks: NormTasks,
        lower: NDArray[np.float64],
        upper: NDArray[np.float64],
        *,
        tolerance: float,
        slack: NDArray[np.float64],
        wanted: Callable[[NDArray[np.float64]], NDArray[np.bool_]],
        margin: NDArray[np.float64],
        width_margin: float,
        coupling: CoupledBatch | None = None,
        seed: int = 0,
    ) -> None:
        from .cell_queue import CellQueue

        self.tasks, self.tolerance, self.slack, self.wanted = tasks, tolerance, slack, wanted
        self.margin, self.width_margin = margin, width_margin
        count = tasks.count
        lower, upper = np.asarray(lower, float), np.asarray(upper, float)
        n = len(lower)
        if coupling is None:
            self._to_tree, self._spread, self._depends = (lambda x: x), np.eye(n), np.eye(n)
        else:
            self._to_tree, self._spread = coupling.tree_coordinates, np.abs(coupling.s).T  # (n, nv)
            self._depends = (coupling.s != 0).astype(float)  # (nv, n): a tree coordinate's weight to the x it moves
        rng = np.random.default_rng(seed)
        # the best values: the box centre and a few uniform samples per task
        samples = lower + (upper - lower) * rng.random((_SEED_SAMPLES, n))
        samples[0] = (lower + upper) / 2
        self.best = np.zeros(count)
        step = max(1, _SEED_WORK // _SEED_SAMPLES)
        for start in range(0, count, step):
            ids = np.arange(start, min(count, start + step))
            points = np.repeat(samples, len(ids), axis=0)
            values = tasks.values(self._to_tree(points), np.tile(ids, _SEED_SAMPLES)).reshape(_SEED_SAMPLES, len(ids))
            self.best[ids] = values.max(axis=0)
        self.closed = np.zeros(count)
        self.spent = np.zeros(count, dtype=np.intp)  # cells evaluated per task
        # a norm of d coordinates may need ~2^d times the cells of one of none: its share
        self._cost = 2.0 ** tasks.coordinates.sum(axis=1)
        self.queue = CellQueue(n, count)
        centre, half = (lower + upper) / 2, (upper - lower) / 2
        self.queue.push(
            np.repeat(centre[None], count, axis=0),
            np.repeat(half[None], count, axis=0),
            np.arange(count),
            np.full(count, np.inf),
        )
        self.closed = np.maximum(self.closed, self.queue.drop(~wanted(self.best)))

    def _thresholds(self) -> NDArray[np.float64]:
        return np.maximum(self.best * (1.0 + self.tolerance), self.best + self.slack)

    @property
    def active(self) -> bool:
        """Cells are left of some wanted task."""
        return self.queue.size > 0

    def step(self, count: int) -> int:
        """Evaluate up to ``count`` cells; return how many were."""
        queue, tasks = self.queue, self.tasks
        if not queue.size or count < 1:
            return 0
        # the tasks that have had the fewest (weighted) cells, as many as fill the batch
        # (every cell of the first ones, the rest of the batch from the next, largest
        # ratio first: a task of many cells must not crowd out one of few)
        held = queue.counts()
        order = np.flatnonzero(held)[np.argsort((self.spent * self._cost)[held > 0], kind="stable")]
        whole = int(np.searchsorted(np.cumsum(held[order]), count, side="right"))
        parts = []
        if whole:
            chosen = np.zeros(len(held), dtype=bool)
            chosen[order[:whole]] = True
            parts.append(queue.pop(int(held[order[:whole]].sum()), self._thresholds(), chosen))
        left = count - (len(parts[0][2]) if parts else 0)
        if whole < len(order) and left > 0:
            chosen = np.zeros(len(held), dtype=bool)
            chosen[order[whole]] = True
            parts.append(queue.pop(left, self._thresholds(), chosen))
        c, r, task, inherited = (np.concatenate(column) for column in zip(*parts))
        self.spent += np.bincount(task, minlength=len(held))
        value, bound, weights = tasks.evaluate(
            tasks.tree.frames(self._to_tree(c)), r @ self._spread + self.width_margin, task
        )
        weights = weights @ self._depends
        bound = np.minimum(bound + self.margin[task], inherited)
        np.maximum.at(self.best, task, value)
        still = bound > self._thresholds()[task]
        np.maximum.at(self.closed, task[~still], bound[~still])
        queue.split(c[still], r[still], np.argmax(weights[still], axis=1), task[still], bound[still])
        self.closed = np.maximum(self.closed, queue.drop(~self.wanted(self.best)))
        return len(task)

    def bound(self) -> NDArray[np.float64]:
        """The certified supremum of every task's norm as it stands, shape (count,): at
        most the closed form (``NormTasks.scale``, widened by the margin), which also
        bounds a task none of whose cells was evaluated."""
        searched = np.maximum(np.maximum(self.closed, self.queue.bound()), self.best)
        return np.minimum(searched, np.maximum(self.tasks.scale + self.margin, self.best))


#: Uniform samples that seed the best value of every norm, and the (sample, task) pairs
#: evaluated at once.
_SEED_SAMPLES = 64
_SEED_WORK = 8192
#: Cells of the norms' branch and bound evaluated per batch.
_NORM_BATCH = 512
