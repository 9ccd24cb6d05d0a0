"""The robot's mesh files as the views draw them: plain triangle meshes, one per colour.

Pinocchio's meshcat viewer sends a ``.dae``, ``.stl`` or ``.obj`` file as it is, and
meshcat's viewer script (0.3.2, ``merge_geometries`` in ``viewer/dist/main.min.js``) parses
it in the browser and merges a COLLADA file's parts into one mesh, one draw group per part,
whose material is the list of the parts' materials. A part with several materials puts its
own list inside that list, and three.js skips a group whose material is not a material: such
parts were never drawn (UR5's dark housings: shoulder, upper-arm ends, wrists 1 and 2;
meshcat's pull request #170 describes the same bug).

So pdg_pin reads every mesh file itself, with trimesh (COLLADA through pycollada), and sends
plain triangle meshes (:class:`MeshPart`), each with one material:

- a COLLADA file: one part per colour of its materials: the diffuse colour, as meshcat's
  COLLADA loader (three.js's) coloured them; white where the diffuse is a texture (textures
  are not drawn); the alpha of the ``<transparent>`` colour as opacity (its
  ``<transparency>`` factor is not applied). Geometry without a material takes the URDF's
  colour. The file's specular colour, shininess and emission are not carried over: every
  part is shaded with meshcat's Phong defaults, as the STL and OBJ files always were;
- an STL or OBJ file: one part in the URDF's colour, as Pinocchio's viewer colours them
  (an OBJ file's material library is not read, as Pinocchio's viewer did not send it).

A COLLADA file's parts are placed by its scene's nodes; its ``<unit>`` and ``<up_axis>``
are not applied, as neither Pinocchio's mesh loader (coal, on assimp) nor meshcat's
viewer (which merged the parts under the scene's root, whose matrix three.js had not yet
updated with them) applies them: the drawing is the geometry Pinocchio places
(``tests/views/test_views_meshes.py`` checks it against coal's copy in every robot's page,
``tests/views/test_mesh_parts.py`` on a file in millimetres and Y up). The file's vertex
normals are kept (smooth shading) unless every corner's normal is its triangle's, which
the browser computes itself (flat shading, and no normals sent).

The file is read without a resolver (trimesh opens no other file: an OBJ's material
library, a COLLADA file's images), and a COLLADA file that declares a DTD is not parsed
(pycollada's XML parser would expand its entities): such a file, and any file trimesh
cannot read, is drawn from Pinocchio's copy of its triangles, in the URDF's colour, with a
warning.
"""

from __future__ import annotations

import functools
import io
import os
import re
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..exceptions import PdgWarning
from ._meshcat import meshcat

#: The mesh files read here: those Pinocchio's meshcat viewer would send as files.
MESH_SUFFIXES = (".dae", ".stl", ".obj")
#: Mesh files kept read (a robot's visuals share files; its views are built one after another).
_CACHED_FILES = 128
#: Least cosine between a corner's normal and its triangle's for the corner to count as flat:
#: 1 deg, above the rounding of normals written with few digits (panda's flat normals are
#: up to 0.8 deg off their triangles'), below any visible change of shading.
_FLAT_COSINE = float(np.cos(np.radians(1.0)))
#: Triangles whose cross product is shorter than this [m^2] have no direction of their own
#: (slivers, repeated corners): they do not decide flatness.
_DEGENERATE_AREA = 1e-14

#: An XML document type declaration (where entities are declared).
_DTD = re.compile(rb"<!DOCTYPE|<!ENTITY", re.IGNORECASE)

#: One scene node's mesh, placed: vertices (V, 3) [m], faces (F, 3), the file's normals (V, 3) or None.
_Chunk = tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64] | None]


@dataclass(frozen=True, eq=False)
class MeshPart:
    """One material of a mesh file, as drawn: a triangle mesh in the file's frame.

    Attributes:
        vertices: corner positions [m] (the file's numbers), shape (V, 3), float32.
        faces: triangles as indices into ``vertices``, shape (F, 3), uint32.
        normals: unit vertex normals, shape (V, 3), float32; None when every triangle is
            flat (the browser computes its normal).
        rgba: the file material's colour, components in [0, 1]; None for the URDF's.
    """

    vertices: NDArray[np.float32]
    faces: NDArray[np.uint32]
    normals: NDArray[np.float32] | None
    rgba: tuple[float, float, float, float] | None

    @property
    def triangles(self) -> int:
        return len(self.faces)


def is_mesh_file(path: str) -> bool:
    """True when ``path`` names a file of :data:`MESH_SUFFIXES` (case-insensitive)."""
    return bool(path) and Path(path).suffix.lower() in MESH_SUFFIXES


