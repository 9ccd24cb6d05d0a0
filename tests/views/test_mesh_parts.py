"""The mesh files as the views read them (:mod:`pdg_pin.views.mesh_parts`), on small
COLLADA files of our own: a part of two materials (the UR5's housings are such parts),
a file in millimetres with Y up, a node's placement, a file declaring a DTD."""

from __future__ import annotations

import warnings
from pathlib import Path

import coal
import numpy as np
import pytest
import views_pages

from pdg_pin import load_robot
from pdg_pin.exceptions import PdgWarning
from pdg_pin.views import SceneStyle, animation_html
from pdg_pin.views.mesh_parts import mesh_parts

#: Two triangles of a red material and one of a blue one, in one geometry, under a node
#: turned a quarter turn about z and moved 1 along x; the file says millimetres and Y up.
_DAE = """<?xml version="1.0" encoding="utf-8"?>
{doctype}<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="millimeter" meter="0.001"/><up_axis>Y_UP</up_axis></asset>
  <library_effects>
    <effect id="red-fx"><profile_COMMON><technique sid="t"><phong>
      <diffuse><color>0.8 0.1 0.1 1</color></diffuse></phong></technique></profile_COMMON></effect>
    <effect id="blue-fx"><profile_COMMON><technique sid="t"><lambert>
      <diffuse><color>0.1 0.2 0.9 1</color></diffuse></lambert></technique></profile_COMMON></effect>
  </library_effects>
  <library_materials>
    <material id="red"><instance_effect url="#red-fx"/></material>
    <material id="blue"><instance_effect url="#blue-fx"/></material>
  </library_materials>
  <library_geometries>
    <geometry id="g"><mesh>
      <source id="p"><float_array id="pa" count="15">0 0 0 100 0 0 0 200 0 100 200 0 0 0 300</float_array>
        <technique_common><accessor source="#pa" count="5" stride="3"><param name="X" type="float"/>
          <param name="Y" type="float"/><param name="Z" type="float"/></accessor></technique_common></source>
      <vertices id="v"><input semantic="POSITION" source="#p"/></vertices>
      <triangles count="2" material="r"><input semantic="VERTEX" source="#v" offset="0"/><p>0 1 2 1 3 2</p></triangles>
      <triangles count="1" material="b"><input semantic="VERTEX" source="#v" offset="0"/><p>0 2 4</p></triangles>
    </mesh></geometry>
  </library_geometries>
  <library_visual_scenes><visual_scene id="s"><node id="n">
    <matrix>0 -1 0 1  1 0 0 0  0 0 1 0  0 0 0 1</matrix>
    <instance_geometry url="#g"><bind_material><technique_common>
      <instance_material symbol="r" target="#red"/><instance_material symbol="b" target="#blue"/>
    </technique_common></bind_material></instance_geometry>
  </node></visual_scene></library_visual_scenes>
  <scene><instance_visual_scene url="#s"/></scene>
</COLLADA>
"""

_URDF = """<robot name="one_mesh">
  <link name="base"/>
  <link name="arm">
    <inertial><mass value="1"/><origin xyz="0.5 0 0"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><mesh filename="part.dae" scale="0.001 0.001 0.001"/></geometry>
      <material name="grey"><color rgba="0.5 0.5 0.5 1"/></material></visual>
  </link>
  <joint name="j" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
</robot>
"""


def _write(folder: Path, *, doctype: str = "") -> Path:
    path = folder / "part.dae"
    path.write_text(_DAE.format(doctype=doctype), encoding="utf-8")
    return path


def _rows(a: np.ndarray) -> set[tuple[float, ...]]:
    return {tuple(round(float(x), 6) for x in row) for row in a}


def test_a_part_of_two_materials_becomes_one_part_per_colour(tmp_path):
    parts = mesh_parts(str(_write(tmp_path)))
    colours = {tuple(round(c, 3) for c in part.rgba): part.triangles for part in parts if part.rgba}
    assert colours == {(0.8, 0.102, 0.102, 1.0): 2, (0.102, 0.2, 0.902, 1.0): 1}
    assert all(part.normals is None for part in parts)  # the file has no normals: flat


def test_the_file_is_placed_as_pinocchio_places_it(tmp_path):
    """The node's matrix applied; the file's unit and up axis not, as coal (assimp) reads it
    for Pinocchio: the same corners."""
    path = _write(tmp_path)
    coal_vertices = np.asarray(coal.MeshLoader().load(str(path), np.ones(3)).vertices()).reshape(-1, 3)
    drawn = np.vstack([part.vertices for part in mesh_parts(str(path))])
    assert _rows(drawn) == _rows(coal_vertices)
    assert (1.0, 0.0, 0.0) in _rows(drawn) and (-200.0 + 1.0, 0.0, 0.0) in _rows(drawn)  # turned, moved, in mm


