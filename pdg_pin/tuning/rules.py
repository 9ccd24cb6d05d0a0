"""The paper's four tuning rules (Table 2) as objects, each with its stability conditions.

========  =========================================  ==========================
rule      kp_i                                       kd_i
========  =========================================  ==========================
Method1   given                                      sqrt(kp_i) (1/2 + k_c + 3 beta)  eq. (29)
                                                     or sqrt(kp_i) (``variant="eq45"``) eq. (45)
Method2   kd_i^2 / 2                                 given                            eq. (30)
Method3   k_gi                                       kp_i / 4                         eq. (40)
Method4   alpha k_gi (alpha > 1, paper: 1.2)         kp_i / 4                         eq. (41)
Manual    given                                      given
========  =========================================  ==========================

Table 2 prints Method 1's square root over the whole product; eq. (29) (the root of kp
only) is the form that reproduces Table 3 (docs/paper.md). Methods 3 and 4 use k_gi per
joint, or one gain k_g for every joint (``sharing="uniform"``, the paper's choice for
parallel mechanisms); with ``certified=True`` they use the certified upper bounds
(``DynamicsBounds.k_gi_upper``), so that ``kp_i > k_gi`` is guaranteed, not estimated.

**Bandwidth floor (not in the paper).** A joint whose gravity torque never depends on the
configuration (a vertical base axis, the last wrist joints) has k_gi ~ 0, and Methods 3/4
would give it kp ~ 0: no position control at all. Methods 3/4 therefore never give a joint
less than a minimum closed-loop bandwidth ``omega`` [rad/s] with its worst-case inertia
I_i = max_q M_ii(q): where ``kp_i < omega^2 I_i`` the joint gets ``kp_i = omega^2 I_i`` and
``kd_i = 2 zeta omega I_i`` (damping ratio ``zeta`` at the worst-case inertia, critically
damped by default), with a warning, the joints in ``Gains.floored`` and a line in
``Gains.notes``: a floor applied is what the rule did, not a condition that failed, so it is
not among ``Gains.conditions``. Since
omega^2 I_i > k_gi there, ``kp_i >= k_gi`` still holds. The default ``omega = pi`` rad/s
(0.5 Hz) is below every joint of the paper's arms (the slowest, planar6's joint 1, has
sqrt(k_g1 / I_1) = 5.5 rad/s), so Tables 3 and 5 are unchanged. ``BandwidthFloor(0)``
switches the floor off.

A rule object checks its own numbers when it is made (finite, positive, in range) and its
vectors against a robot with :meth:`Rule.check` (one value per tuned joint), before any
bound is computed: a front end can refuse a bad request at once.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal, Protocol, cast, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from ..bounds.compute import DynamicsBounds
from ..exceptions import InputError, PdgWarning, TuningError
from ..model.robot import Robot
from ..validation import finite_number, positive_values, positive_vector
from .conditions import Condition, eq29_factor, gravity_conditions, lyapunov_v2, positivity, required

#: Method 4's alpha in the paper (Sections IV-A and IV-B).
DEFAULT_ALPHA = 1.2
#: Default bandwidth floor [rad/s] (see the module docstring for why pi).
DEFAULT_MIN_BANDWIDTH = math.pi
#: Default damping ratio of floored joints, at their worst-case inertia.
DEFAULT_FLOOR_DAMPING = 1.0

Sharing = Literal["per_joint", "uniform"]
SHARINGS = ("per_joint", "uniform")
Vector = Sequence[float] | NDArray[np.float64]


@dataclass(frozen=True)
class Derived:
    """What a rule gives on one robot: the gains and their conditions."""

    kp: NDArray[np.float64]
    kd: NDArray[np.float64]
    conditions: tuple[Condition, ...]
    floored: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()


@runtime_checkable
class Rule(Protocol):
    """A tuning rule: Table 2's Methods 1-4 or gains given by hand (``isinstance(x, Rule)``
    checks that ``x`` has the members below)."""

    #: the paper's method number, None for gains given by hand.
    method: ClassVar[int | None]

    @property
    def equation(self) -> str:
        """The paper's equation of the rule, e.g. ``"eq. (41)"``."""
        ...

    @property
    def needs(self) -> frozenset[str]:
        """The DynamicsBounds quantities the rule reads (empty: none)."""
        ...

    def check(self, robot: Robot) -> None:
        """Raise InputError when a given vector does not fit ``robot``'s tuned joints."""
        ...

    def derive(self, robot: Robot, bounds: DynamicsBounds | None) -> Derived:
        """The gains on ``robot`` from ``bounds`` (checked and computed by :func:`tune`)."""
        ...

    def options(self) -> dict[str, Any]:
        """The rule's settings as JSON-ready values (for reports and exports)."""
        ...


