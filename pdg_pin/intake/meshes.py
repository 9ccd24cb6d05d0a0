"""Mesh and texture files a URDF names: where they are looked for, and where they may be.

A URDF names files for its visuals and collisions (``<mesh filename>``) and materials
(``<texture filename>``). Drawing a robot (``pdg simulate --html``) reads them and embeds
meshes byte for byte in a page that users share, so a URDF must not be able to name just
any file of the machine (``/etc/...``, ``../../...``, ``file:///...``,
``package://pkg/../../...``).

**Where a file name is looked for** (:func:`resolve_mesh`): ``package://pkg/rest`` as
``<dir>/pkg/rest`` (or ``<dir>/rest`` when ``<dir>`` is itself named ``pkg``) for each
package directory (those given, the URDF's folder, ``ROS_PACKAGE_PATH``), then as
``<root>/rest`` when the URDF's description package root is ``pkg`` (by its folder's name
or its ``package.xml``), then as ``<folder>/rest`` for the nearest folder named ``pkg``
above the URDF's (rtb-data's ``kortex_description/arms/gen3/6dof/urdf/``); ``file://`` and
absolute paths as they are; relative paths from the URDF's folder; other schemes
(``model://``, ``http://``) nowhere.

**Where it may be** (:func:`mesh_roots`): after symlinks are resolved, inside one of the
URDF's folder tree, its description package's root (:func:`package_root`: the folder with
the ``package.xml``, or the one holding the ``urdf/`` folder, so that ``../meshes/...``
beside ``urdf/`` is found), the package directories given, the ``ROS_PACKAGE_PATH`` entries, the
package roots of known model libraries (example-robot-data's) or the directories allowed
explicitly (``load_robot(..., allow_mesh_dirs=[...])``, ``pdg --allow-mesh-dir DIR``).

:func:`confine_meshes` applies both to a parsed URDF: a visual or collision whose mesh is
missing, or lies outside, is dropped (a texture: the ``<texture>`` element), each with
a :class:`PdgWarning` naming it; a COLLADA (``.dae``) visual whose embedded image
references lie outside is dropped too (Pinocchio's meshcat viewer inlines those images).
Every file name left is then an absolute, resolved path to an existing file inside the
roots: building the geometry from the text needs no further resolution.
"""

from __future__ import annotations

import functools
import mmap
import os
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

#: Tag fragment of COLLADA elements that name an image file (``<init_from>``).
_DAE_IMAGE_TAG = "init_from"
#: The colour given to a material whose only content, a texture, was dropped: a neutral
#: grey. Without a colour or a texture urdfdom refuses the material ("Material [...] color
#: has no rgba"), and with it the whole robot, although the texture only paints the view.
NEUTRAL_RGBA = "0.7 0.7 0.7 1"
#: Largest COLLADA file whose image references are checked [bytes]; a larger one is
#: dropped (its images cannot be vetted). example-robot-data's largest is 29 MB.
MAX_DAE_BYTES = 100_000_000


@dataclass(frozen=True)
class MeshCheck:
    """What :func:`confine_meshes` did to a URDF.

    Attributes:
        missing: file names that were not found (their elements dropped).
        refused: file names that resolve outside the allowed roots, or a COLLADA mesh
            whose images do (their elements dropped, nothing opened but the COLLADA file).
        changed: True when an element was dropped or a file name rewritten.
        recoloured: materials that held only a texture that was dropped: they were given
            :data:`NEUTRAL_RGBA` (urdfdom refuses a material with neither colour nor texture).
    """

    missing: tuple[str, ...] = ()
    refused: tuple[str, ...] = ()
    changed: bool = False
    recoloured: tuple[str, ...] = ()


def resolve_mesh(filename: str, base_dir: Path, package_dirs: Sequence[str | os.PathLike[str]] = ()) -> Path | None:
    """The file a URDF file name names, or None when it does not exist (not confined:
    see :func:`confine_meshes`).

    ``package://pkg/rest`` is looked for as ``<dir>/pkg/rest`` (and ``<dir>/rest`` when
    ``<dir>`` is the package itself) in ``package_dirs``, ``base_dir``, then
    ``ROS_PACKAGE_PATH``, then in the description package's root (:func:`package_root`) and
    the nearest folder named ``pkg`` above ``base_dir``; ``file://`` and absolute paths are
    taken as they are; relative
    paths are relative to ``base_dir`` (the URDF's directory).
    """
    if filename.startswith("package://"):
        package, _, rest = filename[len("package://") :].partition("/")
        for directory in [Path(d) for d in package_dirs] + [base_dir] + ros_package_path():
            for candidate in (directory / package / rest, directory / rest if directory.name == package else None):
                if candidate is not None and is_file(candidate):
                    return candidate
        root = package_root(base_dir)
        if root is not None and package in (root.name, _manifest_name(root)) and is_file(root / rest):
            return root / rest
        for folder in Path(base_dir).resolve().parents:  # the package is a folder above the URDF's
            if folder.name == package and is_file(folder / rest):
                return folder / rest  # confine_meshes still refuses it outside the allowed roots
        return None
    if filename.startswith("file://"):
        filename = filename[len("file://") :]
    elif "://" in filename:
        return None  # model://, http://: nothing pdg_pin can open
    candidate = Path(filename) if os.path.isabs(filename) else base_dir / filename
    return candidate if is_file(candidate) else None


