"""The paper's four-bar mechanism with slider (Section V): eq. 47, its printed G(q), Table 6.

The shipped model ``fourbar`` (``urdf/fourbar.urdf``, a closed chain; see
:mod:`pdg_pin.model.closed_chain`) is the physics. This module holds what the *paper* prints
about the mechanism, for comparison:

- eq. (47): the coupler angle A and slider distance B from the crank angles, in the
  ``atan2``/``hypot`` form (the printed ``arctan(Y/X)``, ``X / cos A`` is 0/0 at the
  stated start q0 = (0, pi/2) and jumps for X < 0; docs/paper.md);
- the printed gravity vector G(q) = (g1, g2), a fitted model rather than physics
  (``dg1/dq2 != dg2/dq1``: it is not the gradient of a potential; docs/paper.md), as the
  dynamics of :func:`pdg_pin.bounds.compute.compute_bounds` (``pdg bounds fourbar --gravity
  paper``): its M and C are ours (the paper gives none), only G is the paper's;
- Table 6's gains and the experiment's set-up (qd, q0, the Method 1/2 inputs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..bounds.compute import DEFAULT_SAMPLES, DEFAULT_SEED, DynamicsBounds, compute_bounds
from ..exceptions import InputError
from ..model.closed_chain_mechanism import central_difference
from ..model.mechanism import Dynamics
from ..model.robot import Robot
from ..tuning.gains import Gains, tune
from ..tuning.rules import Method1, Method2, Method3, Method4, Rule
from .experiments import EXPERIMENTS

#: Kinematic parameters printed in Section V [m].
C1 = 0.1
C2 = 0.24
C3 = 0.1

# The experiment's set-up is the table entry EXPERIMENTS["fourbar"] (pdg_pin.experiments,
# the one table of the paper's set-ups); the names below are read from it.
_SETUP = EXPERIMENTS["fourbar"]
_METHODS = {m.method: m.rule for m in _SETUP.methods}

#: The experiment (Section V): set point and initial posture [rad].
QD: tuple[float, ...] = _SETUP.qd
Q0: tuple[float, ...] = _SETUP.q0
#: Method 1 uses eq. (45) with Kp = 3 I; Method 2 is given Kd = 3 I (Section V).
METHOD1_KP: float = float(_METHODS[1].kp[0])  # type: ignore[attr-defined]
METHOD2_KD: float = float(_METHODS[2].kd[0])  # type: ignore[attr-defined]
#: Table 6's Method 4 row (Kp = 5.85 = 2 x 2.9235) is alpha = 2, not the 1.2 of the
#: text (ERRATA.md); the reproduction uses the value that gives the table.
TABLE6_ALPHA: float = float(_METHODS[4].alpha)  # type: ignore[attr-defined]
#: Table 6: method -> (Kp, Kd), one gain for both joints.
TABLE6: dict[int, tuple[float, float]] = {m.method: (m.paper_kp[0], m.paper_kd[0]) for m in _SETUP.methods}
#: The paper's gravity bound for the mechanism (Section V), not reproduced (ERRATA.md):
#: Method 3's Kp = k_g in Table 6.
PAPER_KG: float = TABLE6[3][0]

#: Finite-difference step [rad] of the printed G's Jacobian (central differences).
_FD_STEP = 1e-5


def coupler(q1: float, q2: float) -> tuple[float, float]:
    """Eq. (47) in atan2/hypot form: (A [rad], B [m]) at crank angles (q1, q2) [rad]."""
    x = C3 + C2 * math.cos(q2) - C1 * math.cos(q1)
    y = C2 * math.sin(q2) - C1 * math.sin(q1)
    return math.atan2(y, x), math.hypot(x, y)


def paper_gravity(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """The printed G(q) = (g1, g2) of Section V [N m] at crank angles x = (q1, q2)."""
    q1, q2 = float(x[0]), float(x[1])
    a, b = coupler(q1, q2)
    ca, sa = math.cos(a), math.sin(a)
    ca1, ca2 = math.cos(a - q1), math.cos(a - q2)
    g1 = (1.28 * b * math.cos(q1) + 0.078 * ca1 * sa - 0.32 * ca * ca1) / b
    g2 = (0.32 * ca * ca2 + 0.14 * b * math.cos(q2) - 0.078 * sa * ca2) / b
    return np.array([g1, g2])


#: The robot whose printed G this module holds (the shipped model's name).
ROBOT = "fourbar"


class PaperGravityDynamics:
    """Bounds dynamics whose G is the paper's printed one and whose M, C are ``base``'s.

    Args:
        base: the mechanism of the shipped four-bar (``robot.mechanism``); its joints, box,
            M_a and Christoffel symbols are used as they are.
    """

    def __init__(self, base: Dynamics) -> None:
        self.base = base
        self.joint_names = base.joint_names
        self.lower = base.lower
        self.upper = base.upper
        self.periodic = base.periodic

    def mass_matrix(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        return self.base.mass_matrix(x)

    def christoffel_column(self, x: NDArray[np.float64], i: int) -> NDArray[np.float64]:
        return self.base.christoffel_column(x, i)

    def gravity(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        return paper_gravity(x)

    def gravity_jacobian(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """d(printed G)/dq, shape (2, 2), entry [i, j] = dg_i/dq_j (central differences)."""
        x = np.asarray(x, dtype=float)
        return np.stack([central_difference(paper_gravity, x, j, _FD_STEP) for j in range(x.size)], axis=1)


def printed_gravity(robot: Robot) -> PaperGravityDynamics:
    """The bounds dynamics of ``robot`` with the paper's printed G (the four-bar only).

    Raises:
        InputError: another robot: the printed G is the four-bar's.
    """
    if robot.name != ROBOT:
        raise InputError(
            f"{{parameter}} paper is the paper's printed G(q) of the four-bar; it does not apply to {robot.name}",
            parameter="gravity",
        )
    return PaperGravityDynamics(robot.mechanism)


@dataclass(frozen=True)
class Table6Row:
    """One method's gains from three sources (one gain for both joints).

    Attributes:
        method: 1-4.
        paper: (Kp, Kd) printed in Table 6.
        ours: (Kp, Kd) from the shipped model's bounds.
        paper_gravity: (Kp, Kd) from the paper's printed G used as the gravity model.
    """

    method: int
    paper: tuple[float, float]
    ours: tuple[float, float]
    paper_gravity: tuple[float, float]

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "paper": list(self.paper),
            "ours": list(self.ours),
            "paper_gravity": list(self.paper_gravity),
        }


def table6_rule(method: int, n: int) -> Rule:
    """Section V's use of ``method`` on the four-bar's n = 2 cranks: one gain for both."""
    if method == 1:
        return Method1([METHOD1_KP] * n, variant="eq45")
    if method == 2:
        return Method2([METHOD2_KD] * n)
    if method == 3:
        return Method3(sharing="uniform")
    return Method4(alpha=TABLE6_ALPHA, sharing="uniform")


def table6_gains(robot: Robot, method: int, bounds: DynamicsBounds) -> Gains:
    """The Gains of Table 6's ``method`` (Section V's inputs) from ``bounds``."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the floor is not reached; conditions are reported
        return tune(robot, table6_rule(method, robot.n), bounds=bounds)