def _gain(values: Vector, name: str) -> NDArray[np.float64]:
    return positive_values(values, name)


class _ValueEquality:
    """Equality by value for the rules that hold gain vectors: two rules are equal when they
    are of one kind with equal settings (``Method1([1, 2]) == Method1([1, 2])``, as
    ``Method3() == Method3()``), and equal rules hash alike."""

    def options(self) -> dict[str, Any]:
        raise NotImplementedError

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        assert isinstance(other, _ValueEquality)
        return self.options() == other.options()

    def __hash__(self) -> int:
        return hash((type(self).__name__, repr(self.options())))


# ----------------------------------------------------------------------------- the rules


@dataclass(frozen=True, eq=False)
class Method1(_ValueEquality):
    """Method 1: kp given, kd_i = sqrt(kp_i) (1/2 + k_c + 3 beta) (eq. 29), or
    kd_i = sqrt(kp_i) with ``variant="eq45"`` (when M and C are unknown, Section IV-B).

    Attributes:
        kp: proportional gains, shape (n,) [N m/rad or N/m], positive.
        variant: ``"eq29"`` or ``"eq45"``.
    """

    kp: Vector
    variant: Literal["eq29", "eq45"] = "eq29"
    method: ClassVar[int | None] = 1

    def __post_init__(self) -> None:
        object.__setattr__(self, "kp", _gain(self.kp, "kp"))  # a read-only copy, shape (n,)
        if self.variant not in ("eq29", "eq45"):
            raise InputError(f"{{parameter}} must be 'eq29' or 'eq45', got {self.variant!r}", parameter="variant")

    @property
    def equation(self) -> str:
        return "eq. (45)" if self.variant == "eq45" else "eq. (29)"

    @property
    def needs(self) -> frozenset[str]:
        return frozenset() if self.variant == "eq45" else frozenset({"k_c", "beta"})

    def check(self, robot: Robot) -> None:
        positive_vector(robot, self.kp, "kp")

    def derive(self, robot: Robot, bounds: DynamicsBounds | None) -> Derived:
        kp = positive_vector(robot, self.kp, "kp")
        factor = 1.0 if self.variant == "eq45" or bounds is None else eq29_factor(bounds)
        kd = np.sqrt(kp) * factor
        conditions = [positivity(kp, kd)] + (lyapunov_v2(kp, kd, bounds) if bounds and _has_v2(bounds) else [])
        return Derived(kp, kd, tuple(conditions))

    def options(self) -> dict[str, Any]:
        return {"kp": np.asarray(self.kp).tolist(), "variant": self.variant}


@dataclass(frozen=True, eq=False)
class Method2(_ValueEquality):
    """Method 2: kd given, kp_i = kd_i^2 / 2 (eq. 30).

    Attributes:
        kd: derivative gains, shape (n,) [N m s/rad or N s/m], positive.
    """

    kd: Vector
    method: ClassVar[int | None] = 2

    def __post_init__(self) -> None:
        object.__setattr__(self, "kd", _gain(self.kd, "kd"))  # a read-only copy, shape (n,)

    @property
    def equation(self) -> str:
        return "eq. (30)"

    @property
    def needs(self) -> frozenset[str]:
        return frozenset()

    def check(self, robot: Robot) -> None:
        positive_vector(robot, self.kd, "kd")

    def derive(self, robot: Robot, bounds: DynamicsBounds | None) -> Derived:
        kd = positive_vector(robot, self.kd, "kd")
        kp = kd**2 / 2.0
        conditions = [positivity(kp, kd)] + (lyapunov_v2(kp, kd, bounds) if bounds and _has_v2(bounds) else [])
        return Derived(kp, kd, tuple(conditions))

    def options(self) -> dict[str, Any]:
        return {"kd": np.asarray(self.kd).tolist()}


def _has_v2(bounds: DynamicsBounds | None) -> bool:
    """Whether eqs. 27-28 can be evaluated (they need k_c and beta)."""
    return bounds is not None and bounds.k_c is not None and bounds.beta is not None


