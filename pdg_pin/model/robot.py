"""Loading a robot arm from URDF into Pinocchio: :class:`Robot` and :func:`load_robot`.

A robot is named by a shipped model (``planar2``, ``planar6``), an example-robot-data
name (``ur5``, ``panda``, ...) or a path to a ``.urdf`` file. A bare name is always a
registered robot; a path contains a ``/`` or ends in ``.urdf`` (or is a
:class:`os.PathLike`); a bare name that is also a file in the working directory is
refused as ambiguous (write ``./ur5`` for the file). Every model goes through
:mod:`pdg_pin.intake.urdf` first.

Joint coordinates: pdg_pin speaks of configurations as *joint coordinates* ``x`` (one
number per degree of freedom, shape (n,)): angles [rad] for revolute joints and
positions [m] for prismatic ones. Pinocchio's configuration ``q`` (shape (nq,)) differs
for continuous joints, stored as (cos, sin); :meth:`Robot.configuration` and
:meth:`Robot.coordinates` convert with ``pin.integrate``/``pin.difference`` from the
neutral configuration.
"""

from __future__ import annotations

import functools
import math
import os
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from .._frozen import ReadOnlyArrays
from ..exceptions import InputError, ModelError, PdgWarning
from ..intake.inertia import check_turned_inertias, warn_zero_mass_links
from ..intake.joints import JointSet, model_joints
from ..intake.locking import (
    lock_followers,
    lock_joints,
    locks_of_tune,
    mimic_note,
    parse_locks,
)
from ..intake.loop_closure import LoopClosure, closed_chain_of
from ..intake.registry import resolve
from ..intake.urdf import Mimic, UrdfDocument, build_model, read_urdf
from ..validation import shown, shown_names, vector_array
from .closed_chain import ClosedChain
from .closed_chain_mechanism import ClosedChainMechanism
from .coupling import CoupledMechanism, LinearCoupling
from .mechanism import Mechanism, TreeMechanism


