"""Several rules on one task: :func:`compare` -> :class:`Comparison`.

Each rule is tuned on the same bounds and simulated on the same task; a run that
diverges is kept (no metrics, the divergence recorded), so that a comparison always
shows every rule.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..bounds.compute import DynamicsBounds
from ..exceptions import InputError, SimulationDiverged
from ..model.robot import Robot, robot_argument
from ..simulation.driver import DEFAULT_DT, DEFAULT_DURATION, simulate
from ..simulation.steppers import DEFAULT_SCHEME
from ..simulation.trajectory import Trajectory
from ..tuning.gains import Gains, tune
from ..tuning.rules import Rule
from ..validation import instance_argument
from .metrics import EffortExcess, Metrics, effort_limit_exceeded, evaluate


@dataclass(frozen=True, eq=False)
class RuleRun:
    """One rule tuned and simulated.

    Attributes:
        label: ``"Method k"`` (``"Manual"`` for gains given by hand).
        gains: the gains it gave.
        trajectory: the run, or None if it diverged.
        metrics: the run's indexes, or None if it diverged.
        divergence: the divergence, or None.
        effort: the joints whose peak |tau| exceeds the effort limit; empty when none
            or diverged.
        reference_kp, reference_kd: gains to show beside ours (a paper's table), or None.
    """

    label: str
    gains: Gains
    trajectory: Trajectory | None
    metrics: Metrics | None
    divergence: SimulationDiverged | None = None
    effort: tuple[EffortExcess, ...] = ()
    reference_kp: tuple[float, ...] | None = None
    reference_kd: tuple[float, ...] | None = None

    @property
    def diverged(self) -> bool:
        return self.divergence is not None

    def to_dict(self) -> dict[str, Any]:
        g = self.gains
        return {
            "label": self.label,
            "method": g.method,
            "equation": g.equation,
            "kp": g.kp.tolist(),
            "kd": g.kd.tolist(),
            "alpha": g.alpha,
            "floored": list(g.floored),
            "paper_kp": list(self.reference_kp) if self.reference_kp else None,
            "paper_kd": list(self.reference_kd) if self.reference_kd else None,
            "diverged": self.diverged,
            "divergence": None if self.divergence is None else str(self.divergence),
            "divergence_time": None if self.divergence is None else self.divergence.time,
            "suggested_dt": None if self.divergence is None else self.divergence.suggested_dt,
            "effort_limit_exceeded": None if self.metrics is None else [e.joint for e in self.effort],
            "q_final": None if self.trajectory is None else self.trajectory.x[-1].tolist(),
            "metrics": None if self.metrics is None else self.metrics.to_dict(),
        }


@dataclass(frozen=True, eq=False)
class Comparison:
    """Rules compared on one task.

    Attributes:
        robot: the robot's name.
        joint_names: its tuned joints.
        bounds: the bounds every rule was tuned on.
        runs: one per rule, in the order given.
        qd, q0: set point and start, tuned coordinates, shape (n,).
        duration, dt: simulated time and step [s].
        scheme: integration scheme.
    """

    robot: str
    joint_names: tuple[str, ...]
    bounds: DynamicsBounds
    runs: tuple[RuleRun, ...]
    qd: tuple[float, ...]
    q0: tuple[float, ...]
    duration: float
    dt: float
    scheme: str

    @property
    def all_diverged(self) -> bool:
        return bool(self.runs) and all(run.diverged for run in self.runs)


def label_of(rule: Rule) -> str:
    """``"Method k"`` or ``"Manual"``."""
    return "Manual" if rule.method is None else f"Method {rule.method}"


def compare(
    robot: Robot,
    rules: Sequence[Rule],
    *,
    bounds: DynamicsBounds,
    qd: Sequence[float],
    q0: Sequence[float] | None = None,
    duration: float = DEFAULT_DURATION,
    dt: float = DEFAULT_DT,
    scheme: str = DEFAULT_SCHEME,
    references: Sequence[tuple[tuple[float, ...], tuple[float, ...]] | None] | None = None,
    progress: Callable[[int], None] | None = None,
) -> Comparison:
    """Tune each rule on ``robot`` with ``bounds`` and simulate it from ``q0`` (zeros when
    None) to ``qd``; ``references`` gives (kp, kd) to show beside each rule's gains."""
    robot_argument(robot)
    instance_argument(bounds, DynamicsBounds, "bounds", "a DynamicsBounds (from compute_bounds(robot))")
    for rule in rules:
        if not isinstance(rule, Rule):
            raise InputError(
                f"{{parameter}} holds {rule!r}; give rule objects: Method1(kp), Method2(kd), Method3(), "
                "Method4(), Manual(kp, kd)",
                parameter="rules",
            )
    qd = robot.vector(qd, "qd").tolist()  # checked before any run (each run checks it again, and warns)
    runs = []
    start = np.zeros(robot.n) if q0 is None else robot.vector(q0, "q0")
    for k, rule in enumerate(rules):
        reference = references[k] if references else None
        ref_kp, ref_kd = reference if reference else (None, None)
        gains = tune(robot, rule, bounds=bounds)
        try:
            traj = simulate(robot, gains, qd=qd, q0=q0, duration=duration, dt=dt, scheme=scheme, progress=progress)
        except SimulationDiverged as exc:
            runs.append(RuleRun(label_of(rule), gains, None, None, exc, reference_kp=ref_kp, reference_kd=ref_kd))
            continue
        metrics = evaluate(traj)
        runs.append(
            RuleRun(
                label_of(rule),
                gains,
                traj,
                metrics,
                effort=effort_limit_exceeded(robot, traj, metrics),
                reference_kp=ref_kp,
                reference_kd=ref_kd,
            )
        )
    return Comparison(
        robot=robot.name,
        joint_names=tuple(robot.joint_names),
        bounds=bounds,
        runs=tuple(runs),
        qd=tuple(float(v) for v in qd),
        q0=tuple(float(v) for v in start),
        duration=float(duration),
        dt=float(dt),
        scheme=scheme,
    )