def is_file(path: Path) -> bool:
    """``path.is_file()``, but False (not an OSError) for a name the system refuses: too
    long, a symlink loop, an embedded NUL."""
    try:
        return path.is_file()
    except (OSError, ValueError):
        return False


#: Folders that hold a description package's URDF files, beside its ``meshes/``
#: (ROS's ``urdf/`` and ``robots/``).
DESCRIPTION_FOLDERS = ("urdf", "robots")
#: How far above a URDF's own folder its description package's root is looked for: the
#: URDF sits in ``urdf/`` or one folder below it (``urdf/pro/fingerpro.urdf``), and a
#: ``package.xml`` is at most that far up in the packages seen.
PACKAGE_ROOT_LEVELS = 3


def package_root(urdf_dir: Path) -> Path | None:
    """The root of the description package a URDF's folder belongs to, or None: the nearest
    folder at most :data:`PACKAGE_ROOT_LEVELS` above it that holds a ``package.xml`` (ROS's
    marker of a package), else the folder holding the nearest ``urdf/`` or ``robots/`` folder
    among the URDF's folder and its parent (:data:`DESCRIPTION_FOLDERS`). The URDF's own
    folder does not count (its tree is a mesh root anyway)."""
    folder = Path(urdf_dir).resolve()
    above = list(folder.parents)[:PACKAGE_ROOT_LEVELS]
    for candidate in above:
        if is_file(candidate / "package.xml"):
            return candidate
    for candidate in [folder, *above[:1]]:
        if candidate.name in DESCRIPTION_FOLDERS:
            return candidate.parent
    return None


def _manifest_name(root: Path) -> str | None:
    """The ``<name>`` of a ``package.xml`` in ``root`` (read as text: it is never parsed as XML)."""
    manifest = root / "package.xml"
    if not is_file(manifest):
        return None
    try:
        text = manifest.read_text(encoding="utf-8", errors="replace")[:100_000]
    except OSError:
        return None
    start, end = text.find("<name>"), text.find("</name>")
    return text[start + len("<name>") : end].strip() if 0 <= start < end else None


def ros_package_path() -> list[Path]:
    """The directories of the ``ROS_PACKAGE_PATH`` environment variable."""
    return [Path(d) for d in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if d]


@functools.cache
def known_library_roots() -> tuple[Path, ...]:
    """Package roots of the model libraries pdg_pin loads robots from by name
    (example-robot-data's ``share/example-robot-data``), symlinks resolved."""
    try:
        import example_robot_data as erd
        from example_robot_data.robots_loader import getModelPath
    except ImportError:  # pragma: no cover - a dependency, but stay usable without it
        return ()
    try:
        some_robot = next(iter(erd.ROBOTS.values())).path
        return (Path(getModelPath(some_robot)).resolve().parent,)
    except (StopIteration, OSError):  # pragma: no cover - a broken installation
        return ()


def mesh_roots(
    urdf_dir: Path | None,
    package_dirs: Iterable[str | os.PathLike[str]] = (),
    allow_dirs: Iterable[str | os.PathLike[str]] = (),
) -> tuple[Path, ...]:
    """The directories mesh and texture files may be in, symlinks resolved: the URDF's
    folder (None for text without a file) and its description package's root
    (:func:`package_root`: ``meshes/`` beside ``urdf/``), the package directories given,
    ``ROS_PACKAGE_PATH``, the known model libraries and the directories allowed."""
    roots = [] if urdf_dir is None else [Path(urdf_dir)]
    root = None if urdf_dir is None else package_root(Path(urdf_dir))
    roots += [] if root is None else [root]
    roots += [Path(d) for d in package_dirs] + ros_package_path() + [Path(d) for d in allow_dirs]
    resolved = dict.fromkeys(r.expanduser().resolve() for r in roots)
    return tuple(resolved) + tuple(r for r in known_library_roots() if r not in resolved)


def is_inside(path: Path, roots: Sequence[Path]) -> bool:
    """True when ``path`` (symlinks resolved) is inside one of ``roots`` (resolved)."""
    real = path.resolve()
    return any(real.is_relative_to(root) for root in roots)