@dataclass(frozen=True)
class BandwidthFloor:
    """The bandwidth floor of Methods 3/4 (module docstring).

    Attributes:
        omega: minimum closed-loop bandwidth [rad/s]; 0 switches the floor off.
        zeta: damping ratio of floored joints at their worst-case inertia.
    """

    omega: float = DEFAULT_MIN_BANDWIDTH
    zeta: float = DEFAULT_FLOOR_DAMPING

    def __post_init__(self) -> None:
        omega = finite_number(self.omega, "min_bandwidth")
        zeta = finite_number(self.zeta, "floor_damping")
        if omega < 0:
            raise InputError(
                f"{{parameter}} must be >= 0 rad/s (0 disables the floor), got {omega:g}",
                parameter="min_bandwidth",
                got=omega,
            )
        if zeta <= 0:
            raise InputError(
                f"{{parameter}} must be > 0 (a damping ratio, 1 = critical), got {zeta:g}",
                parameter="floor_damping",
                got=zeta,
            )
        object.__setattr__(self, "omega", omega)
        object.__setattr__(self, "zeta", zeta)

    def apply(
        self, kp: NDArray[np.float64], kd: NDArray[np.float64], inertia_max: NDArray[np.float64], names: Sequence[str]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], tuple[str, ...], str | None]:
        """Raise the joints below the floor: (kp, kd, floored joints, the note saying
        which, None when none is)."""
        omega, zeta = np.float64(self.omega), np.float64(self.zeta)  # overflow gives inf, reported by tune
        kp_floor = omega**2 * inertia_max
        low = kp < kp_floor
        floored = tuple(name for name, f in zip(names, low) if f)
        rule_kp = kp
        kp, kd = kp.copy(), kd.copy()
        kp[low] = kp_floor[low]
        kd[low] = 2.0 * zeta * omega * inertia_max[low]
        if floored:
            warnings.warn(
                PdgWarning(
                    f"joint(s) {', '.join(floored)}: the rule gives kp below the bandwidth floor "
                    f"({omega:.3g} rad/s at the worst-case inertia; the rule's kp there <= {rule_kp[low].max():.2g}); "
                    f"using kp = omega^2 I, kd = 2 zeta omega I (zeta = {zeta:g}); set the floor with "
                    "{min_bandwidth} to change it",
                    parameters=("min_bandwidth",),
                ),
                stacklevel=4,
            )
            note = (
                f"bandwidth floor applied on {', '.join(floored)}: kp = omega^2 max M_ii, kd = 2 zeta omega max M_ii "
                f"(omega = {omega:.4g} rad/s, zeta = {zeta:g}; the rule gave kp < omega^2 max M_ii there)"
            )
            return kp, kd, floored, note
        return kp, kd, floored, None


def _sharing(value: Any) -> Sharing | None:
    if value is not None and value not in SHARINGS:
        raise InputError(f"{{parameter}} must be 'per_joint', 'uniform' or None, got {value!r}", parameter="sharing")
    return cast("Sharing | None", value)


class _GravityRule:
    """Methods 3 and 4: kp_i = alpha k_gi (k_g with one gain for every joint), kd = kp / 4."""

    method: ClassVar[int | None]
    sharing: Sharing | None
    floor: BandwidthFloor
    certified: bool

    @property
    def factor(self) -> float:
        raise NotImplementedError

    @property
    def needs(self) -> frozenset[str]:
        return frozenset({"k_g", "inertia_max"} | ({"certificate"} if self.certified else set()))

    def check(self, robot: Robot) -> None:
        return None  # nothing per joint is given

    def shares(self, robot: Robot) -> bool:
        """One gain for every joint: asked for, or the default for a closed chain (the
        paper's choice for parallel mechanisms, Section V)."""
        return self.sharing == "uniform" or (self.sharing is None and robot.is_closed_chain)

    def derive(self, robot: Robot, bounds: DynamicsBounds | None) -> Derived:
        assert bounds is not None  # tune computes them: the rule needs them
        uniform = self.shares(robot)
        k_gi, k_g, name = bounds.k_gi, bounds.k_g, "k_gi"
        if self.certified:
            upper, upper_g = bounds.k_gi_upper, bounds.k_g_upper
            if upper is None or upper_g is None:
                raise TuningError(
                    "{parameter} gains need certified bounds, and these have no k_gi_upper or k_g_upper: compute "
                    "them with compute_bounds(robot, certify=True), or leave bounds=None and tune computes them",
                    parameter="certified",
                )
            k_gi, k_g, name = upper, upper_g, "k_gi_upper"
        kg = np.full(bounds.n, required(k_g, "k_g")) if uniform else np.asarray(_required_array(k_gi), float).copy()
        bound = ("k_g_upper" if self.certified else "k_g") if uniform else name
        with np.errstate(over="ignore", invalid="ignore"):  # overflow is reported by tune
            kp = self.factor * kg
            kd = kp / 4.0
            kp, kd, floored, note = self.floor.apply(kp, kd, _required_array(bounds.inertia_max), robot.joint_names)
        conditions = (positivity(kp, kd), *gravity_conditions(kp, kd, kg, bound))
        return Derived(kp, kd, conditions, floored, () if note is None else (note,))

    def _shared_options(self) -> dict[str, Any]:
        return {
            "sharing": self.sharing,
            "min_bandwidth": self.floor.omega,
            "floor_damping": self.floor.zeta,
            "certified": self.certified,
        }


