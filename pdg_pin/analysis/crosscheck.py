"""Pinocchio's dynamics against MuJoCo's on the same URDF: :func:`crosscheck`.

A wrong inertia frame, a dropped link or a misread mass in either URDF parser changes
G(q) and M(q) silently; two independent parsers agreeing on them at many random
configurations is the check. Both engines load the same URDF text (MuJoCo's copy
without visuals and collisions: the dynamics do not use them, and MuJoCo cannot read
every mesh format), and at each configuration (seeded, uniform over the joint box the
bounds are taken over) this compares, per tuned joint i:

- ``gravity_error[i] = max_q |G_i - G'_i| / s_i``, with ``s_i = max_q |G_i|``, floored
  at :data:`GRAVITY_SCALE_FLOOR` times the largest gravity torque of the robot (a
  joint G never loads, a vertical axis, would otherwise divide noise by noise);
- ``inertia_error[i] = max_q max_j |M_ij - M'_ij| / sqrt(M_ii M_jj)``: the difference
  in the units of the joints' own inertias (|M_ij| <= sqrt(M_ii M_jj) for a positive
  definite M), so a wrist is judged on the wrist's scale, not the shoulder's.

Primes are MuJoCo's, from ``qfrc_bias`` at zero velocity (= G) and ``mj_mulM`` on unit
vectors (= M's columns). Locked joints sit at their locked values in MuJoCo's model.
"""

from __future__ import annotations

import copy
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from .._frozen import ReadOnlyArrays
from ..exceptions import ModelError
from ..model.robot import Robot, robot_argument
from ..validation import count, positive_number, seed_value, shown

#: Relative difference above which the engines disagree. Two parsers of the same text
#: agree to rounding: < 3e-15 on G and < 2e-14 on M over 16 third-party arms, ur5 and
#: panda (MuJoCo diagonalises each inertia, Pinocchio keeps it full); 1e-6 is eight
#: orders above that and far below any modelling mistake worth catching (a 1 g change
#: on a 1 kg link is 1e-3).
DEFAULT_TOLERANCE = 1e-6
#: Random configurations compared by default: every joint of a 9-joint arm is visited
#: over its whole range many times, in well under a second.
DEFAULT_SAMPLES = 200
DEFAULT_SEED = 0
MAX_SAMPLES = 100_000
#: The per-joint gravity scale is at least this fraction of the robot's largest gravity
#: torque (see the module docstring).
GRAVITY_SCALE_FLOOR = 1e-6