def confine_meshes(
    robot: ET.Element,
    *,
    base_dir: Path,
    package_dirs: Sequence[str | os.PathLike[str]],
    roots: Sequence[Path],
) -> MeshCheck:
    """Resolve and confine every mesh and texture file of a parsed ``<robot>`` in place.

    Each ``<visual>``/``<collision>`` mesh and each ``<texture>`` is resolved
    (:func:`resolve_mesh`) and its file name replaced by the absolute, resolved path;
    one that is missing or lies outside ``roots`` is removed (the whole visual or
    collision; for a texture, the ``<texture>`` element). A COLLADA visual whose image
    references lie outside ``roots`` is removed too.
    """
    missing: list[str] = []
    refused: list[str] = []
    changed = False

    def place(filename: str) -> Path | None:
        """The resolved file inside the roots, or None (then listed as missing or refused)."""
        found = resolve_mesh(filename, base_dir, package_dirs) if filename else None
        if found is None:
            missing.append(filename or "(no filename)")
            return None
        real = found.resolve()
        if not is_inside(real, roots):
            refused.append(filename)
            return None
        return real

    def settle(parent: ET.Element, element: ET.Element, named: ET.Element, filename: str, real: Path | None) -> None:
        """Drop ``element`` from ``parent`` (no file), or name the resolved file."""
        nonlocal changed
        if real is None:
            parent.remove(element)
        elif str(real) != filename:
            named.set("filename", str(real))
        else:
            return
        changed = True

    for link in robot.findall("link"):
        for kind in ("visual", "collision"):
            for element in link.findall(kind):
                mesh = element.find("geometry/mesh")
                if mesh is None:
                    continue
                filename = mesh.get("filename", "")
                real = place(filename)
                if real is not None and kind == "visual" and not _dae_images_inside(real, roots):
                    refused.append(filename)
                    real = None
                settle(link, element, mesh, filename, real)
    recoloured: list[str] = []
    for material in robot.iter("material"):
        textures = material.findall("texture")
        for texture in textures:
            filename = texture.get("filename", "")
            settle(material, texture, texture, filename, place(filename))
        if textures and material.find("texture") is None and material.find("color") is None:
            ET.SubElement(material, "color", {"rgba": NEUTRAL_RGBA})
            recoloured.append(material.get("name") or "(unnamed)")
    return MeshCheck(
        missing=tuple(missing), refused=tuple(refused), changed=changed, recoloured=tuple(dict.fromkeys(recoloured))
    )


def _dae_images_inside(path: Path, roots: Sequence[Path]) -> bool:
    """False when a COLLADA file names an image outside ``roots`` (or cannot be vetted).

    Pinocchio's meshcat viewer inlines every ``<library_images>`` ``<init_from>`` file of
    a ``.dae`` visual (relative to the COLLADA file's folder) into the scene. Every
    ``init_from`` element anywhere is checked, a superset of what it reads.
    """
    if path.suffix.lower() != ".dae":
        return True
    stat = path.stat()
    images = _dae_image_references(path, stat.st_mtime_ns, stat.st_size)
    if images is None:
        return False
    for text in images:  # resolved every time: a symlink may have changed
        image = Path(text) if os.path.isabs(text) else path.parent / text
        if is_file(image) and not is_inside(image, roots):
            return False
    return True


@functools.lru_cache(maxsize=4096)
def _dae_image_references(path: Path, mtime_ns: int, size: int) -> tuple[str, ...] | None:
    """The ``init_from`` texts of one version (``mtime_ns``, ``size``) of a COLLADA file,
    or None when it cannot be vetted (too large, a DTD or entities, not XML).

    Remembered per file version, since a robot's meshes are large and loaded again and
    again in one process. A file without the tag in its bytes names no image (tag names
    cannot be escaped); a DTD or entities (which could spell a path) are refused as in
    the URDF itself.
    """
    if size > MAX_DAE_BYTES:
        return None
    if size == 0:
        return ()
    with open(path, "rb") as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as data:
        utf16 = data[:2] in (b"\xff\xfe", b"\xfe\xff") or data.find(b"\x00", 0, 4096) >= 0
        if not utf16 and data.find(_DAE_IMAGE_TAG.encode()) < 0:
            return ()
        raw = data[:]
    import defusedxml.ElementTree as DET
    from defusedxml import DefusedXmlException

    try:
        document = DET.fromstring(raw, forbid_dtd=True, forbid_entities=True, forbid_external=True)
    except (DefusedXmlException, ET.ParseError):
        return None
    texts = {
        text
        for element in document.iter()
        if _DAE_IMAGE_TAG in str(element.tag) and element.text
        for text in (element.text, element.text.strip())
        if text
    }
    return tuple(sorted(texts))