def _required_array(value: NDArray[np.float64] | None) -> NDArray[np.float64]:
    if value is None:
        raise TuningError(
            "the bounds were computed without k_gi or inertia_max, which Methods 3/4 need; "
            "compute them with those quantities",
            parameter="bounds",
        )
    return value


@dataclass(frozen=True)
class Method3(_GravityRule):
    """Method 3: kp_i = k_gi, kd_i = kp_i / 4 (eq. 40); on the boundary of its own
    strict condition kp_i > k_gi.

    Attributes:
        sharing: ``"per_joint"`` (k_gi), ``"uniform"`` (one gain k_g), or None: per joint
            for an open chain, uniform for a closed chain.
        floor: the bandwidth floor.
        certified: use the certified upper bounds k_gi_upper / k_g_upper.
    """

    sharing: Sharing | None = None
    floor: BandwidthFloor = field(default_factory=BandwidthFloor)
    certified: bool = False
    method: ClassVar[int | None] = 3

    def __post_init__(self) -> None:
        _sharing(self.sharing)

    @property
    def equation(self) -> str:
        return "eq. (40)"

    @property
    def factor(self) -> float:
        return 1.0

    def options(self) -> dict[str, Any]:
        return self._shared_options()


@dataclass(frozen=True)
class Method4(_GravityRule):
    """Method 4: kp_i = alpha k_gi, kd_i = kp_i / 4 (eq. 41), alpha > 1 (paper: 1.2).

    Attributes:
        alpha: the factor on k_gi (> 0; the rule's condition asks for > 1: tune warns).
        sharing, floor, certified: as :class:`Method3`.
    """

    alpha: float = DEFAULT_ALPHA
    sharing: Sharing | None = None
    floor: BandwidthFloor = field(default_factory=BandwidthFloor)
    certified: bool = False
    method: ClassVar[int | None] = 4

    def __post_init__(self) -> None:
        alpha = finite_number(self.alpha, "alpha")
        if alpha <= 0:
            raise InputError(
                f"{{parameter}} must be > 0 (Method 4 asks for alpha > 1), got {alpha}", parameter="alpha", got=alpha
            )
        object.__setattr__(self, "alpha", alpha)
        _sharing(self.sharing)

    @property
    def equation(self) -> str:
        return "eq. (41)"

    @property
    def factor(self) -> float:
        return self.alpha

    def options(self) -> dict[str, Any]:
        return {"alpha": self.alpha, **self._shared_options()}


@dataclass(frozen=True, eq=False)
class Manual(_ValueEquality):
    """Gains given by hand (checked for positivity only).

    Attributes:
        kp, kd: shape (n,), positive.
    """

    kp: Vector
    kd: Vector
    method: ClassVar[int | None] = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "kp", _gain(self.kp, "kp"))
        object.__setattr__(self, "kd", _gain(self.kd, "kd"))

    @property
    def equation(self) -> str:
        return "manual"

    @property
    def needs(self) -> frozenset[str]:
        return frozenset()

    def check(self, robot: Robot) -> None:
        positive_vector(robot, self.kp, "kp")
        positive_vector(robot, self.kd, "kd")

    def derive(self, robot: Robot, bounds: DynamicsBounds | None) -> Derived:
        kp, kd = positive_vector(robot, self.kp, "kp"), positive_vector(robot, self.kd, "kd")
        return Derived(kp, kd, (positivity(kp, kd),))

    def options(self) -> dict[str, Any]:
        return {"kp": np.asarray(self.kp).tolist(), "kd": np.asarray(self.kd).tolist()}


METHODS = (1, 2, 3, 4)


