"""What ``pdg compare`` and ``pdg reproduce`` share: animations beside the report, and the
warnings and error of runs that failed."""

from __future__ import annotations

import argparse
import warnings
from collections.abc import Sequence
from pathlib import Path

from ..comparison import Comparison
from ..exceptions import PdgWarning, SimulationDiverged
from ..robot import Robot
from ._checks import warn_effort


def write_run_animations(args: argparse.Namespace, robot: Robot, comparison: Comparison, out: Path,
                         qd: Sequence[float]) -> list[str]:
    """One HTML animation per run that did not diverge, all seen from the same camera."""
    from ..visualization import export_html, frame_camera

    done = [run for run in comparison.runs if run.trajectory is not None]
    if not done:
        return []
    every = [run.trajectory.q[:: max(1, run.trajectory.q.shape[0] // 200)] for run in done if run.trajectory]
    camera = frame_camera(robot, [q for qs in every for q in qs])
    files = []
    for run in done:
        assert run.trajectory is not None
        path = export_html(out / f"method{run.gains.method}.html", robot, run.trajectory.t, run.trajectory.q,
                           qd=qd, speed=args.speed, camera=camera, title=f"{robot.name}, {run.label}")
        files.append(path.name)
    return files


def run_failures(comparison: Comparison, robot: Robot, out: Path) -> SimulationDiverged | None:
    """Warnings for the runs that diverged or exceed the effort limits; when every run
    diverged, the command's error (exit 1; the report, written anyway, says how)."""
    for run in comparison.runs:
        if run.divergence is not None:
            warnings.warn(PdgWarning(f"{run.label} diverged: {run.divergence}"))
        warn_effort(run.effort, robot, run.label)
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
