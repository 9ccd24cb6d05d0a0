"""Reading URDF text safely: the single door through which every model enters.

Every loader (shipped names, example-robot-data names, user paths) goes through
:func:`read_urdf`: the text is size-checked, parsed by a hardened XML parser
(``defusedxml``: no DTD, no entities, no network) and checked for the structure that
Pinocchio needs, *before* Pinocchio or any other tool sees it. Errors name the offending
element and the fix.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from .exceptions import UrdfError

#: Largest URDF accepted [bytes]. Real arm descriptions are well below 1 MB; the cap
#: keeps a hostile or wrong file from exhausting memory.
MAX_URDF_BYTES = 20_000_000

#: Largest number of links accepted: far above any arm, far below what stalls parsing.
MAX_LINKS = 2_000

_JOINT_TYPES = {"revolute", "continuous", "prismatic", "fixed", "floating", "planar"}


@dataclass(frozen=True)
class UrdfDocument:
    """A URDF that passed the intake checks.

    Attributes:
        text: the URDF XML text, as read.
        root: the parsed ``<robot>`` element (hardened parser).
        path: the file it came from, or None for text given directly.
        name: the ``<robot name=...>`` attribute.
    """

    text: str
    root: ET.Element
    path: Path | None
    name: str


def read_urdf(path: str | Path) -> UrdfDocument:
    """Read and check a URDF file.

    Raises:
        UrdfError: the file is missing, too large, not well-formed, hostile (DTD or
            entities) or not a valid robot description.
    """
    path = Path(path)
    if not path.is_file():
        raise UrdfError(f"URDF file '{path}' does not exist; check the path")
    size = path.stat().st_size
    if size > MAX_URDF_BYTES:
        raise UrdfError(
            f"URDF file '{path}' is {size / 1e6:.1f} MB, above the {MAX_URDF_BYTES / 1e6:.0f} MB "
            "limit; is it really a robot description?"
        )
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise UrdfError(f"URDF file '{path}' is not UTF-8 text ({exc.reason})") from None
    return parse_urdf(text, path=path)


def parse_urdf(text: str, *, path: Path | None = None) -> UrdfDocument:
    """Check URDF text (see :func:`read_urdf`); ``path`` only names it in messages."""
    import defusedxml.ElementTree as DET
    from defusedxml import DefusedXmlException

    where = f"URDF '{path}'" if path else "URDF text"
    if len(text) > MAX_URDF_BYTES:
        raise UrdfError(f"{where} is above the {MAX_URDF_BYTES / 1e6:.0f} MB limit")
    try:
        root = DET.fromstring(text, forbid_dtd=True, forbid_entities=True, forbid_external=True)
    except DefusedXmlException:
        raise UrdfError(
            f"{where} declares a DTD or entities, which pdg_pin refuses for safety; "
            "remove the <!DOCTYPE ...> block"
        ) from None
    except ET.ParseError as exc:
        raise UrdfError(f"{where} is not well-formed XML ({exc}); fix or regenerate the file") from None
    if root.tag != "robot":
        raise UrdfError(f"{where} has root element <{root.tag}>, expected <robot>")
    name = root.get("name") or (path.stem if path else "robot")
    _check_structure(root, where)
    return UrdfDocument(text=text, root=root, path=path, name=name)


def _check_structure(root: ET.Element, where: str) -> None:
    """Links, joints and the tree they form: the checks every later stage relies on."""
    links = [link.get("name") for link in root.findall("link")]
    if not links:
        raise UrdfError(f"{where} has no <link>; a robot needs at least one")
    if len(links) > MAX_LINKS:
        raise UrdfError(f"{where} has {len(links)} links, above the limit of {MAX_LINKS}")
    seen: set[str] = set()
    for name in links:
        if not name:
            raise UrdfError(f"{where} has a <link> without a name attribute")
        if name in seen:
            raise UrdfError(f"{where} has two links named '{name}'; link names must be unique")
        seen.add(name)
    parent_of: dict[str, str] = {}
    joint_names: set[str] = set()
    for joint in root.findall("joint"):
        jname = joint.get("name")
        if not jname:
            raise UrdfError(f"{where} has a <joint> without a name attribute")
        if jname in joint_names:
            raise UrdfError(f"{where} has two joints named '{jname}'; joint names must be unique")
        joint_names.add(jname)
        jtype = joint.get("type")
        if jtype not in _JOINT_TYPES:
            raise UrdfError(
                f"joint '{jname}' has unknown type '{jtype}'; use one of {sorted(_JOINT_TYPES)}"
            )
        ends = {}
        for end in ("parent", "child"):
            element = joint.find(end)
            link = element.get("link") if element is not None else None
            if link is None:
                raise UrdfError(f"joint '{jname}' has no <{end} link=...>")
            if link not in seen:
                raise UrdfError(f"joint '{jname}' refers to {end} link '{link}', which does not exist")
            ends[end] = link
        if ends["child"] in parent_of:
            raise UrdfError(
                f"link '{ends['child']}' is the child of two joints; a URDF must be a tree "
                "(declare loop closures with the pdg_pin extension instead)"
            )
        parent_of[ends["child"]] = ends["parent"]
        _check_numbers(joint, f"joint '{jname}'")
    roots = [name for name in links if name not in parent_of]
    if len(roots) != 1:
        raise UrdfError(
            f"{where} has {len(roots)} root links ({', '.join(roots[:5]) or 'none: a cycle'}); "
            "connect them into one tree"
        )
    for name in links:  # walking up from every link must reach the root
        steps, link = 0, name
        while link in parent_of:
            link = parent_of[link]
            steps += 1
            if steps > len(links):
                raise UrdfError(f"{where} has a cycle through link '{name}'; a URDF must be a tree")
    for link in root.findall("link"):
        _check_numbers(link, f"link '{link.get('name')}'")


def _check_numbers(element: ET.Element, what: str) -> None:
    """Every numeric attribute below ``element`` must be finite."""
    for child in element.iter():
        for key, value in child.attrib.items():
            if key in ("name", "link", "filename", "type", "joint"):
                continue
            for token in value.split():
                try:
                    number = float(token)
                except ValueError:
                    continue  # names, colours given as words, ...
                if not math.isfinite(number):
                    raise UrdfError(f"{what} has a non-finite value {key}=\"{value}\" in <{child.tag}>")
