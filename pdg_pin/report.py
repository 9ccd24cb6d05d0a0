"""Comparing the four rules on one task, checking the paper's claims, writing reports.

:func:`run_methods` tunes and simulates every rule of a list of
:class:`pdg_pin.experiments.MethodSetup`; :func:`check_claims` sets each claim of an
:class:`pdg_pin.experiments.Experiment` against the measured metrics;
:func:`write_report` writes ``report.json``, the figures and ``report.md`` into a
directory (atomically, file by file).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .exceptions import SimulationDiverged
from .experiments import BIG_OVERSHOOT, VISIBLE_OVERSHOOT, Claim, MethodSetup
from .metrics import EffortExcess, Metrics, effort_limit_exceeded, evaluate
from .outputs import atomic_write, jsonable
from .simulation import Trajectory, simulate
from .tuning import Gains, tune


@dataclass(frozen=True, eq=False)
class MethodRun:
    """One rule tuned and simulated.

    Attributes:
        label: ``"Method k"``.
        setup: how the rule was used.
        gains: the gains it gave.
        trajectory: the run, or None if it diverged.
        metrics: the run's indexes, or None if it diverged.
        diverged: the divergence message, or None.
        divergence_time: simulated time at which it diverged [s], or None.
        suggested_dt: the time step the divergence suggests [s], or None.
        effort: the joints whose peak |tau| exceeds the URDF effort limit
            (:func:`pdg_pin.metrics.effort_limit_exceeded`); empty when none or diverged.
    """

    label: str
    setup: MethodSetup
    gains: Gains
    trajectory: Trajectory | None
    metrics: Metrics | None
    diverged: str | None = None
    divergence_time: float | None = None
    suggested_dt: float | None = None
    effort: tuple[EffortExcess, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {
            "label": self.label,
            "method": self.setup.method,
            "equation": self.gains.equation,
            "kp": self.gains.kp.tolist(),
            "kd": self.gains.kd.tolist(),
            "alpha": self.gains.alpha,
            "floored": list(self.gains.floored),
            "paper_kp": list(self.setup.paper_kp) or None,
            "paper_kd": list(self.setup.paper_kd) or None,
            "diverged": self.diverged is not None,
            "divergence": self.diverged,
            "divergence_time": self.divergence_time,
            "suggested_dt": self.suggested_dt,
            "effort_limit_exceeded": None if self.metrics is None else [e.joint for e in self.effort],
            "q_final": None if self.trajectory is None else self.trajectory.x[-1].tolist(),
            "metrics": None if self.metrics is None else self.metrics.to_dict(),
        }


@dataclass(frozen=True)
class ClaimResult:
    """A claim of the paper and what the measurement says about it."""

    claim: Claim
    measured: str
    holds: bool

    def to_dict(self) -> dict[str, Any]:
        return {"paper_says": self.claim.says, "where": self.claim.where, "kind": self.claim.kind,
                "methods": list(self.claim.methods), "we_measure": self.measured, "holds": self.holds}


def run_methods(
    robot,
    setups: Sequence[MethodSetup],
    *,
    bounds,
    qd: Sequence[float],
    q0: Sequence[float] | None,
    duration: float,
    dt: float,
    scheme: str,
    tune_options: Mapping[str, Any] | None = None,
    progress: Callable[[int], None] | None = None,
) -> list[MethodRun]:
    """Tune each setup's rule on ``robot`` and simulate it; a diverged run is kept (no metrics).

    ``q0`` None starts every run at zeros (as :func:`pdg_pin.simulation.simulate`).
    ``tune_options`` (e.g. the CLI's) override the setup's own options of the same name.
    """
    runs = []
    for setup in setups:
        gains = tune(robot, setup.method, bounds=bounds, **{**setup.tune_options(), **dict(tune_options or {})})
        try:
            traj = simulate(robot, gains, qd=qd, q0=q0, duration=duration, dt=dt, scheme=scheme, progress=progress)
        except SimulationDiverged as exc:
            runs.append(MethodRun(f"Method {setup.method}", setup, gains, None, None, str(exc),
                                  divergence_time=exc.time, suggested_dt=exc.suggested_dt))
            continue
        metrics = evaluate(traj)
        runs.append(MethodRun(f"Method {setup.method}", setup, gains, traj, metrics,
                              effort=effort_limit_exceeded(robot, traj, metrics)))
    return runs


# ----------------------------------------------------------------------------- claims


def _slowest(m: Metrics) -> float:
    times = [t for t in m.settling_time if t is not None]
    unsettled = any(t is None and o is not None for t, o in zip(m.settling_time, m.overshoot_percent))
    return float("inf") if unsettled or not times else max(times)


def _max_overshoot(m: Metrics) -> float:
    return max([o for o in m.overshoot_percent if o is not None], default=0.0)


def _fmt(values: Mapping[int, float], unit: str = "") -> str:
    return ", ".join(f"M{k} {v:.4g}{unit}" for k, v in values.items())


def check_claims(claims: Sequence[Claim], runs: Sequence[MethodRun]) -> list[ClaimResult]:
    """Each claim against the runs' metrics (see :class:`pdg_pin.experiments.Claim`)."""
    metrics = {r.setup.method: r.metrics for r in runs if r.metrics is not None}
    results = []
    for claim in claims:
        missing = [k for k in claim.methods if k not in metrics]
        if missing:
            results.append(ClaimResult(claim, f"Method(s) {missing} diverged: cannot check", False))
            continue
        chosen, others = list(claim.methods), [k for k in metrics if k not in claim.methods]
        if claim.kind in ("lowest_l2", "lowest_tau", "faster"):
            key = {"lowest_l2": lambda m: m.l2_error, "lowest_tau": lambda m: m.tau_rms, "faster": _slowest}[claim.kind]
            values = {k: key(m) for k, m in sorted(metrics.items())}
            holds = all(values[a] < values[b] for a in chosen for b in others)
            name = {"lowest_l2": "L2[q~] [rad]", "lowest_tau": "||tau|| RMS [N m]", "faster": "slowest 2 % settling [s]"}
            measured = f"{name[claim.kind]}: {_fmt(values)}"
        elif claim.kind == "greater_tau":
            a, b = claim.methods
            holds = metrics[a].tau_rms > metrics[b].tau_rms
            measured = f"||tau|| RMS [N m]: M{a} {metrics[a].tau_rms:.4g}, M{b} {metrics[b].tau_rms:.4g}"
        elif claim.kind in ("no_overshoot", "overshoot", "small_overshoot"):
            values = {k: _max_overshoot(metrics[k]) for k in chosen}
            limit = BIG_OVERSHOOT if claim.kind == "small_overshoot" else VISIBLE_OVERSHOOT
            if claim.kind == "overshoot":
                holds = all(v >= limit for v in values.values())
            else:
                holds = all(v < limit for v in values.values())
            what = "big" if claim.kind == "small_overshoot" else "visible"
            measured = f"largest joint overshoot: {_fmt(values, ' %')} ({what} from {limit:g} %)"
        else:
            raise ValueError(f"unknown claim kind {claim.kind!r}")
        results.append(ClaimResult(claim, measured, bool(holds)))
    return results


# ----------------------------------------------------------------------------- writing


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    def cells(values: Sequence[str]) -> str:
        return "| " + " | ".join(str(v).replace("|", "\\|") for v in values) + " |"  # ||tau|| inside a cell

    return "\n".join([cells(header), "|" + "---|" * len(header), *(cells(row) for row in rows)])


def _vec(values: Sequence[float] | None, digits: int = 5) -> str:
    if values is None or len(values) == 0:
        return "-"
    return "(" + ", ".join(f"{v:.{digits}g}" for v in values) + ")"


def _opt(values: Sequence[float | None], digits: int = 3) -> str:
    return "(" + ", ".join("-" if v is None else f"{v:.{digits}g}" for v in values) + ")"


def write_report(
    out: str | os.PathLike[str],
    *,
    title: str,
    runs: Sequence[MethodRun],
    conditions: Mapping[str, Any],
    claims: Sequence[ClaimResult] = (),
    paper_figures: Mapping[str, str] | None = None,
    notes: Sequence[str] = (),
) -> dict[str, Any]:
    """Write report.json, positions.png, l2.png, tau.png, torques.png and report.md into ``out``.

    ``out`` must exist (see :func:`pdg_pin.outputs.output_dir`). Returns the content of
    report.json plus the list of files written.
    """
    from . import figures

    out = Path(out)
    paper = dict(paper_figures or {})
    done = {r.label: r.trajectory for r in runs if r.trajectory is not None}
    files: list[str] = []
    if done:
        figures.save_figure(figures.positions_figure(done, title=f"{title}: joint positions"), out / "positions.png")
        figures.save_figure(figures.bars_figure({r.label: r.metrics.l2_error for r in runs if r.metrics},
                                                title="L2[q~] (eq. 44)", ylabel="L2[q~] [rad]"), out / "l2.png")
        figures.save_figure(figures.bars_figure({r.label: r.metrics.tau_rms for r in runs if r.metrics},
                                                title="||tau|| (RMS over the run)", ylabel="||tau|| RMS [N m]"),
                            out / "tau.png")
        figures.save_figure(figures.torques_figure(done, title=f"{title}: applied torques"), out / "torques.png")
        files += ["positions.png", "l2.png", "tau.png", "torques.png"]
    report = {
        "title": title,
        "conditions": dict(conditions),
        "runs": [r.to_dict() for r in runs],
        "claims": [c.to_dict() for c in claims],
        "figures": {name: paper.get(name.removesuffix(".png")) for name in files},
    }
    atomic_write(out / "report.json", json.dumps(jsonable(report), indent=2, allow_nan=False))
    files.insert(0, "report.json")
    atomic_write(out / "report.md", _markdown(title, runs, conditions, claims, paper, files, notes))
    files.append("report.md")
    return {**report, "files": files}


def _markdown(title, runs, conditions, claims, paper, files, notes) -> str:
    parts = [f"# {title}", ""]
    parts += ["## Conditions", "", _table(["", "value"], [[k, str(v)] for k, v in conditions.items()]), ""]
    has_paper = any(r.setup.paper_kp for r in runs)
    header = ["method", "rule", "Kp", "Kd"] + (["paper Kp", "paper Kd"] if has_paper else [])
    rows = []
    for r in runs:
        row = [r.label, r.gains.equation + (f", alpha = {r.gains.alpha:g}" if r.gains.alpha else ""),
               _vec(r.gains.kp), _vec(r.gains.kd)]
        if has_paper:
            row += [_vec(r.setup.paper_kp), _vec(r.setup.paper_kd)]
        rows.append(row)
    parts += ["## Gains", "", _table(header, rows), ""]
    rows = []
    for r in runs:
        if r.metrics is None:
            rows.append([r.label, "diverged", "-", "-", "-", "-", "-"])
            continue
        m = r.metrics
        rows.append([r.label, f"{m.l2_error:.5g}", f"{m.tau_rms:.5g}", f"{m.tau_mean:.5g}",
                     _opt(m.overshoot_percent), _opt(m.settling_time), f"{m.final_error:.3g}"])
    parts += ["## Metrics", "",
              _table(["method", "L2[q~] [rad]", "||tau|| RMS [N m]", "||tau|| mean [N m]",
                      "overshoot per joint [%]", "2 % settling per joint [s]", "final ||q~|| [rad]"], rows), "",
              "L2[q~] is eq. (44); ||tau|| = sqrt(tau^T tau) of the applied torque (PD + gravity "
              "compensation), as RMS and time mean over the run (trapezoid rule). '-' where a joint has "
              "no step (overshoot, settling undefined) or never settles.", ""]
    for r in runs:
        if r.diverged:
            parts += [f"- {r.label}: {r.diverged}"]
    if claims:
        rows = [[c.claim.says, c.claim.where, c.measured, "yes" if c.holds else "**no**"] for c in claims]
        parts += ["## Paper says / we measure", "", _table(["paper says", "where", "we measure", "holds"], rows), ""]
    if notes:
        parts += ["## Notes", ""] + [f"- {n}" for n in notes] + [""]
    captions = {"positions.png": "Joint positions", "l2.png": "L2[q~] per method",
                "tau.png": "||tau|| per method", "torques.png": "Applied torques"}
    figs = [f for f in files if f.endswith(".png")]
    if figs:
        parts += ["## Figures", ""]
        for f in figs:
            ref = paper.get(f.removesuffix(".png"))
            caption = captions[f] + (f" (the paper's {ref})" if ref else "")
            parts += [f"![{caption}]({f})", "", f"*{caption}*", ""]
    return "\n".join(parts)
