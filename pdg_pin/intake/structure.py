"""The structure of a URDF, checked: links, joints, numbers, axes and limits, the tree,
mimic couplings (the checks :func:`pdg_pin.intake.urdf.parse_urdf` runs, each message
naming the offending element)."""

from __future__ import annotations

import math
import re
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass

from ..exceptions import PdgWarning, UrdfError
from ..validation import shown

#: Largest number of links accepted: far above any arm (example-robot-data's largest
#: has 130), far below what breaks Pinocchio 4.1's parser (a 5000-link chain
#: segfaults it with the default 8 MB stack; 3000 links still load).
MAX_LINKS = 2_000

JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
#: Joint types pdg_pin tunes (one actuated coordinate each).
MOVING_JOINT_TYPES = ("revolute", "continuous", "prismatic")
#: Moving joints that turn their child: a link's rotational inertia enters M(q) only
#: through these (a prismatic joint translates, and a massless link's translation
#: moves no mass).
ROTATING_JOINT_TYPES = ("revolute", "continuous")
#: The name of an engine's implicit world frame: a joint may have it as parent in a
#: file that declares no such link (Drake's convention).
WORLD = "world"
#: Joint types that need a <limit> element (URDF specification).
_LIMITED_TYPES = ("revolute", "prismatic")

#: A decimal number as C++ ``std::stod`` (urdfdom) and Python both read it. Python's
#: ``float`` alone would also take ``1_000``, ``infinity`` or surrounding blanks.
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?\Z")
_NON_FINITE = re.compile(r"[+-]?(?:nan|inf|infinity)\Z", re.IGNORECASE)

#: Numeric attributes of the URDF specification: element tag -> attribute -> number
#: of components. Checked everywhere below <link>, <joint> and <material>.
_NUMERIC: dict[str, dict[str, int]] = {
    "origin": {"xyz": 3, "rpy": 3},
    "axis": {"xyz": 3},
    "mass": {"value": 1},
    "inertia": dict.fromkeys(("ixx", "ixy", "ixz", "iyy", "iyz", "izz"), 1),
    "limit": dict.fromkeys(("lower", "upper", "effort", "velocity"), 1),
    "dynamics": dict.fromkeys(("damping", "friction"), 1),
    "safety_controller": dict.fromkeys(("soft_lower_limit", "soft_upper_limit", "k_position", "k_velocity"), 1),
    "calibration": dict.fromkeys(("rising", "falling", "reference_position"), 1),
    "mimic": dict.fromkeys(("multiplier", "offset"), 1),
    "color": {"rgba": 4},
    "box": {"size": 3},
    "cylinder": dict.fromkeys(("radius", "length"), 1),
    "capsule": dict.fromkeys(("radius", "length"), 1),
    "sphere": {"radius": 1},
    "mesh": {"scale": 3},
}
#: An axis shorter than this is zero-length (Pinocchio normalises the axis).
_MIN_AXIS_NORM = 1e-9
#: An offset longer than this [m] in a joint or inertial <origin> is suspicious: the
#: largest arms reach a few metres (example-robot-data's longest offset is 1.6 m), and
#: a URDF written in millimetres has offsets of hundreds.
_SUSPICIOUS_LENGTH = 50.0


@dataclass(frozen=True)
class Mimic:
    """A ``<mimic>`` coupling of the URDF: ``joint = multiplier * master + offset``.

    Attributes:
        joint: the mimic joint.
        master: the joint it follows (``<mimic joint=...>``).
        multiplier: ``<mimic multiplier>`` (default 1) [-, or m/rad and rad/m between a
            prismatic and a revolute joint].
        offset: ``<mimic offset>`` (default 0) [rad or m].
    """

    joint: str
    master: str
    multiplier: float = 1.0
    offset: float = 0.0


def check_links(root: ET.Element, where: str) -> dict[str, ET.Element]:
    """Unique, named links with valid numbers and inertials; name -> element."""
    elements = root.findall("link")
    if not elements:
        raise UrdfError(f"{where} has no <link>; a robot needs at least one")
    if len(elements) > MAX_LINKS:
        raise UrdfError(
            f"{where} has {len(elements)} links, above the limit of {MAX_LINKS} "
            "(an arm has tens); is it really one robot?"
        )
    links: dict[str, ET.Element] = {}
    for element in elements:
        name = element.get("name")
        if not name:
            raise UrdfError(f"{where} has a <link> without a name attribute; give every link a unique name")
        if name in links:
            raise UrdfError(f"{where} has two links named '{shown(name)}'; link names must be unique")
        links[name] = element
        check_numbers(element, f"link '{shown(name)}'")
    for material in root.findall("material"):
        check_numbers(material, f"material '{shown(material.get('name') or '?')}'")
    return links


