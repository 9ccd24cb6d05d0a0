"""The search for the bounds' extrema: :class:`Search` (sampling, then local refinement).

Scores are 'larger is better': -lambda_min, lambda_max, M_ii, max_j |dG_i/dq_j| per row
i, |c_ijk|; each with the configuration where it was reached. The configurations are
uniform over the box (seeded); the best are refined (see the constants for how many):
for an open chain every kind's starts together, vectorised, with exact derivatives
(:mod:`pdg_pin.kernels.ascent`); for other dynamics one start at a time with SciPy's L-BFGS-B and
finite differences.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from ..exceptions import ModelError
from ..kernels.sampling import local_minimum, uniform_samples
from .objectives import TreeObjectives

Progress = Callable[[str, int, int], None]

#: Christoffel symbols evaluated by sampling at most (configurations x n^3): 4096
#: configurations up to n = 12, 512 at n = 24, 64 at n = 48. Their refinement (below)
#: starts from the largest found.
CHRISTOFFEL_WORK = 4096 * 12**3
_MIN_CHRISTOFFEL_SAMPLES = 64
#: Samples evaluated between two progress reports.
_CHUNK = 256
#: Memory budget of one chunk of evaluated samples [numbers]: the Christoffel symbols
#: take n^3 per sample, 1 MB at n = 50.
_CHUNK_NUMBERS = 4_000_000
#: Best samples kept as refinement starts for the eigenvalue bounds.
_STARTS = 3
#: Per row of dG/dq: the best _GRAVITY_POOL samples are kept, and up to _GRAVITY_STARTS of
#: them refined, best first, each at least _DIVERSITY [rad or m] (max-norm, periodic
#: coordinates wrapped) from those chosen before. The best samples of a 7-DOF arm crowd
#: into a few basins, some of them mirror images of nearly equal height: 16 starts reach
#: the highest from every seed that tests/bounds/test_certify.py tries (the batched Newton
#: makes starts cheap). A start
#: costs O(n^2) per Newton step for each of the n rows: beyond 8 joints the starts per row
#: shrink as _GRAVITY_WORK / n (10 at n = 12, 5 at n = 24, 4 at n = 48).
_GRAVITY_POOL = 64
_GRAVITY_STARTS = 16
_GRAVITY_WORK = 128
_MIN_GRAVITY_STARTS = 4
#: Starts per row for other dynamics (a closed chain's), refined one at a time with finite
#: differences: each costs ~100 evaluations of an assembled loop.
_POINT_GRAVITY_STARTS = 1
_DIVERSITY = 0.3
#: From each start, the entries of the row within _REFINE_FRACTION of its largest there
#: are refined (another entry may win in a nearby basin), at most this many.
_ENTRIES_PER_START = 3
#: A Christoffel entry is refined when its sampled maximum is at least this fraction of
#: the largest: entries far below cannot overtake it within a local refinement.
_REFINE_FRACTION = 0.5
#: Entries below this absolute size [N m/rad, kg m^2] are structural zeros (UR5's base
#: joint has k_gi ~ 1e-13): refining them is noise.
_NEGLIGIBLE = 1e-10
#: At most this many Christoffel entries (the largest sampled) are refined: a 7-DOF arm
#: has 343 and k_c only feeds Method 1's eq. 29.
_MAX_CHRISTOFFEL_REFINED = 6


class Search:
    """Sampling, then refinement, of the requested extrema (module docstring).

    Scores are 'larger is better': -lambda_min, lambda_max, M_ii, max_j |dG_i/dq_j| per
    row i, |c_ijk|; each with the configuration where it was reached.
    """

    def __init__(
        self, objectives, box, wanted: frozenset[str], samples: int, seed: int, progress: Progress | None
    ) -> None:
        self.obj = objectives
        self.n = n = objectives.n
        self.lower, self.upper, self.periodic = box
        self.wanted = wanted
        self.samples = samples
        self.seed = seed
        self.progress = progress
        self.xs = uniform_samples(self.lower, self.upper, samples, seed)
        self.christoffel_samples = min(samples, max(_MIN_CHRISTOFFEL_SAMPLES, CHRISTOFFEL_WORK // n**3))
        self.gravity_starts = max(_MIN_GRAVITY_STARTS, min(_GRAVITY_STARTS, _GRAVITY_WORK // n))
        if not isinstance(objectives, TreeObjectives):  # one L-BFGS-B run per start: as before
            self.gravity_starts = _POINT_GRAVITY_STARTS
        # best scores (rows: ranks) and the sample (or refined point) where each was reached
        self.top: dict[str, tuple[NDArray[np.float64], NDArray[np.intp]]] = {}
        self.value: dict[str, NDArray[np.float64]] = {}
        self.where: dict[str, NDArray[np.float64]] = {}

    def _groups(self, start: int) -> set[str]:
        groups = set()
        if self.wanted & {"lambda_min", "beta"}:
            groups.add("eig")
        if "inertia_max" in self.wanted:
            groups.add("diag")
        if "k_g" in self.wanted:
            groups.add("grav")
        if "k_c" in self.wanted and start < self.christoffel_samples:
            groups.add("chris")
        return groups

    def sample(self) -> None:
        n, samples = self.n, self.samples
        start = 0
        while start < samples:
            christoffel = "k_c" in self.wanted and start < self.christoffel_samples
            width = n**3 if christoffel else n * n
            stop = min(samples, start + max(1, min(_CHUNK, _CHUNK_NUMBERS // width)))
            if christoffel:
                stop = min(stop, self.christoffel_samples)
            out = self.obj.evaluate(self.xs[start:stop], self._groups(start))
            index = np.arange(start, stop)
            if "eig" in out:
                self._keep("eig", np.column_stack([-out["eig"][:, 0], out["eig"][:, 1]]), index, _STARTS)
            if "diag" in out:
                self._keep("diag", out["diag"], index, 1)
            if "grav" in out:
                self._keep("grav", out["grav"].max(axis=2), index, _GRAVITY_POOL)
            if "chris" in out:
                self._keep("chris", out["chris"], index, 1)
            if self.progress is not None:
                self.progress("sampling", stop, samples)
            start = stop
        for group, (values, indices) in self.top.items():
            self.value[group] = values[0].copy()
            self.where[group] = self.xs[indices[0]].copy()

    def _keep(self, group: str, scores: NDArray[np.float64], index: NDArray[np.intp], k: int) -> None:
        """Merge a chunk's scores (m, columns) into the best k per column."""
        if k == 1:  # the chunk's best per column, taken where strictly better (ties: the earlier sample, as argmax)
            best = np.argmax(scores, axis=0)
            values = np.take_along_axis(scores, best[None, :], axis=0)
            where = index[best][None, :]
            if group in self.top:
                old_values, old_indices = self.top[group]
                better = (values > old_values) | np.isnan(values)  # a NaN stays, as argmax keeps it: refused later
                values, where = np.where(better, values, old_values), np.where(better, where, old_indices)
            self.top[group] = values, where
            return
        indices = np.broadcast_to(index[:, None], scores.shape)
        if group in self.top:
            old_values, old_indices = self.top[group]
            scores = np.vstack([old_values, scores])
            indices = np.vstack([old_indices, indices])
        best = np.argsort(-scores, axis=0, kind="stable")[:k]
        self.top[group] = np.take_along_axis(scores, best, axis=0), np.take_along_axis(indices, best, axis=0)

    def _tasks(self) -> list[tuple[str, int, str, tuple[int, ...], int]]:
        """(group, column, kind, entry, start sample) for every local refinement."""
        n = self.n
        tasks: list[tuple[str, int, str, tuple[int, ...], int]] = []
        if "eig" in self.top:
            values, indices = self.top["eig"]
            for column, kind in ((0, "lambda_min"), (1, "beta")):
                if kind in self.wanted:
                    tasks += [("eig", column, kind, (), int(s)) for s in indices[:, column]]
        if "diag" in self.top:
            tasks += [("diag", i, "inertia_max", (i,), int(self.top["diag"][1][0, i])) for i in range(n)]
        if "grav" in self.top:
            values, indices = self.top["grav"]
            for i in range(n):
                if values[0, i] > _NEGLIGIBLE:
                    tasks += [("grav", i, "k_g", (i,), s) for s in self._diverse(indices[:, i])]
        if "chris" in self.top:
            chris = self.top["chris"][0][0]
            if chris.max() > _NEGLIGIBLE:
                candidates = np.flatnonzero(chris >= _REFINE_FRACTION * chris.max())
                order = candidates[np.argsort(-chris[candidates], kind="stable")][:_MAX_CHRISTOFFEL_REFINED]
                for c in order:
                    i, rest = divmod(int(c), n * n)
                    tasks.append(("chris", int(c), "k_c", (i, *divmod(rest, n)), int(self.top["chris"][1][0, c])))
        return tasks

    def _diverse(self, ranked: NDArray[np.intp]) -> list[int]:
        """Up to ``gravity_starts`` of the samples ``ranked`` (best first), each at least
        _DIVERSITY from those chosen before (periodic coordinates wrapped)."""
        chosen: list[int] = []
        for s in ranked:
            gap = np.abs(self.xs[chosen] - self.xs[s])
            gap = np.where(self.periodic, np.minimum(gap, 2 * math.pi - gap), gap)
            if not chosen or gap.max(axis=1).min() >= _DIVERSITY:
                chosen.append(int(s))
            if len(chosen) == self.gravity_starts:
                break
        return chosen

    def refine(self) -> None:
        tasks = self._tasks()
        done, total = 0, len(tasks)
        if isinstance(self.obj, TreeObjectives):  # vectorised: every kind's starts together
            for kind in ("k_g", "lambda_min", "beta", "inertia_max", "k_c"):
                group = [t for t in tasks if t[2] == kind]
                if group:
                    report = None
                    if self.progress is not None:
                        report = lambda finished, before=done: self.progress("refining", before + finished, total)  # noqa: E731
                    self._refine_together(kind, group, report)
                    done += len(group)
                    if self.progress is not None:
                        self.progress("refining", done, total)
            return
        for group_name, column, kind, entry, start in tasks:
            x, score = self.refine_one(kind, entry, self.xs[start])
            self._improve(group_name, column, x, score)
            done += 1
            if self.progress is not None:
                self.progress("refining", done, total)

    def _refine_together(self, kind: str, tasks, progress: Callable[[int], None] | None = None) -> None:
        """All starts of one kind at once: Newton for the rows of dG/dq (exact Hessians),
        BFGS for the others (:mod:`pdg_pin.kernels.ascent`)."""
        from ..kernels.ascent import quasi_newton_ascent

        starts = self.xs[[t[4] for t in tasks]]
        if kind == "k_g":
            points, scores = self.gravity_ascent(starts, np.array([t[3][0] for t in tasks]), progress)
        else:
            entries = [t[3] for t in tasks]
            if kind == "lambda_min":
                signs = -np.ones(len(tasks))
            elif kind == "k_c":
                values, _ = self.obj.batch(kind, entries, np.ones(len(tasks)))(starts, np.arange(len(tasks)))
                signs = np.where(values >= 0, 1.0, -1.0)  # the sign of c_ijk at each start
            else:
                signs = np.ones(len(tasks))
            evaluate = self.obj.batch(kind, entries, signs)
            points, scores = quasi_newton_ascent(evaluate, starts, self.lower, self.upper, self.periodic, progress)
        for (group, column, *_), x, score in zip(tasks, points, scores):
            self._improve(group, column, x, score)

    def _improve(self, group: str, column: int, x: NDArray[np.float64], score: float) -> None:
        if score > self.value[group][column]:
            self.value[group][column], self.where[group][column] = score, x

    def gravity_ascent(
        self, starts: NDArray[np.float64], rows: NDArray[np.intp], progress: Callable[[int], None] | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """From each start, maximise the entries of its row of |dG/dq| that can win there
        (Newton, :mod:`pdg_pin.kernels.ascent`); return per start the best point reached and the
        row's maximum max_j |dG_i/dq_j| there. ``progress`` gets the starts done (in
        proportion to the entries done)."""
        from ..kernels.ascent import newton_ascent

        tree = self.obj.tree
        jacobian = tree.gravity_jacobian(tree.frames(starts))[np.arange(len(rows)), rows]  # (B, n)
        task, columns = _winning_entries(np.abs(jacobian))
        sign = np.where(jacobian[task, columns] >= 0, 1.0, -1.0)
        entry_rows = rows[task]

        index = tree.entry_index(entry_rows, columns)

        def evaluate(x, which):
            value, gradient, hessian = tree.gravity_entry_derivatives(tree.frames(x), index.take(which))
            s = sign[which]
            return s * value, s[:, None] * gradient, s[:, None, None] * hessian

        share = None if progress is None else (lambda finished: progress(finished * len(rows) // max(1, len(task))))
        points, _ = newton_ascent(evaluate, starts[task], self.lower, self.upper, self.periodic, share)
        reached = np.abs(tree.gravity_jacobian(tree.frames(points))[np.arange(len(task)), entry_rows]).max(axis=1)
        best_points, best = starts.copy(), np.full(len(rows), -np.inf)
        for t, x, value in zip(task, points, reached):
            if value > best[t]:
                best_points[t], best[t] = x, value
        return best_points, best

    def refine_one(
        self, kind: str, entry: tuple[int, ...], x0: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], float]:
        """Refine from x0 one start at a time (dynamics other than an open chain's):
        return the point and its score."""
        dyn = self.obj
        if kind == "k_g":  # the row's entry largest at the start
            (i,) = entry
            row = np.asarray(dyn.dyn.gravity_jacobian(x0))[i]
            j = int(np.argmax(np.abs(row)))
            x = _minimise(
                dyn.objective(kind, (i, j), 1.0 if row[j] >= 0 else -1.0), x0, self.lower, self.upper, self.periodic
            )
            return x, float(np.abs(np.asarray(dyn.dyn.gravity_jacobian(x))[i]).max())
        if kind == "lambda_min":
            sign = -1.0
        elif kind == "k_c":
            sign = 1.0 if dyn.objective(kind, entry, -1.0)(x0) >= 0 else -1.0  # the sign of c at x0
        else:
            sign = 1.0
        fun = dyn.objective(kind, entry, sign)
        x = _minimise(fun, x0, self.lower, self.upper, self.periodic)
        return x, -fun(x)

    def check_finite(self, name: str) -> None:
        if not all(np.all(np.isfinite(v)) for v in self.value.values()):
            raise ModelError(
                f"the dynamics of {name} are not finite over the joint range (huge lengths, masses or "
                "inertias?); check the URDF's values and units (m, kg, kg m^2)"
            )

    def certify(self, tree, options):
        from .certify import certify_gravity

        n = self.n
        report = self.progress
        progress = None if report is None else (lambda done, total: report("certifying", done, total))
        best = n * self.value["grav"]
        certificate = certify_gravity(
            tree,
            self.lower,
            self.upper,
            best,
            self.where["grav"],
            progress=progress,
            tolerance=options.tolerance,
            floor=options.floor,
            max_cells=options.max_cells,
        )
        # The certificate's cell centres can beat the search: refine from them.
        better = np.flatnonzero(certificate.k_gi_best > best)
        if len(better):
            points, scores = self.gravity_ascent(certificate.q_best[better], better)
            for i, x, score in zip(better, points, scores):
                self._improve("grav", int(i), x, max(score, certificate.k_gi_best[i] / n))
        return certificate


def _winning_entries(magnitude: NDArray[np.float64]) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """(start, column) of the entries of each row (B, n) worth refining: those at least
    _REFINE_FRACTION of the row's largest, at most _ENTRIES_PER_START of them, largest
    first, skipping equal values (the planar chains' identical entries)."""
    task, columns = [], []
    for b, row in enumerate(magnitude):
        order = np.argsort(-row, kind="stable")
        seen: list[float] = []
        for j in order:
            if row[j] < _REFINE_FRACTION * row[order[0]] or len(seen) == _ENTRIES_PER_START:
                break
            if any(abs(row[j] - v) <= 1e-12 * v for v in seen):
                continue
            seen.append(float(row[j]))
            task.append(b)
            columns.append(int(j))
    return np.array(task, dtype=np.intp), np.array(columns, dtype=np.intp)


def _minimise(fun, x0, lower, upper, periodic) -> NDArray[np.float64]:
    """Local minimisation of ``fun`` from ``x0`` in the box (finite differences;
    :func:`pdg_pin.kernels.sampling.local_minimum`); the start if nothing better was found."""
    x = local_minimum(fun, x0, lower, upper, periodic)
    return x if fun(x) <= fun(x0) else x0.copy()
