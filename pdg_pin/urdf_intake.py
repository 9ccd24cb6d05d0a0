"""Reading URDF text safely: the single door through which every model enters.

Every loader (shipped names, example-robot-data names, user paths) goes through
:func:`read_urdf` (or :func:`parse_urdf` for text), then :func:`build_model`:

1. the text is size-checked and parsed by a hardened XML parser
   (:mod:`pdg_pin.urdf_xml`: a ``<!DOCTYPE>`` of any kind, entities and external
   references are refused, so no entity is ever expanded and its target never read;
   undeclared namespace prefixes are declared and ignored; the nesting depth is capped);
2. the model is checked for what Pinocchio needs and what it would get silently wrong
   (see :func:`parse_urdf` for the list), each message naming the offending element;
3. mesh and texture files are resolved and confined (:mod:`pdg_pin.meshes`): those
   missing or outside the allowed directories are dropped with a :class:`PdgWarning`
   (they do not enter the dynamics), the others named by absolute, resolved paths;
4. only then does Pinocchio's URDF parser see the (cleaned) text, with the C++
   parser's own diagnostics captured and turned into :class:`UrdfError`.

What Pinocchio 4.1 does on its own with bad input (why step 2 exists): it *segfaults*
on a 5000-link chain (recursion in the parser; 3000 links still load); it silently
accepts negative masses, non positive-definite inertias, a zero-length axis (a
``RevoluteUnaligned`` joint with a NaN motion), ``lower > upper`` and mimic joints
(ignored); a mass it cannot read (``heavy``, ``0.5kg``, ``1e400``, ``nan``) becomes 0
after a message on the C stderr; entities are left unexpanded; most other errors give
only "The XML stream does not contain a valid URDF model.", and a cycle gives the
misleading "Model does not have any body named ...".

Unknown elements (``<gazebo>``, ``<transmission>``, loop-closure extensions) are
ignored, as other URDF tools do.
"""

from __future__ import annotations

import math
import os
import re
import tempfile
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from .exceptions import PdgWarning, UrdfError
from .meshes import confine_meshes, mesh_roots
from .urdf_inertia import (
    check_inertial,
    massless_joints,
    zero_mass_links,
)
from .urdf_xml import parse_xml
from .validation import shown, shown_names

if TYPE_CHECKING:  # pinocchio is imported lazily by build_model
    import pinocchio as pin

#: Largest URDF accepted [bytes]. Real arm descriptions are well below 1 MB (the
#: largest of example-robot-data, tiago_dual, is 0.3 MB); the cap keeps a hostile or
#: wrong file (a 50 MB mesh dump) from exhausting memory.
MAX_URDF_BYTES = 20_000_000

#: Largest number of links accepted: far above any arm (example-robot-data's largest
#: has 130), far below what breaks Pinocchio 4.1's parser (a 5000-link chain
#: segfaults it with the default 8 MB stack; 3000 links still load).
MAX_LINKS = 2_000

#: Longest chain of moving joints accepted (root to tip). Pinocchio's ``createData``
#: grows as the cube of the depth (0.18 s at 100 joints in a chain, 3.9 s at 300,
#: so about 20 minutes at 2000): a deeper chain would look like a hang. Serial arms
#: have under 10, hands and humanoid arms under 30.
MAX_CHAIN_JOINTS = 100
#: Most moving joints accepted in all. Pinocchio's ``createData`` memory grows as the
#: cube of their number (measured: 0.6 GB at 200 joints, 4.3 GB at 400; a MemoryError
#: at 2000); example-robot-data's largest fixed-base model, tiago_dual, has 101.
MAX_MOVING_JOINTS = 150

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
#: Elements of this namespace are xacro macros: the file needs ``xacro`` first.
_XACRO_NAMESPACE = "{http://www.ros.org/wiki/xacro}"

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


