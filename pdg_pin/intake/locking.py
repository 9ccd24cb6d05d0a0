"""Joints left out of the tuning: locks (``lock``), the joints to tune (``tune``), and the
mimic joints that follow a locked or tuned master.

A locked joint is removed from the model at its coordinate (Pinocchio's
``buildReducedModel``); the value must lie within the joint's limits.
"""

from __future__ import annotations

import difflib
import math
import warnings
from collections.abc import Callable, Iterable, Sequence

import numpy as np
import pinocchio as pin

from ..exceptions import InputError, ModelError, PdgWarning
from ..validation import QUOTE_LIMIT, number_text, shown, shown_names
from .joints import joint_type
from .structure import Mimic

#: Largest magnitude of a locked coordinate on a joint without finite limits (a
#: continuous joint) [rad or m]: 1000 rad is 159 turns, 1000 m beyond any arm; a larger
#: value is a typo or a unit error (and sin/cos of 1e308 keep no digit of the angle).
MAX_LOCKED_MAGNITUDE = 1e3


def mimic_note(coupled: Sequence[Mimic], followers: Sequence[Mimic], locked: dict[str, float]) -> str:
    """One line on the URDF's mimic couplings: the joints that follow a tuned master (not
    tuned themselves), and those locked with their locked master."""
    parts = [
        f"joint '{shown(m.joint)}' mimics '{shown(m.master)}' (multiplier {m.multiplier:g}, offset "
        f"{m.offset:g}): it follows its master and is not tuned"
        for m in coupled
    ]
    parts += [
        f"joint '{shown(m.joint)}' mimics '{shown(m.master)}', which is locked: locked with it at {locked[m.joint]:g}"
        for m in followers
    ]
    return shown_names(parts, quote=False) + " (lock a mimic joint to leave its coupling out)"


def tuned_followers(couplings: Iterable[Mimic], tune: Sequence[str] | str) -> set[str]:
    """The mimic joints whose master is tuned: they follow it, so ``tune`` does not lock them."""
    wanted = {tune} if isinstance(tune, str) else {str(t) for t in tune}
    return {m.joint for m in couplings if m.master in wanted}


def lock_followers(couplings: Iterable[Mimic], locked: dict[str, float]) -> dict[str, float]:
    """``locked`` plus every mimic joint whose master is locked, at the value the coupling
    gives it (``multiplier * master + offset``)."""
    extra = {
        m.joint: m.multiplier * locked[m.master] + m.offset
        for m in couplings
        if m.master in locked and m.joint not in locked
    }
    return {**locked, **extra}


def unknown_joint(name: str, names: Sequence[str], robot_name: str, action: str) -> ModelError:
    """``cannot lock 'elbow': ur5 has no such joint; did you mean ...``"""
    close = difflib.get_close_matches(name, names, n=3, cutoff=0.4) if len(name) <= QUOTE_LIMIT else []
    hint = f"did you mean {', '.join(close)}?" if close else f"its joints: {shown(', '.join(names))}"
    return ModelError(f"cannot {action} '{shown(name)}': {shown(robot_name)} has no such joint; {hint}", joint=name)


def locks_of_tune(
    full: pin.Model,
    tune: Sequence[str] | str,
    locked: dict[str, float],
    robot_name: str,
    couplings: Iterable[Mimic] = (),
) -> dict[str, float]:
    """The locks that leave exactly ``tune`` (and the mimic joints that follow a tuned
    master, :func:`tuned_followers`): every other moving joint, at its ``locked`` value or
    at :func:`default_lock` (0, or the limit nearest 0 when 0 is outside the joint's range:
    one warning names those).

    Raises:
        ModelError: a joint ``tune`` names that the model does not have.
        InputError: no joint, joints out of model order, a joint both tuned and locked, a
            mimic joint without its master (it is not tuned on its own: it follows it).
    """
    names = list(full.names[1:])
    wanted = [tune] if isinstance(tune, str) else [str(t) for t in tune]
    if not wanted:
        raise InputError("{parameter} names no joint; give at least one joint to tune", parameter="tune")
    for joint in wanted:
        if joint not in names:
            raise unknown_joint(joint, names, robot_name, "tune")
    chosen = set(wanted)
    couplings = list(couplings)
    orphans = [m for m in couplings if m.joint in chosen and m.master not in chosen]
    if orphans:
        mimic = orphans[0]
        raise InputError(
            f"{{parameter}} names joint '{shown(mimic.joint)}', which mimics '{shown(mimic.master)}' and follows it: "
            f"it is not tuned on its own; tune its master '{shown(mimic.master)}' instead (both fingers of a "
            "gripper follow one gain), or leave it out to lock it with its master",
            parameter="tune",
            joint=mimic.joint,
            expected=mimic.master,
            got=mimic.joint,
        )
    followers = tuned_followers(couplings, wanted)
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
    held = {
        n: locked[n] if n in locked else default_lock(full, n) for n in names if n not in chosen and n not in followers
    }
    moved = {n: v for n, v in held.items() if n not in locked and v != 0.0}
    if moved:
        one = len(moved) == 1
        parts = [
            f"'{shown(n)}' at {v:.6g} {_unit(full, n)} (its range: {_range_text(full, n)})" for n, v in moved.items()
        ]
        warnings.warn(
            PdgWarning(
                f"tune holds the joints it does not name at 0, which is outside the limits of "
                f"{'one' if one else 'some'} of them: locked {shown_names(parts, quote=False)}, the limit nearest 0; "
                f"to hold {'it' if one else 'them'} elsewhere, give a value in lock (NAME=VALUE)"
            ),
            stacklevel=3,
        )
    return {**held, **locked}


