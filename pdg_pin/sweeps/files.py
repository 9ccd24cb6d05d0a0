"""A sweep's files: ``sweep.csv``, ``sweep.json`` and its figure (:func:`write_sweep`).

The figure is a ``matplotlib.figure.Figure`` made with the object-oriented API (no pyplot,
no backend switch), :func:`sweep_figure`: a heatmap of the final error over two swept
parameters, a line plot over one, each beside the static prediction when the plant
differs from the model. Every file is written atomically (:mod:`pdg_pin.outputs.writing`).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..analysis.figures import save_figure
from ..outputs.writing import atomic_write, jsonable
from .parameters import PARAMETERS
from .result import SweepResult

if TYPE_CHECKING:  # matplotlib is imported when a figure is drawn, not with pdg_pin
    from matplotlib.figure import Figure

#: The files of a sweep, in the order they are written.
CSV_NAME, JSON_NAME, FIGURE_NAME = "sweep.csv", "sweep.json", "sweep.png"
#: Size of one panel [in].
_PANEL = (4.6, 3.6)

#: The per-cell columns of sweep.csv (after the parameters), with their units.
SCALAR_COLUMNS = {
    "diverged": "0 or 1",
    "divergence_time": "s",
    "final_error": "rad, ||qd - x(t_f)||",
    "predicted_error": "rad, ||e*|| at the static equilibrium",
    "l2_error": "rad, eq. (44)",
    "overshoot_percent": "%, largest over the joints",
    "peak_tau": "N m, largest over the joints",
    "effort_excess": "fraction over the tightest exceeded effort limit, 0 within",
}
#: Per-joint columns, written as ``name[joint]``.
JOINT_COLUMNS = ("final_error", "predicted_error", "peak_tau", "kp", "kd")


def csv_text(result: SweepResult) -> str:
    """sweep.csv: a header, then one row per cell in grid order; an empty field where a
    diverged cell has no value."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(
        [
            "cell",
            *result.parameters,
            *SCALAR_COLUMNS,
            *(f"{column}[{joint}]" for column in JOINT_COLUMNS for joint in result.joint_names),
        ]
    )
    for index in range(result.size):
        cell = result.cell(index)
        per_joint = {
            "final_error": cell["final_error_per_joint"],
            "predicted_error": cell["predicted_error_per_joint"],
            "peak_tau": cell["peak_tau_per_joint"],
            "kp": cell["kp"],
            "kd": cell["kd"],
        }
        scalars = [int(cell["diverged"]), *(cell[name] for name in list(SCALAR_COLUMNS)[1:])]
        writer.writerow(
            [
                index,
                *(_field(v) for v in cell["params"].values()),
                *(_field(v) for v in scalars),
                *(_field(v) for column in JOINT_COLUMNS for v in per_joint[column]),
            ]
        )
    return buffer.getvalue()


def _field(value: Any) -> str:
    if isinstance(value, float):
        return "" if not math.isfinite(value) else repr(value)
    return str(value)


def json_text(result: SweepResult) -> str:
    """sweep.json: :meth:`SweepResult.to_dict` (null where a diverged cell has no value)."""
    return json.dumps(jsonable(result.to_dict()), allow_nan=False) + "\n"


def plotted_parameters(result: SweepResult) -> tuple[int, ...]:
    """Indexes of the parameters a figure shows: those with more than one value (one or
    two of them; none for three or more, which no single figure shows)."""
    varied = tuple(i for i, size in enumerate(result.shape) if size > 1)
    return varied if 1 <= len(varied) <= 2 else ()


def _label(name: str) -> str:
    unit = PARAMETERS[name].unit
    return name if unit == "-" else f"{name} [{unit}]"


def sweep_figure(result: SweepResult) -> Figure:
    """The final error ||qd - x(t_f)|| over the swept parameters, as a
    ``matplotlib.figure.Figure``; diverged cells are marked x.

    One varied parameter: a line against it, the static prediction dashed. Two: a
    heatmap, with the prediction as a second heatmap on the same colour scale when some
    cell's plant differs from the model.

    Raises:
        ValueError: no parameter, or more than two, has more than one value.
    """
    from matplotlib.figure import Figure

    shown = plotted_parameters(result)
    if not shown:
        raise ValueError(
            f"a figure shows one or two varied parameters; this sweep varies {sum(s > 1 for s in result.shape)}"
        )
    simulated = np.where(result.diverged, np.nan, result.final_error_norm)
    predicted = result.predicted_error_norm
    with_prediction = bool(np.nanmax(np.abs(predicted), initial=0.0) > 0)
    title = f"{result.robot}, Method {result.method}: final error ||q~(t_f)|| [rad]"
    if len(shown) == 1:
        (p,) = shown
        x = np.asarray(result.axes[p])
        fig = Figure(figsize=_PANEL, layout="constrained")
        ax = fig.add_subplot()
        ax.plot(x, _squeeze(result, simulated), "o-", label="simulated")
        if with_prediction:
            ax.plot(x, _squeeze(result, predicted), "--", label="static prediction")
        failed = _squeeze(result, result.diverged.astype(float)) > 0
        if failed.any():
            ax.plot(x[failed], np.zeros(failed.sum()), "rx", label="diverged")
        ax.set_xlabel(_label(result.parameters[p]))
        ax.set_ylabel("||q~(t_f)|| [rad]")
        ax.set_title(title, fontsize="medium")
        ax.grid(True, alpha=0.3)
        ax.legend()
        return fig
    rows, cols = shown
    panels = [("simulated", simulated)] + ([("static prediction", predicted)] if with_prediction else [])
    fig = Figure(figsize=(_PANEL[0] * len(panels) + 0.8, _PANEL[1]), layout="constrained")
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    finite = np.concatenate([v[np.isfinite(v)] for _, v in panels])
    top = float(finite.max()) if finite.size else 1.0
    x, y = np.asarray(result.axes[cols]), np.asarray(result.axes[rows])
    for ax, (name, values) in zip(axes, panels):
        image = ax.pcolormesh(
            x, y, _squeeze(result, values), shading="nearest", vmin=0.0, vmax=top or 1.0, cmap="viridis"
        )
        failed = _squeeze(result, result.diverged.astype(float)) > 0
        yy, xx = np.nonzero(failed)
        if yy.size:
            ax.plot(x[xx], y[yy], "rx", label="diverged")
            ax.legend(loc="upper right", fontsize="small")
        ax.set_xlabel(_label(result.parameters[cols]))
        ax.set_ylabel(_label(result.parameters[rows]))
        ax.set_title(name, fontsize="medium")
    fig.colorbar(image, ax=list(axes), label="||q~(t_f)|| [rad]")
    fig.suptitle(title, fontsize="medium")
    return fig


def _squeeze(result: SweepResult, per_cell: np.ndarray) -> np.ndarray:
    """A per-cell array on the grid, its one-value axes dropped (1-D or 2-D)."""
    return result.grid(per_cell).reshape([s for s in result.shape if s > 1])


def write_sweep(result: SweepResult, directory: str | os.PathLike[str]) -> list[str]:
    """Write sweep.csv, sweep.json and, when one or two parameters vary, sweep.png into
    ``directory`` (created if missing), each atomically; return the file names written."""
    directory = Path(directory)
    atomic_write(directory / CSV_NAME, csv_text(result))
    atomic_write(directory / JSON_NAME, json_text(result))
    names = [CSV_NAME, JSON_NAME]
    if plotted_parameters(result):
        save_figure(sweep_figure(result), directory / FIGURE_NAME)
        names.append(FIGURE_NAME)
    return names
