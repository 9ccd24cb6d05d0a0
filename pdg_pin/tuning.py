"""The paper's four tuning rules (Table 2) and their stability conditions: :func:`tune`.

========  =========================================  ==========================
Method    kp_i                                       kd_i
========  =========================================  ==========================
1         given by the user                          sqrt(kp_i) (1/2 + k_c + 3 beta)  eq. (29)
                                                     or sqrt(kp_i)                    eq. (45)
2         kd_i^2 / 2                                 given by the user               eq. (30)
3         k_gi                                       kp_i / 4                        eq. (40)
4         alpha k_gi (alpha > 1, paper: 1.2)         kp_i / 4                        eq. (41)
========  =========================================  ==========================

Table 2 prints Method 1's square root over the whole product; eq. (29) (the root of kp
only) is the form that reproduces Table 3 (ERRATA.md). Methods 3 and 4 use k_gi per
joint, or one gain k_g for every joint (``per_joint=False``, the paper's choice for
parallel mechanisms).

**Bandwidth floor (not in the paper).** A joint whose gravity torque never depends on
the configuration (a vertical base axis, the last wrist joints) has k_gi ~ 0, and
Methods 3/4 would give it kp ~ 0: no position control at all. Methods 3/4 therefore
never give a joint less than a minimum closed-loop bandwidth ``omega`` [rad/s] with its
worst-case inertia I_i = max_q M_ii(q): where ``kp_i < omega^2 I_i`` the joint gets
``kp_i = omega^2 I_i`` and ``kd_i = 2 zeta omega I_i`` (damping ratio ``zeta`` at
the worst-case inertia, critically damped by default), with a warning and a line in
``Gains.conditions``. Since omega^2 I_i > k_gi there, ``kp_i >= k_gi`` still holds.
The default ``omega = pi`` rad/s (0.5 Hz) is below every joint of the paper's arms (the
slowest, planar6's joint 1, has sqrt(k_g1 / I_1) = 5.5 rad/s), so Tables 3 and 5 are
unchanged. ``min_bandwidth=0`` switches the floor off.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._frozen import ReadOnlyArrays
from .bounds import DynamicsBounds, compute_bounds
from .exceptions import InputError, PdgWarning, TuningError
from .validation import finite_number, positive_vector

#: Method 4's alpha in the paper (Sections IV-A and IV-B).
DEFAULT_ALPHA = 1.2
#: Default bandwidth floor [rad/s] (see the module docstring for why pi).
DEFAULT_MIN_BANDWIDTH = math.pi
#: Default damping ratio of floored joints, at their worst-case inertia.
DEFAULT_FLOOR_DAMPING = 1.0
#: Relative slack when checking an inequality that a rule meets by construction
#: (e.g. eq. 28 with equality for Method 2): rounding must not turn it false.
_RTOL = 1e-12

METHODS = (1, 2, 3, 4)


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


@dataclass(frozen=True, eq=False)
class Gains(ReadOnlyArrays):
    """Diagonal PD gains and how they were obtained.

    Attributes:
        kp: proportional gains, shape (n,) [N m/rad or N/m].
        kd: derivative gains, shape (n,) [N m s/rad or N s/m].
        method: tuning rule 1-4 of Table 2, or 0 for gains given by hand.
        equation: the paper's equation of the rule, e.g. ``"eq. (41)"``.
        conditions: the rule's stability conditions, evaluated.
        joint_names: the joints the gains are for.
        alpha: Method 4's factor (None for other methods).
        floored: joints whose gains come from the bandwidth floor.
    """

    kp: NDArray[np.float64]
    kd: NDArray[np.float64]
    method: int
    equation: str
    conditions: tuple[Condition, ...]
    joint_names: tuple[str, ...]
    alpha: float | None = None
    floored: tuple[str, ...] = ()

    @classmethod
    def manual(cls, kp: Sequence[float], kd: Sequence[float], joint_names: Sequence[str]) -> Gains:
        """Gains chosen by hand (method 0), checked only for positivity."""
        kp_a, kd_a = np.array(kp, float), np.array(kd, float)  # copies: the caller keeps its arrays
        return cls(kp_a, kd_a, 0, "manual", (_positive(kp_a, kd_a),), tuple(joint_names))

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "equation": self.equation,
            "kp": self.kp.tolist(),
            "kd": self.kd.tolist(),
            "alpha": self.alpha,
            "floored": list(self.floored),
            "conditions": [c.to_dict() for c in self.conditions],
        }


@dataclass(frozen=True)
class _Rule:
    """A row of Table 2: which gain the user gives, how the rest follows."""

    equation: str
    given: str | None  # "kp", "kd" or None (both derived from the bounds)
    #: (source vector, factor) -> (kp, kd); the source is the given gain or k_g(i).
    derive: Callable[[NDArray[np.float64], float], tuple[NDArray, NDArray]]
    #: (kp, kd, bounds, k_g(i) used, per_joint) -> the rule's conditions, evaluated.
    conditions: Callable[[NDArray, NDArray, DynamicsBounds, NDArray, bool], list[Condition]]
    gravity_based: bool


def _eq29_factor(b: DynamicsBounds) -> float:
    return 0.5 + b.k_c + 3.0 * b.beta


def _lyapunov_v2(kp: NDArray, kd: NDArray, b: DynamicsBounds, _kg: NDArray, _per_joint: bool) -> list[Condition]:
    """Conditions (27) and (28) of the strict Lyapunov function V2, gamma2 = sqrt(min kp)."""
    need = math.sqrt(kp.min()) * _eq29_factor(b)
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


def _gravity_conditions(kp: NDArray, kd: NDArray, b: DynamicsBounds, kg: NDArray, per_joint: bool) -> list[Condition]:
    """Conditions of Methods 3/4 (Section III-C): kp_i > k_gi (kp_i > k_g with one gain
    for all joints) and Kd below Kp."""
    bound = "k_gi" if per_joint else "k_g"
    on_boundary = np.isclose(kp, kg, rtol=1e-9, atol=0.0)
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


def _method1(kp: NDArray, factor: float) -> tuple[NDArray, NDArray]:
    """kd_i = sqrt(kp_i) * factor: eq. (29) with factor 1/2 + k_c + 3 beta, eq. (45) with 1."""
    return kp, np.sqrt(kp) * factor


def _method2(kd: NDArray, _: float) -> tuple[NDArray, NDArray]:
    """kp_i = kd_i^2 / 2, eq. (30)."""
    return kd**2 / 2.0, kd


def _gravity_rule(kg: NDArray, alpha: float) -> tuple[NDArray, NDArray]:
    """kp_i = alpha k_gi, kd_i = kp_i / 4: eq. (40) with alpha = 1, eq. (41)."""
    kp = alpha * kg
    return kp, kp / 4.0


_RULES = {
    1: _Rule("eq. (29)", "kp", _method1, _lyapunov_v2, gravity_based=False),
    2: _Rule("eq. (30)", "kd", _method2, _lyapunov_v2, gravity_based=False),
    3: _Rule("eq. (40)", None, _gravity_rule, _gravity_conditions, gravity_based=True),
    4: _Rule("eq. (41)", None, _gravity_rule, _gravity_conditions, gravity_based=True),
}


def _positive(kp: NDArray, kd: NDArray) -> Condition:
    return Condition(
        "Kp > 0 and Kd > 0  [eq. 21; La Salle, eqs. 14-16]",
        bool(np.all(kp > 0) and np.all(kd > 0)),
        f"min(kp) = {kp.min():.6g}, min(kd) = {kd.min():.6g}",
    )


def tune(
    robot,
    method: int,
    *,
    bounds: DynamicsBounds | None = None,
    kp: Sequence[float] | None = None,
    kd: Sequence[float] | None = None,
    alpha: float = DEFAULT_ALPHA,
    eq45: bool = False,
    per_joint: bool | None = None,
    min_bandwidth: float = DEFAULT_MIN_BANDWIDTH,
    floor_damping: float = DEFAULT_FLOOR_DAMPING,
) -> Gains:
    """Tune PD+G gains with one of the paper's rules (Table 2).

    Args:
        robot: a :class:`pdg_pin.robot.Robot`.
        method: 1 (eq. 29/45), 2 (eq. 30), 3 (eq. 40) or 4 (eq. 41).
        bounds: the robot's bounds; computed with default settings when None.
        kp: Method 1's proportional gains, shape (n,) [N m/rad].
        kd: Method 2's derivative gains, shape (n,) [N m s/rad].
        alpha: Method 4's factor on k_gi (the rule asks for alpha > 1).
        eq45: Method 1 with kd_i = sqrt(kp_i) (eq. 45), for when M and C are unknown.
        per_joint: Methods 3/4 with k_gi per joint (True) or k_g for all joints (False);
            None: per joint for an open chain, one gain k_g for a closed chain (the
            paper's choice for parallel mechanisms, Section V).
        min_bandwidth: bandwidth floor omega [rad/s] of Methods 3/4; 0 disables it.
        floor_damping: damping ratio zeta of floored joints at their worst-case inertia.

    Raises:
        TuningError: a gain the rule needs is missing, or one it derives is given.
        InputError: a vector of the wrong length or non-finite, a non-positive gain,
            alpha <= 0, a negative bandwidth or damping, bounds of other joints.
    """
    rule, given, alpha, min_bandwidth, floor_damping = _checked_request(
        robot, method, kp=kp, kd=kd, alpha=alpha, eq45=eq45, min_bandwidth=min_bandwidth, floor_damping=floor_damping
    )
    b = bounds if bounds is not None else compute_bounds(robot)
    joints = tuple(robot.actuated_joints)
    if tuple(b.joint_names) != joints:
        raise InputError(
            f"the bounds are for joints ({', '.join(b.joint_names)}) of {b.robot} but {robot.name} tunes "
            f"({', '.join(joints)}); compute them with compute_bounds(robot)"
        )
    if per_joint is None:
        per_joint = not robot.is_closed_chain
    kg = b.k_gi.copy() if per_joint else np.full(b.n, b.k_g)

    with np.errstate(over="ignore", invalid="ignore"):  # overflow is reported below
        if rule.gravity_based:
            kp_a, kd_a = rule.derive(kg, alpha if method == 4 else 1.0)
            kp_a, kd_a, floored, floor_note = _apply_floor(
                kp_a, kd_a, b, np.float64(min_bandwidth), np.float64(floor_damping), joints
            )
            extra = [floor_note]
        else:
            kp_a, kd_a = rule.derive(given, 1.0 if eq45 else _eq29_factor(b))
            floored, extra = (), []
    for gain, values in (("kp", kp_a), ("kd", kd_a)):
        bad = [name for name, v in zip(joints, values) if not np.isfinite(v)]
        if bad:
            raise InputError(
                f"{gain} overflows on joint(s) {', '.join(bad)}: the inputs are too large "
                "(--kp/--kd, --alpha, --min-bandwidth or --floor-damping); give realistic values"
            )
    conditions = (_positive(kp_a, kd_a), *rule.conditions(kp_a, kd_a, b, kg, per_joint), *extra)
    return Gains(
        kp=kp_a,
        kd=kd_a,
        method=method,
        equation="eq. (45)" if eq45 else rule.equation,
        conditions=conditions,
        joint_names=joints,
        alpha=float(alpha) if method == 4 else None,
        floored=floored,
    )


def check_tuning(
    robot,
    method: int,
    *,
    kp: Sequence[float] | None = None,
    kd: Sequence[float] | None = None,
    alpha: float = DEFAULT_ALPHA,
    eq45: bool = False,
    min_bandwidth: float = DEFAULT_MIN_BANDWIDTH,
    floor_damping: float = DEFAULT_FLOOR_DAMPING,
) -> None:
    """Raise what :func:`tune` would raise about its arguments, without computing bounds
    (a command line checks its whole request before the seconds the bounds take).

    Raises:
        TuningError, InputError: as :func:`tune`.
    """
    _checked_request(robot, method, kp=kp, kd=kd, alpha=alpha, eq45=eq45, min_bandwidth=min_bandwidth,
                     floor_damping=floor_damping)


def _checked_request(robot, method, *, kp, kd, alpha, eq45, min_bandwidth, floor_damping):
    """tune's arguments checked: (rule, given gain, alpha, min_bandwidth, floor_damping)."""
    if isinstance(method, (bool, np.bool_)) or method not in _RULES:  # True == 1 is not a method
        raise InputError(f"unknown method {method!r}; choose 1, 2, 3 or 4 (Table 2)")
    rule = _RULES[method]
    given = _given_gain(robot, method, rule, kp, kd)
    alpha = finite_number(alpha, "alpha")
    min_bandwidth = finite_number(min_bandwidth, "min_bandwidth")
    floor_damping = finite_number(floor_damping, "floor_damping")
    if alpha <= 0:
        raise InputError(f"alpha must be > 0 (Method 4 asks for alpha > 1), got {alpha}")
    if min_bandwidth < 0:
        raise InputError(f"min_bandwidth must be >= 0 rad/s (0 disables the floor), got {min_bandwidth:g}")
    if floor_damping <= 0:
        raise InputError(f"floor_damping must be > 0 (a damping ratio, 1 = critical), got {floor_damping:g}")
    if method == 4 and alpha <= 1:
        warnings.warn(
            PdgWarning(f"alpha = {alpha} <= 1: below Method 4's condition alpha > 1 (eq. 41)"),
            stacklevel=3,  # the caller of tune / check_tuning
        )
    if eq45 and method != 1:
        raise TuningError(f"eq45 applies to Method 1 only, not Method {method}")
    return rule, given, alpha, min_bandwidth, floor_damping


def _given_gain(robot, method: int, rule: _Rule, kp, kd) -> NDArray | None:
    """The user's gain vector the rule needs (validated), refusing the ones it derives."""
    offered = {"kp": kp, "kd": kd}
    for name, value in offered.items():
        if value is not None and name != rule.given:
            raise TuningError(
                f"Method {method} derives {name} itself; drop --{name}"
                + (f" (Method {'1' if name == 'kp' else '2'} takes a given {name})" if method in (3, 4) else "")
            )
    if rule.given is None:
        return None
    value = offered[rule.given]
    if value is None:
        count = len(robot.actuated_joints)
        example = " ".join(["1.0"] * count)
        raise TuningError(
            f"Method {method} needs {rule.given}: pass --{rule.given} with {count} values, "
            f"e.g. --{rule.given} {example}"
        )
    return positive_vector(robot, value, f"--{rule.given}")


def _apply_floor(
    kp: NDArray,
    kd: NDArray,
    b: DynamicsBounds,
    omega: float,
    zeta: float,
    names: Sequence[str],
) -> tuple[NDArray, NDArray, tuple[str, ...], Condition]:
    """Raise joints below the bandwidth floor (see the module docstring)."""
    kp_floor = omega**2 * b.inertia_max
    low = kp < kp_floor
    floored = tuple(name for name, f in zip(names, low) if f)
    rule_kp = kp
    kp, kd = kp.copy(), kd.copy()
    kp[low] = kp_floor[low]
    kd[low] = 2.0 * zeta * omega * b.inertia_max[low]
    if floored:
        warnings.warn(
            PdgWarning(
                f"joint(s) {', '.join(floored)}: the rule gives kp below the bandwidth floor "
                f"({omega:.3g} rad/s at the worst-case inertia; the rule's kp there <= {rule_kp[low].max():.2g}); "
                f"using kp = omega^2 I, kd = 2 zeta omega I (zeta = {zeta:g}); "
                "set min_bandwidth / --min-bandwidth to change it"
            ),
            stacklevel=3,
        )
        detail = (
            f"floored: {', '.join(floored)} (kp = omega^2 max M_ii, kd = 2 zeta omega max M_ii, "
            f"omega = {omega:.4g} rad/s, zeta = {zeta:g})"
        )
    else:
        detail = f"no joint below the floor omega = {omega:.4g} rad/s" if omega > 0 else "floor disabled"
    note = Condition("rule gives kp_i >= omega^2 max M_ii on every joint (bandwidth floor)", not floored, detail)
    return kp, kd, floored, note
