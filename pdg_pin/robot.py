"""Loading a robot arm from URDF into Pinocchio: :class:`Robot` and :func:`load_robot`.

A robot is named by a shipped model (``planar2``, ``planar6``), an example-robot-data
name (``ur5``, ``panda``, ...) or a path to a ``.urdf`` file. A bare name is always a
registered robot; a path contains a ``/`` or ends in ``.urdf`` (or is a
:class:`os.PathLike`); a bare name that is also a file in the working directory is
refused as ambiguous (write ``./ur5`` for the file). Every model goes through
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
from .joints import JointSet, joint_type, model_joints
from .loop_closure import LoopClosure, read_closed_chain
from .mechanism import Mechanism, TreeMechanism
from .meshes import is_file
from .urdf_inertia import check_zero_mass_links
from .urdf_intake import Mimic, UrdfDocument, build_model, read_urdf
from .validation import QUOTE_LIMIT, shown, shown_names, vector_array

#: Largest magnitude of a locked coordinate on a joint without finite limits (a
#: continuous joint) [rad or m]: 1000 rad is 159 turns, 1000 m beyond any arm; a larger
#: value is a typo or a unit error (and sin/cos of 1e308 keep no digit of the angle).
MAX_LOCKED_MAGNITUDE = 1e3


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
        mimic: the URDF's ``<mimic>`` couplings whose mimic joint is in ``model``
            (tuned, for now, as independent joints; :class:`pdg_pin.urdf_intake.Mimic`).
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
            raise InputError(f"{{parameter}} contains NaN or inf ({shown(array.tolist())}); give finite numbers",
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
    # the package itself (share/example-robot-data), not all of share/: its package://
    # URIs resolve there, and mesh files may be nowhere else
    return Path(root) / relative, (str(Path(root).parent),)


def _resolve(spec: str | os.PathLike[str]) -> tuple[str, Path, tuple[str, ...]]:
    """(name, URDF path, package dirs) of a robot spec; see :func:`load_robot`."""
    if isinstance(spec, os.PathLike):
        return _urdf_path(os.fspath(spec))
    if not isinstance(spec, str):
        raise InputError(
            f"a robot is a registered name or a path to a .urdf file, got {shown(repr(spec))}", parameter="robot"
        )
    if spec.endswith(".urdf") or "/" in spec or os.sep in spec:
        return _urdf_path(spec)
    shipped = shipped_models()
    arms = example_robot_data_arms()
    registered = spec in shipped or spec in arms or spec in _example_robot_data_names()
    if is_file(Path(spec)):  # a bare name never loads a file, but says so when one is there
        raise ModelError(
            f"'{shown(spec)}' is both a registered robot and a file in the working directory; write "
            f"./{shown(spec)} to load the file, or run from another directory to load the robot"
            if registered
            else f"unknown robot '{shown(spec)}'; a bare name is a registered robot: to load the file "
            f"'{shown(spec)}' of the working directory as a URDF, write ./{shown(spec)}",
            parameter="robot",
        )
    if spec in shipped:
        return spec, shipped[spec], ()
    if registered:
        path, dirs = _example_robot_data_urdf(spec)  # refuses floating-base robots
        return spec, path, dirs
    known = list(shipped) + arms
    close = difflib.get_close_matches(spec, known, n=3, cutoff=0.5) if len(spec) <= QUOTE_LIMIT else []
    hint = f"did you mean {', '.join(close)}? " if close else ""
    raise ModelError(
        f"unknown robot '{shown(spec)}'; {hint}run 'pdg robots' for the list, or give a path to a .urdf file",
        parameter="robot",
    )


def _urdf_path(text: str) -> tuple[str, Path, tuple[str, ...]]:
    path = Path(text).expanduser()
    if path.is_dir():
        raise ModelError(f"'{shown(text)}' is a directory; give the path of a .urdf file", parameter="robot")
    if not is_file(path):
        raise ModelError(
            f"URDF file '{shown(text)}' does not exist (or is not a regular file); check the path", parameter="robot"
        )
    return "", path, (str(path.resolve().parent),)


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
            must lie within the joint's limits (within +-:data:`MAX_LOCKED_MAGNITUDE`
            for a joint without limits).
        tune: the joints to tune, in model order; every other moving joint is locked, at
            its value in ``lock`` or at 0 (a joint named in both is refused). None:
            every joint not in ``lock``.
        package_dirs: extra directories to resolve ``package://`` mesh URIs.
        allow_mesh_dirs: more directories mesh files may be in, besides the URDF's folder
            and the package directories (see :mod:`pdg_pin.meshes`).

    Raises:
        ModelError: unknown name, unknown joint, or a joint pdg_pin cannot tune.
        InputError: a lock value out of range, ``tune`` and ``lock`` inconsistent.
        UrdfError: the URDF is unreadable, hostile or invalid.
    """
    name, path, dirs = _resolve(spec)
    dirs = tuple(dirs) + tuple(os.fspath(d) for d in package_dirs)
    document = read_urdf(path, package_dirs=dirs, allow_mesh_dirs=allow_mesh_dirs)
    full = build_model(document)
    locked = _parse_locks(lock)
    robot_name = name or document.name
    if tune is not None:
        locked = _locks_of_tune(full, tune, locked, robot_name)
    model = _lock_joints(full, locked, robot_name)
    tree = model_joints(model)
    if model.nv == 0:
        raise ModelError(
            f"'{shown(robot_name)}' has no actuated joint to tune"
            + (" after locking " + shown_names(list(locked)) if locked else ": all its joints are fixed")
            + "; pdg_pin tunes revolute, continuous and prismatic joints"
        )
    check_zero_mass_links(document.zero_mass_links, set(model.names))
    for joint in document.massless_joints:
        if joint in model.names:
            raise ModelError(
                f"joint '{shown(joint)}' moves no mass (every link after it is massless), so its inertia is "
                f"zero and no gain is meaningful; {{parameter}} {shown(joint)} or give those links an <inertial>",
                parameter="lock", joint=joint,
            )
    mimic = tuple(m for m in document.mimic.values() if m.joint in model.names)
    if mimic:
        warnings.warn(PdgWarning(_mimic_warning(mimic, locked)), stacklevel=2)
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
        mimic=mimic,
    )


