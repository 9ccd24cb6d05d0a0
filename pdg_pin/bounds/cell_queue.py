"""The cells a branch and bound has still to evaluate: :class:`CellQueue` (used by
:func:`pdg_pin.bounds.certify.certify_gravity`)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


class CellQueue:
    """Cells still to evaluate: centres, half-widths, open rows, the row bounds of their
    parent (valid for them too: the bound if the budget runs out first) and a priority:
    first the cells whose bound exceeds the threshold of the largest row (they decide
    k_g_upper), then the others, each largest excess over its threshold [N m/rad] first.
    Stored in arrays that grow by doubling; a pop fills its holes from the end."""

    _FIELDS = ("centers", "halves", "open_rows", "inherited", "priority", "decides")

    def __init__(self, lower: NDArray[np.float64], upper: NDArray[np.float64]) -> None:
        n = len(lower)
        self.size = 1
        self.centers = ((lower + upper) / 2)[None, :]
        self.halves = ((upper - lower) / 2)[None, :]
        self.open_rows = np.ones((1, n), dtype=bool)
        self.inherited = np.full((1, n), np.inf)
        self.priority = np.full(1, np.inf)
        self.decides = np.ones(1, dtype=bool)

    def deciding(self, threshold: float) -> NDArray[np.bool_]:
        """The rows to evaluate next, shape (n,): those open above ``threshold`` in the
        cells that decide k_g_upper if any are left, else every open row. Cells marked as
        deciding whose bounds all fell below ``threshold`` (the best value rose since they
        were split) decide nothing any more: their marks are cleared."""
        size = self.size
        decides = self.decides[:size]
        rows = self.open_rows[:size]
        if decides.any():
            chosen = rows[decides] & (self.inherited[:size][decides] > threshold)
            if chosen.any():
                return np.asarray(chosen.any(axis=0), dtype=bool)
            self.decides[:size] = False
        return np.asarray(rows.any(axis=0), dtype=bool)

    def pop(self, count: int):
        """The ``count`` cells of highest priority: (centres, half-widths, open rows, the
        row bounds they inherited)."""
        size = self.size
        decides = self.decides[:size]
        candidates = np.flatnonzero(decides) if decides.any() else np.arange(size)
        if count < len(candidates):
            chosen = candidates[np.argpartition(-self.priority[candidates], count - 1)[:count]]
        else:
            chosen = candidates
        popped = self.centers[chosen], self.halves[chosen], self.open_rows[chosen], self.inherited[chosen]
        end = size - len(chosen)
        taken = np.zeros(size, dtype=bool)
        taken[chosen] = True
        holes = np.flatnonzero(taken[:end])
        movers = end + np.flatnonzero(~taken[end:])
        for name in self._FIELDS:
            array = getattr(self, name)
            array[holes] = array[movers]
        self.size = end
        return popped

    def split(self, c, r, axis, rows, row_bound, priority, decides) -> None:
        """Push the two halves of each cell along ``axis``."""
        index = np.arange(len(r)), axis
        child = r.copy()
        child[index] /= 2
        shift = np.zeros_like(r)
        shift[index] = child[index]
        new = {
            "centers": np.concatenate([c - shift, c + shift]),
            "halves": np.concatenate([child, child]),
            "open_rows": np.concatenate([rows, rows]),
            "inherited": np.concatenate([row_bound, row_bound]),
            "priority": np.concatenate([priority, priority]),
            "decides": np.concatenate([decides, decides]),
        }
        size, extra = self.size, 2 * len(r)
        if size + extra > len(self.centers):
            capacity = max(2 * len(self.centers), size + extra)
            for name in self._FIELDS:
                array = getattr(self, name)
                grown = np.empty((capacity, *array.shape[1:]), dtype=array.dtype)
                grown[:size] = array[:size]
                setattr(self, name, grown)
        for name in self._FIELDS:
            getattr(self, name)[size : size + extra] = new[name]
        self.size = size + extra

    def bound(self) -> NDArray[np.float64]:
        """Per row, the largest inherited bound of a cell where it is open (0 if none)."""
        size = self.size
        return np.where(self.open_rows[:size], self.inherited[:size], 0.0).max(axis=0, initial=0.0)
