"""URDF text to an XML element tree, hardened: the first step of :mod:`pdg_pin.intake.urdf`.

- A ``<!DOCTYPE>`` of any kind, entities and external references are refused
  (``defusedxml``): no entity is ever expanded and its target never read.
- A namespace prefix the file uses without declaring it (``drake:...`` attributes in a
  file with no ``xmlns:drake``) is declared for it, on the root element, and its
  elements and attributes are ignored like every foreign extension. Other engines
  (Pinocchio, pybullet, MuJoCo) load such files; expat alone refuses them.
- XML that is not well-formed is refused with expat's message and position; it is
  called truncated only when the text really ends early (an element, tag, comment or
  CDATA section still open at its end).
- Elements nested deeper than :data:`MAX_XML_DEPTH` are refused before anything walks
  the tree recursively (Python's serializer, Pinocchio's tinyxml2).
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from xml.parsers import expat

from ..exceptions import UrdfError
from ..validation import shown

#: Deepest element nesting accepted (the root is level 1). The URDF specification's
#: deepest element is at level 5 (robot/link/visual/geometry/mesh) and simulator
#: extension blocks add a few; Pinocchio's XML parser (tinyxml2) refuses about 500
#: levels, and re-serializing the tree (after dropping a missing mesh) recurses once per
#: level, against Python's recursion limit of 1000.
MAX_XML_DEPTH = 200

#: Most undeclared namespace prefixes declared for a file (each costs one more parse of
#: the text); a real file uses one or two (``drake``, ``gazebo``).
MAX_UNDECLARED_PREFIXES = 16

#: expat errors that mean the text ended while something was still open.
_ENDS_EARLY = {
    expat.errors.codes[message]
    for message in (
        expat.errors.XML_ERROR_NO_ELEMENTS,  # an element still open (or none at all)
        expat.errors.XML_ERROR_UNCLOSED_TOKEN,  # a tag, comment or declaration cut
        expat.errors.XML_ERROR_PARTIAL_CHAR,  # a multi-byte character cut
        expat.errors.XML_ERROR_UNCLOSED_CDATA_SECTION,
    )
}
_UNBOUND_PREFIX = expat.errors.codes[expat.errors.XML_ERROR_UNBOUND_PREFIX]

#: Namespace URI given to a prefix the file does not declare.
UNDECLARED_NAMESPACE = "urn:pdg_pin:undeclared-prefix:"

#: A start tag: its name and attributes (quoted values may hold any character but their quote).
_START_TAG = re.compile(r"""<([^\s/>]+)((?:\s+[^\s=/>]+\s*=\s*(?:"[^"]*"|'[^']*'))*)\s*/?>""")
_ATTRIBUTE_NAME = re.compile(r"""\s+([^\s=/>]+)\s*=\s*(?:"[^"]*"|'[^']*')""")
#: The prolog before the root element: BOM, XML declaration, comments, processing
#: instructions, blanks (a DOCTYPE is refused before this is used).
_PROLOG = re.compile(r"\A\ufeff?(?:\s+|<\?.*?\?>|<!--.*?-->)*<([^\s/>]+)", re.DOTALL)
_NCNAME = re.compile(r"[A-Za-z_][\w.\-]*\Z")


def parse_xml(text: str, where: str) -> ET.Element:
    """The root element of URDF text, parsed by the hardened rules of this module.

    Args:
        text: the XML text.
        where: how messages name it (``URDF 'arm.urdf'``).

    Raises:
        UrdfError: a DTD or entities, XML that is not well-formed (or truncated), too
            many undeclared prefixes, or too deep a nesting.
    """
    declared: list[str] = []
    source = text
    while True:
        try:
            root = _parse(source, where)
            break
        except ET.ParseError as exc:
            found = _unbound_prefixes(source, exc) if exc.code == _UNBOUND_PREFIX else []
            prefixes = [p for p in found if p not in declared]
            if not prefixes or len(declared) + len(prefixes) > MAX_UNDECLARED_PREFIXES:
                raise UrdfError(_not_well_formed(where, exc)) from None
            declared += prefixes
            declaring = _declare(text, declared)
            if declaring is None:
                raise UrdfError(_not_well_formed(where, exc)) from None
            source = declaring
    _check_depth(root, where)
    return root


def _parse(text: str, where: str) -> ET.Element:
    import defusedxml.ElementTree as DET
    from defusedxml import DefusedXmlException

    try:
        return DET.fromstring(text, forbid_dtd=True, forbid_entities=True, forbid_external=True)
    except DefusedXmlException:
        raise UrdfError(
            f"{where} declares a DTD or entities, which pdg_pin refuses for safety; remove the <!DOCTYPE ...> block"
        ) from None


def _not_well_formed(where: str, exc: ET.ParseError) -> str:
    if exc.code in _ENDS_EARLY:
        return f"{where} ends early ({exc}): is it truncated? fix or regenerate the file"
    return f"{where} is not well-formed XML ({exc}); fix or regenerate the file"


def _unbound_prefixes(text: str, exc: ET.ParseError) -> list[str]:
    """The undeclared prefixes of the start tag expat stopped at (its position).

    expat reports an unbound prefix at the start of the tag that uses it; its column
    counts characters here (Python's expat 2.x); it counted UTF-8 bytes in some builds, so
    both readings are tried.
    """
    line, column = exc.position
    lines = text.splitlines(keepends=True)
    if not 0 < line <= len(lines):
        return []
    current, rest = lines[line - 1], "".join(lines[line:])
    tag = None
    for tail in (current[column:], current.encode("utf-8")[column:].decode("utf-8", errors="ignore")):
        tag = _START_TAG.match(tail + rest)
        if tag is not None:
            break
    if tag is None:
        return []
    names = [tag.group(1), *_ATTRIBUTE_NAME.findall(tag.group(2))]
    prefixes = dict.fromkeys(name.split(":", 1)[0] for name in names if ":" in name and not name.startswith("xmlns"))
    return [p for p in prefixes if p != "xml" and _NCNAME.match(p)]


def _declare(text: str, prefixes: list[str]) -> str | None:
    """``text`` with ``xmlns:PREFIX`` declarations added to its root element's start tag."""
    root = _PROLOG.match(text)
    if root is None:
        return None
    declarations = "".join(f' xmlns:{p}="{UNDECLARED_NAMESPACE}{p}"' for p in prefixes)
    return text[: root.end()] + declarations + text[root.end() :]


def _check_depth(root: ET.Element, where: str) -> None:
    """Refuse a nesting deeper than MAX_XML_DEPTH (walked without recursion)."""
    stack = [(root, 1)]
    while stack:
        element, depth = stack.pop()
        if depth > MAX_XML_DEPTH:
            raise UrdfError(
                f"{where}: element nesting is too deep (more than {MAX_XML_DEPTH} levels, in <{shown(element.tag)}>); "
                "a URDF needs about 5: is it really a robot description?"
            )
        stack.extend((child, depth + 1) for child in element)