def mesh_parts(path: str) -> tuple[MeshPart, ...]:
    """The parts of a ``.dae``, ``.stl`` or ``.obj`` file, in the order of the file's
    geometry (read once per file version, then shared).

    Raises:
        OSError: the file cannot be read.
        ValueError: trimesh cannot parse it (its own errors, and pycollada's, as raised).
    """
    stat = os.stat(path)
    return _read_parts(os.path.realpath(path), stat.st_mtime_ns, stat.st_size)


@functools.lru_cache(maxsize=_CACHED_FILES)
def _read_parts(path: str, mtime_ns: int, size: int) -> tuple[MeshPart, ...]:
    import trimesh

    suffix = Path(path).suffix.lower()
    data = Path(path).read_bytes()
    if suffix == ".dae" and _DTD.search(data):
        raise ValueError("it declares a DTD (entities), which a COLLADA file never needs")
    # bytes, not a path: trimesh then has no resolver and opens no other file
    scene = trimesh.load_scene(io.BytesIO(data), file_type=suffix[1:], process=False)
    pieces: dict[tuple[float, float, float, float] | None, list[_Chunk]] = {}
    for node in scene.graph.nodes_geometry:
        transform, name = scene.graph[node]
        mesh = scene.geometry[name]
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            continue  # a COLLADA file's lines or points: not drawn
        rgba = _material_rgba(mesh) if suffix == ".dae" else None
        pieces.setdefault(rgba, []).append(_placed(mesh, np.asarray(transform, dtype=float)))
    return tuple(_part(chunks, rgba) for rgba, chunks in pieces.items())


def _material_rgba(mesh: Any) -> tuple[float, float, float, float] | None:
    """The colour of a COLLADA part's material (trimesh keeps it as a PBR base colour,
    0-255), or None when the part has none."""
    material = getattr(mesh.visual, "material", None)
    colour = getattr(material, "baseColorFactor", None)
    if colour is None:
        return None
    r, g, b, a = (float(c) / 255.0 for c in np.asarray(colour).reshape(-1)[:4])
    return (r, g, b, a)


def _placed(mesh: Any, transform: NDArray[np.float64]) -> _Chunk:
    """(vertices (V, 3), faces (F, 3), normals (V, 3) or None) of a scene node's mesh,
    placed by the node's 4x4 transform (normals by its inverse transpose). The normals are
    the file's, None when it has none: trimesh keeps the normals its loader read in the
    mesh's cache, and would otherwise average its triangles' (an STL file has no vertex
    normals, nor an OBJ file without ``vn``: their viewers shade them flat)."""
    rotation, translation = transform[:3, :3], transform[:3, 3]
    vertices = np.asarray(mesh.vertices, dtype=float) @ rotation.T + translation
    faces = np.asarray(mesh.faces, dtype=np.int64)
    if "vertex_normals" not in mesh._cache:
        return vertices, faces, None
    normals = np.asarray(mesh.vertex_normals, dtype=float) @ np.linalg.inv(rotation)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return vertices, faces, np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)


def _part(chunks: list[_Chunk], rgba: tuple[float, float, float, float] | None) -> MeshPart:
    """The chunks of one colour as one indexed mesh: equal corners merged (position, and
    normal when smooth). Flat when a chunk has no normals, or all corners are flat."""
    offsets = np.cumsum([0] + [len(v) for v, _, _ in chunks])
    vertices = np.vstack([v for v, _, _ in chunks])
    faces = np.vstack([f + offset for (_, f, _), offset in zip(chunks, offsets)])
    given = [n for _, _, n in chunks if n is not None]
    normals = np.vstack(given) if len(given) == len(chunks) else None
    smooth = normals is not None and not _flat(vertices, faces, normals)
    corners = np.hstack([vertices, normals]) if smooth and normals is not None else vertices
    unique, inverse = np.unique(corners.astype(np.float32), axis=0, return_inverse=True)
    arrays = (
        np.ascontiguousarray(unique[:, :3]),
        inverse.reshape(-1)[faces].astype(np.uint32),
        np.ascontiguousarray(unique[:, 3:]) if smooth else None,
    )
    for array in arrays:
        if array is not None:
            array.flags.writeable = False  # shared by every view of the file (cached)
    return MeshPart(vertices=arrays[0], faces=arrays[1], normals=arrays[2], rgba=rgba)