@dataclass(frozen=True, eq=False)
class Robot(ReadOnlyArrays):
    """A fixed-base robot loaded into Pinocchio, with what tuning needs to know.

    Every per-joint attribute (``joint_names``, ``joint_types``, ``lower``, ``upper``,
    ``effort_limit``, ``velocity_limit``, shape (n,)) is about the n *tuned* joints: every
    joint of an open chain, the actuated joints of a closed chain (``tree`` has all the
    model's joints).

    Attributes:
        name: the name it was loaded by (``planar2``, ``ur5``) or the URDF's robot name.
        model: the Pinocchio model of the (spanning) tree, locked joints removed.
        data: a Pinocchio data of ``model``, for quick evaluations.
        urdf: the checked URDF document it came from.
        package_dirs: directories where ``package://`` mesh URIs are resolved.
        locked: joint name -> coordinate [rad or m] of every locked joint.
        tree: the joints of ``model`` (names, types, limits), in model order.
        joints: the tuned joints, in model order.
        neutral: Pinocchio's neutral configuration of ``model``, shape (nq,).
        closures: loop closures of a closed chain (``<pdg:loop_closure>``, see
            :mod:`pdg_pin.intake.loop_closure`); empty for an open chain.
        mimic: the URDF's ``<mimic>`` couplings whose mimic joint and master are both in
            ``model`` (:class:`pdg_pin.intake.urdf.Mimic`): each mimic joint follows its master
            (:mod:`pdg_pin.model.coupling`) and is not tuned; a mimic joint whose master is locked
            is locked with it, at the value the coupling gives.
    """

    name: str
    model: pin.Model
    data: pin.Data
    urdf: UrdfDocument
    package_dirs: tuple[str, ...]
    locked: dict[str, float]
    tree: JointSet
    joints: JointSet
    neutral: NDArray[np.float64] = field(repr=False)
    closures: tuple[LoopClosure, ...] = ()
    mimic: tuple[Mimic, ...] = ()

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The n tuned joints, in model order."""
        return self.joints.names

    @property
    def joint_types(self) -> tuple[str, ...]:
        """``revolute``, ``continuous`` or ``prismatic`` per tuned joint."""
        return self.joints.types

    @property
    def lower(self) -> NDArray[np.float64]:
        """Lower position limit per tuned joint [rad or m], shape (n,); -inf when none."""
        return self.joints.lower

    @property
    def upper(self) -> NDArray[np.float64]:
        """Upper position limit per tuned joint [rad or m], shape (n,); inf when none."""
        return self.joints.upper

    @property
    def effort_limit(self) -> NDArray[np.float64]:
        """Actuator torque/force limit per tuned joint [N m or N], shape (n,) (0: none)."""
        return self.joints.effort_limit

    @property
    def velocity_limit(self) -> NDArray[np.float64]:
        """Velocity limit per tuned joint [rad/s or m/s], shape (n,)."""
        return self.joints.velocity_limit

    @property
    def is_closed_chain(self) -> bool:
        """True when the URDF declares loop closures."""
        return bool(self.closures)

    @property
    def actuated_joints(self) -> tuple[str, ...]:
        """The joints the controller drives: the tuned joints."""
        return self.joints.names

    @property
    def passive_joints(self) -> tuple[str, ...]:
        """The tree joints that follow from the loop closures (none for an open chain)."""
        return tuple(name for name in self.tree.names if name not in self.joints.names)

    @property
    def n(self) -> int:
        """Number of tuned coordinates (every joint of an open chain, the actuated joints
        of a closed chain)."""
        return len(self.joints)

    @property
    def nq(self) -> int:
        """Size of Pinocchio's configuration vector of the tree (> nv with continuous joints)."""
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        """Degrees of freedom of the tree model (= model.nv)."""
        return int(self.model.nv)

    @property
    def periodic(self) -> NDArray[np.bool_]:
        """Per tuned joint: True where the dynamics repeat over the joint's whole range (a
        mimic master: only if its followers repeat with it, :func:`pdg_pin.model.coupling.coupled_periodic`)."""
        return self.mechanism.periodic if self.mimic else self.joints.periodic

    @property
    def sample_lower(self) -> NDArray[np.float64]:
        """Lower corner of the coordinate box the bounds are taken over, shape (n,)."""
        return self.joints.sample_lower

    @property
    def sample_upper(self) -> NDArray[np.float64]:
        """Upper corner of the coordinate box the bounds are taken over, shape (n,)."""
        return self.joints.sample_upper

    @functools.cached_property
    def mechanism(self) -> Mechanism:
        """The dynamics of the tuned coordinates (:mod:`pdg_pin.model.mechanism`), built once per
        Robot (a closed chain's set-up, the reference assembly and the structural-zero
        detection, is costly) and shared by the bounds, the simulation
        and the views.

        Raises:
            ModelError: a closure that does not assemble.
        """
        if self.closures:
            return ClosedChainMechanism(self.closed_chain)
        if self.mimic:
            return CoupledMechanism(LinearCoupling(self.model, self.tree, self.mimic, self.name))
        return TreeMechanism(self.model, self.tree)

    @functools.cached_property
    def closed_chain(self) -> ClosedChain:
        """The :class:`pdg_pin.model.closed_chain.ClosedChain` of a closed chain, built once.

        Raises:
            ModelError: an open chain, or a closure that does not assemble.
        """
        return ClosedChain(self.model, self.closures, self.tree, self.joints.names, self.name)

    def dynamics(self) -> Mechanism:
        """The mechanism (kept for code written against earlier versions: use ``mechanism``)."""
        return self.mechanism

    def configuration(self, x: Sequence[float] | NDArray[np.float64]) -> NDArray[np.float64]:
        """Pinocchio configuration q (nq,) of tuned coordinates x (n,) (a closed chain
        assembled there)."""
        return self.mechanism.configuration(np.asarray(x, dtype=float))

    def coordinates(self, q: Sequence[float] | NDArray[np.float64]) -> NDArray[np.float64]:
        """Tuned coordinates x (n,) of a Pinocchio configuration q (nq,)."""
        return self.mechanism.coordinates(np.asarray(q, dtype=float))

    def tree_coordinates(self, q: Sequence[float] | NDArray[np.float64]) -> NDArray[np.float64]:
        """Coordinates of every tree joint (nv,) of a configuration q (nq,)."""
        return pin.difference(self.model, self.neutral, np.asarray(q, dtype=float))

    def vector(self, values: Sequence[float] | NDArray[np.float64], what: str) -> NDArray[np.float64]:
        """Check a per-joint vector given by a user: one finite number per tuned joint.

        Args:
            values: the numbers.
            what: the parameter's name (``"kp"``), for the message and the error's field.

        Raises:
            InputError: naming the parameter, the length expected and got.
        """
        array = vector_array(values, what)  # a copy: results never alias the caller's array
        joints = self.joints.names
        if array.size != len(joints):
            kind = "actuated joints" if self.closures else "joints"
            raise InputError(
                f"{{parameter}} has {array.size} value(s) but {self.name} has {len(joints)} {kind} "
                f"({', '.join(joints)}); give one value per joint",
                parameter=what,
                expected=len(joints),
                got=int(array.size),
            )
        if not np.all(np.isfinite(array)):
            raise InputError(
                f"{{parameter}} contains NaN or inf ({shown(array.tolist())}); give finite numbers", parameter=what
            )
        return array