def check_numbers(element: ET.Element, what: str) -> None:
    """Every numeric attribute of the URDF specification below ``element`` is a finite
    number with the right number of components."""
    for child in element.iter():
        spec = _NUMERIC.get(child.tag)
        if spec is None:
            continue
        for key, size in spec.items():
            value = child.get(key)
            if value is None:
                continue
            tokens = value.split()
            given = shown(value)
            if len(tokens) != size:
                raise UrdfError(f'{what}: <{child.tag} {key}="{given}"> needs {size} number(s), got {len(tokens)}')
            for token in tokens:
                if _NON_FINITE.match(token) or (_NUMBER.match(token) and not math.isfinite(float(token))):
                    raise UrdfError(f'{what}: <{child.tag} {key}="{given}"> is not finite; give a finite number')
                if not _NUMBER.match(token):
                    raise UrdfError(
                        f'{what}: <{child.tag} {key}="{given}"> is not a number (units and words are not allowed)'
                    )


def attribute_floats(element: ET.Element, key: str, default: str) -> list[float]:
    """Numbers of an attribute already checked by check_numbers."""
    return [float(t) for t in element.get(key, default).split()]


def moving_depths(
    links: dict[str, ET.Element], tree: dict[str, tuple[str, str]], joint_type: dict[str, str]
) -> dict[str, int]:
    """Number of moving joints between each link and the root (0: welded to the root).

    Linear in the number of links (each is resolved once), so a long chain stays fast.
    """
    depth: dict[str, int] = {}
    for name in links:
        path, link = [], name
        while link not in depth and link in tree:
            path.append(link)
            link = tree[link][1]
        level = depth.get(link, 0)  # a resolved link, or the root
        for below in reversed(path):  # from the top of the walk down to ``name``
            level += joint_type[tree[below][0]] != "fixed"
            depth[below] = level
        depth.setdefault(name, level)
    return depth


def check_joints(root: ET.Element, where: str, links: dict[str, ET.Element]) -> dict[str, tuple[str, str]]:
    """Joint names, types, ends, numbers, axes and limits; child link -> (joint, parent)."""
    tree: dict[str, tuple[str, str]] = {}
    names: set[str] = set()
    for joint in root.findall("joint"):
        jname = joint.get("name")
        if not jname:
            raise UrdfError(f"{where} has a <joint> without a name attribute; give every joint a unique name")
        what = f"joint '{shown(jname)}'"
        if jname in names:
            raise UrdfError(f"{where} has two joints named '{shown(jname)}'; joint names must be unique")
        names.add(jname)
        jtype = joint.get("type")
        if jtype is None:
            raise UrdfError(f'{what} has no type; add type="revolute" (or continuous, prismatic, fixed)')
        if jtype not in JOINT_TYPES:
            raise UrdfError(f"{what} has unknown type '{shown(jtype)}'; use revolute, continuous, prismatic or fixed")
        if jtype in ("floating", "planar"):
            raise UrdfError(
                f"{what} is {jtype}: pdg_pin tunes fixed-base arms; bolt the arm to its base by making "
                f'it type="fixed" (or remove it and its world link)'
            )
        ends = {}
        for end in ("parent", "child"):
            element = joint.find(end)
            link = element.get("link") if element is not None else None
            if link is None:
                raise UrdfError(f'{what} has no <{end} link="...">; name the {end} link')
            if link not in links:
                raise UrdfError(
                    f"{what} refers to {end} link '{shown(link)}', which does not exist; check the spelling"
                )
            ends[end] = link
        if ends["parent"] == ends["child"]:
            raise UrdfError(f"{what} connects link '{shown(ends['child'])}' to itself")
        if ends["child"] in tree:
            raise UrdfError(
                f"link '{shown(ends['child'])}' is the child of two joints ('{shown(tree[ends['child']][0])}' and "
                f"'{shown(jname)}'); a URDF must be a tree (declare loop closures with the pdg_pin extension)"
            )
        tree[ends["child"]] = (jname, ends["parent"])
        check_numbers(joint, what)
        if jtype in MOVING_JOINT_TYPES:
            check_axis_and_limits(joint, what, jtype)
    return tree


