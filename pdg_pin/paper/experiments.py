"""The paper's simulation experiments as data: :data:`EXPERIMENTS`.

Each :class:`Experiment` is one robot's setup of Sections IV and V (set point, start,
duration, the four rules with the values the paper proposes) plus the claims the paper
makes about the results, in a form :mod:`pdg_pin.paper.claims` checks against a
measurement. Adding an experiment is adding a table entry, not code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..tuning.rules import Method1, Method2, Method3, Method4, Rule
from .claims import Claim


@dataclass(frozen=True, eq=False)
class MethodSetup:
    """One rule of Table 2 as an experiment uses it.

    Attributes:
        rule: the rule with the values the paper proposes (Methods 3/4 with the robot's
            default sharing: per joint for open chains, one gain for a closed chain, the
            paper's choice for the four-bar in Section V).
        paper_kp, paper_kd: the gains the paper's table prints, for the side-by-side.
    """

    rule: Rule
    paper_kp: tuple[float, ...] = ()
    paper_kd: tuple[float, ...] = ()

    @property
    def method(self) -> int:
        assert self.rule.method is not None
        return self.rule.method


@dataclass(frozen=True)
class Experiment:
    """One simulation study of the paper.

    Attributes:
        name: key of :data:`EXPERIMENTS` (``pdg reproduce NAME``).
        robot: robot spec for :func:`pdg_pin.model.robot.load_robot`.
        title: a heading for the report.
        qd: set point [rad], shape (n,).
        q0: start [rad], shape (n,) (the paper does not state it for Section IV; zero).
        duration: simulated time [s].
        methods: the four rules as used.
        figures: our figure kind -> the paper's figure it corresponds to.
        claims: what the paper says about the results.
        notes: remarks for the report (default: the Section IV ones).
    """

    name: str
    robot: str
    title: str
    qd: tuple[float, ...]
    q0: tuple[float, ...]
    duration: float
    methods: tuple[MethodSetup, ...]
    figures: dict[str, str] = field(default_factory=dict)
    claims: tuple[Claim, ...] = ()
    notes: tuple[str, ...] = ()


_PLANAR2 = Experiment(
    name="planar2",
    robot="planar2",
    title="2-DOF planar robot (Section IV-A, Table 3)",
    qd=(math.pi / 3, math.pi / 4),
    q0=(0.0, 0.0),
    duration=10.0,
    methods=(
        MethodSetup(Method1((3.5, 1.0)), paper_kp=(3.5, 1.0), paper_kd=(1.2862, 0.6875)),
        MethodSetup(Method2((3.0, 2.0)), paper_kp=(4.5, 2.0), paper_kd=(3.0, 2.0)),
        MethodSetup(Method3(), paper_kp=(3.4531, 0.7063), paper_kd=(0.8633, 0.1766)),
        MethodSetup(Method4(alpha=1.2), paper_kp=(4.1437, 0.8476), paper_kd=(1.0359, 0.2119)),
    ),
    figures={"positions": "Fig. 2", "l2": "Fig. 3", "tau": "Fig. 4"},
    claims=(
        Claim(
            "method 3 and method 4 show a fast convergence ... both methods [1, 2] show a relatively "
            "large transient time",
            "Section IV-A, Fig. 2",
            "faster",
            (3, 4),
        ),
        Claim("method 3 and method 4 ... without big overshoots", "Section IV-A, Fig. 2", "small_overshoot", (3, 4)),
        Claim(
            "our approach (method 3 and method 4) has best performance [L2] in comparison to method 1 and 2",
            "Section IV-A, Fig. 3",
            "lowest_l2",
            (3, 4),
        ),
        Claim(
            "our tuning methods (method 3 and method 4) present less ||tau|| in comparison to the others",
            "Section IV-A, Fig. 4",
            "lowest_tau",
            (3, 4),
        ),
        Claim("method 4 is slightly bigger [in ||tau||] than method 3", "Section IV-A, Fig. 4", "greater_tau", (4, 3)),
    ),
)

_PLANAR6 = Experiment(
    name="planar6",
    robot="planar6",
    title="6-DOF planar robot (Section IV-B, Table 5)",
    qd=(math.pi / 4, math.pi / 6, math.pi / 2, 0.0, math.pi / 3, math.pi / 3),
    q0=(0.0,) * 6,
    duration=10.0,
    methods=(
        MethodSetup(
            Method1((450.0, 300.0, 200.0, 100.0, 50.0, 25.0), variant="eq45"),
            paper_kp=(450, 300, 200, 100, 50, 25),
            paper_kd=(21.2132, 17.3205, 14.1421, 10, 7.0711, 5),
        ),
        MethodSetup(
            Method2((30.0, 25.0, 20.0, 15.0, 10.0, 5.0)),
            paper_kp=(450, 312.5, 200, 112.5, 50, 12.5),
            paper_kd=(30, 25, 20, 15, 10, 5),
        ),
        MethodSetup(
            Method3(),
            paper_kp=(444.36, 282.48, 158.88, 85.32, 49.98, 14.7),
            paper_kd=(111.09, 70.62, 39.72, 21.33, 12.495, 3.675),
        ),
        MethodSetup(
            Method4(alpha=1.2),
            paper_kp=(533.232, 338.98, 190.66, 102.384, 59.98, 17.64),
            paper_kd=(133.308, 84.744, 47.664, 25.60, 14.994, 4.41),  # "840744" is 84.744 (ERRATA)
        ),
    ),
    figures={"positions": "Fig. 6", "l2": "Fig. 7", "tau": "Fig. 8"},
    claims=(
        Claim(
            "method 1 and method 2 ... its response presents overshoots",
            "Section IV-B, Fig. 6",
            "overshoot",
            (1, 2),
        ),
        Claim(
            "method 3 and 4 have smooth responses without overshoots", "Section IV-B, Fig. 6", "no_overshoot", (3, 4)
        ),
        Claim(
            "our approach presents less RMS error [L2] in comparison to the other tuning methods",
            "Section IV-B, Fig. 7",
            "lowest_l2",
            (3, 4),
        ),
        Claim(
            "our approach presents better control performance in terms of ... the applied torque",
            "Section IV-B, Fig. 8",
            "lowest_tau",
            (3, 4),
        ),
    ),
)

_FOURBAR = Experiment(
    name="fourbar",
    robot="fourbar",
    title="2-DOF four-bar mechanism with slider (Section V, Table 6)",
    qd=(math.pi / 2, -math.pi / 4),
    q0=(0.0, math.pi / 2),
    duration=10.0,
    methods=(
        MethodSetup(Method1((3.0, 3.0), variant="eq45"), paper_kp=(3.0, 3.0), paper_kd=(1.73, 1.73)),
        MethodSetup(Method2((3.0, 3.0)), paper_kp=(4.5, 4.5), paper_kd=(3.0, 3.0)),
        MethodSetup(Method3(), paper_kp=(2.9235, 2.9235), paper_kd=(0.73, 0.73)),
        # Table 6's Method 4 row (5.85 = 2 x 2.9235) is alpha = 2, not the text's 1.2 (ERRATA)
        MethodSetup(Method4(alpha=2.0), paper_kp=(5.85, 5.85), paper_kd=(1.4618, 1.4618)),
    ),
    figures={"positions": "Fig. 10", "l2": "Fig. 11a", "tau": "Fig. 11b"},
    claims=(
        Claim(
            "our tuning methods (method 3 and method 4) have fast transient time without overshoots",
            "Section V, Fig. 10",
            "faster",
            (3, 4),
        ),
        Claim(
            "[methods 3 and 4] without overshoots and any oscillations", "Section V, Fig. 10", "no_overshoot", (3, 4)
        ),
        Claim("our tuning approach is fast and has minor RMS error", "Section V, Fig. 11a", "lowest_l2", (3, 4)),
    ),
    notes=(
        "The four-bar is a closed chain (urdf/fourbar.urdf: spanning tree + <pdg:loop_closure>); the runs "
        "integrate the reduced dynamics on the two cranks with a Newton projection of the passive joints "
        "onto the closure every step.",
        "The prototype's mass properties are not published: the URDF's are assumed (aluminium bars, a small "
        "block), so the gains of Methods 3/4 differ from Table 6 (our k_g vs the paper's 2.9235).",
        "The start q0 = (0, pi/2) is 0/0 in the printed B = X / cos(A); the mechanism assembles there "
        "(coupler vertical, A = pi/2, B = 0.24 m).",
        "One gain for both joints from k_g (the paper's choice for parallel robots); Method 4 with alpha = 2, "
        "the value Table 6's row implies.",
        "The paper's figures are measurements on the prototype (with slider friction); ours are simulations.",
    ),
)

#: The experiments ``pdg reproduce`` knows, by name.
EXPERIMENTS: dict[str, Experiment] = {e.name: e for e in (_PLANAR2, _PLANAR6, _FOURBAR)}