def _flat(vertices: NDArray[np.float64], faces: NDArray[np.int64], normals: NDArray[np.float64]) -> bool:
    """True when every corner's normal is its (non-degenerate) triangle's."""
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    cross = np.cross(b - a, c - a)
    area = np.linalg.norm(cross, axis=1)
    keep = area > _DEGENERATE_AREA
    facing = cross[keep] / area[keep, None]
    return bool(np.all(np.einsum("fkj,fj->fk", normals[faces[keep]], facing) >= _FLAT_COSINE))


def _rgb_int(rgba: tuple[float, ...]) -> int:
    """0xRRGGBB of colour components in [0, 1] (clipped), each to the nearest 8-bit step."""
    r, g, b = (int(255 * min(max(c, 0.0), 1.0) + 0.5) for c in rgba[:3])
    return (r << 16) | (g << 8) | b


@functools.cache
def _triangles_class() -> type:
    """A meshcat geometry sending a :class:`MeshPart` as a three.js ``BufferGeometry``
    (meshcat's ``TriangularMeshGeometry`` sends no normals)."""
    mg = meshcat().geometry

    class Triangles(mg.Geometry):  # type: ignore[name-defined]
        def __init__(self, part: MeshPart) -> None:
            super().__init__()
            self.part = part

        def lower(self, object_data: Any) -> dict[str, Any]:
            attributes = {"position": mg.pack_numpy_array(self.part.vertices.T)}
            if self.part.normals is not None:
                attributes["normal"] = mg.pack_numpy_array(self.part.normals.T)
            return {
                "uuid": self.uuid,
                "type": "BufferGeometry",
                "data": {"attributes": attributes, "index": mg.pack_numpy_array(self.part.faces.T)},
            }

    return Triangles


def draw_mesh_file(node: Any, geometry_object: Any, rgba: Any = None) -> int:
    """Draw a visual whose geometry is a mesh file under the meshcat ``node`` (its
    children ``0``, ``1``, ...: one per part), coloured by the file's materials, or by the
    URDF's colour (``geometry_object.meshColor``) where it has none, or all in ``rgba``
    when given. Returns the number of parts.

    A file trimesh cannot read is drawn from Pinocchio's own copy of its triangles
    (``geometry_object.geometry``, which coal read), in one colour, with a warning.
    """
    mg = meshcat().geometry
    try:
        parts = mesh_parts(geometry_object.meshPath)
    except Exception as exc:  # trimesh and pycollada raise many kinds; Pinocchio read the file
        warnings.warn(
            PdgWarning(
                f"cannot read {Path(geometry_object.meshPath).name} for drawing "
                f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}); "
                "drawn from Pinocchio's copy, in one colour"
            ),
            stacklevel=2,
        )
        parts = (_pinocchio_part(geometry_object),)
    fallback = tuple(float(c) for c in geometry_object.meshColor)
    triangles = _triangles_class()
    for k, part in enumerate(parts):
        colour = tuple(float(c) for c in rgba) if rgba is not None else part.rgba or fallback
        material = mg.MeshPhongMaterial(
            color=_rgb_int(colour), opacity=colour[3], transparent=colour[3] < 1.0, flatShading=part.normals is None
        )
        node[str(k)].set_object(triangles(part), material)
    return len(parts)


def _pinocchio_part(geometry_object: Any) -> MeshPart:
    """Pinocchio's triangles of a mesh visual (coal's BVH, in the file's frame: the scale is
    undone, the viewer applies it), flat, in the URDF's colour."""
    shape = geometry_object.geometry
    vertices = np.asarray(shape.vertices(), dtype=float).reshape(-1, 3) / np.asarray(geometry_object.meshScale)
    faces = np.array(
        [[t[0], t[1], t[2]] for t in (shape.tri_indices(k) for k in range(shape.num_tris))], dtype=np.uint32
    ).reshape(-1, 3)
    return MeshPart(vertices=vertices.astype(np.float32), faces=faces, normals=None, rgba=None)


@functools.cache
def meshcat_visualizer_class() -> type:
    """Pinocchio's ``MeshcatVisualizer`` (imported after meshcat, with its hint), drawing
    mesh files as this module reads them (:func:`draw_mesh_file`) instead of sending the files
    (meshcat's viewer leaves parts of a COLLADA file out): the HTML pages and the live
    view draw the same triangles."""
    meshcat()
    from pinocchio.visualize import MeshcatVisualizer

    class Visualizer(MeshcatVisualizer):
        def loadViewerGeometryObject(self, geometry_object: Any, geometry_type: Any, color: Any = None) -> None:
            if not is_mesh_file(geometry_object.meshPath):
                super().loadViewerGeometryObject(geometry_object, geometry_type, color)
                return
            draw_mesh_file(self.viewer[self.getViewerNodeName(geometry_object, geometry_type)], geometry_object, color)

    return Visualizer
