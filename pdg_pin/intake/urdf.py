"""Reading URDF text safely: the single door through which every model enters.

Every loader (shipped names, example-robot-data names, user paths) goes through
:func:`read_urdf` (or :func:`parse_urdf` for text), then :func:`build_model`:

1. the text is size-checked and parsed by a hardened XML parser
   (:mod:`pdg_pin.intake.xml`: a ``<!DOCTYPE>`` of any kind, entities and external
   references are refused, so no entity is ever expanded and its target never read;
   undeclared namespace prefixes are declared and ignored; the nesting depth is capped);
2. the model is checked for what Pinocchio needs and what it would get silently wrong
   (see :func:`parse_urdf` for the list), each message naming the offending element;
3. mesh and texture files are resolved and confined (:mod:`pdg_pin.intake.meshes`): those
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

from ..exceptions import PdgWarning, UrdfError
from ..validation import shown, shown_names
from .inertia import (
    LinkInertia,
    link_inertias,
    massless_joints,
    zero_mass_links,
)
from .loop_closure import LoopClosure, parse_loop_closures, transmission_joints
from .meshes import NEUTRAL_RGBA, confine_meshes, mesh_roots
from .structure import (
    MOVING_JOINT_TYPES,
    ROTATING_JOINT_TYPES,
    Mimic,
    add_implicit_world,
    check_joints,
    check_links,
    check_mimic,
    check_tree,
    moving_depths,
    warn_long_offsets,
)
from .xml import parse_xml

if TYPE_CHECKING:  # pinocchio is imported lazily by build_model
    import pinocchio as pin

#: Largest URDF accepted [bytes]. Real arm descriptions are well below 1 MB (the
#: largest of example-robot-data, tiago_dual, is 0.3 MB); the cap keeps a hostile or
#: wrong file (a 50 MB mesh dump) from exhausting memory.
MAX_URDF_BYTES = 20_000_000


#: Longest chain of moving joints accepted (root to tip). Pinocchio's ``createData``
#: grows as the cube of the depth (minutes at a few thousand joints): a deeper chain would
#: look like a hang. Serial arms
#: have under 10, hands and humanoid arms under 30.
MAX_CHAIN_JOINTS = 100
#: Most moving joints accepted in all. Pinocchio's ``createData`` memory grows as the
#: cube of their number (gigabytes at a few hundred joints); example-robot-data's
#: largest fixed-base model, tiago_dual, has 101.
MAX_MOVING_JOINTS = 150

#: Elements of this namespace are xacro macros: the file needs ``xacro`` first.
_XACRO_NAMESPACE = "{http://www.ros.org/wiki/xacro}"


@dataclass(frozen=True)
class UrdfDocument:
    """A URDF that passed the intake checks.

    Attributes:
        text: the URDF XML text to build models from: the file's text, or a
            re-serialisation of ``root`` when the intake changed something (dropped or
            rewrote a mesh, added the implicit ``world`` link, zeroed a massless link's
            inertia). Every mesh and texture file name in it is an absolute, resolved path
            to an existing file inside the allowed directories (:mod:`pdg_pin.intake.meshes`).
        root: the parsed ``<robot>`` element (hardened parser), matching ``text``.
        path: the file it came from, or None for text given directly.
        name: the ``<robot name=...>`` attribute.
        mimic: mimic joint name -> its :class:`Mimic` coupling (Pinocchio's default
            model ignores it; :func:`pdg_pin.model.robot.load_robot` warns).
        massless_joints: moving joints that move no mass at all (every link after them
            is massless): their inertia is zero, so :func:`pdg_pin.model.robot.load_robot`
            refuses them unless they are locked.
        zero_mass_links: links with ``<mass value="0">`` and a non-zero ``<inertia>`` ->
            the revolute/continuous joints between the base and them. They are taken as
            massless frames (their inertia is zeroed in ``text`` and ``root``);
            :func:`pdg_pin.intake.inertia.warn_zero_mass_links` says so.
        zero_mass_inertias: the same links -> the non-zero ``<inertia>`` components dropped
            [kg m^2].
        inertias: link with a positive mass -> its :class:`pdg_pin.intake.inertia.LinkInertia`
            (principal moments, the joints that turn it);
            :func:`pdg_pin.intake.inertia.check_turned_inertias` checks those a tuned joint turns.
        missing_meshes: mesh/texture file names that were not found (their elements dropped).
        refused_meshes: mesh/texture file names outside the allowed directories (their
            elements dropped; the files were never opened).
        closures: the loop closures of a closed chain (``<pdg:loop_closure>``,
            :mod:`pdg_pin.intake.loop_closure`); empty for an open chain.
        transmissions: the joints of the ``<transmission>`` elements, in file order.
    """

    text: str
    root: ET.Element
    path: Path | None
    name: str
    mimic: dict[str, Mimic] = field(default_factory=dict)
    massless_joints: tuple[str, ...] = ()
    zero_mass_links: dict[str, tuple[str, ...]] = field(default_factory=dict)
    zero_mass_inertias: dict[str, dict[str, float]] = field(default_factory=dict)
    inertias: dict[str, LinkInertia] = field(default_factory=dict)
    missing_meshes: tuple[str, ...] = ()
    refused_meshes: tuple[str, ...] = ()
    closures: tuple[LoopClosure, ...] = ()
    transmissions: tuple[str, ...] = ()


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
        allow_mesh_dirs: more directories mesh files may be in (see :mod:`pdg_pin.intake.meshes`).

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
    :data:`pdg_pin.intake.xml.MAX_XML_DEPTH`; a root other than
    ``<robot>``; no link; more than :data:`MAX_LINKS` links, :data:`MAX_MOVING_JOINTS`
    moving joints or a chain of more than :data:`MAX_CHAIN_JOINTS`; unnamed or duplicate links
    and joints; joints without type, of an unknown type, or floating/planar (pdg_pin
    tunes fixed-base arms); a joint referring to a missing link, to its own child, a
    link with two parents, several roots, a cycle; a numeric attribute that is not a
    number, not finite or has the wrong number of components; an ``<inertial>``
    without ``<mass value>`` or ``<inertia>``; a negative mass; a
    zero-length axis; a revolute/prismatic joint without ``<limit effort velocity>``,
    with ``lower > upper``, a negative effort or velocity, a prismatic joint with no
    range; an unexpanded xacro file.

    Warned: a mimic of a missing joint (ignored), a mesh or texture file that does not exist
    or lies outside the allowed directories (dropped, see :mod:`pdg_pin.intake.meshes`).

    Accepted: a link without ``<inertial>`` or with zero mass and zero inertia (a
    massless frame, as UR's ``tool0``); a positive mass with zero inertia (a point
    mass, as the paper's arms); unknown elements anywhere (``<gazebo>``, extensions), also in a
    namespace prefix the file does not declare (``drake:...``); a joint whose parent is
    ``world`` in a file without a ``world`` link (an engine's implicit world: it becomes
    the fixed base). Recorded for :func:`pdg_pin.model.robot.load_robot`: mimic joints
    (:class:`Mimic`), moving joints that move no mass (refused unless locked), links
    with ``<mass value="0">`` and a non-zero inertia (taken as massless frames; see
    :func:`pdg_pin.intake.inertia.warn_zero_mass_links`), the principal moments of every
    link with a mass: an inertia that is not positive semi-definite (refused) or breaks
    the triangle inequality (warned) matters only on a link a tuned joint turns, so
    :func:`pdg_pin.intake.inertia.check_turned_inertias` checks it once the locks are known.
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
    changed = add_implicit_world(root)
    links = check_links(root, where)
    tree = check_joints(root, where, links)
    check_tree(where, links, tree)
    closures = parse_loop_closures(root)  # pdg_pin's extension: checked here, with the rest of the file
    joint_type = {str(j.get("name")): str(j.get("type")) for j in root.findall("joint")}  # checked above
    moving_joints = sum(t in MOVING_JOINT_TYPES for t in joint_type.values())
    if moving_joints > MAX_MOVING_JOINTS:
        raise UrdfError(
            f"{where} has {moving_joints} moving joints, above the limit of {MAX_MOVING_JOINTS} "
            "(an arm has tens); is it really one robot?"
        )
    depth = moving_depths(links, tree, joint_type)
    deepest = max(depth.values())
    if deepest > MAX_CHAIN_JOINTS:
        raise UrdfError(
            f"{where} has a chain of {deepest} moving joints (to link "
            f"'{shown(max(depth, key=depth.__getitem__))}'), above the limit of {MAX_CHAIN_JOINTS}; "
            "an arm has tens: is it really one robot?"
        )
    rotating = [j for j, t in joint_type.items() if t in ROTATING_JOINT_TYPES]
    inertias = link_inertias(links, tree, rotating)
    zero_mass, dropped = zero_mass_links(links, tree, rotating)
    changed |= bool(zero_mass)
    warn_long_offsets(root, where)
    mimic = check_mimic(root, joint_type)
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
    if meshes.recoloured:
        warnings.warn(
            PdgWarning(
                f"{where}: material(s) {shown_names(meshes.recoloured)} held only a texture, which was dropped; "
                f"drawn in neutral grey (rgba {NEUTRAL_RGBA}) instead (the dynamics do not use it)"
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
        zero_mass_inertias=dropped,
        inertias=inertias,
        missing_meshes=tuple(shown(m) for m in meshes.missing),
        refused_meshes=tuple(shown(m) for m in meshes.refused),
        closures=closures,
        transmissions=transmission_joints(root),
    )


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
        raise UrdfError(f"Pinocchio cannot build a model from {where}: {shown(diagnostic or failure or '')}")
    return model
