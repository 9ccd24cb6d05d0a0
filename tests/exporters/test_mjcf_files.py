"""The MJCF export writes files MuJoCo loads: inertias that break the triangle inequality
balanced (with a warning saying what changed), meshes named relative to the file (the
folder moves as a whole), and a time step above max_control_period that MuJoCo still settles at."""

from __future__ import annotations

import shutil
import struct
import warnings
from pathlib import Path

import numpy as np
import pytest

from pdg_pin import PdgWarning, export, load_robot, tune
from pdg_pin.drives import max_control_period

mujoco = pytest.importorskip("mujoco")

CORPUS = Path(__file__).resolve().parents[1] / "corpus"


def _stl() -> bytes:
    """A tetrahedron as a binary STL (MuJoCo reads binary STL, of 4 vertices or more)."""
    corners = [(0, 0, 0), (0.05, 0, 0), (0, 0.05, 0), (0, 0, 0.05)]
    faces = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    body = b"".join(struct.pack("<12fH", 0, 0, 0, *corners[a], *corners[b], *corners[c], 0) for a, b, c in faces)
    return b"\0" * 80 + struct.pack("<I", len(faces)) + body


def _tuned(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        robot = load_robot(str(path))
        return robot, tune(robot, 4)


def test_a_triangle_breaking_inertia_is_balanced_and_said(tmp_path):
    robot, gains = _tuned(CORPUS / "ok_inertia_triangle_violated.urdf")
    with pytest.warns(PdgWarning, match=r"'link2' \(principal moments 0.01, 0.01, 0.03 kg m\^2 written as 0.015"):
        path = export(robot, gains, "mjcf", tmp_path / "tri.xml", qd=[0.1, 0.1])
    model = mujoco.MjModel.from_xml_path(str(path))  # MuJoCo refused the unbalanced inertia
    a, b, c = np.sort(model.body_inertia[2])
    assert a + b >= c and c == pytest.approx(0.03)


def test_balanced_inertia_keeps_a_valid_one_and_the_axes():
    from pdg_pin.exporters.mjcf import balanced_inertia

    valid = np.diag([0.01, 0.02, 0.025])
    assert balanced_inertia(valid)[1] == "" and balanced_inertia(valid)[0] is valid
    rotation = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    bad = rotation @ np.diag([0.01, 0.01, 0.05]) @ rotation.T
    fixed, change = balanced_inertia(bad)
    moments = np.linalg.eigvalsh(fixed)
    assert change and moments[0] + moments[1] >= moments[2] and moments[2] == pytest.approx(0.05)


def _mesh_robot(root: Path) -> Path:
    (root / "urdf" / "meshes").mkdir(parents=True)
    (root / "urdf" / "meshes" / "arm.stl").write_bytes(_stl())
    urdf = root / "urdf" / "arm.urdf"
    urdf.write_text("""<?xml version="1.0"?>
<robot name="arm">
  <link name="base"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/></joint>
  <link name="l1">
    <inertial><origin xyz="0 0.2 0"/><mass value="1"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="meshes/arm.stl"/></geometry></visual>
  </link>
</robot>
""")
    return urdf


def test_meshes_are_named_relative_to_the_file(tmp_path):
    where = tmp_path / "first"
    robot, gains = _tuned(_mesh_robot(where))
    out = export(robot, gains, "mjcf", where / "out" / "arm.xml", qd=[0.2])
    text = out.read_text()
    assert str(tmp_path) not in text  # no path of this machine
    moved = tmp_path / "elsewhere"
    shutil.move(str(where), str(moved))
    model = mujoco.MjModel.from_xml_path(str(moved / "out" / "arm.xml"))
    assert model.nmesh == 1 and model.ngeom == 1


def _mujoco_settles(path, qd, steps) -> bool:
    """MuJoCo's run of the exported file from ``start`` stays finite and ends near ``qd``."""
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("start").id)
    for _ in range(steps):
        mujoco.mj_step(model, data)
    return bool(np.all(np.isfinite(data.qpos)) and np.abs(data.qpos - qd).max() < 1e-2)


def test_a_time_step_well_above_max_control_period_settles_in_mujoco(tmp_path):
    """max_control_period bounds a torque held over the period; MuJoCo takes the position
    actuators' kv implicitly, so its loop settles at 4x that step, and the export says
    nothing about it (a warning there would be false)."""
    robot, gains = _tuned(CORPUS.parent.parent / "urdf" / "planar2.urdf")
    qd, step = [0.5, 0.5], 4.0 * max_control_period(robot, gains)
    with warnings.catch_warnings():
        warnings.simplefilter("error", PdgWarning)
        export(robot, gains, "mjcf", tmp_path / "arm.xml", qd=qd, q0=[0.0, 0.0], control_period=step)
    assert _mujoco_settles(tmp_path / "arm.xml", qd, steps=int(20.0 / step))
