"""pdg_pin's URDF extension for closed chains: loop closures and actuated joints.

A closed chain (the paper's four-bar, Section V) is written as a URDF *spanning tree*
plus one cut joint per loop, declared with pdg_pin's extension element, which
Pinocchio's URDF parser and other URDF tools ignore::

    <robot name="..." xmlns:pdg="urn:pdg_pin:urdf-extensions:1">
      ...
      <pdg:loop_closure name="slider_pin" type="revolute">
        <pdg:parent link="crank2"/>          <!-- link carrying the cut joint frame -->
        <pdg:child link="slider_block"/>     <!-- its origin is pinned to that frame -->
        <pdg:origin xyz="0 0.24 0" rpy="0 0 0"/>  <!-- joint frame in the parent link -->
        <pdg:axis xyz="1 0 0"/>              <!-- revolute axis, in the joint frame -->
      </pdg:loop_closure>
      <transmission name="...">             <!-- standard URDF: an actuated joint -->
        <joint name="crank1_joint"/> ...
      </transmission>

``type`` is ``revolute`` (the child's origin on the joint frame's origin and its axis
aligned with the joint axis: 3 + 3 residual rows) or ``spherical`` (the point only: 3
rows). The actuated joints of a closed chain are the joints named by the URDF's
``<transmission>`` elements; the other tree joints are passive.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..exceptions import ModelError, UrdfError
from ..validation import shown, shown_names

#: XML namespace of pdg_pin's URDF extension elements.
PDG_NAMESPACE = "urn:pdg_pin:urdf-extensions:1"
_TAG = f"{{{PDG_NAMESPACE}}}"
CLOSURE_TYPES = ("revolute", "spherical")


@dataclass(frozen=True, eq=False)
class LoopClosure:
    """One cut joint closing a kinematic loop (``<pdg:loop_closure>``).

    Attributes:
        name: the element's name.
        kind: ``revolute`` or ``spherical``.
        parent: link carrying the cut joint's frame.
        child: link whose origin is pinned to that frame.
        placement: the joint frame in the parent link's frame (``<origin>``).
        axis: unit axis of a revolute cut joint, in the joint frame, shape (3,).
    """

    name: str
    kind: str
    parent: str
    child: str
    placement: pin.SE3
    axis: NDArray[np.float64]

    @property
    def rows(self) -> int:
        """Residual rows: 3 (point) + 3 (axis alignment, revolute only)."""
        return 6 if self.kind == "revolute" else 3


def _floats(text: str | None, count: int, what: str, default: str) -> NDArray[np.float64]:
    tokens = (text if text is not None else default).split()
    try:
        values = np.array([float(t) for t in tokens])
    except ValueError:
        raise UrdfError(f"{what} must be {count} numbers, got '{text}'") from None
    if values.size != count or not np.all(np.isfinite(values)):
        raise UrdfError(f"{what} must be {count} finite numbers, got '{text}'")
    return values


def parse_loop_closures(root: ET.Element) -> tuple[LoopClosure, ...]:
    """The ``<pdg:loop_closure>`` elements of a parsed ``<robot>`` element.

    Raises:
        UrdfError: a closure without name, with an unknown type, a missing or unknown
            link, or malformed numbers.
    """
    links = {link.get("name") for link in root.findall("link")}
    closures = []
    for element in root.findall(f"{_TAG}loop_closure"):
        name = element.get("name")
        if not name:
            raise UrdfError("a <pdg:loop_closure> has no name attribute; name it")
        kind = element.get("type", "revolute")
        if kind not in CLOSURE_TYPES:
            raise UrdfError(f"loop closure '{name}' has type '{kind}'; use one of {list(CLOSURE_TYPES)}")
        ends = {}
        for end in ("parent", "child"):
            sub = element.find(f"{_TAG}{end}")
            link = sub.get("link") if sub is not None else None
            if link is None:
                raise UrdfError(f"loop closure '{name}' has no <pdg:{end} link=...>")
            if link not in links:
                raise UrdfError(f"loop closure '{name}' refers to {end} link '{link}', which does not exist")
            ends[end] = link
        if ends["parent"] == ends["child"]:
            raise UrdfError(f"loop closure '{name}' joins link '{ends['parent']}' to itself")
        origin = element.find(f"{_TAG}origin")
        xyz = _floats(origin.get("xyz") if origin is not None else None, 3, f"loop closure '{name}' xyz", "0 0 0")
        rpy = _floats(origin.get("rpy") if origin is not None else None, 3, f"loop closure '{name}' rpy", "0 0 0")
        axis_el = element.find(f"{_TAG}axis")
        axis = _floats(axis_el.get("xyz") if axis_el is not None else None, 3, f"loop closure '{name}' axis", "1 0 0")
        norm = float(np.linalg.norm(axis))
        if norm < 1e-12:
            raise UrdfError(f"loop closure '{name}' has a zero axis; give <pdg:axis xyz='1 0 0'> or similar")
        placement = pin.SE3(pin.rpy.rpyToMatrix(*rpy), xyz)
        closures.append(LoopClosure(name, kind, ends["parent"], ends["child"], placement, axis / norm))
    return tuple(closures)


def transmission_joints(root: ET.Element) -> tuple[str, ...]:
    """Joint names of the URDF's ``<transmission>`` elements, in file order, unique."""
    names: list[str] = []
    for transmission in root.findall("transmission"):
        for joint in transmission.findall("joint"):
            name = joint.get("name")
            if name and name not in names:
                names.append(name)
    return tuple(names)


def closed_chain_of(
    closures: tuple[LoopClosure, ...], transmissions: tuple[str, ...], model: pin.Model, robot_name: str
) -> tuple[str, ...]:
    """The actuated joints (in model order) of a closed chain whose tree gave ``model``,
    its closures and transmission joints parsed by the intake (:class:`UrdfDocument`);
    ``()`` for an open chain.

    Raises:
        ModelError: a closed chain without transmissions, whose transmissions name joints
            that are not in the model, or whose closure links are not in it.
    """
    if not closures:
        return ()
    names = list(model.names[1:])
    if not transmissions:
        raise ModelError(
            f"'{shown(robot_name)}' is a closed chain but declares no actuated joint; add a "
            "<transmission> with <joint name=...> for each actuated joint"
        )
    missing = [name for name in transmissions if name not in names]
    if missing:
        raise ModelError(
            f"'{shown(robot_name)}': transmission joint(s) {shown_names(missing)} are not movable joints "
            f"of the model ({shown(', '.join(names))}); fix the <transmission> or do not lock them"
        )
    for closure in closures:
        for link in (closure.parent, closure.child):
            if not model.existFrame(link):
                raise ModelError(f"loop closure '{shown(closure.name)}': link '{shown(link)}' is not in the model")
    return tuple(name for name in names if name in transmissions)
