"""Writing a comparison of rules as a report: :func:`write_report`.

``report.json`` (the comparison's data), the figures (positions, L2, ||tau||, torques) and
``report.md`` (tables of conditions, gains and metrics, the figures embedded) go into one
directory, each file atomically. A front end adds its own sections (the paper's claims,
say) as markdown and JSON.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..outputs.writing import atomic_write, jsonable
from .comparison import Comparison, RuleRun

# ----------------------------------------------------------------------------- writing

#: The characters that make Markdown structure (headings, emphasis, links and images,
#: raw HTML, entities, code, tables): escaped with a backslash in text from the input.
_MARKDOWN_SPECIAL = re.compile(r"([\\`*_\[\]<>#!|&~])")
#: Line breaks and other control characters: shown as ``\\xNN`` escapes, so that a name
#: never starts a new Markdown line (a heading, an image on its own line).
_CONTROL = re.compile(r"[\x00-\x1f\x7f\x85\u2028\u2029]")


def plain(text: object) -> str:
    """``text`` (a robot's or joint's name, a message) as Markdown that shows exactly it:
    control characters written as ``\\xNN``, Markdown's special characters backslash-escaped."""
    shown = _CONTROL.sub(lambda m: f"\\x{ord(m.group()):02x}", str(text))
    return _MARKDOWN_SPECIAL.sub(r"\\\1", shown)


def table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A markdown table (``|`` inside a cell escaped; the cells are Markdown: pass text
    from the input through :func:`plain`)."""
    return _table(header, rows)


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    def cell(value: str) -> str:
        return re.sub(r"(?<!\\)\|", r"\\|", str(value))  # ||tau|| inside a cell (a plain() one is escaped)

    def cells(values: Sequence[str]) -> str:
        return "| " + " | ".join(cell(v) for v in values) + " |"

    return "\n".join([cells(header), "|" + "---|" * len(header), *(cells(row) for row in rows)])


def _vec(values: Sequence[float] | NDArray[np.float64] | None, digits: int = 5) -> str:
    if values is None or len(values) == 0:
        return "-"
    return "(" + ", ".join(f"{v:.{digits}g}" for v in values) + ")"


def _opt(values: Sequence[float | None], digits: int = 3) -> str:
    return "(" + ", ".join("-" if v is None else f"{v:.{digits}g}" for v in values) + ")"


def conditions_of(comparison: Comparison) -> dict[str, Any]:
    """The task and the bounds of a comparison, as the report's "Conditions" table."""
    b = comparison.bounds
    return {
        "robot": comparison.robot,
        "joints": ", ".join(comparison.joint_names),
        "qd [rad]": _vec(comparison.qd),
        "q0 [rad]": _vec(comparison.q0),
        "qdot0": "0",
        "duration [s]": comparison.duration,
        "dt [s]": comparison.dt,
        "scheme": comparison.scheme,
        "k_gi": _vec(b.k_gi),
        "beta, k_c": f"{b.beta:.5g}, {b.k_c:.5g}" if b.beta is not None and b.k_c is not None else "-",
    }


def write_report(
    out: str | os.PathLike[str],
    comparison: Comparison,
    *,
    title: str,
    conditions: Mapping[str, Any] | None = None,
    sections: Sequence[tuple[str, str]] = (),
    data: Mapping[str, Any] | None = None,
    paper_figures: Mapping[str, str] | None = None,
    notes: Sequence[str] = (),
) -> dict[str, Any]:
    """Write report.json, positions.png, l2.png, tau.png, torques.png and report.md into ``out``.

    Args:
        out: an existing directory (see :func:`pdg_pin.outputs.writing.staged_outputs`).
        comparison: the runs.
        title: the report's heading (text: shown as it is, Markdown escaped).
        conditions: the "Conditions" table (default: :func:`conditions_of`); keys and
            values are text (escaped).
        sections: (heading, markdown body) pairs added after the metrics (the body is
            Markdown: its author escapes the input's text in it with :func:`plain`).
        data: more keys of report.json (e.g. ``claims``).
        paper_figures: figure kind (``positions``, ``l2``, ``tau``) -> the paper's figure.
        notes: lines of the "Notes" section (Markdown, as the sections' bodies).

    Returns the content of report.json plus the list of files written.
    """
    from . import figures

    out = Path(out)
    runs = comparison.runs
    conditions = dict(conditions if conditions is not None else conditions_of(comparison))
    paper = dict(paper_figures or {})
    done = {r.label: r.trajectory for r in runs if r.trajectory is not None}
    files: list[str] = []
    if done:
        figures.save_figure(figures.positions_figure(done, title=f"{title}: joint positions"), out / "positions.png")
        figures.save_figure(
            figures.bars_figure(
                {r.label: r.metrics.l2_error for r in runs if r.metrics}, title="L2[q~] (eq. 44)", ylabel="L2[q~] [rad]"
            ),
            out / "l2.png",
        )
        figures.save_figure(
            figures.bars_figure(
                {r.label: r.metrics.tau_rms for r in runs if r.metrics},
                title="||tau|| (RMS over the run)",
                ylabel="||tau|| RMS [N m]",
            ),
            out / "tau.png",
        )
        figures.save_figure(figures.torques_figure(done, title=f"{title}: applied torques"), out / "torques.png")
        files += ["positions.png", "l2.png", "tau.png", "torques.png"]
    report = {
        "title": title,
        "conditions": dict(conditions),
        "runs": [r.to_dict() for r in runs],
        **dict(data or {}),
        "figures": {name: paper.get(name.removesuffix(".png")) for name in files},
    }
    atomic_write(out / "report.json", json.dumps(jsonable(report), indent=2, allow_nan=False))
    files.insert(0, "report.json")
    atomic_write(out / "report.md", _markdown(title, runs, conditions, sections, paper, files, notes))
    files.append("report.md")
    return {**report, "files": files}