@dataclass(frozen=True)
class UrdfDocument:
    """A URDF that passed the intake checks.

    Attributes:
        text: the URDF XML text to build models from: the file's text, or a
            re-serialisation of ``root`` when the intake changed something (dropped or
            rewrote a mesh, added the implicit ``world`` link, zeroed a massless link's
            inertia). Every mesh and texture file name in it is an absolute, resolved path
            to an existing file inside the allowed directories (:mod:`pdg_pin.meshes`).
        root: the parsed ``<robot>`` element (hardened parser), matching ``text``.
        path: the file it came from, or None for text given directly.
        name: the ``<robot name=...>`` attribute.
        mimic: mimic joint name -> its :class:`Mimic` coupling (Pinocchio's default
            model ignores it; :func:`pdg_pin.robot.load_robot` warns).
        massless_joints: moving joints that move no mass at all (every link after them
            is massless): their inertia is zero, so :func:`pdg_pin.robot.load_robot`
            refuses them unless they are locked.
        zero_mass_links: links with ``<mass value="0">`` and a non-zero ``<inertia>`` ->
            the revolute/continuous joints between the base and them. They are taken as
            massless (their inertia is zeroed in ``text`` and ``root``);
            :func:`pdg_pin.urdf_inertia.check_zero_mass_links` refuses those that a tuned joint turns.
        missing_meshes: mesh/texture file names that were not found (their elements dropped).
        refused_meshes: mesh/texture file names outside the allowed directories (their
            elements dropped; the files were never opened).
    """

    text: str
    root: ET.Element
    path: Path | None
    name: str
    mimic: dict[str, Mimic] = field(default_factory=dict)
    massless_joints: tuple[str, ...] = ()
    zero_mass_links: dict[str, tuple[str, ...]] = field(default_factory=dict)
    missing_meshes: tuple[str, ...] = ()
    refused_meshes: tuple[str, ...] = ()


def read_urdf(
    path: str | Path,
    *,
    package_dirs: Sequence[str | os.PathLike[str]] = (),
    allow_mesh_dirs: Sequence[str | os.PathLike[str]] = (),
) -> UrdfDocument:
    """Read and check a URDF file (see :func:`parse_urdf`).

    Args:
        path: the ``.urdf`` file.
        package_dirs: directories where ``package://`` mesh URIs are resolved (each
            holds package folders); the URDF's own directory is always searched.
        allow_mesh_dirs: more directories mesh files may be in (see :mod:`pdg_pin.meshes`).

    Raises:
        UrdfError: the file is missing, too large, unreadable, not well-formed, hostile
            (DTD or entities) or not a valid robot description.
    """
    path = Path(path)
    named = shown(str(path))
    if path.is_dir():
        raise UrdfError(f"'{named}' is a directory; give the path of a .urdf file")
    if not path.is_file():
        raise UrdfError(f"URDF file '{named}' does not exist (or is not a regular file); check the path")
    size = path.stat().st_size
    if size > MAX_URDF_BYTES:
        raise UrdfError(
            f"URDF file '{named}' is {size / 1e6:.1f} MB, above the {MAX_URDF_BYTES / 1e6:.0f} MB "
            "limit; is it really a robot description?"
        )
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise UrdfError(f"URDF file '{named}' is not UTF-8 text ({exc.reason}); save it as UTF-8") from None
    except OSError as exc:
        raise UrdfError(f"cannot read URDF file '{named}': {exc.strerror}") from None
    return parse_urdf(text, path=path, package_dirs=package_dirs, allow_mesh_dirs=allow_mesh_dirs)