def load_robot(
    spec: str | os.PathLike[str],
    *,
    lock: Sequence[str] | dict[str, float] = (),
    tune: Sequence[str] | None = None,
    package_dirs: Sequence[str | os.PathLike[str]] = (),
    allow_mesh_dirs: Sequence[str | os.PathLike[str]] = (),
) -> Robot:
    """Load a fixed-base robot.

    Args:
        spec: a shipped model name (``planar2``), an example-robot-data name (``ur5``)
            or a path to a ``.urdf`` file (a ``str`` with a ``/`` or ending in ``.urdf``,
            or a :class:`os.PathLike`).
        lock: joints to remove from the tuning, as names (locked at 0) or
            ``"name=value"`` strings, or a dict name -> coordinate [rad or m]. A value
            must lie within the joint's limits (within +-:data:`pdg_pin.intake.locking.MAX_LOCKED_MAGNITUDE`
            for a joint without limits).
        tune: the joints to tune, in model order; every other moving joint is locked, at
            its value in ``lock`` or at 0 (at the limit nearest 0, with a warning, when 0
            is outside its limits); a joint named in both is refused. None: every joint
            not in ``lock``.
        package_dirs: extra directories to resolve ``package://`` mesh URIs.
        allow_mesh_dirs: more directories mesh files may be in, besides the URDF's folder
            and the package directories (see :mod:`pdg_pin.intake.meshes`).

    Raises:
        ModelError: unknown name, unknown joint, a joint pdg_pin cannot tune, no link with
            a mass, a joint that moves no mass or no inertia (M(q) singular; the error's
            ``parameter`` is ``lock`` and ``joint`` the joint to lock).
        InputError: a lock value out of range, ``tune`` and ``lock`` inconsistent.
        UrdfError: the URDF is unreadable, hostile or invalid.
    """
    name, path, dirs = resolve(spec)
    dirs = tuple(dirs) + tuple(os.fspath(d) for d in package_dirs)
    document = read_urdf(path, package_dirs=dirs, allow_mesh_dirs=allow_mesh_dirs)
    full = build_model(document)
    locked = parse_locks(lock)
    robot_name = name or document.name
    if tune is not None:
        locked = locks_of_tune(full, tune, locked, robot_name, document.mimic.values())
    given = dict(locked)
    locked = lock_followers(document.mimic.values(), locked)
    model = lock_joints(full, locked, robot_name)
    tree = model_joints(model)
    if model.nv == 0:
        raise ModelError(
            f"'{shown(robot_name)}' has no actuated joint to tune"
            + (" after locking " + shown_names(list(locked)) if locked else ": all its joints are fixed")
            + "; pdg_pin tunes revolute, continuous and prismatic joints"
        )
    if not document.inertias or set(full.names[1:]) <= set(document.massless_joints):
        # one refusal at once, instead of "lock this joint" after "lock that joint" until
        # nothing is left to tune
        what = (
            "no link of '{0}' has a mass (no <inertial>, or mass 0)"
            if not document.inertias
            else "no link that a joint of '{0}' moves has a mass (only links fixed to the base have an <inertial>)"
        )
        raise ModelError(
            what.format(shown(robot_name)) + ": the gains come from the arm's dynamics, and this file describes only "
            "its kinematics; give the links their <inertial> (mass, centre of mass, inertia), e.g. from the maker's "
            "data sheet or the CAD model"
        )
    check_turned_inertias(document.inertias, set(model.names))
    for joint in document.massless_joints:
        if joint in model.names:
            raise ModelError(
                f"joint '{shown(joint)}' moves no mass (every link after it is massless), so its inertia is "
                f"zero and no gain is meaningful; {{parameter}} {shown(joint)} or give those links an <inertial>",
                parameter="lock",
                joint=joint,
            )
    mimic = tuple(m for m in document.mimic.values() if m.joint in model.names and m.master in model.names)
    followers = [m for m in document.mimic.values() if m.joint in locked and m.joint not in given]
    if mimic or followers:
        warnings.warn(PdgWarning(mimic_note(mimic, followers, locked)), stacklevel=2)
    warn_zero_mass_links(document.zero_mass_links, document.zero_mass_inertias, set(model.names))
    for j, kind in enumerate(tree.types, start=1):
        iq, iv = model.idx_qs[j], model.idx_vs[j]
        if kind == "revolute" and tree.lower[iv] == tree.upper[iv]:
            # lower = upper (0 = 0, the URDF default) is a placeholder for "no limits"
            # (example-robot-data's double_pendulum): sampling one point would give
            # silently wrong bounds, so take the full turn and say so.
            warnings.warn(
                PdgWarning(
                    f"revolute joint '{model.names[j]}' has no range (lower = upper = {tree.lower[iv]:g}); "
                    "treating it as a full turn [-pi, pi]: give its real <limit lower upper> or make "
                    'it type="continuous"'
                ),
                stacklevel=2,
            )
            model.lowerPositionLimit[iq], model.upperPositionLimit[iq] = -math.pi, math.pi
        if kind == "prismatic" and not (np.isfinite(tree.lower[iv]) and np.isfinite(tree.upper[iv])):
            raise ModelError(
                f"prismatic joint '{model.names[j]}' has no finite position limits; "
                "add <limit lower=... upper=...> to the URDF or lock it",
                joint=model.names[j],
            )
    tree = model_joints(model)  # with the full turns just set
    closures = document.closures
    actuated = closed_chain_of(closures, document.transmissions, model, robot_name)
    if closures and mimic:
        raise ModelError(
            f"'{shown(robot_name)}' is a closed chain with mimic joints ({shown_names([m.joint for m in mimic])}); "
            "pdg_pin models one kind of coupling at a time: lock the mimic joints",
            joint=mimic[0].joint,
        )
    if mimic:
        actuated = tuple(n for n in tree.names if n not in {m.joint for m in mimic})
    robot = Robot(
        name=robot_name,
        model=model,
        data=model.createData(),
        urdf=document,
        package_dirs=dirs,
        locked=locked,
        tree=tree,
        joints=tree.subset(actuated) if closures or mimic else tree,
        neutral=pin.neutral(model),
        closures=closures,
        mimic=mimic,
    )
    if not closures:
        check_regular_mass_matrix(robot)
    return robot


