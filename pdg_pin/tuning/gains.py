"""Tuning a robot with one of the paper's rules: :func:`tune` -> :class:`Gains`.

The rules are objects (:mod:`pdg_pin.tuning.rules`): ``tune(robot, Method4(alpha=1.2))``. The
int form ``tune(robot, 4, alpha=1.2)`` stays as a convenience that builds the object
(:func:`pdg_pin.tuning.rules.rule_for`).
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from .._frozen import ReadOnlyArrays
from ..bounds.compute import DynamicsBounds, compute_bounds
from ..exceptions import InputError, PdgWarning
from ..model.robot import Robot, robot_argument
from ..validation import instance_argument, positive_vector, shown, shown_names
from .rules import (
    DEFAULT_ALPHA,
    DEFAULT_FLOOR_DAMPING,
    DEFAULT_MIN_BANDWIDTH,
    METHODS,
    Condition,
    Manual,
    Method4,
    Rule,
    positivity,
    rule_for,
)

__all__ = ["DEFAULT_ALPHA", "DEFAULT_FLOOR_DAMPING", "DEFAULT_MIN_BANDWIDTH", "METHODS", "Condition", "Gains", "tune"]


@dataclass(frozen=True, eq=False)
class Gains(ReadOnlyArrays):
    """Diagonal PD gains and how they were obtained.

    Attributes:
        kp: proportional gains, shape (n,) [N m/rad or N/m].
        kd: derivative gains, shape (n,) [N m s/rad or N s/m].
        rule: the rule that gave them (:mod:`pdg_pin.tuning.rules`).
        conditions: the rule's stability conditions, evaluated.
        joint_names: the joints the gains are for.
        floored: joints whose gains come from the bandwidth floor.
        notes: what the rule did besides its formula (the bandwidth floor: which joints
            it raised, and how), not conditions: nothing in them failed.
        max_control_period: the longest control period [s] at which these gains' sampled
            loop, linearised at the worst-case inertia over the joint box, is stable, when
            it was computed where the robot was at hand (:func:`pdg_pin.read_gains` fills
            it); None from :func:`tune` (the tuning sits below the drives) and
            :meth:`manual`. :func:`pdg_pin.drives.max_control_period` computes it for any gains.
            A value given for other kp or kd (``dataclasses.replace``) reads as None.
    """

    kp: NDArray[np.float64]
    kd: NDArray[np.float64]
    rule: Rule
    conditions: tuple[Condition, ...]
    joint_names: tuple[str, ...]
    floored: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()
    #: the recorded control-period limit and the digest of the kp, kd it is for (keyword-only:
    #: :meth:`with_control_period` sets it, :attr:`max_control_period` reads it)
    period_limit: tuple[float, bytes] | None = field(default=None, repr=False, kw_only=True)

    @property
    def max_control_period(self) -> float | None:
        """The recorded control-period limit [s] of these kp and kd, or None (see the
        class docstring: :func:`pdg_pin.drives.max_control_period` computes it)."""
        if self.period_limit is None or self.period_limit[1] != _gains_digest(self.kp, self.kd):
            return None
        return float(self.period_limit[0])

    def with_control_period(self, value: float) -> Gains:
        """These gains with ``value`` [s] recorded as their :attr:`max_control_period`."""
        return dataclasses.replace(self, period_limit=(float(value), _gains_digest(self.kp, self.kd)))

    @property
    def method(self) -> int | None:
        """Table 2's method number, None for gains given by hand."""
        return self.rule.method

    @property
    def equation(self) -> str:
        """The paper's equation of the rule, e.g. ``"eq. (41)"`` (``"manual"`` by hand)."""
        return self.rule.equation

    @property
    def alpha(self) -> float | None:
        """Method 4's factor (None for other rules)."""
        return self.rule.alpha if isinstance(self.rule, Method4) else None

    @classmethod
    def manual(
        cls,
        kp: Sequence[float] | NDArray[np.float64],
        kd: Sequence[float] | NDArray[np.float64],
        joint_names: Sequence[str],
    ) -> Gains:
        """Gains chosen by hand, checked for positivity only (copies of kp and kd are kept)."""
        rule = Manual(kp, kd)
        kp_a, kd_a = np.array(rule.kp, dtype=float), np.array(rule.kd, dtype=float)
        names = () if isinstance(joint_names, (str, bytes)) else tuple(joint_names)
        if not names or not all(isinstance(n, str) for n in names):  # "ab" is not the joints ("a", "b")
            raise InputError(
                f"{{parameter}} must be a sequence of joint names (str), got {shown(joint_names)}",
                parameter="joint_names",
            )
        if len(names) != kp_a.size or kd_a.size != kp_a.size:
            raise InputError(
                f"{{parameter}}: kp has {kp_a.size} values, kd {kd_a.size}, joint_names "
                f"{len(names)}; give one of each per joint",
                parameter="joint_names",
            )
        return cls(kp_a, kd_a, rule, (positivity(kp_a, kd_a),), names)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: the keys of ``pdg tune --json``."""
        return {
            "method": self.method,
            "equation": self.equation,
            "kp": self.kp.tolist(),
            "kd": self.kd.tolist(),
            "alpha": self.alpha,
            "floored": list(self.floored),
            "notes": list(self.notes),
            "joint_names": list(self.joint_names),
            "options": self.rule.options(),
            "conditions": [c.to_dict() for c in self.conditions],
        }


def tune(
    robot: Robot,
    rule: Rule | int,
    *,
    bounds: DynamicsBounds | None = None,
    kp: Sequence[float] | NDArray[np.float64] | None = None,
    kd: Sequence[float] | NDArray[np.float64] | None = None,
    alpha: float = DEFAULT_ALPHA,
    eq45: bool = False,
    per_joint: bool | None = None,
    min_bandwidth: float = DEFAULT_MIN_BANDWIDTH,
    floor_damping: float = DEFAULT_FLOOR_DAMPING,
    certified: bool = False,
) -> Gains:
    """Tune PD+G gains of ``robot`` with ``rule``.

    Args:
        robot: a :class:`pdg_pin.model.robot.Robot`.
        rule: a rule object (``Method1(kp)``, ``Method2(kd)``, ``Method3()``,
            ``Method4(alpha=1.2)``, ``Manual(kp, kd)``), or Table 2's method number 1-4
            with the options below.
        bounds: the robot's bounds; computed with default settings (what the rule needs)
            when None.
        kp, kd, alpha, eq45, per_joint, min_bandwidth, floor_damping, certified: the int
            form's options (see :func:`pdg_pin.tuning.rules.rule_for`); refused with a rule object.

    Returns:
        the :class:`Gains` (their control-period limit:
        :func:`pdg_pin.drives.max_control_period` ``(robot, gains)``).

    Raises:
        TuningError: a gain the rule needs is missing, or one it derives is given.
        InputError: a vector of the wrong length or non-finite, a non-positive gain,
            alpha <= 0, a negative bandwidth or damping, bounds of other joints.
    """
    robot_argument(robot)
    if bounds is not None:
        instance_argument(bounds, DynamicsBounds, "bounds", "a DynamicsBounds (from compute_bounds(robot)) or None")
    if isinstance(rule, (int, np.integer)) or isinstance(rule, bool):
        rule = rule_for(
            cast(int, rule),
            kp=kp,
            kd=kd,
            alpha=alpha,
            eq45=eq45,
            per_joint=per_joint,
            min_bandwidth=min_bandwidth,
            floor_damping=floor_damping,
            certified=certified,
            robot=robot,
        )
    elif (
        any(v is not None for v in (kp, kd, per_joint))
        or eq45
        or certified
        or alpha != DEFAULT_ALPHA
        or min_bandwidth != DEFAULT_MIN_BANDWIDTH
        or floor_damping != DEFAULT_FLOOR_DAMPING
    ):
        raise InputError(
            "a rule object carries its own options; give them to the rule, e.g. Method4(alpha=2.0)", parameter="rule"
        )
    elif not isinstance(rule, Rule):
        raise InputError(
            f"unknown {{parameter}} {rule!r}; give Method1(kp), Method2(kd), Method3(), Method4() or "
            "Manual(kp, kd), or a method number 1-4",
            parameter="rule",
        )
    rule.check(robot)
    if isinstance(rule, Method4) and rule.alpha <= 1:
        warnings.warn(
            PdgWarning(f"alpha = {rule.alpha} <= 1: below Method 4's condition alpha > 1 (eq. 41)"), stacklevel=2
        )
    if rule.needs and bounds is None:  # only what the rule reads
        bounds = compute_bounds(robot, quantities=rule.needs - {"certificate"}, certify="certificate" in rule.needs)
    if bounds is not None and tuple(bounds.joint_names) != tuple(robot.joint_names):
        raise InputError(
            f"the {{parameter}} are for joints ({', '.join(bounds.joint_names)}) of {bounds.robot} but {robot.name} "
            f"tunes ({', '.join(robot.joint_names)}); compute them with compute_bounds(robot)",
            parameter="bounds",
        )
    derived = rule.derive(robot, bounds)
    for gain, values in (("kp", derived.kp), ("kd", derived.kd)):
        bad = [name for name, v in zip(robot.joint_names, values) if not np.isfinite(v)]
        if bad:
            raise InputError(
                f"{gain} overflows on joint(s) {', '.join(bad)}: the rule's inputs are too large "
                "(the given gains, alpha or the bandwidth floor); give realistic values",
                parameter="rule",
                joint=bad[0],
            )
    return Gains(
        kp=derived.kp,
        kd=derived.kd,
        rule=rule,
        conditions=derived.conditions,
        joint_names=tuple(robot.joint_names),
        floored=derived.floored,
        notes=derived.notes,
    )


def _gains_digest(kp: NDArray[np.float64], kd: NDArray[np.float64]) -> bytes:
    """kp and kd as bytes: what a recorded control-period limit belongs to."""
    return np.asarray(kp, dtype=float).tobytes() + np.asarray(kd, dtype=float).tobytes()


def gain_vectors(
    robot: Robot, gains: Gains, *, positive: bool = True
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(kp, kd) of ``gains`` given for ``robot``, shapes (n,): one finite number per tuned
    joint, for the robot's joints (when the gains name theirs), strictly positive (eq. 21)
    unless ``positive`` is False (:func:`pdg_pin.analysis.gate.check` reports eq. 21 itself).

    Raises:
        InputError: not a Gains, gains of other joints, a wrong length, a non-finite or
            (``positive``) non-positive gain.
    """
    instance_argument(gains, Gains, "gains", "a Gains (from tune(...) or Gains.manual(kp, kd, joint_names))")
    if gains.joint_names and tuple(gains.joint_names) != tuple(robot.joint_names):
        raise InputError(
            f"the gains are for joints ({shown_names(gains.joint_names, quote=False)}) but {robot.name} tunes "
            f"({shown_names(robot.joint_names, quote=False)}); tune for this robot or give "
            "Gains.manual(kp, kd, robot.joint_names)",
            parameter="gains",
            expected=tuple(robot.joint_names),
            got=tuple(gains.joint_names),
        )
    if positive:
        return positive_vector(robot, gains.kp, "kp"), positive_vector(robot, gains.kd, "kd")
    return robot.vector(gains.kp, "kp"), robot.vector(gains.kd, "kd")
