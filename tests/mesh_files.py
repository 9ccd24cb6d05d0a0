"""How many triangles a mesh file holds, of which colour: counted from the file itself,
independently of the loaders the views use (trimesh and pycollada in pdg_pin, assimp in
Pinocchio, three.js in the browser).

- COLLADA: the XML read with ElementTree. Every ``<instance_geometry>`` of the scene's
  visual scene (through nested ``<node>`` and ``<instance_node>``) counts its geometry's
  primitives once more: ``<triangles>`` from the length of ``<p>`` (3 corners of one index
  per ``<input>`` offset each), ``<polylist>`` and ``<polygons>`` fanned (a polygon of k
  corners is k - 2 triangles), ``<trifans>`` and ``<tristrips>`` likewise per ``<p>``;
  lines draw none. A primitive's colour is the diffuse colour of the effect of the
  material its ``material`` symbol is bound to in that instance (white when the diffuse is
  a texture); None when unbound or without a diffuse colour.
- STL: the binary header's count (a file of exactly 84 + 50 n bytes), else ASCII facets.
- OBJ: the ``f`` lines (k corners: k - 2 triangles), no colour of their own.
"""

from __future__ import annotations

import re
import struct
import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path

Colour = tuple[float, float, float] | None


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _children(element: ET.Element, name: str) -> list[ET.Element]:
    return [c for c in element if _local(c.tag) == name]


def _first(element: ET.Element, name: str) -> ET.Element | None:
    found = _children(element, name)
    return found[0] if found else None


def _ints(element: ET.Element | None) -> list[int]:
    return [int(v) for v in (element.text or "").split()] if element is not None else []


def _primitive_triangles(primitive: ET.Element) -> int:
    kind = _local(primitive.tag)
    stride = 1 + max((int(i.get("offset", "0")) for i in _children(primitive, "input")), default=0)
    if kind == "triangles":
        return sum(len(_ints(p)) // (3 * stride) for p in _children(primitive, "p"))
    if kind == "polylist":
        return sum(max(k - 2, 0) for k in _ints(_first(primitive, "vcount")))
    if kind in ("polygons", "trifans", "tristrips"):
        return sum(max(len(_ints(p)) // stride - 2, 0) for p in _children(primitive, "p"))
    return 0  # lines, linestrips, points


def _diffuse(effect: ET.Element) -> Colour:
    for element in effect.iter():
        if _local(element.tag) == "diffuse":
            colour = _first(element, "color")
            if colour is not None:
                r, g, b = (float(v) for v in (colour.text or "").split()[:3])
                return (r, g, b)
            if _first(element, "texture") is not None:
                return (1.0, 1.0, 1.0)
    return None


def collada_triangles(path: str | Path) -> Counter[Colour]:
    """Colour (RGB in [0, 1], or None) -> triangles drawn of that colour, for a COLLADA file."""
    root = ET.parse(path).getroot()
    by_id = {e.get("id"): e for e in root.iter() if e.get("id")}

    def target(url: str | None) -> ET.Element | None:
        return by_id.get((url or "").lstrip("#"))

    def material_colour(material_id: str | None) -> Colour:
        material = target(material_id)
        instance = _first(material, "instance_effect") if material is not None else None
        effect = target(instance.get("url")) if instance is not None else None
        return _diffuse(effect) if effect is not None else None

    counts: Counter[Colour] = Counter()

    def visit(node: ET.Element) -> None:
        for child in node:
            kind = _local(child.tag)
            if kind == "node":
                visit(child)
            elif kind == "instance_node":
                found = target(child.get("url"))
                if found is not None:
                    visit(found)
            elif kind == "instance_geometry":
                bound = {m.get("symbol"): m.get("target") for m in child.iter() if _local(m.tag) == "instance_material"}
                geometry = target(child.get("url"))
                mesh = _first(geometry, "mesh") if geometry is not None else None
                for primitive in mesh if mesh is not None else ():
                    triangles = _primitive_triangles(primitive)
                    if triangles:
                        symbol = primitive.get("material")
                        counts[material_colour(bound.get(symbol)) if symbol in bound else None] += triangles

    scene = _first(root, "scene")
    instance = _first(scene, "instance_visual_scene") if scene is not None else None
    visual_scene = target(instance.get("url")) if instance is not None else None
    if visual_scene is not None:
        visit(visual_scene)
    return counts


def stl_triangles(path: str | Path) -> int:
    data = Path(path).read_bytes()
    if len(data) >= 84:
        (count,) = struct.unpack("<I", data[80:84])
        if len(data) == 84 + 50 * count:
            return count
    return len(re.findall(rb"^\s*facet\b", data, re.MULTILINE))


def obj_triangles(path: str | Path) -> int:
    text = Path(path).read_text(errors="replace")
    faces = (line.split() for line in text.splitlines())
    return sum(max(len(words) - 3, 0) for words in faces if words and words[0] == "f")


def file_triangles(path: str | Path) -> Counter[Colour]:
    """Colour -> triangles of any mesh file the views read (None: no colour of the file's)."""
    suffix = Path(path).suffix.lower()
    if suffix == ".dae":
        return collada_triangles(path)
    if suffix == ".stl":
        return Counter({None: stl_triangles(path)})
    if suffix == ".obj":
        return Counter({None: obj_triangles(path)})
    raise ValueError(f"not a mesh file: {path}")
