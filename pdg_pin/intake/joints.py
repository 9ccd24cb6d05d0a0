"""Per-joint data of a set of one-coordinate joints: :class:`JointSet`.

A robot has two joint sets: the joints of its Pinocchio tree model (:attr:`Robot.tree`)
and the tuned joints, which are the tree's for an open chain and the actuated ones for a
closed chain. Each array has one entry per joint, in model order.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from .._frozen import ReadOnlyArrays
from ..exceptions import ModelError

#: Joint kinds pdg_pin tunes, by Pinocchio joint model short name.
_REVOLUTE = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
_CONTINUOUS = {
    "JointModelRUBX",
    "JointModelRUBY",
    "JointModelRUBZ",
    "JointModelRevoluteUnboundedUnaligned",
}
_PRISMATIC = {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}
JOINT_TYPES = ("revolute", "continuous", "prismatic")

#: A revolute joint whose range spans at least a full turn (less this slack [rad]) is
#: treated as periodic: the dynamics repeat every 2 pi, so the bounds sample [-pi, pi].
_FULL_TURN_SLACK = 1e-9


@dataclass(frozen=True, eq=False)
class JointSet(ReadOnlyArrays):
    """Names, kinds and limits of a set of one-coordinate joints, in model order.

    Attributes:
        names: joint names, n of them.
        types: ``revolute``, ``continuous`` or ``prismatic`` per joint.
        lower, upper: position limits per joint coordinate [rad or m], shape (n,);
            -inf/inf for continuous joints.
        effort_limit: actuator torque/force limit [N m or N], shape (n,) (0: none given).
        velocity_limit: joint velocity limit [rad/s or m/s], shape (n,).
    """

    names: tuple[str, ...]
    types: tuple[str, ...]
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    effort_limit: NDArray[np.float64]
    velocity_limit: NDArray[np.float64]

    def __len__(self) -> int:
        return len(self.names)

    @property
    def periodic(self) -> NDArray[np.bool_]:
        """Per joint: True where the dynamics repeat over the joint's whole range."""
        span = self.upper - self.lower
        revolute = np.array([t != "prismatic" for t in self.types], dtype=bool)
        return revolute & ~(span < 2 * math.pi - _FULL_TURN_SLACK)

    @property
    def continuous(self) -> NDArray[np.bool_]:
        """Per joint: True for a continuous joint (its errors wrap to (-pi, pi])."""
        return np.array([t == "continuous" for t in self.types], dtype=bool)

    @property
    def sample_lower(self) -> NDArray[np.float64]:
        """Lower corner of the coordinate box the bounds are taken over, shape (n,)."""
        return np.where(self.periodic, -math.pi, self.lower)

    @property
    def sample_upper(self) -> NDArray[np.float64]:
        """Upper corner of the coordinate box the bounds are taken over, shape (n,)."""
        return np.where(self.periodic, math.pi, self.upper)

    def index(self, names: Sequence[str]) -> NDArray[np.intp]:
        """Positions of ``names`` in this set, shape (len(names),)."""
        position = {name: i for i, name in enumerate(self.names)}
        return np.array([position[name] for name in names], dtype=np.intp)

    def subset(self, names: Sequence[str]) -> JointSet:
        """The joints ``names`` of this set (in the order given)."""
        i = self.index(names)
        return JointSet(
            tuple(names),
            tuple(self.types[k] for k in i),
            self.lower[i],
            self.upper[i],
            self.effort_limit[i],
            self.velocity_limit[i],
        )


def joint_type(model: pin.Model, joint_id: int) -> str:
    """``revolute``, ``continuous`` or ``prismatic`` of a joint of ``model``.

    Raises:
        ModelError: another kind of joint (spherical, planar, ...).
    """
    short = model.joints[joint_id].shortname()
    if short in _REVOLUTE:
        return "revolute"
    if short in _CONTINUOUS:
        return "continuous"
    if short in _PRISMATIC:
        return "prismatic"
    raise ModelError(
        f"joint '{model.names[joint_id]}' is a {short.removeprefix('JointModel')} joint; pdg_pin "
        "tunes fixed-base arms with revolute, continuous and prismatic joints: lock it or fix it in the URDF",
        joint=model.names[joint_id],
    )


def model_joints(model: pin.Model) -> JointSet:
    """The joints of a Pinocchio model (every joint one coordinate, see :func:`joint_type`)."""
    types = tuple(joint_type(model, j) for j in range(1, model.njoints))
    lower = np.full(model.nv, -np.inf)
    upper = np.full(model.nv, np.inf)
    for j, kind in enumerate(types, start=1):
        if kind != "continuous":
            iq, iv = model.idx_qs[j], model.idx_vs[j]
            lower[iv], upper[iv] = model.lowerPositionLimit[iq], model.upperPositionLimit[iq]
    return JointSet(
        names=tuple(model.names[1:]),
        types=types,
        lower=lower,
        upper=upper,
        effort_limit=np.array(model.effortLimit, dtype=float),
        velocity_limit=np.array(model.velocityLimit, dtype=float),
    )