#: Configurations, besides the neutral one, at which :func:`check_regular_mass_matrix`
#: looks for a null direction of M(q); seeded, so a file loads the same way every time.
_REGULARITY_SAMPLES = 4
_REGULARITY_SEED = 0
#: M(q) counts as singular where its smallest eigenvalue is below this fraction of its
#: largest: 1e4 times double precision's rounding of M(q) (CRBA sums tens of link inertias,
#: each to ~1e-16 of the largest), the same floor as the intake's inertia checks
#: (:data:`pdg_pin.intake.inertia.INERTIA_NOISE_FLOOR`). Real arms are far above it: the
#: smallest link inertia of example-robot-data's models is 8.3e-8 of their largest.
SINGULAR_RTOL = 1e-12


def check_regular_mass_matrix(robot: Robot) -> None:
    """Refuse a robot whose M(q) has a null direction at every configuration tried (the
    neutral one and a few seeded ones in the joint box): a joint whose motion moves no
    inertia, as a link whose mass sits on its joint's axis with no inertia about it. No gain
    is meaningful there (its k_gi, kp and the mass-matrix bounds are all zero), and the
    simulation divides by M(q).

    Raises:
        ModelError: naming the joints of the null direction and the lock that works.
    """
    mechanism = robot.mechanism
    rng = np.random.default_rng(_REGULARITY_SEED)
    low, high = robot.sample_lower, robot.sample_upper
    points = [robot.coordinates(robot.neutral)] + [rng.uniform(low, high) for _ in range(_REGULARITY_SAMPLES)]
    matrices = []
    for x in points:
        matrix = mechanism.mass_matrix(x)
        if not np.all(np.isfinite(matrix)):
            return  # the bounds refuse it, naming the units (a file in millimetres?)
        matrices.append(matrix)
    # Lock, one after another, the joint that weighs most in M's null direction, until what
    # is left is regular somewhere: those are the locks that work (one, unless several
    # joints move no inertia). M of the locked model is M's submatrix of the joints left.
    left, locks, null = list(range(robot.n)), [], None
    while left:
        nulls = [_null_direction(m[np.ix_(left, left)]) for m in matrices]
        here = nulls[0]
        if here is None or any(v is None for v in nulls):
            break
        null = here if null is None else null  # the whole arm's, for the message
        locks.append(left.pop(int(np.argmax(np.abs(here)))))
    if not locks:
        return
    assert null is not None
    weight = np.abs(null) / np.max(np.abs(null))
    joints = [name for name, w in zip(robot.joint_names, weight) if w > 0.1]
    one = len(joints) == 1
    moves = (
        f"joint '{shown(joints[0])}' moves no inertia"
        if one
        else f"joints {shown_names(joints)} together move no inertia"
    )
    named = [robot.joint_names[i] for i in sorted(locks)]
    raise ModelError(
        f"M(q) of '{shown(robot.name)}' is singular at every configuration tried: {moves} (the mass after "
        f"{'it' if one else 'them'} sits on {'its' if one else 'their'} axis, with no inertia about it), so no gain is "
        f"meaningful; {{parameter}} {' '.join(shown(j) for j in named)} or give the links after "
        f"{'it' if one else 'them'} an inertia about {'its' if one else 'their'} axis",
        parameter="lock",
        joint=named[0],
    )


