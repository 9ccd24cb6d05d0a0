"""Figures of closed-loop runs (matplotlib, Agg backend, imported lazily).

Every function writes one figure atomically (:func:`pdg_pin.outputs.atomic_path`) and
returns its path; the format follows the path's suffix (:data:`PLOT_SUFFIXES`: PNG, PDF
or SVG), any other suffix is refused before anything is written. The figure kinds follow
the paper's: joint positions of every method against the set point (Figs. 2 and 6), bar
plots of L2 (Figs. 3 and 7) and of ||tau|| (Figs. 4 and 8), plus the torque traces the
paper does not show.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .exceptions import InputError, PdgError
from .outputs import atomic_path
from .trajectory import Trajectory

#: Resolution of the written PNGs [dots per inch]: sharp on a screen, small on disk.
DPI = 110
#: File name endings of the figure formats written (matplotlib's png, pdf and svg backends,
#: which need nothing beyond matplotlib itself), mapped to matplotlib's format name.
PLOT_SUFFIXES = {".png": "png", ".pdf": "pdf", ".svg": "svg"}
#: Width of one subplot [in]; heights follow.
_PANEL_WIDTH = 4.2
_PANEL_HEIGHT = 2.6


def _pyplot():
    try:
        import matplotlib
    except ImportError:  # pragma: no cover - matplotlib is a dependency
        raise PdgError("plotting needs matplotlib: pip install matplotlib") from None
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _grid(n: int) -> tuple[int, int]:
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
            f"{what} '{path}' must end in {', '.join(PLOT_SUFFIXES)}, got {suffix or 'no suffix'}; rename it"
        )
    return PLOT_SUFFIXES[suffix]


def _save(fig, path: str | os.PathLike[str]) -> Path:
    plt = _pyplot()
    try:
        fmt = plot_format(path)
        fig.tight_layout()
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format=fmt, dpi=DPI)
    finally:
        plt.close(fig)
    return Path(path)


def _plot_per_joint(
    runs: Mapping[str, Trajectory],
    path: str | os.PathLike[str],
    *,
    title: str,
    values: Callable[[Trajectory], NDArray[np.float64]],
    symbol: str,
    unit: str,
    linewidth: float,
    setpoint: bool,
) -> Path:
    """One panel per joint, one line per run (``values(traj)``: shape (N, n))."""
    plt = _pyplot()
    first = next(iter(runs.values()))
    n = values(first).shape[1]
    rows, cols = _grid(n)
    fig, axes = plt.subplots(rows, cols, figsize=(_PANEL_WIDTH * cols, _PANEL_HEIGHT * rows), squeeze=False)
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
    return _save(fig, path)


def plot_positions(runs: Mapping[str, Trajectory], path: str | os.PathLike[str], *, title: str) -> Path:
    """Joint coordinates of every run against time, one panel per joint, set point dashed."""
    return _plot_per_joint(runs, path, title=title, values=lambda traj: traj.x, symbol="q",
                           unit="rad", linewidth=1.2, setpoint=True)


def plot_torques(runs: Mapping[str, Trajectory], path: str | os.PathLike[str], *, title: str) -> Path:
    """Applied torque of every run against time, one panel per joint."""
    return _plot_per_joint(runs, path, title=title, values=lambda traj: traj.tau, symbol="tau",
                           unit="N m", linewidth=1.0, setpoint=False)


def plot_bars(values: Mapping[str, float], path: str | os.PathLike[str], *, title: str, ylabel: str) -> Path:
    """One bar per run (e.g. L2[q~] or ||tau|| per method), value printed on top."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(_PANEL_WIDTH * 1.2, _PANEL_HEIGHT * 1.3))
    labels = list(values)
    heights = np.array([values[k] for k in labels], dtype=float)
    bars = ax.bar(labels, heights, color=[f"C{i}" for i in range(len(labels))])
    for bar, value in zip(bars, heights):
        ax.annotate(f"{value:.4g}", (bar.get_x() + bar.get_width() / 2, bar.get_height()),
                    ha="center", va="bottom", fontsize=8)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    return _save(fig, path)


def plot_run(trajectory: Trajectory, path: str | os.PathLike[str], *, title: str) -> Path:
    """One run: joint coordinates with the set point (top) and applied torques (bottom)."""
    plt = _pyplot()
    fig, (ax_q, ax_t) = plt.subplots(2, 1, figsize=(_PANEL_WIDTH * 1.6, _PANEL_HEIGHT * 2.2), sharex=True)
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
    return _save(fig, path)
