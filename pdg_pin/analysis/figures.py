"""Figures of closed-loop runs, as matplotlib :class:`~matplotlib.figure.Figure` objects.

Every function draws one figure with matplotlib's object-oriented API and returns it: no
pyplot, no backend switch, nothing written. A notebook shows the figure (make it the last
expression of a cell); :func:`save_figure` writes it atomically, in the format its path's
suffix names (:data:`PLOT_SUFFIXES`: PNG, PDF or SVG). The figure kinds follow the
paper's: joint positions of every run against the set point (Figs. 2 and 6), bar plots of
L2 (Figs. 3 and 7) and of ||tau|| (Figs. 4 and 8), plus the torque traces the paper does
not show.

matplotlib is imported when a figure is drawn, not with :mod:`pdg_pin`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..exceptions import InputError, PdgError
from ..outputs.writing import atomic_path
from ..simulation.trajectory import Trajectory

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: Resolution of the written PNGs [dots per inch]: sharp on a screen, small on disk.
DPI = 110
#: File name endings of the figure formats written (matplotlib's png, pdf and svg backends,
#: which need nothing beyond matplotlib itself), mapped to matplotlib's format name.
PLOT_SUFFIXES = {".png": "png", ".pdf": "pdf", ".svg": "svg"}
#: Size of one subplot [in]: two columns of them fit a page's width.
_PANEL_WIDTH = 4.2
_PANEL_HEIGHT = 2.6


def _new_figure(width: float, height: float) -> Figure:
    """An empty figure that belongs to no pyplot state (garbage-collected when dropped)."""
    try:
        from matplotlib.figure import Figure
    except ImportError:  # pragma: no cover - matplotlib is a dependency
        raise PdgError("plotting needs matplotlib: pip install matplotlib") from None
    return Figure(figsize=(width, height), layout="constrained")


def _grid(n: int) -> tuple[int, int]:
    """(rows, columns) of n panels: one column for one, two up to four, then three."""
    cols = 1 if n == 1 else 2 if n <= 4 else 3
    return math.ceil(n / cols), cols


def plot_format(path: str | os.PathLike[str], what: str = "figure") -> str:
    """matplotlib's format name for ``path``'s suffix (case-insensitive).

    Raises:
        InputError: a suffix outside :data:`PLOT_SUFFIXES`, naming the accepted ones.
    """
    suffix = Path(path).suffix.lower()
    if suffix not in PLOT_SUFFIXES:
        raise InputError(
            f"{what} '{path}' must end in {', '.join(PLOT_SUFFIXES)}, got {suffix or 'no suffix'}; rename it",
            expected=tuple(PLOT_SUFFIXES),
            got=suffix,
        )
    return PLOT_SUFFIXES[suffix]


def save_figure(fig: Figure, path: str | os.PathLike[str]) -> Path:
    """Write ``fig`` to ``path`` atomically, in the format of the path's suffix.

    The parent directories are created; on any failure ``path`` is left as it was.

    Raises:
        InputError: a suffix outside :data:`PLOT_SUFFIXES` (nothing is written).
    """
    fmt = plot_format(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=fmt, dpi=DPI)
    return Path(path)


def _per_joint(
    runs: Mapping[str, Trajectory],
    *,
    title: str,
    values: Callable[[Trajectory], NDArray[np.float64]],
    symbol: str,
    unit: str,
    linewidth: float,
    setpoint: bool,
) -> Figure:
    """One panel per joint, one line per run (``values(traj)``: shape (N, n))."""
    if not runs:
        raise InputError("no run to plot; give at least one trajectory")
    first = next(iter(runs.values()))
    n = values(first).shape[1]
    rows, cols = _grid(n)
    fig = _new_figure(_PANEL_WIDTH * cols, _PANEL_HEIGHT * rows)
    axes = fig.subplots(rows, cols, squeeze=False)
    for i in range(n):
        ax = axes.flat[i]
        for label, traj in runs.items():
            ax.plot(traj.t, values(traj)[:, i], label=label, linewidth=linewidth)
        if setpoint:
            ax.axhline(first.qd[i], color="k", linestyle="--", linewidth=0.9, label="q_d")
        ax.set_title(f"{symbol}{i + 1} ({first.joint_names[i]})", fontsize=9)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"[{unit}]")
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    return fig


def positions_figure(runs: Mapping[str, Trajectory], *, title: str) -> Figure:
    """Joint coordinates [rad or m] of every run against time, one panel per joint, the
    set point dashed (the paper's Figs. 2 and 6). ``runs``: label -> trajectory."""
    return _per_joint(
        runs, title=title, values=lambda traj: traj.x, symbol="q", unit="rad", linewidth=1.2, setpoint=True
    )


def torques_figure(runs: Mapping[str, Trajectory], *, title: str) -> Figure:
    """Applied torque [N m] of every run against time, one panel per joint."""
    return _per_joint(
        runs, title=title, values=lambda traj: traj.tau, symbol="tau", unit="N m", linewidth=1.0, setpoint=False
    )


def bars_figure(values: Mapping[str, float], *, title: str, ylabel: str) -> Figure:
    """One bar per run (e.g. L2[q~] or ||tau|| per method), its value printed on top
    (the paper's Figs. 3-4 and 7-8). ``values``: label -> number."""
    fig = _new_figure(_PANEL_WIDTH * 1.2, _PANEL_HEIGHT * 1.3)
    ax = fig.subplots()
    labels = list(values)
    heights = np.array([values[k] for k in labels], dtype=float)
    bars = ax.bar(labels, heights, color=[f"C{i}" for i in range(len(labels))])
    for bar, value in zip(bars, heights):
        ax.annotate(
            f"{value:.4g}", (bar.get_x() + bar.get_width() / 2, bar.get_height()), ha="center", va="bottom", fontsize=8
        )
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    return fig


def run_figure(trajectory: Trajectory, *, title: str) -> Figure:
    """One run: joint coordinates with the set point dashed (top), applied torques (bottom)."""
    fig = _new_figure(_PANEL_WIDTH * 1.6, _PANEL_HEIGHT * 2.2)
    ax_q, ax_t = fig.subplots(2, 1, sharex=True)
    for i, name in enumerate(trajectory.joint_names):
        (line,) = ax_q.plot(trajectory.t, trajectory.x[:, i], label=name, linewidth=1.2)
        ax_q.axhline(trajectory.qd[i], color=line.get_color(), linestyle="--", linewidth=0.8)
        ax_t.plot(trajectory.t, trajectory.tau[:, i], color=line.get_color(), linewidth=1.0)
    ax_q.set_ylabel("q [rad] (dashed: q_d)")
    ax_t.set_ylabel("tau [N m]")
    ax_t.set_xlabel("t [s]")
    for ax in (ax_q, ax_t):
        ax.grid(alpha=0.3)
    ax_q.legend(fontsize=7, ncol=2)
    ax_q.set_title(title, fontsize=10)
    return fig