def _limits(full: pin.Model, name: str) -> tuple[float, float]:
    """A joint's position range as tuning takes it: infinite for a continuous joint, a full
    turn for a revolute joint with ``lower = upper`` (a placeholder for no limits)."""
    joint_id = full.getJointId(name)
    kind = joint_type(full, joint_id)
    if kind == "continuous" or full.joints[joint_id].nq != 1:
        return -math.inf, math.inf
    iq = full.idx_qs[joint_id]
    lower, upper = float(full.lowerPositionLimit[iq]), float(full.upperPositionLimit[iq])
    if kind == "revolute" and lower == upper:
        return -math.pi, math.pi
    return lower, upper


def _unit(full: pin.Model, name: str) -> str:
    return "m" if joint_type(full, full.getJointId(name)) == "prismatic" else "rad"


def _range_text(full: pin.Model, name: str) -> str:
    lower, upper = _limits(full, name)
    return f"[{lower:.6g}, {upper:.6g}] {_unit(full, name)}"


def default_lock(full: pin.Model, name: str) -> float:
    """Where ``tune`` holds a joint it does not name: 0, or the end of its range nearest 0
    when 0 is outside it (panda's ``panda_joint4``: [-3.07, -0.07] rad)."""
    lower, upper = _limits(full, name)
    return min(max(0.0, lower), upper)


def parse_locks(lock: Sequence[str] | dict[str, float] | str) -> dict[str, float]:
    """Joint name -> locked coordinate, from names, ``NAME=VALUE`` strings or a dict."""
    if isinstance(lock, str):  # one joint, not its characters
        lock = [lock]
    items: list[tuple[str, object]] = []
    if isinstance(lock, dict):
        items = [(str(jname), value) for jname, value in lock.items()]
        texts = [(jname, value) for jname, value in items if isinstance(value, str)]
        if texts:  # a mapping holds numbers; text is the NAME=VALUE form's
            raise InputError(
                f"locked joint '{shown(texts[0][0])}' is given as text {shown(repr(texts[0][1]))}; "
                "give the value as a number (rad or m)",
                parameter="lock",
                joint=texts[0][0],
            )
    else:
        for entry in lock:
            jname, _, text = str(entry).partition("=")
            items.append((jname, text or 0.0))
    result = {}
    for jname, value in items:
        try:
            if isinstance(value, bool):
                raise TypeError
            number = number_text(value) if isinstance(value, str) else float(value)  # type: ignore[arg-type]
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


def lock_joints(full: pin.Model, locked: dict[str, float], robot_name: str) -> pin.Model:
    """``full`` with the ``locked`` joints removed at their coordinates (Pinocchio's
    ``buildReducedModel``).

    Raises:
        ModelError: an unknown joint, or one that is not 1-DOF.
        InputError: a value outside the joint's limits (:func:`check_lock_value`).
    """
    if not locked:
        return full
    names = list(full.names[1:])
    reference = pin.neutral(full)
    ids = []
    for jname, value in locked.items():
        if jname not in names:
            raise unknown_joint(jname, names, robot_name, "lock")
        joint_id = full.getJointId(jname)
        if full.joints[joint_id].nv != 1:
            raise ModelError(f"cannot lock '{shown(jname)}' at {value:g}: it is not a 1-DOF joint", joint=jname)
        check_lock_value(full, joint_id, jname, value)
        delta = np.zeros(full.nv)
        delta[full.idx_vs[joint_id]] = value
        reference = pin.integrate(full, reference, delta)
        ids.append(joint_id)
    return _reduced(full, ids, reference)


#: Appended to a joint's name (and its frame's) while Pinocchio reduces the model: a name no
#: URDF can hold (XML has no NUL), so it is unique.
_REDUCING = "\x00pdg-joint"


def _reduced(full: pin.Model, ids: list[int], reference: np.ndarray) -> pin.Model:
    """``buildReducedModel``, also for a URDF where a joint and a link share a name (legal:
    they are different elements). Pinocchio 4.1's reduction looks frames up by name alone and
    fails ("Several frames match the filter") there, so those joints and their frames are
    renamed while it runs, and named back after."""
    bodies = {frame.name for frame in full.frames if frame.type == pin.FrameType.BODY}
    shared = {name for name in full.names[1:] if name in bodies} | {
        frame.name for frame in full.frames if frame.type != pin.FrameType.BODY and frame.name in bodies
    }
    if not shared:
        return pin.buildReducedModel(full, ids, reference)
    renamed = full.copy()
    for j in range(1, renamed.njoints):
        if renamed.names[j] in shared:
            renamed.names[j] = renamed.names[j] + _REDUCING
    _rename_frames(renamed, lambda f: f.type != pin.FrameType.BODY and f.name in shared, lambda n: n + _REDUCING)
    model = pin.buildReducedModel(renamed, ids, reference)
    for j in range(1, model.njoints):
        model.names[j] = model.names[j].removesuffix(_REDUCING)
    _rename_frames(model, lambda f: f.name.endswith(_REDUCING), lambda n: n.removesuffix(_REDUCING))
    return model


def _rename_frames(model: pin.Model, which: Callable[[pin.Frame], bool], rename: Callable[[str], str]) -> None:
    for k, frame in enumerate(model.frames):
        if which(frame):
            frame.name = rename(frame.name)
            model.frames[k] = frame


def check_lock_value(full: pin.Model, joint_id: int, name: str, value: float) -> None:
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
