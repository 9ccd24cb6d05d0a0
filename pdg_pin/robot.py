"""Loading a robot arm from URDF into Pinocchio: :class:`Robot` and :func:`load_robot`.

A robot is named by a shipped model (``planar2``, ``planar6``), an example-robot-data
name (``ur5``, ``panda``, ...) or a path to a ``.urdf`` file. Every model goes through
:mod:`pdg_pin.urdf_intake` first.

Joint coordinates: pdg_pin speaks of configurations as *joint coordinates* ``x`` (one
number per degree of freedom, shape (n,)): angles [rad] for revolute joints and
positions [m] for prismatic ones. Pinocchio's configuration ``q`` (shape (nq,)) differs
for continuous joints, stored as (cos, sin); :meth:`Robot.configuration` and
:meth:`Robot.coordinates` convert with ``pin.integrate``/``pin.difference`` from the
neutral configuration.
"""

from __future__ import annotations

import difflib
import functools
import importlib.resources
import math
import os
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ._frozen import ReadOnlyArrays
from .closed_chain import ClosedChain
from .closed_chain_mechanism import ClosedChainMechanism
from .exceptions import InputError, ModelError, PdgWarning
from .joints import JointSet, model_joints
from .loop_closure import LoopClosure, read_closed_chain
from .mechanism import Mechanism, TreeMechanism
from .urdf_intake import UrdfDocument, build_model, read_urdf
from .validation import vector_array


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
            :mod:`pdg_pin.loop_closure`); empty for an open chain.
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
        """Per tuned joint: True where the dynamics repeat over the joint's whole range."""
        return self.joints.periodic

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
        """The dynamics of the tuned coordinates (:mod:`pdg_pin.mechanism`), built once per
        Robot (a closed chain's set-up, the reference assembly and the structural-zero
        detection, takes ~0.5 s on the four-bar) and shared by the bounds, the simulation
        and the views.

        Raises:
            ModelError: a closure that does not assemble.
        """
        if self.closures:
            return ClosedChainMechanism(self.closed_chain)
        return TreeMechanism(self.model, self.tree)

    @functools.cached_property
    def closed_chain(self) -> ClosedChain:
        """The :class:`pdg_pin.closed_chain.ClosedChain` of a closed chain, built once.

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
                parameter=what, expected=len(joints), got=int(array.size),
            )
        if not np.all(np.isfinite(array)):
            raise InputError(f"{{parameter}} contains NaN or inf ({array.tolist()}); give finite numbers",
                             parameter=what)
        return array


def shipped_models_dir() -> Path:
    """Directory of the shipped URDF models (inside the wheel, or the source checkout)."""
    packaged = importlib.resources.files("pdg_pin") / "urdf"
    if packaged.is_dir():
        return Path(str(packaged))
    return Path(__file__).resolve().parent.parent / "urdf"  # editable install / checkout


def shipped_models() -> dict[str, Path]:
    """Shipped model name -> URDF path."""
    return {p.stem: p for p in sorted(shipped_models_dir().glob("*.urdf"))}


def example_robot_data_arms() -> list[str]:
    """Names of the fixed-base, URDF-described robots of example-robot-data."""
    try:
        import example_robot_data as erd
    except ImportError:  # pragma: no cover - a dependency, but stay usable without it
        return []
    return sorted(
        name for name, loader in erd.ROBOTS.items() if not loader.free_flyer and loader.urdf_filename
    )


def _example_robot_data_names() -> set[str]:
    try:
        import example_robot_data as erd
    except ImportError:  # pragma: no cover
        return set()
    return set(erd.ROBOTS)


def _example_robot_data_urdf(name: str) -> tuple[Path, tuple[str, ...]]:
    """URDF path and package directories of an example-robot-data robot, without loading it."""
    import example_robot_data as erd
    from example_robot_data.robots_loader import getModelPath

    loader = erd.ROBOTS[name]
    if loader.free_flyer or not loader.urdf_filename:
        raise ModelError(
            f"'{name}' is a floating-base robot in example-robot-data; pdg_pin tunes fixed-base "
            "arms (see 'pdg robots')"
        )
    relative = os.path.join(loader.path, loader.urdf_subpath, loader.urdf_filename)
    root = getModelPath(relative)
    return Path(root) / relative, (str(Path(root).parent.parent),)


def _resolve(spec: str | os.PathLike[str]) -> tuple[str, Path, tuple[str, ...]]:
    """(name, URDF path, package dirs) of a robot spec; see :func:`load_robot`."""
    text = os.fspath(spec)
    shipped = shipped_models()
    if text in shipped:
        return text, shipped[text], ()
    looks_like_path = text.endswith(".urdf") or os.sep in text or "/" in text
    if looks_like_path or Path(text).is_file():
        path = Path(text).expanduser()
        if path.is_dir():
            raise ModelError(f"'{text}' is a directory; give the path of a .urdf file")
        if not path.is_file():
            raise ModelError(f"URDF file '{text}' does not exist (or is not a regular file); check the path")
        return "", path, (str(path.resolve().parent),)
    arms = example_robot_data_arms()
    if text in arms or text in _example_robot_data_names():
        path, dirs = _example_robot_data_urdf(text)  # refuses floating-base robots
        return text, path, dirs
    known = list(shipped) + arms
    close = difflib.get_close_matches(text, known, n=3, cutoff=0.5)
    hint = f"did you mean {', '.join(close)}? " if close else ""
    raise ModelError(
        f"unknown robot '{text}'; {hint}run 'pdg robots' for the list, or give a path to a .urdf file"
    )


def load_robot(
    spec: str | os.PathLike[str],
    *,
    lock: Sequence[str] | dict[str, float] = (),
    package_dirs: Sequence[str] = (),
) -> Robot:
    """Load a fixed-base robot.

    Args:
        spec: a shipped model name (``planar2``), an example-robot-data name (``ur5``)
            or a path to a ``.urdf`` file.
        lock: joints to remove from the tuning, as names (locked at 0) or
            ``"name=value"`` strings, or a dict name -> coordinate [rad or m].
        package_dirs: extra directories to resolve ``package://`` mesh URIs.

    Raises:
        ModelError: unknown name, unknown locked joint, or a joint pdg_pin cannot tune.
        UrdfError: the URDF is unreadable, hostile or invalid.
    """
    name, path, dirs = _resolve(spec)
    dirs = tuple(dirs) + tuple(str(d) for d in package_dirs)
    document = read_urdf(path, package_dirs=dirs)
    full = build_model(document)
    locked = _parse_locks(lock)
    robot_name = name or document.name
    model = _lock_joints(full, locked, robot_name)
    tree = model_joints(model)
    if model.nv == 0:
        raise ModelError(
            f"'{robot_name}' has no actuated joint to tune"
            + (" after locking " + ", ".join(locked) if locked else ": all its joints are fixed")
            + "; pdg_pin tunes revolute, continuous and prismatic joints"
        )
    for joint in document.massless_joints:
        if joint in model.names:
            raise ModelError(
                f"joint '{joint}' moves no mass (every link after it is massless), so its inertia is "
                f"zero and no gain is meaningful; {{parameter}} {joint} or give those links an <inertial>",
                parameter="lock", joint=joint,
            )
    for mimic, target in document.mimic.items():
        if mimic in model.names:
            warnings.warn(
                PdgWarning(
                    f"joint '{mimic}' mimics '{target}' in the URDF; pdg_pin ignores the coupling and "
                    f"tunes it as an independent actuated joint (leave it out by locking it)"
                ),
                stacklevel=2,
            )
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
    closures, actuated = read_closed_chain(document.root, model, robot_name)
    return Robot(
        name=robot_name,
        model=model,
        data=model.createData(),
        urdf=document,
        package_dirs=dirs,
        locked=locked,
        tree=tree,
        joints=tree.subset(actuated) if closures else tree,
        neutral=pin.neutral(model),
        closures=closures,
    )


def _parse_locks(lock: Sequence[str] | dict[str, float] | str) -> dict[str, float]:
    if isinstance(lock, str):  # one joint, not its characters
        lock = [lock]
    if isinstance(lock, dict):
        items = []
        for jname, value in lock.items():
            try:
                items.append((jname, float(value)))
            except (TypeError, ValueError):
                raise InputError(
                    f"locked joint '{jname}' has value {value!r}; give a number (rad or m)"
                ) from None
    else:
        items = []
        for entry in lock:
            jname, _, value = str(entry).partition("=")
            try:
                items.append((jname, float(value) if value else 0.0))
            except ValueError:
                raise InputError(
                    f"cannot read locked joint '{entry}'; write NAME or NAME=VALUE (rad or m)"
                ) from None
    result = {}
    for jname, value in items:
        if not math.isfinite(value):
            raise InputError(f"locked joint '{jname}' has a non-finite value {value}")
        result[str(jname)] = float(value)
    return result


def _lock_joints(full: pin.Model, locked: dict[str, float], robot_name: str) -> pin.Model:
    if not locked:
        return full
    names = list(full.names[1:])
    reference = pin.neutral(full)
    ids = []
    for jname, value in locked.items():
        if jname not in names:
            close = difflib.get_close_matches(jname, names, n=3, cutoff=0.4)
            hint = f"did you mean {', '.join(close)}?" if close else f"joints: {', '.join(names)}"
            raise ModelError(f"cannot lock '{jname}': {robot_name} has no such joint; {hint}")
        joint_id = full.getJointId(jname)
        if full.joints[joint_id].nv != 1:
            raise ModelError(f"cannot lock '{jname}' at {value}: it is not a 1-DOF joint")
        delta = np.zeros(full.nv)
        delta[full.idx_vs[joint_id]] = value
        reference = pin.integrate(full, reference, delta)
        ids.append(joint_id)
    return pin.buildReducedModel(full, ids, reference)