def _mimic_warning(mimic: Sequence[Mimic], locked: dict[str, float]) -> str:
    """One warning about the mimic joints left in the model, naming each master."""
    couplings = []
    for m in mimic:
        text = f"joint '{shown(m.joint)}' mimics '{shown(m.master)}' (multiplier {m.multiplier:g}, offset {m.offset:g})"
        if m.master in locked:
            text += f", whose master is locked: lock it at {m.multiplier * locked[m.master] + m.offset:g} to keep the coupling"
        couplings.append(text)
    return (
        f"{shown_names(couplings, quote=False)} in the URDF; pdg_pin tunes each as an independent joint for now: "
        "n counts it, and every gain scales with n (lock it, or tune only the other joints, to leave it out)"
    )


def _unknown_joint(name: str, names: Sequence[str], robot_name: str, action: str) -> ModelError:
    """``cannot lock 'elbow': ur5 has no such joint; did you mean ...``"""
    close = difflib.get_close_matches(name, names, n=3, cutoff=0.4) if len(name) <= QUOTE_LIMIT else []
    hint = f"did you mean {', '.join(close)}?" if close else f"its joints: {shown(', '.join(names))}"
    return ModelError(
        f"cannot {action} '{shown(name)}': {shown(robot_name)} has no such joint; {hint}", joint=name
    )


def _locks_of_tune(
    full: pin.Model, tune: Sequence[str] | str, locked: dict[str, float], robot_name: str
) -> dict[str, float]:
    """The locks that leave exactly ``tune``: every other moving joint, at its ``locked``
    value or 0."""
    names = list(full.names[1:])
    wanted = [tune] if isinstance(tune, str) else [str(t) for t in tune]
    if not wanted:
        raise InputError("{parameter} names no joint; give at least one joint to tune", parameter="tune")
    for joint in wanted:
        if joint not in names:
            raise _unknown_joint(joint, names, robot_name, "tune")
    chosen = set(wanted)
    order = [n for n in names if n in chosen]
    if list(dict.fromkeys(wanted)) != order:
        raise InputError(
            f"{{parameter}} lists the joints in another order than the model's ({shown(', '.join(order))}); "
            "list them in that order, the order of every per-joint value",
            parameter="tune",
            expected=order,
            got=wanted,
        )
    both = [j for j in locked if j in chosen]
    if both:
        raise InputError(
            f"joint(s) {shown_names(both)} are both tuned and locked; name each joint in one of tune and lock",
            parameter="lock",
            joint=both[0],
        )
    return {**{n: locked.get(n, 0.0) for n in names if n not in chosen}, **locked}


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
    _, path, dirs = _resolve(spec)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        document = read_urdf(path, package_dirs=tuple(dirs) + tuple(os.fspath(d) for d in package_dirs),
                             allow_mesh_dirs=allow_mesh_dirs)
    return tuple(build_model(document).names[1:])


