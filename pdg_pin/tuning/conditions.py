"""The stability conditions of the paper's rules, evaluated on gains (Sections III-B, III-C).

- :func:`positivity`: eq. (21), Kp > 0 and Kd > 0 (La Salle, eqs. 14-16);
- :func:`lyapunov_v2`: eqs. (27) and (28) of the strict Lyapunov function V2 (Methods 1, 2);
- :func:`gravity_conditions`: kp_i > k_gi (eqs. 33-35) and Kd below Kp (eq. 38) (Methods 3, 4).

Each gives :class:`Condition` objects: the inequality with its equation number, whether the
gains satisfy it, and the numbers behind the verdict.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..bounds.compute import DynamicsBounds
from ..exceptions import TuningError

#: Relative slack when checking an inequality that a rule meets by construction
#: (e.g. eq. 28 with equality for Method 2): rounding must not turn it false.
_RTOL = 1e-12
#: kp_i within this relative distance of k_gi counts as on the boundary of kp_i > k_gi.
_BOUNDARY_RTOL = 1e-9


@dataclass(frozen=True)
class Condition:
    """One stability condition of a rule, evaluated on the gains.

    Attributes:
        name: the inequality, with its equation number.
        holds: whether the gains satisfy it.
        detail: the numbers behind the verdict.
    """

    name: str
    holds: bool
    detail: str

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "holds": self.holds, "detail": self.detail}


def positivity(kp: NDArray[np.float64], kd: NDArray[np.float64]) -> Condition:
    """Eq. (21): Kp > 0 and Kd > 0 (La Salle, eqs. 14-16)."""
    return Condition(
        "Kp > 0 and Kd > 0  [eq. 21; La Salle, eqs. 14-16]",
        bool(np.all(kp > 0) and np.all(kd > 0)),
        f"min(kp) = {kp.min():.6g}, min(kd) = {kd.min():.6g}",
    )


def eq29_factor(b: DynamicsBounds) -> float:
    """1/2 + k_c + 3 beta, the factor of eq. (29)."""
    return 0.5 + required(b.k_c, "k_c") + 3.0 * required(b.beta, "beta")


def lyapunov_v2(kp: NDArray[np.float64], kd: NDArray[np.float64], b: DynamicsBounds) -> list[Condition]:
    """Conditions (27) and (28) of the strict Lyapunov function V2, gamma2 = sqrt(min kp)."""
    need = math.sqrt(kp.min()) * eq29_factor(b)
    c27 = Condition(
        "min(kd) >= sqrt(min(kp)) (1/2 + k_c + 3 beta)  [eq. 27]",
        bool(kd.min() >= need * (1 - _RTOL)),
        f"min(kd) = {kd.min():.6g}, sqrt(min(kp)) (1/2 + k_c + 3 beta) = {need:.6g}",
    )
    c28 = Condition(
        "min(kp) >= min(kd)^2 / 2  [eq. 28]",
        bool(kp.min() >= kd.min() ** 2 / 2 * (1 - _RTOL)),
        f"min(kp) = {kp.min():.6g}, min(kd)^2 / 2 = {kd.min() ** 2 / 2:.6g}",
    )
    return [c27, c28]


def gravity_conditions(
    kp: NDArray[np.float64], kd: NDArray[np.float64], kg: NDArray[np.float64], bound: str
) -> list[Condition]:
    """Conditions of Section III-C: kp_i > ``bound`` (eqs. 33-35; ``bound`` names what kg
    holds: ``k_gi``, ``k_g``, or their certified upper bounds) and Kd below Kp (eq. 38)."""
    on_boundary = np.isclose(kp, kg, rtol=_BOUNDARY_RTOL, atol=0.0)
    strict = (kp > kg) & ~on_boundary
    if np.all(strict):
        detail = f"smallest kp_i - {bound} = {np.min(kp - kg):.6g}"
    elif np.all(strict | on_boundary):
        detail = (
            f"kp_i = {bound} on joint(s) {np.flatnonzero(on_boundary).tolist()}: on the boundary of "
            "the strict condition (Method 4 with alpha > 1 meets it)"
        )
    else:
        detail = f"kp_i < {bound} on joint(s) {np.flatnonzero(kp < kg).tolist()}"
    c_kg = Condition(f"kp_i > {bound}  [eqs. 33-35]", bool(np.all(strict)), detail)
    c_kd = Condition(
        "min(kd) <= min(kp) and max(kd) <= max(kp)  [Section III-C, eq. 38]",
        bool(kd.min() <= kp.min() and kd.max() <= kp.max()),
        f"kd in [{kd.min():.6g}, {kd.max():.6g}], kp in [{kp.min():.6g}, {kp.max():.6g}]",
    )
    return [c_kg, c_kd]


def required(value: float | None, name: str) -> float:
    if value is None:
        raise TuningError(
            f"the bounds were computed without {name}, which this rule needs; "
            "compute them with it (or with every quantity)",
            parameter="bounds",
        )
    return float(value)