def parse_urdf(
    text: str,
    *,
    path: Path | None = None,
    package_dirs: Sequence[str | os.PathLike[str]] = (),
    allow_mesh_dirs: Sequence[str | os.PathLike[str]] = (),
) -> UrdfDocument:
    """Check URDF text; ``path`` names it in messages and anchors relative mesh paths.

    Refused (:class:`UrdfError`, naming the element): a DTD, entities or external
    references; XML that is not well-formed or truncated, or nested deeper than
    :data:`pdg_pin.urdf_xml.MAX_XML_DEPTH`; a root other than
    ``<robot>``; no link; more than :data:`MAX_LINKS` links, :data:`MAX_MOVING_JOINTS`
    moving joints or a chain of more than :data:`MAX_CHAIN_JOINTS`; unnamed or duplicate links
    and joints; joints without type, of an unknown type, or floating/planar (pdg_pin
    tunes fixed-base arms); a joint referring to a missing link, to its own child, a
    link with two parents, several roots, a cycle; a numeric attribute that is not a
    number, not finite or has the wrong number of components; an ``<inertial>``
    without ``<mass value>`` or ``<inertia>``; a negative mass; an inertia that is not
    positive semi-definite on a link that moves (it would make M(q) indefinite); a
    zero-length axis; a revolute/prismatic joint without ``<limit effort velocity>``,
    with ``lower > upper``, a negative effort or velocity, a prismatic joint with no
    range; an unexpanded xacro file.

    Warned: an inertia breaking the triangle inequality on a link that moves (M(q) stays
    positive definite; published models such as example-robot-data's allegro hands have
    it), a mimic of a missing joint (ignored), a mesh or texture file that does not exist
    or lies outside the allowed directories (dropped, see :mod:`pdg_pin.meshes`).

    Accepted: a link without ``<inertial>`` or with zero mass and zero inertia (a
    massless frame, as UR's ``tool0``); a positive mass with zero inertia (a point
    mass, as the paper's arms); any inertia on a link welded to the base (it does not
    enter M(q)); unknown elements anywhere (``<gazebo>``, extensions), also in a
    namespace prefix the file does not declare (``drake:...``); a joint whose parent is
    ``world`` in a file without a ``world`` link (an engine's implicit world: it becomes
    the fixed base). Recorded for :func:`pdg_pin.robot.load_robot`: mimic joints
    (:class:`Mimic`), moving joints that move no mass (refused unless locked), links
    with ``<mass value="0">`` and a non-zero inertia (taken as massless; see
    :func:`pdg_pin.urdf_inertia.check_zero_mass_links`).
    """
    where = f"URDF '{shown(str(path))}'" if path else "URDF text"
    if len(text) > MAX_URDF_BYTES:
        raise UrdfError(f"{where} is above the {MAX_URDF_BYTES / 1e6:.0f} MB limit; is it really a robot description?")
    if not text.strip():
        raise UrdfError(f"{where} is empty; give a URDF robot description")
    root = parse_xml(text, where)
    if root.tag != "robot":
        raise UrdfError(f"{where} has root element <{shown(root.tag)}>, expected <robot>: is it a URDF?")
    name = root.get("name") or (path.stem if path else "robot")
    if any(str(element.tag).startswith(_XACRO_NAMESPACE) for element in root.iter()):
        raise UrdfError(
            f"{where} is a xacro file, not plain URDF; expand it first: xacro model.urdf.xacro > model.urdf"
        )
    changed = _add_implicit_world(root)
    links = _check_links(root, where)
    tree = _check_joints(root, where, links)
    _check_tree(where, links, tree)
    joint_type = {str(j.get("name")): str(j.get("type")) for j in root.findall("joint")}  # checked above
    moving_joints = sum(t in MOVING_JOINT_TYPES for t in joint_type.values())
    if moving_joints > MAX_MOVING_JOINTS:
        raise UrdfError(
            f"{where} has {moving_joints} moving joints, above the limit of {MAX_MOVING_JOINTS} "
            "(an arm has tens); is it really one robot?"
        )
    depth = _moving_depths(links, tree, joint_type)
    deepest = max(depth.values())
    if deepest > MAX_CHAIN_JOINTS:
        raise UrdfError(
            f"{where} has a chain of {deepest} moving joints (to link "
            f"'{shown(max(depth, key=depth.__getitem__))}'), above the limit of {MAX_CHAIN_JOINTS}; "
            "an arm has tens: is it really one robot?"
        )
    for link_name, element in links.items():
        check_inertial(element, f"link '{shown(link_name)}'", moving=depth[link_name] > 0)
    zero_mass = zero_mass_links(links, tree, [j for j, t in joint_type.items() if t in ROTATING_JOINT_TYPES])
    changed |= bool(zero_mass)
    _warn_long_offsets(root, where)
    mimic = _check_mimic(root, joint_type)
    massless = massless_joints(links, tree, [j for j, t in joint_type.items() if t in MOVING_JOINT_TYPES])
    base = path.parent if path is not None else Path.cwd()
    roots = mesh_roots(path.parent if path is not None else None, package_dirs, allow_mesh_dirs)
    meshes = confine_meshes(root, base_dir=base, package_dirs=package_dirs, roots=roots)
    if meshes.missing:
        warnings.warn(
            PdgWarning(
                f"{where}: mesh file(s) {shown_names(meshes.missing)} not found; going on without those visuals "
                "(the dynamics do not use them); check the filename: relative paths start at the URDF's folder, "
                "package:// URIs are searched there, in the package directories and in ROS_PACKAGE_PATH"
            ),
            stacklevel=3,
        )
    if meshes.refused:
        warnings.warn(
            PdgWarning(
                f"{where}: mesh file(s) {shown_names(meshes.refused)} lie outside the URDF's folder and the package "
                "directories; dropped without opening them (a URDF may only name files there); "
                "allow another directory with allow_mesh_dirs"
            ),
            stacklevel=3,
        )
    if changed or meshes.changed:
        text = ET.tostring(root, encoding="unicode")
    return UrdfDocument(
        text=text,
        root=root,
        path=path,
        name=name,
        mimic=mimic,
        massless_joints=massless,
        zero_mass_links=zero_mass,
        missing_meshes=tuple(shown(m) for m in meshes.missing),
        refused_meshes=tuple(shown(m) for m in meshes.refused),
    )