def _kp_kd(gains: Gains) -> tuple[float, float]:
    return float(gains.kp[0]), float(gains.kd[0])


@dataclass(frozen=True)
class Table6:
    """Table 6 from three sources, and the k_g behind them."""

    rows: tuple[Table6Row, ...]
    k_g_ours: float
    k_g_paper_gravity: float
    k_gi_ours: tuple[float, ...]
    k_gi_paper_gravity: tuple[float, ...]

    def to_dict(self) -> dict[str, Any]:
        return {
            "rows": [r.to_dict() for r in self.rows],
            "k_g": {"paper": PAPER_KG, "ours": self.k_g_ours, "paper_gravity": self.k_g_paper_gravity},
            "k_gi": {"ours": list(self.k_gi_ours), "paper_gravity": list(self.k_gi_paper_gravity)},
        }

    def markdown(self) -> str:
        """``table6.md``: :data:`TABLE6_HEADING` as its title, then :meth:`body`."""
        return f"# {TABLE6_HEADING}\n\n{self.body()}"

    def body(self) -> str:
        """The table side by side, with the k_g line and the notes (Markdown, no heading:
        also a section of report.md)."""
        lines = [
            f"k_g: paper {PAPER_KG}; our model {self.k_g_ours:.5g} (k_gi {self.k_gi_ours[0]:.4g}, "
            f"{self.k_gi_ours[1]:.4g}); the paper's printed G {self.k_g_paper_gravity:.5g} (k_gi "
            f"{self.k_gi_paper_gravity[0]:.4g}, {self.k_gi_paper_gravity[1]:.4g}), eq. (7) with n = 2, over the "
            "declared working range of the cranks.",
            "",
            "| method | paper Kp | paper Kd | ours Kp | ours Kd | printed G Kp | printed G Kd |",
            "|---|---|---|---|---|---|---|",
        ]
        for r in self.rows:
            lines.append(
                f"| {r.method} | {r.paper[0]:.5g} | {r.paper[1]:.5g} | {r.ours[0]:.5g} | {r.ours[1]:.5g} | "
                f"{r.paper_gravity[0]:.5g} | {r.paper_gravity[1]:.5g} |"
            )
        lines += [
            "",
            "Method 1: eq. (45), Kp = 3; Method 2: Kd = 3; Method 3: Kp = k_g, Kd = Kp/4; Method 4: "
            f"alpha = {TABLE6_ALPHA:g} (Table 6's row; the text says 1.2, docs/paper.md). Methods 1/2 do not "
            "depend on the model. The printed G is a fitted model, not physics (dg1/dq2 != dg2/dq1); its k_g is "
            f"not the paper's {PAPER_KG} either (docs/paper.md). Suprema are sampled + refined lower estimates.",
            "",
        ]
        return "\n".join(lines)


TABLE6_FILE = "table6.md"
#: The heading of Table 6 side by side, in table6.md and report.md.
TABLE6_HEADING = "Table 6 side by side (one gain for both joints)"


def table6(
    robot: Robot, *, ours: DynamicsBounds | None = None, samples: int = DEFAULT_SAMPLES, seed: int = DEFAULT_SEED
) -> Table6:
    """Table 6 from the paper, the shipped model's bounds (``ours``, computed when None)
    and the paper's printed G."""
    ours = ours if ours is not None else compute_bounds(robot, samples=samples, seed=seed)
    paper = compute_bounds(robot, dynamics=printed_gravity(robot), samples=samples, seed=seed)
    rows = tuple(
        Table6Row(m, TABLE6[m], _kp_kd(table6_gains(robot, m, ours)), _kp_kd(table6_gains(robot, m, paper)))
        for m in (1, 2, 3, 4)
    )
    if ours.k_gi is None or ours.k_g is None or paper.k_gi is None or paper.k_g is None:
        raise InputError(
            "{parameter} were computed without k_g; compute them with k_g among the quantities", parameter="ours"
        )
    return Table6(rows, ours.k_g, paper.k_g, tuple(ours.k_gi.tolist()), tuple(paper.k_gi.tolist()))
