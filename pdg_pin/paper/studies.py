"""The paper's simulation studies, run and checked: :func:`reproduce` -> :class:`Reproduction`."""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis.comparison import Comparison, compare
from ..analysis.report import conditions_of, table, write_report
from ..bounds.compute import DEFAULT_SAMPLES, DEFAULT_SEED, DynamicsBounds, compute_bounds
from ..model.robot import Robot, load_robot
from ..outputs.writing import atomic_write
from ..simulation.driver import DEFAULT_DT
from ..simulation.steppers import DEFAULT_SCHEME
from ..validation import time_grid
from .claims import ClaimResult, check_claims
from .experiments import EXPERIMENTS, Experiment
from .fourbar import ROBOT as FOURBAR
from .fourbar import TABLE6_FILE, TABLE6_HEADING, Table6, printed_gravity, table6

#: The notes of Section IV's studies (an experiment may give its own).
_SECTION_IV_NOTES = (
    "The paper does not state the initial state of Section IV; q0 = 0, qdot0 = 0 is used.",
    "The paper's figures come from Matlab/Simulink; the runs here are Pinocchio ABA on the URDF model "
    "(point masses at the link tips, Tables 1 and 4).",
)
GRAVITIES = ("model", "paper")


@dataclass(frozen=True, eq=False)
class Reproduction:
    """One study of the paper, reproduced.

    Attributes:
        experiment: the study's set-up.
        robot: the robot it ran on.
        comparison: the four rules on the study's task.
        claims: each of the paper's claims with what we measure.
        table6: the four-bar's Table 6 from three sources (None for the other studies).
        notes: remarks for the report.
    """

    experiment: Experiment
    robot: Robot
    comparison: Comparison
    claims: tuple[ClaimResult, ...]
    table6: Table6 | None
    notes: tuple[str, ...]


def experiment(name: str) -> Experiment:
    """The study ``name`` (a key of :data:`EXPERIMENTS`)."""
    from ..exceptions import InputError

    if name not in EXPERIMENTS:
        raise InputError(
            f"unknown {{parameter}} '{name}'; choose one of {', '.join(sorted(EXPERIMENTS))}", parameter="experiment"
        )
    return EXPERIMENTS[name]


def study_bounds(
    robot: Robot,
    *,
    gravity: str = "model",
    samples: int = DEFAULT_SAMPLES,
    seed: int = DEFAULT_SEED,
    refine: bool = True,
    progress: Callable[[str, int, int], None] | None = None,
) -> DynamicsBounds:
    """The bounds a study tunes on: of the model, or (``gravity="paper"``, the four-bar
    only) with the paper's printed G."""
    dynamics = printed_gravity(robot) if gravity == "paper" else None
    return compute_bounds(robot, samples=samples, seed=seed, refine=refine, progress=progress, dynamics=dynamics)


def reproduce(
    name: str,
    *,
    dt: float = DEFAULT_DT,
    scheme: str = DEFAULT_SCHEME,
    gravity: str = "model",
    samples: int = DEFAULT_SAMPLES,
    seed: int = DEFAULT_SEED,
    refine: bool = True,
    bounds: DynamicsBounds | None = None,
    progress: Callable[[int], None] | None = None,
) -> Reproduction:
    """Run study ``name`` (``planar2``, ``planar6``, ``fourbar``) and check its claims.

    Args:
        dt, scheme: the simulation's step [s] and scheme.
        gravity: the bounds' gravity, ``"model"`` or (four-bar) ``"paper"``.
        samples, seed, refine: the bounds' settings (when ``bounds`` is None).
        bounds: bounds already computed (e.g. with a progress bar).
        progress: called with the number of simulation steps done.
    """
    exp = experiment(name)
    time_grid(dt, exp.duration)
    robot = load_robot(exp.robot)
    if bounds is None:
        bounds = study_bounds(robot, gravity=gravity, samples=samples, seed=seed, refine=refine)
    comparison = compare(
        robot,
        [m.rule for m in exp.methods],
        bounds=bounds,
        qd=exp.qd,
        q0=exp.q0,
        duration=exp.duration,
        dt=dt,
        scheme=scheme,
        references=[(m.paper_kp, m.paper_kd) for m in exp.methods],
        progress=progress,
    )
    claims = tuple(check_claims(exp.claims, comparison.runs))
    notes = list(exp.notes or _SECTION_IV_NOTES)
    six = None
    if robot.name == FOURBAR:
        # "ours" is the model's gravity; with the printed G the runs' bounds are the printed G's
        six = table6(robot, ours=bounds if gravity == "model" else None, samples=samples, seed=seed)
        notes.append(
            f"Table 6 from three sources (the paper's, our model's, the paper's printed G): the section "
            f"'{TABLE6_HEADING}' above, also in {TABLE6_FILE}."
        )
    return Reproduction(exp, robot, comparison, claims, six, tuple(notes))


def write_reproduction(out: str | os.PathLike[str], reproduction: Reproduction) -> dict[str, Any]:
    """The report of a study into the existing directory ``out`` (:func:`pdg_pin.analysis.report.write_report`,
    plus the claims and, for the four-bar, Table 6 side by side: a section of report.md and
    ``table6.md``); returns report.json's content and the
    files written."""
    r, out = reproduction, Path(out)
    conditions = conditions_of(r.comparison)
    if r.robot.is_closed_chain:
        errors = [
            float(np.max(run.trajectory.closure_error))
            for run in r.comparison.runs
            if run.trajectory is not None and run.trajectory.closure_error is not None
        ]
        conditions["closure error max [m]"] = f"{max(errors):.3g}" if errors else "- (every run diverged)"
    rows = [[c.claim.says, c.claim.where, c.measured, "yes" if c.holds else "**no**"] for c in r.claims]
    sections = (
        [("Paper says / we measure", table(["paper says", "where", "we measure", "holds"], rows))] if rows else []
    )
    extra: dict[str, Any] = {}
    if r.table6 is not None:  # in report.md too, so that report.html (report.md's page) holds it
        sections.append((TABLE6_HEADING, r.table6.body()))
        path = atomic_write(out / TABLE6_FILE, r.table6.markdown())
        extra = {"file": path.name, **r.table6.to_dict()}
    report = write_report(
        out,
        r.comparison,
        title=r.experiment.title,
        conditions=conditions,
        sections=sections,
        data={"claims": [c.to_dict() for c in r.claims]},
        paper_figures=r.experiment.figures,
        notes=r.notes,
    )
    if extra:
        report["table6"] = extra
        report["files"].append(extra["file"])
    return report