# ----------------------------------------------------------------------------- checks


def _check_links(root: ET.Element, where: str) -> dict[str, ET.Element]:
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
        _check_numbers(element, f"link '{shown(name)}'")
    for material in root.findall("material"):
        _check_numbers(material, f"material '{shown(material.get('name') or '?')}'")
    return links


def _check_numbers(element: ET.Element, what: str) -> None:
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
                raise UrdfError(
                    f'{what}: <{child.tag} {key}="{given}"> needs {size} number(s), got {len(tokens)}'
                )
            for token in tokens:
                if _NON_FINITE.match(token) or (_NUMBER.match(token) and not math.isfinite(float(token))):
                    raise UrdfError(f'{what}: <{child.tag} {key}="{given}"> is not finite; give a finite number')
                if not _NUMBER.match(token):
                    raise UrdfError(
                        f'{what}: <{child.tag} {key}="{given}"> is not a number (units and words are not allowed)'
                    )


def _floats(element: ET.Element, key: str, default: str) -> list[float]:
    """Numbers of an attribute already checked by _check_numbers."""
    return [float(t) for t in element.get(key, default).split()]


def _moving_depths(links: dict[str, ET.Element], tree: dict[str, tuple[str, str]], joint_type: dict[str, str]) -> dict[str, int]:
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


def _check_joints(root: ET.Element, where: str, links: dict[str, ET.Element]) -> dict[str, tuple[str, str]]:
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
            raise UrdfError(f"{what} has no type; add type=\"revolute\" (or continuous, prismatic, fixed)")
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
        _check_numbers(joint, what)
        if jtype in MOVING_JOINT_TYPES:
            _check_axis_and_limits(joint, what, jtype)
    return tree


def _check_axis_and_limits(joint: ET.Element, what: str, jtype: str) -> None:
    axis = joint.find("axis")
    if axis is not None and math.hypot(*_floats(axis, "xyz", "1 0 0")) < _MIN_AXIS_NORM:
        raise UrdfError(f'{what} has a zero-length <axis xyz="{shown(axis.get("xyz"))}">; give its direction, e.g. "0 0 1"')
    limit = joint.find("limit")
    if jtype not in _LIMITED_TYPES:
        return
    if limit is None or limit.get("effort") is None or limit.get("velocity") is None:
        raise UrdfError(
            f'{what} is {jtype} and needs <limit lower="..." upper="..." effort="..." velocity="...">; '
            + ('use type="continuous" for a joint without position limits' if jtype == "revolute" else "add it")
        )
    lower, upper = _floats(limit, "lower", "0")[0], _floats(limit, "upper", "0")[0]
    if lower > upper:
        raise UrdfError(f"{what} has lower limit {lower:g} > upper limit {upper:g}; swap them")
    if jtype == "prismatic" and lower == upper:
        raise UrdfError(
            f'{what} is prismatic with no range (lower = upper = {lower:g}); add <limit lower=... upper=...> '
            'or make it type="fixed"'
        )
    for key in ("effort", "velocity"):
        value = _floats(limit, key, "0")[0]
        if value < 0:
            raise UrdfError(f'{what} has a negative <limit {key}="{value:g}">; limits are magnitudes')


