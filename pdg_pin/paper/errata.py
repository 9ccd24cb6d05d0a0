"""The paper's errata, and the numbers that reproduce its tables: the tests' oracles.

Each :class:`Erratum` says where the paper is wrong (or silent), what it prints, what
pdg_pin uses instead, and the evidence: the form that reproduces the paper's own numbers.
docs/paper.md tells the same story in prose. The oracle numbers below are the paper's
(or follow from its equations by hand); the tests check the library against them, the
library never reads them.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Erratum:
    """One place where the paper's text cannot be taken literally.

    Attributes:
        where: equation, table or section.
        printed: what the paper prints.
        used: what pdg_pin uses instead.
        evidence: why (the numbers that decide it).
    """

    where: str
    printed: str
    used: str
    evidence: str


ERRATA: tuple[Erratum, ...] = (
    Erratum(
        "eq. 42 (2-DOF inertia matrix)",
        "2 m1 l1 l2 cos q2 in M11",
        "2 m2 l1 l2 cos q2",
        "with m1 the matrix is not positive definite at q2 = pi; with m2 lambda_min = 0.0024494 as printed",
    ),
    Erratum(
        "eq. 43 (2-DOF Coriolis matrix)",
        "C21 qdot2",
        "[[-h qd2, -h (qd1 + qd2)], [h qd1, 0]], h = m2 l1 l2 sin q2",
        "the corrected matrix equals Pinocchio's computeCoriolisMatrix on the 2-DOF model "
        "(tests/kernels/test_dynamics_identities.py)",
    ),
    Erratum(
        "Table 2, Method 1",
        "kd_i = sqrt(kp_i (1/2 + k_c + 3 beta))",
        "eq. 29: kd_i = sqrt(kp_i) (1/2 + k_c + 3 beta)",
        "the literal form gives Kd = (1.5512, 0.8292) on the 2-DOF arm; eq. 29 gives Table 3's (1.2862, 0.6875)",
    ),
    Erratum(
        "Table 5, Method 3/4",
        "k_gi rounded, partly with g = 9.8",
        "eq. 46 with g = 9.81",
        "eq. 46 gives (444.393, 282.528, ...); Table 5 differs by up to 0.1 %",
    ),
    Erratum("Table 5, Method 4, Kd of joint 2", "840744", "84.744", "Kp2 / 4 = 338.98 / 4"),
    Erratum("Section IV, initial state", "not stated", "q0 = 0, qdot0 = 0", "the natural reading of Figs. 2 and 6"),
    Erratum(
        "eq. 47 (four-bar)",
        "A = arctan(Y / X), B = X / cos A",
        "A = atan2(Y, X), B = hypot(X, Y)",
        "the printed form is 0/0 at the stated start q0 = (0, pi/2) and jumps for X < 0",
    ),
    Erratum(
        "Section V, printed G(q)",
        "a gravity vector",
        "a fitted model (comparison only)",
        "dG1/dq2 != dG2/dq1: it is not the gradient of any potential",
    ),
    Erratum(
        "Section V, k_g = 2.9235",
        "k_g of the printed G",
        "the model's own k_g, shown beside the paper's",
        "eq. 7 with n = 2 on the printed G gives about 5.7 over the box spanned by q0 and qd (2.87 without n)",
    ),
    Erratum("Table 6, Method 4", "alpha = 1.2 (text)", "alpha = 2", "the row's Kp = 5.85 = 2 x 2.9235"),
)

#: The 2-DOF arm's bounds (Table 1 with eq. 42 corrected; lambda_min printed as 0.0024).
PLANAR2_BOUNDS = {"lambda_min": 0.0024494, "beta": 0.0529, "k_c": 0.0288, "k_gi": (3.4531, 0.7063)}
#: Table 2's literal Method 1 on the 2-DOF arm (kp = (3.5, 1)): not Table 3.
TABLE2_LITERAL_METHOD1_KD = (1.5512, 0.8292)
#: Eq. 46 on the 6-DOF arm, g = 9.81: k_gi per joint [N m/rad]; k_g is the first.
PLANAR6_KGI_EQ46 = (444.393, 282.528, 158.922, 85.347, 50.031, 14.715)
#: Table 5's Method 4 Kd with "840744" read as 84.744.
TABLE5_METHOD4_KD = (133.3080, 84.744, 47.664, 25.60, 14.994, 4.41)
#: k_g of the four-bar's printed G by eq. 7 (n = 2) over the box spanned by q0 and qd.
FOURBAR_PRINTED_G_KG_ON_TASK_BOX = 5.7
