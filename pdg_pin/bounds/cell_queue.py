"""The cells a branch and bound has still to evaluate: :class:`CellQueue` (used by
:func:`pdg_pin.bounds.certify.certify_gravity` for the rows of dG/dq and by
:class:`pdg_pin.bounds.levers.NormSearch` for the norms)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


class CellQueue:
    """Cells still to evaluate, each of one *task* (a bounded function: a row of dG/dq, a
    lever's norm): centres, half-widths, the task, and the bound of its parent (valid for
    the cell too: its bound if the budget runs out first). Popped largest bound relative
    to its task's threshold first, so that the cells go to the task whose gap is largest
    relative to its own value. Stored in arrays that grow by doubling; a pop fills its
    holes from the end.

    Args:
        n: coordinates per cell.
        tasks: number of tasks.
    """

    _FIELDS = ("centers", "halves", "task", "inherited")

    def __init__(self, n: int, tasks: int) -> None:
        self.tasks = tasks
        self.size = 0
        self.centers = np.empty((16, n))
        self.halves = np.empty((16, n))
        self.task = np.empty(16, dtype=np.intp)
        self.inherited = np.empty(16)

    def push(self, centers, halves, task, inherited) -> None:
        """Add cells: centres and half-widths (m, n), their tasks (m,) and bounds (m,)."""
        extra = len(task)
        size = self.size
        if size + extra > len(self.task):
            capacity = max(2 * len(self.task), size + extra)
            for name in self._FIELDS:
                array = getattr(self, name)
                grown = np.empty((capacity, *array.shape[1:]), dtype=array.dtype)
                grown[:size] = array[:size]
                setattr(self, name, grown)
        self.centers[size : size + extra] = centers
        self.halves[size : size + extra] = halves
        self.task[size : size + extra] = task
        self.inherited[size : size + extra] = inherited
        self.size = size + extra

    def split(self, c, r, axis, task, bound) -> None:
        """Push the two halves of each cell (c, r of shape (m, n)) along ``axis`` (m,)."""
        index = np.arange(len(r)), axis
        child = r.copy()
        child[index] /= 2
        shift = np.zeros_like(r)
        shift[index] = child[index]
        self.push(
            np.concatenate([c - shift, c + shift]),
            np.concatenate([child, child]),
            np.concatenate([task, task]),
            np.concatenate([bound, bound]),
        )

    def _remove(self, chosen: NDArray[np.intp]) -> None:
        size = self.size
        end = size - len(chosen)
        taken = np.zeros(size, dtype=bool)
        taken[chosen] = True
        holes = np.flatnonzero(taken[:end])
        movers = end + np.flatnonzero(~taken[end:])
        for name in self._FIELDS:
            array = getattr(self, name)
            array[holes] = array[movers]
        self.size = end

    def pop(self, count: int, threshold: NDArray[np.float64], active: NDArray[np.bool_] | None = None):
        """The ``count`` cells (of the ``active`` tasks (tasks,), default all) with the
        largest ratio of their bound to their task's ``threshold`` (tasks,): (centres,
        half-widths, tasks, inherited bounds)."""
        size = self.size
        task = self.task[:size]
        candidates = np.arange(size) if active is None else np.flatnonzero(active[task])
        if count < len(candidates):
            ratio = self.inherited[candidates] / np.maximum(threshold[task[candidates]], 1e-300)
            candidates = candidates[np.argpartition(-ratio, count - 1)[:count]]
        popped = (
            self.centers[candidates].copy(),
            self.halves[candidates].copy(),
            self.task[candidates].copy(),
            self.inherited[candidates].copy(),
        )
        self._remove(candidates)
        return popped

    def drop(self, which: NDArray[np.bool_]) -> NDArray[np.float64]:
        """Remove every cell whose task is in ``which`` (tasks,) and return, per task, the
        largest bound removed (0 if none): what those cells still prove."""
        size = self.size
        task = self.task[:size]
        chosen = np.flatnonzero(which[task])
        largest = np.zeros(self.tasks)
        np.maximum.at(largest, task[chosen], self.inherited[chosen])
        self._remove(chosen)
        return largest

    def bound(self) -> NDArray[np.float64]:
        """Per task, the largest inherited bound of its cells (0 if none), shape (tasks,)."""
        largest = np.zeros(self.tasks)
        np.maximum.at(largest, self.task[: self.size], self.inherited[: self.size])
        return largest

    def counts(self) -> NDArray[np.intp]:
        """Per task, its cells left, shape (tasks,)."""
        return np.bincount(self.task[: self.size], minlength=self.tasks)

    def pending(self) -> NDArray[np.bool_]:
        """Per task, whether it has cells left, shape (tasks,)."""
        left = np.zeros(self.tasks, dtype=bool)
        left[self.task[: self.size]] = True
        return left
