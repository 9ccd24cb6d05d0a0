"""The result of a sweep: :class:`SweepResult`, one row per cell, in the grid's C order."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._frozen import ReadOnlyArrays
from ..tuning.rules import Rule


@dataclass(frozen=True, eq=False)
class SweepResult(ReadOnlyArrays):
    """Every cell of a sweep (``C = size`` cells, ``n`` joints, ``P`` parameters).

    The cells are the points of the full grid over :attr:`parameters` in C order (the last
    parameter varies fastest); :meth:`grid` reshapes a per-cell array to the grid.
    NaN marks what a diverged cell does not have.

    Attributes:
        robot: the robot's name.
        rule: the rule the cells are tuned by (with a swept ``alpha``, each cell's own
            replaces the rule's).
        joint_names: the n joints.
        parameters: the P swept parameters (:data:`pdg_pin.sweeps.PARAMETERS`).
        axes: each parameter's values, in grid order.
        values: each cell's parameter values, shape (C, P).
        qd, q0: set point and start [rad or m], shape (n,).
        duration, dt: simulated time and time step [s].
        scheme: the integration scheme.
        payload_frame: the frame a payload is attached to.
        effort_limit: the effort limits ``effort_excess`` is measured against [N m or N],
            shape (n,) (0 or inf: none): the URDF's, or the ones given to the sweep.
        diverged: the cell's simulation left the finite range, shape (C,).
        divergence_time: when [s], shape (C,) (NaN where it did not diverge).
        final_error: qd - x(t_f) [rad or m], shape (C, n).
        predicted_error: the static prediction e* = Kp^-1 (G_plant(q*) - G_model(q*)) at
            the equilibrium q* (:func:`pdg_pin.sweeps.plant.static_error`), shape (C, n);
            zero where the plant is the nominal model.
        l2_error: eq. (44) over the run [rad], shape (C,).
        overshoot: the largest overshoot over the joints [%], shape (C,).
        peak_tau: max_t |tau_i| of the applied torque [N m or N], shape (C, n).
        kp, kd: each cell's gains, shape (C, n).
        elapsed: wall time of the sweep [s].
        workers: how the cells ran (``"process pool, 2 workers"``, an executor's type).
    """

    robot: str
    rule: Rule
    joint_names: tuple[str, ...]
    parameters: tuple[str, ...]
    axes: tuple[tuple[float, ...], ...]
    values: NDArray[np.float64]
    qd: NDArray[np.float64]
    q0: NDArray[np.float64]
    duration: float
    dt: float
    scheme: str
    payload_frame: str
    effort_limit: NDArray[np.float64]
    diverged: NDArray[np.bool_]
    divergence_time: NDArray[np.float64]
    final_error: NDArray[np.float64]
    predicted_error: NDArray[np.float64]
    l2_error: NDArray[np.float64]
    overshoot: NDArray[np.float64]
    peak_tau: NDArray[np.float64]
    kp: NDArray[np.float64]
    kd: NDArray[np.float64]
    elapsed: float
    workers: str

    @property
    def method(self) -> int | None:
        """Table 2's method number of the rule (None for gains given by hand)."""
        return self.rule.method

    @property
    def shape(self) -> tuple[int, ...]:
        """Values per parameter."""
        return tuple(len(axis) for axis in self.axes)

    @property
    def size(self) -> int:
        """Number of cells C."""
        return int(self.values.shape[0])

    @property
    def final_error_norm(self) -> NDArray[np.float64]:
        """||qd - x(t_f)|| per cell [rad], shape (C,) (Metrics.final_error)."""
        return np.linalg.norm(self.final_error, axis=1)

    @property
    def predicted_error_norm(self) -> NDArray[np.float64]:
        """||e*|| per cell [rad], shape (C,)."""
        return np.linalg.norm(self.predicted_error, axis=1)

    @property
    def effort_excess(self) -> NDArray[np.float64]:
        """Per cell, how far the peak |tau| goes over the effort limits: the largest
        ``peak_tau_i / limit_i - 1`` over the joints with a limit, 0 when within every
        limit (0.25: 25 % over), NaN for a diverged cell; shape (C,)."""
        limit = np.asarray(self.effort_limit, float)
        has = np.isfinite(limit) & (limit > 0)
        if not has.any():
            return np.where(self.diverged, np.nan, 0.0)
        ratio = self.peak_tau[:, has] / limit[has] - 1.0
        with np.errstate(invalid="ignore"):
            return np.where(self.diverged, np.nan, np.maximum(ratio.max(axis=1), 0.0))

    def grid(self, per_cell: NDArray[Any]) -> NDArray[Any]:
        """A per-cell array (C, ...) reshaped to the grid, shape (*shape, ...)."""
        array = np.asarray(per_cell)
        return array.reshape(self.shape + array.shape[1:])

    def cell(self, index: int) -> dict[str, Any]:
        """Cell ``index`` as a dict of plain numbers (NaN where undefined)."""
        return {
            "index": index,
            "params": dict(zip(self.parameters, self.values[index].tolist())),
            "diverged": bool(self.diverged[index]),
            "divergence_time": float(self.divergence_time[index]),
            "final_error": float(self.final_error_norm[index]),
            "predicted_error": float(self.predicted_error_norm[index]),
            "l2_error": float(self.l2_error[index]),
            "overshoot_percent": float(self.overshoot[index]),
            "peak_tau": float(np.max(self.peak_tau[index])),
            "effort_excess": float(self.effort_excess[index]),
            "final_error_per_joint": self.final_error[index].tolist(),
            "predicted_error_per_joint": self.predicted_error[index].tolist(),
            "peak_tau_per_joint": self.peak_tau[index].tolist(),
            "kp": self.kp[index].tolist(),
            "kd": self.kd[index].tolist(),
        }

    def summary(self) -> dict[str, Any]:
        """Counts and extremes over the cells that did not diverge."""
        ok = ~self.diverged
        gap = np.abs(self.final_error - self.predicted_error)[ok]
        return {
            "cells": self.size,
            "diverged": int(self.diverged.sum()),
            "effort_exceeded": int(np.sum(self.effort_excess[ok] > 0)),
            "final_error_max": _largest(self.final_error_norm[ok]),
            "prediction_gap_max": _largest(gap),
        }

    def to_dict(self) -> dict[str, Any]:
        """Everything, as JSON-ready values (NaN stays NaN: :func:`pdg_pin.outputs.writing.jsonable`
        turns it into null)."""
        return {
            "robot": self.robot,
            "method": self.method,
            "equation": self.rule.equation,
            "options": {k: v for k, v in self.rule.options().items() if k not in self.parameters},
            "joint_names": list(self.joint_names),
            "parameters": {name: list(axis) for name, axis in zip(self.parameters, self.axes)},
            "shape": list(self.shape),
            "qd": self.qd.tolist(),
            "q0": self.q0.tolist(),
            "duration": self.duration,
            "dt": self.dt,
            "scheme": self.scheme,
            "payload_frame": self.payload_frame,
            "effort_limit": self.effort_limit.tolist(),
            "elapsed": self.elapsed,
            "workers": self.workers,
            "summary": self.summary(),
            "cells": [self.cell(i) for i in range(self.size)],
        }


def _largest(values: NDArray[np.float64]) -> float:
    finite = values[np.isfinite(values)]
    return float(finite.max()) if finite.size else math.nan
