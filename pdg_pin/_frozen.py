"""Frozen results hold read-only arrays.

A frozen dataclass stops ``result.kp = ...`` but not ``result.kp[0] = ...``: the results of
pdg_pin (``Robot``, ``DynamicsBounds``, ``Gains``, ``Trajectory``, ``Metrics``) therefore
keep read-only *views* of their array fields. A view, not the array itself, is marked, so
that a caller's own array passed to a constructor stays writable for the caller; the
library copies what it is given at its boundaries (``Robot.vector``) so that nothing a
caller holds aliases a result it returns.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np


def readonly(value: Any) -> Any:
    """A read-only view of an ndarray (a non-array is returned unchanged)."""
    if isinstance(value, np.ndarray):
        view = value.view()
        view.flags.writeable = False
        return view
    return value


def freeze_arrays(result: Any) -> None:
    """Replace every ndarray field of a frozen dataclass instance by a read-only view.
    Fields stored as something else (e.g. a callable computing the value on first read)
    are left alone."""
    for f in dataclasses.fields(result):
        value = result.__dict__.get(f.name)
        if isinstance(value, np.ndarray):
            object.__setattr__(result, f.name, readonly(value))


class ReadOnlyArrays:
    """Base of the frozen result dataclasses: their array fields are read-only views when
    constructed, and again after unpickling or ``copy.deepcopy`` (which rebuild the
    instance from its state without calling ``__init__``)."""

    def __post_init__(self) -> None:
        freeze_arrays(self)

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        freeze_arrays(self)
