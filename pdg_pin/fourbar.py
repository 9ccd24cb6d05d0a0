"""The paper's four-bar mechanism with slider (Section V): eq. 47, its printed G(q), Table 6.

The shipped model ``fourbar`` (``urdf/fourbar.urdf``, a closed chain; see
:mod:`pdg_pin.closed_chain`) is the physics. This module holds what the *paper* prints
about the mechanism, for comparison:

- eq. (47): the coupler angle A and slider distance B from the crank angles, in the
  ``atan2``/``hypot`` form (the printed ``arctan(Y/X)``, ``X / cos A`` is 0/0 at the
  stated start q0 = (0, pi/2) and jumps for X < 0; ERRATA.md);
- the printed gravity vector G(q) = (g1, g2), a fitted model rather than physics
  (``dg1/dq2 != dg2/dq1``: it is not the gradient of a potential; ERRATA.md), as a
  ``Dynamics`` object for :func:`pdg_pin.bounds.compute_bounds` (``--gravity paper``):
  its M and C are ours (the paper gives none), only G is the paper's;
- Table 6's gains and the experiment's set-up (qd, q0, the Method 1/2 inputs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .closed_chain import central_difference
from .experiments import EXPERIMENTS

#: Kinematic parameters printed in Section V [m].
C1 = 0.1
C2 = 0.24
C3 = 0.1

# The experiment's set-up is the table entry EXPERIMENTS["fourbar"] (pdg_pin.experiments,
# the one table of the paper's set-ups); the names below are read from it.
_SETUP = EXPERIMENTS["fourbar"]
_METHODS = {m.method: m for m in _SETUP.methods}

#: The experiment (Section V): set point and initial posture [rad].
QD: tuple[float, ...] = _SETUP.qd
Q0: tuple[float, ...] = _SETUP.q0
#: Method 1 uses eq. (45) with Kp = 3 I; Method 2 is given Kd = 3 I (Section V).
METHOD1_KP: float = _METHODS[1].kp[0]
METHOD2_KD: float = _METHODS[2].kd[0]
#: Table 6's Method 4 row (Kp = 5.85 = 2 x 2.9235) is alpha = 2, not the 1.2 of the
#: text (ERRATA.md); the reproduction uses the value that gives the table.
TABLE6_ALPHA: float = _METHODS[4].alpha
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


class PaperGravityDynamics:
    """A ``Dynamics`` whose G is the paper's printed one and whose M, C are ``base``'s.

    Args:
        base: the reduced dynamics of the shipped four-bar (``robot.dynamics()``); its
            joints, box, M_a and Christoffel symbols are used as they are.
    """

    def __init__(self, base) -> None:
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

    def to_dict(self) -> dict:
        return {
            "method": self.method,
            "paper": list(self.paper),
            "ours": list(self.ours),
            "paper_gravity": list(self.paper_gravity),
        }


def table6_gains(robot, method: int, bounds):
    """The Gains of Table 6's ``method`` (Section V's inputs) from ``bounds``."""
    import warnings

    from .tuning import tune

    n = len(robot.actuated_joints)
    options = {1: {"kp": [METHOD1_KP] * n, "eq45": True}, 2: {"kd": [METHOD2_KD] * n}, 3: {}, 4: {"alpha": TABLE6_ALPHA}}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the floor is not reached; conditions are reported
        return tune(robot, method, bounds=bounds, per_joint=False, **options[method])


def _table6_gains(robot, method: int, bounds) -> tuple[float, float]:
    gains = table6_gains(robot, method, bounds)
    return float(gains.kp[0]), float(gains.kd[0])


TABLE6_FILE = "table6.md"


def write_table6(out, robot, *, ours=None, samples: int | None = None, seed: int | None = None) -> dict:
    """Write ``table6.md`` (Table 6 from the three sources) into ``out``; return its data.

    Args:
        out: an existing directory.
        robot: the shipped ``fourbar``.
        ours: the model's bounds, if already computed (else computed here).
        samples, seed: for the bounds computed here.
    """
    from pathlib import Path

    from .bounds import DEFAULT_SAMPLES, DEFAULT_SEED, compute_bounds
    from .outputs import atomic_write

    options = {"samples": samples or DEFAULT_SAMPLES, "seed": DEFAULT_SEED if seed is None else seed}
    base = robot.dynamics()
    ours = ours if ours is not None else compute_bounds(robot, dynamics=base, **options)
    paper = compute_bounds(robot, dynamics=PaperGravityDynamics(base), **options)
    rows = [
        Table6Row(m, TABLE6[m], _table6_gains(robot, m, ours), _table6_gains(robot, m, paper)) for m in (1, 2, 3, 4)
    ]
    lines = [
        "# Table 6 side by side (one gain for both joints)",
        "",
        f"k_g: paper {PAPER_KG}; our model {ours.k_g:.5g} (k_gi {ours.k_gi[0]:.4g}, {ours.k_gi[1]:.4g}); "
        f"the paper's printed G {paper.k_g:.5g} (k_gi {paper.k_gi[0]:.4g}, {paper.k_gi[1]:.4g}), eq. (7) with "
        "n = 2, over the declared working range of the cranks.",
        "",
        "| method | paper Kp | paper Kd | ours Kp | ours Kd | printed G Kp | printed G Kd |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r.method} | {r.paper[0]:.5g} | {r.paper[1]:.5g} | {r.ours[0]:.5g} | {r.ours[1]:.5g} | "
            f"{r.paper_gravity[0]:.5g} | {r.paper_gravity[1]:.5g} |"
        )
    lines += [
        "",
        "Method 1: eq. (45), Kp = 3; Method 2: Kd = 3; Method 3: Kp = k_g, Kd = Kp/4; Method 4: "
        f"alpha = {TABLE6_ALPHA:g} (Table 6's row; the text says 1.2, ERRATA.md). Methods 1/2 do not depend "
        "on the model. The printed G is a fitted model, not physics (dg1/dq2 != dg2/dq1); its k_g is not "
        f"the paper's {PAPER_KG} either (ERRATA.md). Suprema are sampled + refined lower estimates.",
        "",
    ]
    path = atomic_write(Path(out) / TABLE6_FILE, "\n".join(lines))
    return {
        "file": path.name,
        "rows": [r.to_dict() for r in rows],
        "k_g": {"paper": PAPER_KG, "ours": ours.k_g, "paper_gravity": paper.k_g},
        "k_gi": {"ours": ours.k_gi.tolist(), "paper_gravity": paper.k_gi.tolist()},
    }
