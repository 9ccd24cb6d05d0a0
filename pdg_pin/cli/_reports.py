"""What ``pdg compare`` and ``pdg reproduce`` share: report.html beside the report, and the
warnings and error of runs that failed."""

from __future__ import annotations

import argparse
import warnings
from collections.abc import Sequence
from pathlib import Path

from ..analysis.comparison import Comparison
from ..exceptions import PdgWarning, SimulationDiverged
from ..model.robot import Robot
from ._checks import warn_effort


def write_run_animations(
    args: argparse.Namespace, robot: Robot, comparison: Comparison, out: Path, qd: Sequence[float]
) -> list[str]:
    """DIR/report.html: the runs' animations side by side on one clock, with report.md's
    tables and the figures (written into ``out`` before) inlined; nothing when every run
    diverged."""
    from ..views import write_report_html

    if all(run.trajectory is None for run in comparison.runs):
        return []
    shown = {
        run.label: run.trajectory if run.trajectory is not None else f"{run.label} diverged: {run.divergence}"
        for run in comparison.runs
    }
    images = {path.name: path.read_bytes() for path in sorted(Path(out).glob("*.png"))}
    path = write_report_html(
        Path(out) / "report.html",
        robot,
        shown,
        qd=qd,
        speed=args.speed,
        markdown=(Path(out) / "report.md").read_text(encoding="utf-8"),
        images=images,
    )
    return [path.name]


def run_failures(comparison: Comparison, robot: Robot, out: Path) -> SimulationDiverged | None:
    """Warnings for the runs that diverged or exceed the effort limits; when every run
    diverged, the command's error (exit 1; the report, written anyway, says how)."""
    for run in comparison.runs:
        if run.divergence is not None:
            warnings.warn(PdgWarning(f"{run.label} diverged: {run.divergence}"), stacklevel=2)
        warn_effort(run.effort, robot, run.label, ways_out=())  # compare and reproduce have no --ramp, --saturate
    if not comparison.all_diverged:
        return None
    divergences = [run.divergence for run in comparison.runs if run.divergence is not None]
    suggested = [d.suggested_dt for d in divergences if d.suggested_dt is not None]
    return SimulationDiverged(
        f"every run diverged ({', '.join(run.label for run in comparison.runs)}); the report (report.json, "
        f"report.md: gains and divergence times, no figures) was still written to {out}; lower --dt"
        + (f" to {min(suggested):.3g} s or less" if suggested else ""),
        time=min(d.time for d in divergences),
        suggested_dt=min(suggested) if suggested else None,
    )