def _markdown(
    title: str,
    runs: Sequence[RuleRun],
    conditions: Mapping[str, Any],
    sections: Sequence[tuple[str, str]],
    paper: Mapping[str, str],
    files: Sequence[str],
    notes: Sequence[str],
) -> str:
    parts = [f"# {plain(title)}", ""]
    parts += ["## Conditions", "", _table(["", "value"], [[plain(k), plain(v)] for k, v in conditions.items()]), ""]
    has_paper = any(r.reference_kp for r in runs)
    header = ["method", "rule", "Kp", "Kd"] + (["paper Kp", "paper Kd"] if has_paper else [])
    rows = []
    for r in runs:
        row = [
            r.label,
            r.gains.equation + (f", alpha = {r.gains.alpha:g}" if r.gains.alpha else ""),
            _vec(r.gains.kp),
            _vec(r.gains.kd),
        ]
        if has_paper:
            row += [_vec(r.reference_kp), _vec(r.reference_kd)]
        rows.append(row)
    parts += ["## Gains", "", _table(header, rows), ""]
    rows = []
    for r in runs:
        if r.metrics is None:
            rows.append([r.label, "diverged", "-", "-", "-", "-", "-"])
            continue
        m = r.metrics
        rows.append(
            [
                r.label,
                f"{m.l2_error:.5g}",
                f"{m.tau_rms:.5g}",
                f"{m.tau_mean:.5g}",
                _opt(m.overshoot_percent),
                _opt(m.settling_time),
                f"{m.final_error:.3g}",
            ]
        )
    parts += [
        "## Metrics",
        "",
        _table(
            [
                "method",
                "L2[q~] [rad]",
                "||tau|| RMS [N m]",
                "||tau|| mean [N m]",
                "overshoot per joint [%]",
                "2 % settling per joint [s]",
                "final ||q~|| [rad]",
            ],
            rows,
        ),
        "",
        "L2[q~] is eq. (44); ||tau|| = sqrt(tau^T tau) of the applied torque (PD + gravity "
        "compensation), as RMS and time mean over the run (trapezoid rule). '-' where a joint has "
        "no step (overshoot, settling undefined) or never settles.",
        "",
    ]
    for r in runs:
        if r.divergence is not None:
            parts += [f"- {plain(r.label)}: {plain(r.divergence)}"]
    for heading, body in sections:
        parts += [f"## {plain(heading)}", "", body, ""]
    if notes:
        parts += ["## Notes", ""] + [f"- {n}" for n in notes] + [""]
    captions = {
        "positions.png": "Joint positions",
        "l2.png": "L2[q~] per method",
        "tau.png": "||tau|| per method",
        "torques.png": "Applied torques",
    }
    figs = [f for f in files if f.endswith(".png")]
    if figs:
        parts += ["## Figures", ""]
        for f in figs:
            ref = paper.get(f.removesuffix(".png"))
            caption = captions[f] + (f" (the paper's {ref})" if ref else "")
            parts += [f"![{caption}]({f})", "", f"*{caption}*", ""]
    return "\n".join(parts)