@dataclass(frozen=True, eq=False)
class CrossCheck(ReadOnlyArrays):
    """Pinocchio against MuJoCo on one robot (definitions in the module docstring).

    Attributes:
        robot: name of the robot.
        engine: the other engine and its version (``"mujoco 4.0.1"``).
        joint_names: the n compared joints, in model order.
        gravity_error: largest relative difference of G_i per joint, shape (n,).
        inertia_error: largest relative difference of row i of M per joint, shape (n,).
        tolerance: the largest relative difference accepted.
        samples: random configurations compared.
        seed: seed of the random generator.
    """

    robot: str
    engine: str
    joint_names: tuple[str, ...]
    gravity_error: NDArray[np.float64]
    inertia_error: NDArray[np.float64]
    tolerance: float
    samples: int
    seed: int

    @property
    def largest(self) -> float:
        """The largest relative difference of G or M over every joint."""
        return float(max(self.gravity_error.max(), self.inertia_error.max()))

    @property
    def passed(self) -> bool:
        """True when every difference is within the tolerance."""
        return self.largest <= self.tolerance

    @property
    def failing(self) -> tuple[str, ...]:
        """The joints whose G or M difference is above the tolerance."""
        bad = (self.gravity_error > self.tolerance) | (self.inertia_error > self.tolerance)
        return tuple(name for name, flag in zip(self.joint_names, bad) if flag)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: the keys of ``pdg crosscheck --json``."""
        return {
            "robot": self.robot,
            "engine": self.engine,
            "joint_names": list(self.joint_names),
            "gravity_error": self.gravity_error.tolist(),
            "inertia_error": self.inertia_error.tolist(),
            "largest": self.largest,
            "tolerance": self.tolerance,
            "passed": self.passed,
            "failing": list(self.failing),
            "samples": self.samples,
            "seed": self.seed,
        }


def _mujoco() -> Any:
    try:
        import mujoco
    except ImportError:
        raise ModelError(
            "the cross-check needs MuJoCo, which is not installed; pip install 'pdg_pin[mujoco]'"
        ) from None
    return mujoco


def mujoco_model_of(robot: Robot) -> Any:
    """MuJoCo's own import of the robot's URDF (visuals and collisions removed).

    No mass or inertia floor is added (MuJoCo's ``boundmass`` would also give the massless
    frames welded to a link a mass, and change G by 3e-5 on ur5's wrist): a URDF that
    MuJoCo refuses as it stands is reported.

    Raises:
        ModelError: MuJoCo is not installed or refuses the URDF.
    """
    mujoco = _mujoco()
    root = copy.deepcopy(robot.urdf.root)
    for link in root.findall("link"):
        for kind in ("visual", "collision"):
            for element in link.findall(kind):
                link.remove(element)
    for extension in root.findall("mujoco"):
        root.remove(extension)
    try:
        return mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
    except ValueError as exc:
        message = " ".join(str(exc).split())
        hint = ""
        if "mjMINVAL" in message:
            hint = (
                "; MuJoCo refuses a moving link without mass or rotational inertia (a point mass): "
                "give it a small <inertia> (1e-9 kg m^2 changes nothing measurable)"
            )
        raise ModelError(f"MuJoCo cannot load the URDF of {shown(robot.name)}: {shown(message)}{hint}") from None


def crosscheck(
    robot: Robot,
    *,
    samples: int = DEFAULT_SAMPLES,
    seed: int = DEFAULT_SEED,
    tolerance: float = DEFAULT_TOLERANCE,
    mujoco_model: Any = None,
) -> CrossCheck:
    """Compare G(q) and M(q) of Pinocchio (``robot.model``) and MuJoCo.

    Args:
        robot: a :class:`pdg_pin.model.robot.Robot`.
        samples: random configurations compared.
        seed: seed of the random generator.
        tolerance: the largest relative difference that passes.
        mujoco_model: the ``mujoco.MjModel`` to compare against; by default MuJoCo's
            import of the robot's URDF (:func:`mujoco_model_of`). Any model holding the
            robot's joints by name does: an exported MJCF, a hand-written one. Its
            joints that the robot has locked are held at the locked values.

    Returns:
        the :class:`CrossCheck`; ``passed`` tells whether the engines agree.

    Raises:
        ModelError: MuJoCo missing or refusing the URDF, or a MuJoCo model without one
            of the robot's joints or with a joint that is neither tuned nor locked.
        InputError: a sample count outside [1, MAX_SAMPLES], a tolerance that is not a
            positive number, a negative seed.
    """
    robot_argument(robot)
    mujoco = _mujoco()
    samples = count(samples, "samples", high=MAX_SAMPLES)
    tolerance = positive_number(tolerance, "tolerance")
    seed = seed_value(seed)
    mj_model = mujoco_model_of(robot) if mujoco_model is None else mujoco_model
    mj_data = mujoco.MjData(mj_model)
    names = tuple(robot.tree.names)  # the spanning tree's joints (a closed chain's passive ones too)
    qpos_index, dof_index, locked_qpos = _joint_map(mujoco, mj_model, robot)
    rng = np.random.default_rng(seed)
    model, data = robot.model, robot.model.createData()
    n = len(names)
    gravity_pin = np.empty((samples, n))
    gravity_mj = np.empty((samples, n))
    inertia_diff = np.zeros(n)
    unit = np.zeros(mj_model.nv)
    column = np.zeros(mj_model.nv)
    for s in range(samples):
        x = rng.uniform(robot.tree.sample_lower, robot.tree.sample_upper)
        q = pin.integrate(model, robot.neutral, x)  # a tree configuration (a closed chain is not assembled)
        gravity_pin[s] = pin.computeGeneralizedGravity(model, data, q)
        mass = pin.crba(model, data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        mj_data.qpos[:] = mj_model.qpos0
        for address, value in locked_qpos:
            mj_data.qpos[address] = value
        mj_data.qpos[qpos_index] = x
        mj_data.qvel[:] = 0.0
        mujoco.mj_forward(mj_model, mj_data)
        gravity_mj[s] = mj_data.qfrc_bias[dof_index]
        mass_mj = np.empty((n, n))
        for k, dof in enumerate(dof_index):
            unit[:] = 0.0
            unit[dof] = 1.0
            mujoco.mj_mulM(mj_model, mj_data, column, unit)
            mass_mj[:, k] = column[dof_index]
        diagonal = np.sqrt(np.diag(mass))
        inertia_diff = np.maximum(inertia_diff, np.max(np.abs(mass - mass_mj) / np.outer(diagonal, diagonal), axis=1))
    scale = np.max(np.abs(gravity_pin), axis=0)
    scale = np.maximum(scale, GRAVITY_SCALE_FLOOR * scale.max(initial=0.0))
    scale = np.maximum(scale, np.finfo(float).tiny)
    gravity_error = np.max(np.abs(gravity_pin - gravity_mj), axis=0) / scale
    return CrossCheck(
        robot=robot.name,
        engine=f"mujoco {mujoco.__version__}",
        joint_names=names,
        gravity_error=gravity_error,
        inertia_error=inertia_diff,
        tolerance=float(tolerance),
        samples=samples,
        seed=int(seed),
    )


def _joint_map(mujoco: Any, mj_model: Any, robot: Robot) -> tuple[list[int], list[int], list[tuple[int, float]]]:
    """(qpos addresses, dof addresses) of the robot's joints in the MuJoCo model, and
    (qpos address, value) of its locked joints there."""
    joint_type = mujoco.mjtJoint
    one_dof = (int(joint_type.mjJNT_HINGE), int(joint_type.mjJNT_SLIDE))
    found = {}
    for j in range(mj_model.njnt):
        joint = mj_model.joint(j)
        found[joint.name] = (int(mj_model.jnt_qposadr[j]), int(mj_model.jnt_dofadr[j]), int(mj_model.jnt_type[j]))
    tree = robot.tree.names
    missing = [name for name in tree if name not in found]
    if missing:
        raise ModelError(
            f"the MuJoCo model has no joint {', '.join(repr(m) for m in missing)} of {robot.name}; "
            f"it has {', '.join(found) or 'none'}: give a model of the same robot"
        )
    extra = [name for name in found if name not in tree and name not in robot.locked]
    wrong = [name for name in tree if found[name][2] not in one_dof]
    if extra or wrong:
        what = (
            f"joint(s) {', '.join(extra)} that {robot.name} neither tunes nor locks"
            if extra
            else f"joint(s) {', '.join(wrong)} that are not hinge or slide joints"
        )
        raise ModelError(f"the MuJoCo model has {what}; give a model of the same robot (or lock them)")
    locked = [(found[name][0], value) for name, value in robot.locked.items() if name in found]
    names = robot.tree.names
    return [found[n][0] for n in names], [found[n][1] for n in names], locked
