"""The paper's claims about its results, checked against a comparison's metrics.

A :class:`Claim` is a statement of the paper ("method 3 and method 4 show a fast
convergence"), with where it is made and a ``kind`` that says how to test it on the
measured :class:`pdg_pin.analysis.metrics.Metrics`; :func:`check_claims` returns one
:class:`ClaimResult` (what we measure, whether it holds) per claim.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..analysis.comparison import RuleRun
from ..analysis.metrics import Metrics

#: Overshoot [%] below which a response counts as "without overshoot": a peak inside
#: the 2 % settling band is invisible on the paper's figures.
VISIBLE_OVERSHOOT = 2.0
#: Overshoot [%] beyond which it counts as "big" (the paper's "without big overshoots"):
#: 5 % is a common specification limit of a step response.
BIG_OVERSHOOT = 5.0


@dataclass(frozen=True)
class Claim:
    """A statement of the paper about the results, checkable on metrics.

    ``kind`` is one of:

    - ``"lowest_l2"`` / ``"lowest_tau"``: every method of ``methods`` has a lower L2
      (resp. tau_rms) than every other method;
    - ``"greater_tau"``: ``methods[0]`` has a larger tau_rms than ``methods[1]``;
    - ``"no_overshoot"`` / ``"overshoot"``: every joint of every method in ``methods``
      stays below (resp. some joint exceeds) :data:`VISIBLE_OVERSHOOT`;
    - ``"small_overshoot"``: every joint of every method in ``methods`` stays below
      :data:`BIG_OVERSHOOT`;
    - ``"faster"``: the slowest joint's settling time of each method of ``methods`` is
      shorter than that of every other method.
    """

    says: str
    where: str
    kind: str
    methods: tuple[int, ...]


@dataclass(frozen=True)
class ClaimResult:
    """A claim of the paper and what the measurement says about it."""

    claim: Claim
    measured: str
    holds: bool

    def to_dict(self) -> dict[str, Any]:
        return {
            "paper_says": self.claim.says,
            "where": self.claim.where,
            "kind": self.claim.kind,
            "methods": list(self.claim.methods),
            "we_measure": self.measured,
            "holds": self.holds,
        }


def _slowest(m: Metrics) -> float:
    times = [t for t in m.settling_time if t is not None]
    unsettled = any(t is None and o is not None for t, o in zip(m.settling_time, m.overshoot_percent))
    return float("inf") if unsettled or not times else max(times)


def _max_overshoot(m: Metrics) -> float:
    return max([o for o in m.overshoot_percent if o is not None], default=0.0)


def _fmt(values: Mapping[int, float], unit: str = "") -> str:
    return ", ".join(f"M{k} {v:.4g}{unit}" for k, v in values.items())


def check_claims(claims: Sequence[Claim], runs: Sequence[RuleRun]) -> list[ClaimResult]:
    """Each claim against the runs' metrics (see :class:`pdg_pin.experiments.Claim`)."""
    metrics = {r.gains.method: r.metrics for r in runs if r.metrics is not None and r.gains.method is not None}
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
            name = {
                "lowest_l2": "L2[q~] [rad]",
                "lowest_tau": "||tau|| RMS [N m]",
                "faster": "slowest 2 % settling [s]",
            }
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