def _check_tree(where: str, links: dict[str, ET.Element], tree: dict[str, tuple[str, str]]) -> None:
    """One root, every link reachable from it (no cycle, no second tree)."""
    roots = [name for name in links if name not in tree]
    if not roots:
        raise UrdfError(f"{where} has no root link (every link has a parent): the joints form a cycle")
    if len(roots) > 1:
        listed = ", ".join(f"'{shown(r)}'" for r in roots[:5]) + (", ..." if len(roots) > 5 else "")
        raise UrdfError(
            f"{where} has {len(roots)} root links ({listed}); connect them into one tree with joints"
        )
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


def _warn_long_offsets(root: ET.Element, where: str) -> None:
    """Warn once when a joint or centre-of-mass offset is implausibly long (units?)."""
    for element, what in [(j, f"joint '{shown(j.get('name'))}'") for j in root.findall("joint")] + [
        (i, f"link '{shown(link.get('name'))}' <inertial>")
        for link in root.findall("link")
        for i in link.findall("inertial")
    ]:
        origin = element.find("origin")
        if origin is None:
            continue
        length = math.hypot(*_floats(origin, "xyz", "0 0 0"))
        if length > _SUSPICIOUS_LENGTH:
            warnings.warn(
                PdgWarning(
                    f"{where}: {what} has an <origin> offset of {length:g} m; URDF lengths are in metres: "
                    "is the file in millimetres?"
                ),
                stacklevel=4,
            )
            return


def _check_mimic(root: ET.Element, joint_type: dict[str, str]) -> dict[str, Mimic]:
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
            "which does not exist" if target not in joint_type
            else "itself" if target == name
            else f"a {joint_type[target]} joint" if joint_type[target] not in MOVING_JOINT_TYPES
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
        multiplier, offset = (_floats(element, key, default)[0] for key, default in (("multiplier", "1"), ("offset", "0")))
        mimic[name] = Mimic(joint=name, master=target, multiplier=multiplier, offset=offset)
    return mimic


def _add_implicit_world(root: ET.Element) -> bool:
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


# ----------------------------------------------------------------------------- Pinocchio


@contextmanager
def _captured_stderr_fd() -> Iterator[list[str]]:
    """Capture what C/C++ code writes to file descriptor 2 (urdfdom's diagnostics).

    Yields a list that holds the captured text once the block exits.
    """
    import sys

    sys.stderr.flush()
    out: list[str] = []
    try:
        saved = os.dup(2)
    except OSError:  # no fd 2 (embedded interpreter): nothing to capture
        yield out
        return
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield out
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            out.append(sink.read().decode("utf-8", errors="replace"))


#: urdfdom messages quoted in an error: the first names the fault, the second
#: usually the element it was in ("Could not parse visual element for Link [x]").
_QUOTED_DIAGNOSTICS = 2


def _first_error(diagnostics: str) -> str | None:
    """urdfdom's first ``Error:`` messages, on one line, without their source location."""
    found = re.findall(r"Error:\s*(.*?)\s*(?:at line \d+ in \S+|(?=Error:)|\Z)", diagnostics, re.DOTALL)
    messages = [" ".join(m.split()) for m in found if m.strip()][:_QUOTED_DIAGNOSTICS]
    return "; ".join(messages)[:300] if messages else None


def build_model(document: UrdfDocument) -> pin.Model:
    """Pinocchio model of a checked URDF document.

    Pinocchio's URDF parser (urdfdom) prints its diagnostics on the C stderr and may
    still return a model (e.g. with a mass it could not read set to 0). Both its
    exceptions and any diagnostic it prints become a :class:`UrdfError`.
    """
    import pinocchio as pin

    where = f"'{document.path}'" if document.path else "the URDF text"
    with _captured_stderr_fd() as captured:
        try:
            model = pin.buildModelFromXML(document.text)
            failure = None
        except (RuntimeError, ValueError) as exc:
            model, failure = None, (str(exc).strip().splitlines() or [type(exc).__name__])[0]
    diagnostic = _first_error(captured[0] if captured else "")
    if model is None or diagnostic is not None:
        raise UrdfError(f"Pinocchio cannot build a model from {where}: {diagnostic or failure}")
    return model