def check_axis_and_limits(joint: ET.Element, what: str, jtype: str) -> None:
    axis = joint.find("axis")
    if axis is not None and math.hypot(*attribute_floats(axis, "xyz", "1 0 0")) < _MIN_AXIS_NORM:
        raise UrdfError(
            f'{what} has a zero-length <axis xyz="{shown(axis.get("xyz"))}">; give its direction, e.g. "0 0 1"'
        )
    limit = joint.find("limit")
    if jtype not in _LIMITED_TYPES:
        return
    missing = [] if limit is None else [key for key in ("effort", "velocity") if limit.get(key) is None]
    if missing:  # as ManiSkill's Koch arm ships (urdfdom, hence Pinocchio, refuses it too)
        raise UrdfError(
            f"{what} has a <limit> without {' or '.join(missing)}, which URDF requires of a {jtype} joint; add "
            + " and ".join(f'{key}="..."' for key in missing)
            + " (the drive's largest torque or force, and speed; pdg_pin reads the effort as the drive's limit)"
        )
    if limit is None:
        raise UrdfError(
            f'{what} is {jtype} and needs <limit lower="..." upper="..." effort="..." velocity="...">; '
            + ('use type="continuous" for a joint without position limits' if jtype == "revolute" else "add it")
        )
    lower, upper = attribute_floats(limit, "lower", "0")[0], attribute_floats(limit, "upper", "0")[0]
    if lower > upper:
        raise UrdfError(f"{what} has lower limit {lower:g} > upper limit {upper:g}; swap them")
    if jtype == "prismatic" and lower == upper:
        raise UrdfError(
            f"{what} is prismatic with no range (lower = upper = {lower:g}); add <limit lower=... upper=...> "
            'or make it type="fixed"'
        )
    for key in ("effort", "velocity"):
        value = attribute_floats(limit, key, "0")[0]
        if value < 0:
            raise UrdfError(f'{what} has a negative <limit {key}="{value:g}">; limits are magnitudes')


def check_tree(where: str, links: dict[str, ET.Element], tree: dict[str, tuple[str, str]]) -> None:
    """One root, every link reachable from it (no cycle, no second tree)."""
    roots = [name for name in links if name not in tree]
    if not roots:
        raise UrdfError(f"{where} has no root link (every link has a parent): the joints form a cycle")
    if len(roots) > 1:
        listed = ", ".join(f"'{shown(r)}'" for r in roots[:5]) + (", ..." if len(roots) > 5 else "")
        raise UrdfError(f"{where} has {len(roots)} root links ({listed}); connect them into one tree with joints")
    children: dict[str, list[str]] = {}
    for child, (_, parent) in tree.items():
        children.setdefault(parent, []).append(child)
    reached, stack = {roots[0]}, [roots[0]]
    while stack:  # iterative: a deep chain must not exhaust the Python stack
        for child in children.get(stack.pop(), ()):
            reached.add(child)
            stack.append(child)
    if len(reached) != len(links):
        looped = next(name for name in links if name not in reached)
        raise UrdfError(f"{where} has a cycle through link '{shown(looped)}'; a URDF must be a tree")


def warn_long_offsets(root: ET.Element, where: str) -> None:
    """Warn once when a joint or centre-of-mass offset is implausibly long (units?)."""
    for element, what in [(j, f"joint '{shown(j.get('name'))}'") for j in root.findall("joint")] + [
        (i, f"link '{shown(link.get('name'))}' <inertial>")
        for link in root.findall("link")
        for i in link.findall("inertial")
    ]:
        origin = element.find("origin")
        if origin is None:
            continue
        length = math.hypot(*attribute_floats(origin, "xyz", "0 0 0"))
        if length > _SUSPICIOUS_LENGTH:
            warnings.warn(
                PdgWarning(
                    f"{where}: {what} has an <origin> offset of {length:g} m; URDF lengths are in metres: "
                    "is the file in millimetres?"
                ),
                stacklevel=4,
            )
            return


def check_mimic(root: ET.Element, joint_type: dict[str, str]) -> dict[str, Mimic]:
    """Mimic joint -> its coupling; a mimic of a missing, fixed or its own joint is
    warned about and ignored (example-robot-data's alex_psyonic_hands has some)."""
    mimic = {}
    for joint in root.findall("joint"):
        element = joint.find("mimic")
        name = str(joint.get("name"))
        if element is None or joint_type[name] not in MOVING_JOINT_TYPES:
            continue
        target = element.get("joint") or ""
        problem = (
            "which does not exist"
            if target not in joint_type
            else "itself"
            if target == name
            else f"a {joint_type[target]} joint"
            if joint_type[target] not in MOVING_JOINT_TYPES
            else None
        )
        if problem is not None:
            warnings.warn(
                PdgWarning(
                    f"joint '{shown(name)}' mimics joint '{shown(str(target))}', {problem}; ignoring that <mimic>"
                    if target != name
                    else f"joint '{shown(name)}' mimics itself; ignoring that <mimic>"
                ),
                stacklevel=4,
            )
            continue
        multiplier, offset = (
            attribute_floats(element, key, default)[0] for key, default in (("multiplier", "1"), ("offset", "0"))
        )
        mimic[name] = Mimic(joint=name, master=target, multiplier=multiplier, offset=offset)
    return mimic


def add_implicit_world(root: ET.Element) -> bool:
    """Add ``<link name="world"/>`` when a joint's parent is ``world`` and no link has
    that name (an engine's implicit world frame); True when it was added."""
    if any(link.get("name") == WORLD for link in root.findall("link")):
        return False
    if not any(parent.get("link") == WORLD for parent in root.findall("joint/parent")):
        return False
    world = ET.Element("link", {"name": WORLD})
    world.tail = root.text
    root.insert(0, world)
    return True