def _parse_locks(lock: Sequence[str] | dict[str, float] | str) -> dict[str, float]:
    """Joint name -> locked coordinate, from names, ``NAME=VALUE`` strings or a dict."""
    if isinstance(lock, str):  # one joint, not its characters
        lock = [lock]
    items: list[tuple[str, object]] = []
    if isinstance(lock, dict):
        items = [(str(jname), value) for jname, value in lock.items()]
    else:
        for entry in lock:
            jname, _, text = str(entry).partition("=")
            items.append((jname, text or 0.0))
    result = {}
    for jname, value in items:
        try:
            if isinstance(value, bool):
                raise TypeError
            number = float(value)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise InputError(
                f"cannot read locked joint '{shown(jname)}' = {shown(repr(value))}; "
                "give a number (rad or m): NAME or NAME=VALUE",
                parameter="lock",
                joint=jname,
            ) from None
        if not math.isfinite(number):
            raise InputError(
                f"locked joint '{shown(jname)}' has a non-finite value {number}", parameter="lock", joint=jname
            )
        result[jname] = number
    return result


def _lock_joints(full: pin.Model, locked: dict[str, float], robot_name: str) -> pin.Model:
    if not locked:
        return full
    names = list(full.names[1:])
    reference = pin.neutral(full)
    ids = []
    for jname, value in locked.items():
        if jname not in names:
            raise _unknown_joint(jname, names, robot_name, "lock")
        joint_id = full.getJointId(jname)
        if full.joints[joint_id].nv != 1:
            raise ModelError(f"cannot lock '{shown(jname)}' at {value:g}: it is not a 1-DOF joint", joint=jname)
        _check_lock_value(full, joint_id, jname, value)
        delta = np.zeros(full.nv)
        delta[full.idx_vs[joint_id]] = value
        reference = pin.integrate(full, reference, delta)
        ids.append(joint_id)
    return pin.buildReducedModel(full, ids, reference)


def _check_lock_value(full: pin.Model, joint_id: int, name: str, value: float) -> None:
    """A locked coordinate within the joint's limits (a zero range counts as the full
    turn, as for tuning), or within +-MAX_LOCKED_MAGNITUDE on a joint without limits."""
    kind = joint_type(full, joint_id)
    unit = "m" if kind == "prismatic" else "rad"
    lower, upper = -math.inf, math.inf
    if kind != "continuous":
        iq = full.idx_qs[joint_id]
        lower, upper = float(full.lowerPositionLimit[iq]), float(full.upperPositionLimit[iq])
        if kind == "revolute" and lower == upper:
            lower, upper = -math.pi, math.pi
    if math.isfinite(lower) and math.isfinite(upper):
        if not lower <= value <= upper:
            raise InputError(
                f"cannot lock '{shown(name)}' at {value:g} {unit}: outside its limits [{lower:.6g}, {upper:.6g}] {unit}; "
                "give a value within them",
                parameter="lock",
                joint=name,
                expected=(lower, upper),
                got=value,
            )
    elif abs(value) > MAX_LOCKED_MAGNITUDE:
        raise InputError(
            f"cannot lock '{shown(name)}' at {value:g} {unit}: a {kind} joint without limits is locked within "
            f"+-{MAX_LOCKED_MAGNITUDE:g} {unit}; is it a typo or a unit error?",
            parameter="lock",
            joint=name,
            expected=(-MAX_LOCKED_MAGNITUDE, MAX_LOCKED_MAGNITUDE),
            got=value,
        )