def rule_for(
    method: int,
    *,
    kp: Vector | None = None,
    kd: Vector | None = None,
    alpha: float = DEFAULT_ALPHA,
    eq45: bool = False,
    per_joint: bool | None = None,
    min_bandwidth: float = DEFAULT_MIN_BANDWIDTH,
    floor_damping: float = DEFAULT_FLOOR_DAMPING,
    certified: bool = False,
    robot: Robot | None = None,
) -> Rule:
    """The rule object of Table 2's ``method`` with the options of the int form of
    :func:`pdg_pin.tuning.gains.tune` (``per_joint``: True/False/None for sharing).

    Raises:
        InputError: an unknown method or a bad option value.
        TuningError: a gain the rule needs is missing, or one it derives is given, or
            ``eq45`` on another method. With ``robot``, the given vector is checked against
            its tuned joints (the message names them) and the example has the right length.
    """
    if isinstance(method, (bool, np.bool_)) or method not in METHODS:  # True == 1 is not a method
        raise InputError(
            f"unknown {{parameter}} {method!r}; choose 1, 2, 3 or 4 (Table 2)", parameter="method", got=method
        )
    method = int(method)
    for flag, given_flag in (("per_joint", per_joint), ("eq45", eq45), ("certified", certified)):
        if given_flag is not None and not isinstance(given_flag, (bool, np.bool_)):  # "no" is truthy
            raise InputError(f"{{parameter}} must be True or False, got {given_flag!r}", parameter=flag, got=given_flag)
    given = {1: "kp", 2: "kd"}.get(method)
    for name, value in (("kp", kp), ("kd", kd)):
        if value is not None and name != given:
            hint = f" (Method {'1' if name == 'kp' else '2'} takes a given {name})" if method in (3, 4) else ""
            raise TuningError(f"Method {method} derives {name} itself; drop {{parameter}}{hint}", parameter=name)
    if eq45 and method != 1:
        raise TuningError(f"eq45 applies to Method 1 only, not Method {method}", parameter="eq45")
    n = robot.n if robot is not None else None
    if given is not None and (kp if given == "kp" else kd) is None:
        what = "the proportional gains" if given == "kp" else "the derivative gains"
        count = f"{n} values" if n else "one value per joint"
        example = f" (e.g. {' '.join(['1.0'] * n)})" if n else ""
        raise TuningError(
            f"Method {method} needs {given}, {what}: give {{parameter}} with {count}{example}", parameter=given
        )
    vector = kp if given == "kp" else kd
    if robot is not None and given is not None and vector is not None:
        positive_vector(robot, vector, given)
    if method == 1:
        assert kp is not None
        return Method1(kp, "eq45" if eq45 else "eq29")
    if method == 2:
        assert kd is not None
        return Method2(kd)
    sharing: Sharing | None = None if per_joint is None else ("per_joint" if per_joint else "uniform")
    floor = BandwidthFloor(min_bandwidth, floor_damping)
    if method == 3:
        return Method3(sharing, floor, bool(certified))
    return Method4(alpha, sharing, floor, bool(certified))


def rule_from_record(
    method: int | None, options: dict[str, Any] | None, *, kp: Vector, kd: Vector, alpha: float | None = None
) -> Rule:
    """The rule a record of gains names (``Gains.to_dict()``: its ``method`` and
    ``options``; an older record without options gives the method's defaults and its
    ``alpha``): the inverse of :meth:`Rule.options` for reading gains back, built by
    :func:`rule_for` like every other rule of a method number."""
    opts = dict(options or {})
    if method is None or method == 0:
        return Manual(kp, kd)
    if method not in METHODS:
        raise InputError(f"unknown {{parameter}} {method!r} in the record; 1-4 or none", parameter="method")
    variant = opts.get("variant", "eq29")
    if variant not in ("eq29", "eq45"):
        raise InputError(f"{{parameter}} must be 'eq29' or 'eq45', got {variant!r}", parameter="variant")
    sharing = _sharing(opts.get("sharing"))
    return rule_for(
        int(method),
        kp=opts.get("kp", kp) if method == 1 else None,
        kd=opts.get("kd", kd) if method == 2 else None,
        alpha=opts.get("alpha", alpha if alpha is not None else DEFAULT_ALPHA),
        eq45=variant == "eq45",
        per_joint=None if sharing is None else sharing == "per_joint",
        min_bandwidth=opts.get("min_bandwidth", DEFAULT_MIN_BANDWIDTH),
        floor_damping=opts.get("floor_damping", DEFAULT_FLOOR_DAMPING),
        certified=bool(opts.get("certified", False)),
    )