def _null_direction(matrix: NDArray[np.float64]) -> NDArray[np.float64] | None:
    """The eigenvector of the smallest eigenvalue of a symmetric ``matrix`` when that value
    is at most :data:`SINGULAR_RTOL` of the largest (a null direction), else None."""
    values, vectors = np.linalg.eigh(matrix)
    if not values[0] <= SINGULAR_RTOL * max(values[-1], 0.0):
        return None
    return vectors[:, 0]


def moving_joint_names(
    spec: str | os.PathLike[str],
    *,
    package_dirs: Sequence[str | os.PathLike[str]] = (),
    allow_mesh_dirs: Sequence[str | os.PathLike[str]] = (),
) -> tuple[str, ...]:
    """The moving joints of a robot's URDF in model order, before any lock: the order of
    a whole-arm vector such as the CLI's ``--q0`` with ``--tune``. Runs the intake
    without its warnings (:func:`load_robot` gives them).

    Raises:
        ModelError, UrdfError: as :func:`load_robot`.
    """
    _, path, dirs = resolve(spec)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        document = read_urdf(
            path, package_dirs=tuple(dirs) + tuple(os.fspath(d) for d in package_dirs), allow_mesh_dirs=allow_mesh_dirs
        )
    return tuple(build_model(document).names[1:])


def robot_argument(value: object, what: str = "robot") -> None:
    """Refuse anything but a :class:`pdg_pin.model.robot.Robot` (a name or a path: load it first)."""
    if isinstance(value, Robot):
        return
    hint = f"; load it first: load_robot({shown(value)!r})" if isinstance(value, (str, os.PathLike)) else ""
    raise InputError(
        f"{{parameter}} must be a Robot (from load_robot(...)), got {type(value).__name__}{hint}", parameter=what
    )
