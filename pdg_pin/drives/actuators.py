"""What a robot's actuators can give: effort limits, the gravity load, and the step gains
can take within them.

- :func:`effort_limits`: the limit per tuned joint [N m or N], from the URDF's
  ``<limit effort>`` (:attr:`pdg_pin.model.robot.Robot.effort_limit`) or given; ``inf`` where a
  joint has none (no limit, or 0: URDF writers put 0 for "not specified").
- :func:`gravity_load`: ``max |G_i(x)|`` over the joint box, per joint: what the actuator
  of joint i must give just to hold the arm still somewhere in the box.
- :func:`max_step`: the largest step from rest each joint can be asked for without the
  initial torque exceeding its limit, whatever the start in the box.
- :func:`drive_limits` -> :class:`DriveLimits`: the three with the gains'
  ``max_control_period``, what the drives and the controller's rate allow (the drive keys
  of ``pdg tune --json``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._frozen import ReadOnlyArrays
from ..exceptions import InputError
from ..kernels.sampling import local_minimum, uniform_samples
from ..model.robot import Robot
from ..tuning.gains import Gains
from ..validation import count
from .control_rate import max_control_period

__all__ = ["DriveLimits", "GravityLoad", "drive_limits", "effort_limits", "gravity_load", "max_step"]

#: Random configurations of :func:`gravity_load`: |G_i| is smooth and has few maxima on
#: an arm (a link horizontal), so 2048 samples put a start in every basin of the arms
#: shipped and tried (ur5, planar6); the L-BFGS-B refinement then reaches the maximum.
DEFAULT_LOAD_SAMPLES = 2048
#: Samples refined per joint by L-BFGS-B (the best ones).
_LOAD_STARTS = 3


def effort_limits(
    robot: Robot, effort_limit: Sequence[float] | NDArray[np.float64] | None = None
) -> NDArray[np.float64]:
    """The effort limit per tuned joint [N m or N], shape (n,), ``inf`` where unlimited.

    Args:
        robot: a :class:`pdg_pin.model.robot.Robot`.
        effort_limit: one value per tuned joint overriding the URDF's (0 or inf: no
            limit), or None for the URDF's ``<limit effort>``.

    Raises:
        InputError: not one value per tuned joint, NaN, or negative.
    """
    if effort_limit is None:
        values = np.array(robot.effort_limit, dtype=float)
    else:
        try:
            values = np.array(effort_limit, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise InputError("{parameter} must be numbers, one per joint", parameter="effort_limit") from None
        if values.shape != (robot.n,):
            raise InputError(
                f"{{parameter}} has {values.size} value(s) but {robot.name} tunes {robot.n} joint(s) "
                f"({', '.join(robot.joint_names)}); give one per joint (0 for none)",
                parameter="effort_limit",
                expected=robot.n,
                got=values.size,
            )
        bad = [name for name, v in zip(robot.joint_names, values) if math.isnan(v) or v < 0]
        if bad:
            raise InputError(
                f"{{parameter}} must be >= 0 on every joint (0: no limit); {', '.join(bad)} got "
                + ", ".join(f"{v:g}" for v in values if math.isnan(v) or v < 0),
                parameter="effort_limit",
                joint=bad[0],
            )
    return np.where(np.isfinite(values) & (values > 0), values, np.inf)


@dataclass(frozen=True, eq=False)
class GravityLoad(ReadOnlyArrays):
    """``max |G_i(x)|`` over the joint box, per tuned joint (a sampled + refined estimate,
    a lower estimate of the maximum like every bound of :func:`pdg_pin.compute_bounds`).

    Attributes:
        load: max |G_i| per joint [N m or N], shape (n,).
        where: the joint coordinates where each was reached, shape (n, n) (row i).
        samples: random configurations evaluated.
        seed: seed of the random generator.
    """

    load: NDArray[np.float64]
    where: NDArray[np.float64]
    samples: int
    seed: int


def gravity_load(robot: Robot, *, samples: int = DEFAULT_LOAD_SAMPLES, seed: int = 0) -> GravityLoad:
    """``max_x |G_i(x)|`` over the box of the bounds (joint limits; a full turn on periodic
    joints), per joint: uniform samples, the best few refined by L-BFGS-B."""
    samples = count(samples, "samples", high=1_000_000)
    mech = robot.mechanism
    lower, upper = np.asarray(mech.lower, float), np.asarray(mech.upper, float)
    xs = uniform_samples(lower, upper, samples, seed)
    values = np.abs(np.array([mech.gravity(x) for x in xs]))  # (samples, n)
    load = values.max(axis=0)
    where = xs[values.argmax(axis=0)].copy()
    for i in range(robot.n):
        if load[i] == 0.0:
            continue
        for start in np.argsort(-values[:, i])[:_LOAD_STARTS]:

            def objective(x: NDArray[np.float64], i: int = i) -> float:
                return -abs(float(mech.gravity(x)[i]))

            x = local_minimum(objective, xs[start], lower, upper, mech.periodic)
            value = abs(float(mech.gravity(x)[i]))
            if value > load[i]:
                load[i], where[i] = value, x
    return GravityLoad(load=load, where=where, samples=samples, seed=int(seed))


def max_step(
    robot: Robot,
    gains: Gains,
    *,
    effort_limit: Sequence[float] | NDArray[np.float64] | None = None,
    load: GravityLoad | None = None,
) -> NDArray[np.float64]:
    """The largest step per joint the gains can take within the effort limit [rad or m].

    At the start of a step from rest (``xdot = 0``) the PD+G law asks joint i for
    ``tau_i = kp_i s_i + G_i(x_0)`` with ``s_i = x_d,i - x_0,i`` the step. Over every
    start in the joint box this stays within the limit when

        kp_i |s_i| + max_x |G_i(x)| <= effort_limit_i,

    so ``max_step_i = (effort_limit_i - max_x |G_i(x)|) / kp_i``: the largest step that
    does not saturate joint i at once, whatever the start (0 where the gravity load alone
    reaches the limit somewhere in the box; ``inf`` where the joint is unlimited). It is
    a necessary condition, not a sufficient one: later in the motion the coupling of the
    other joints (their accelerations through M, the Coriolis terms) can ask for more,
    and a larger step can still fit from a start where G_i is smaller. Steps beyond it
    need a ramp (:func:`pdg_pin.analysis.ramp.shortest_ramp`).

    Args:
        robot: a :class:`pdg_pin.model.robot.Robot`.
        gains: its :class:`pdg_pin.tuning.gains.Gains`.
        effort_limit: as :func:`effort_limits` (None: the URDF's).
        load: the robot's :func:`gravity_load` (computed when None).

    Returns:
        shape (n,) [rad or m], ``inf`` where unlimited.
    """
    limits = effort_limits(robot, effort_limit)
    kp = np.asarray(gains.kp, dtype=float)
    if kp.shape != (robot.n,):
        raise InputError(f"the gains have {kp.size} joints but {robot.name} tunes {robot.n}", parameter="gains")
    g = (load if load is not None else gravity_load(robot)).load
    with np.errstate(invalid="ignore"):
        step = np.maximum(limits - g, 0.0) / kp
    return np.where(np.isfinite(limits), step, np.inf)


@dataclass(frozen=True, eq=False)
class DriveLimits(ReadOnlyArrays):
    """What the drives and the controller's rate allow a set of gains: :func:`drive_limits`.

    Attributes:
        joint_names: the n tuned joints.
        effort_limit: the limit per joint [N m or N], shape (n,), inf where unlimited.
        gravity_load: max |G_i| over the joint box (:func:`gravity_load`).
        max_step: the largest step from rest per joint [rad or m], shape (n,), inf where
            unlimited (:func:`max_step`).
        max_control_period: :func:`pdg_pin.drives.control_rate.max_control_period` of the gains [s].
    """

    joint_names: tuple[str, ...]
    effort_limit: NDArray[np.float64]
    gravity_load: GravityLoad
    max_step: NDArray[np.float64]
    max_control_period: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``effort_limit``, ``gravity_load``, ``max_step`` (null where
        unlimited) and ``max_control_period``, as ``pdg tune --json`` has them."""
        return {
            "effort_limit": [_finite_or_none(v) for v in self.effort_limit],
            "gravity_load": self.gravity_load.load.tolist(),
            "max_step": [_finite_or_none(v) for v in self.max_step],
            "max_control_period": self.max_control_period,
        }


def drive_limits(
    robot: Robot, gains: Gains, *, effort_limit: Sequence[float] | NDArray[np.float64] | None = None, seed: int = 0
) -> DriveLimits:
    """The effort limits, the gravity load, :func:`max_step` and the control-period limit
    of ``gains`` on ``robot``.

    Args:
        robot: a :class:`pdg_pin.model.robot.Robot`.
        gains: its :class:`pdg_pin.tuning.gains.Gains`.
        effort_limit: as :func:`effort_limits` (None: the URDF's).
        seed: seed of :func:`gravity_load`, and of
            :func:`pdg_pin.drives.control_rate.max_control_period` for gains that have no
            recorded limit (tuned, or :meth:`pdg_pin.tuning.gains.Gains.manual`).

    Raises:
        InputError: as :func:`effort_limits`; gains of another size.
    """
    limits = effort_limits(robot, effort_limit)
    load = gravity_load(robot, seed=seed)
    steps = max_step(robot, gains, effort_limit=limits, load=load)
    period = gains.max_control_period
    if period is None:
        period = max_control_period(robot, gains, seed=seed)
    return DriveLimits(
        joint_names=tuple(robot.joint_names),
        effort_limit=limits,
        gravity_load=load,
        max_step=steps,
        max_control_period=float(period),
    )


def _finite_or_none(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None