def test_the_parts_are_read_once_and_shared_read_only(tmp_path):
    path = str(_write(tmp_path))
    first, again = mesh_parts(path), mesh_parts(path)
    assert first is again
    with pytest.raises(ValueError):
        first[0].vertices[0, 0] = 1.0


def _page_parts(page: str) -> list[tuple[str, int]]:
    """(node path, triangles) of every triangle mesh a page sends (no file is sent)."""
    out = []
    for command in views_pages.commands(page):
        if command["type"] != "set_object":
            continue
        for geometry in command["object"].get("geometries", []):
            assert not str(geometry.get("type", "")).startswith("_meshfile"), "a mesh file was sent as it is"
            index = geometry.get("data", {}).get("index")
            if index is not None:
                out.append((command["path"], len(index["array"].data) // 4 // 3))
    return out


def test_a_page_sends_the_parts_and_a_file_declaring_a_dtd_falls_back(tmp_path):
    """A robot of one mesh: its page holds one triangle mesh per colour (2 + 1 triangles).
    The same file declaring a DTD is not parsed: drawn from Pinocchio's copy of its 3
    triangles, with a warning naming it."""
    (tmp_path / "robot.urdf").write_text(_URDF, encoding="utf-8")
    style = SceneStyle(grid=False, axes=False, path=False)
    _write(tmp_path)
    robot = load_robot(tmp_path / "robot.urdf")
    with warnings.catch_warnings():
        warnings.simplefilter("error", PdgWarning)
        page = animation_html(robot, [0.0], [[0.0]], style=style)
    assert sorted(n for _, n in _page_parts(page)) == [1, 2]

    _write(tmp_path, doctype='<!DOCTYPE COLLADA [<!ENTITY big "x">]>\n')
    robot = load_robot(tmp_path / "robot.urdf")
    with pytest.warns(PdgWarning, match=r"part\.dae.*declares a DTD.*Pinocchio's copy"):
        page = animation_html(robot, [0.0], [[0.0]], style=style)
    assert [n for _, n in _page_parts(page)] == [3]


def _decompose(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(scale (3,), rotation (3, 3)) of a 4x4 transform as three.js's Matrix4.decompose
    splits it when meshcat sets a node's matrix: the columns' lengths, the first negated
    when the matrix mirrors."""
    scale = np.linalg.norm(matrix[:3, :3], axis=0)
    if np.linalg.det(matrix[:3, :3]) < 0:
        scale[0] = -scale[0]
    return scale, matrix[:3, :3] / scale


def _rotation(quaternion: list[float]) -> np.ndarray:
    x, y, z, w = quaternion
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def test_a_mirrored_mesh_moves_where_pinocchio_places_it(tmp_path):
    """A visual scaled by -1 along y (the left arm of a robot mirrored from its right):
    the still view sets its matrix, which three.js splits into scale and rotation; each
    keyframe of the animation then sets position and quaternion. Composed with the scale
    of the still view, every keyframe must be Pinocchio's placement of the visual there."""
    from pdg_pin.views._meshcat import meshcat
    from pdg_pin.views.geometry import visual_model
    from pdg_pin.views.recorder import SceneRecorder
    from pdg_pin.views.scene import load_robot_nodes, node_transforms

    (tmp_path / "robot.urdf").write_text(
        _URDF.replace('scale="0.001 0.001 0.001"', 'scale="0.001 -0.001 0.001"'), encoding="utf-8"
    )
    _write(tmp_path)
    robot = load_robot(tmp_path / "robot.urdf")
    t = np.linspace(0.0, 1.0, 4)
    q = np.outer(t, [1.2])
    page = animation_html(robot, t, q, style=SceneStyle(grid=False, axes=False, path=False))
    commands = views_pages.commands(page)
    visualizer = load_robot_nodes(
        meshcat().Visualizer(window=SceneRecorder()), robot, visual_model(robot), root="pinocchio"
    )
    ((name, _),) = node_transforms(visualizer, q[0])
    (still,) = [c for c in commands if c["type"] == "set_transform" and c["path"] == "/meshcat/" + name]
    scale, _ = _decompose(np.array(still["matrix"], dtype=float).reshape(4, 4).T)
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    (clip,) = [a["clip"] for a in animation["animations"] if a["path"] == "/meshcat/" + name]
    tracks = {track["name"]: [key["value"] for key in track["keys"]] for track in clip["tracks"]}
    assert len(tracks[".quaternion"]) == len(q) >= 2
    for qk, position, quaternion in zip(q, tracks[".position"], tracks[".quaternion"]):
        ((_, placed),) = node_transforms(visualizer, qk)
        np.testing.assert_allclose(_rotation(quaternion) * scale, placed[:3, :3], atol=1e-12)
        np.testing.assert_allclose(position, placed[:3, 3], atol=1e-12)
