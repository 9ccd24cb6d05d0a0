"""The URDF intake on real models: what it accepts, what it warns about, and that its
fixes (dropped meshes, captured C diagnostics) leave the dynamics unchanged."""

from __future__ import annotations

import os
import re
import warnings

import numpy as np
import pinocchio as pin
import pytest

from pdg_pin import ModelError, PdgWarning, UrdfError, load_robot
from pdg_pin.intake.meshes import resolve_mesh
from pdg_pin.intake.registry import example_robot_data_arms, shipped_models
from pdg_pin.intake.urdf import build_model, parse_urdf, read_urdf

#: example-robot-data arms that need a word: name -> fragment of the expected warning
#: (or, for ModelError, of the message). Every other arm must load silently.
ARMS_WITH_NOTES = {
    "allegro_left_hand": "triangle inequality",
    "allegro_right_hand": "triangle inequality",
    "alex_psyonic_hands": "which does not exist",
    "baxter": "mimics",
    "double_pendulum": "no range",
    "double_pendulum_simple": "no range",
    "panda": "mimics",
    "panda_collision": "mimics",
    "tiago_pro": "mimics",
}
REFUSED_ARMS = {"bravo7_gripper": "moves no mass"}


@pytest.mark.parametrize("name", example_robot_data_arms())
def test_example_robot_data_arms_pass_the_intake(name):
    """No false alarm on published models: each loads, silently unless noted."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PdgWarning)
        if name in REFUSED_ARMS:
            with pytest.raises(ModelError, match=REFUSED_ARMS[name]):
                load_robot(name)
            return
        robot = load_robot(name)
    messages = [str(w.message) for w in caught if issubclass(w.category, PdgWarning)]
    if name in ARMS_WITH_NOTES:
        assert any(ARMS_WITH_NOTES[name] in m for m in messages), messages
    else:
        assert messages == []
    assert robot.n >= 1
    assert not robot.urdf.missing_meshes  # every mesh of example-robot-data resolves


def test_refused_arm_loads_once_the_massless_joints_are_locked():
    robot = load_robot("bravo7_gripper", lock=["bravo_finger1_joint", "bravo_finger2_joint"])
    assert robot.n == 6


def test_mimic_warning_goes_once_the_mimic_joint_is_locked():
    with warnings.catch_warnings():
        warnings.simplefilter("error", PdgWarning)
        load_robot("panda", lock=["panda_finger_joint1", "panda_finger_joint2"])


def test_intake_leaves_shipped_models_untouched():
    for _name, path in shipped_models().items():
        with warnings.catch_warnings():
            warnings.simplefilter("error", PdgWarning)
            document = read_urdf(path)
        assert document.text == path.read_text()  # not re-serialised
        assert document.mimic == {} and document.massless_joints == ()


def test_zero_range_revolute_becomes_a_full_turn():
    with pytest.warns(PdgWarning, match="full turn"):
        robot = load_robot("double_pendulum")
    assert np.allclose(robot.lower, -np.pi) and np.allclose(robot.upper, np.pi)
    assert robot.periodic.all()
    assert np.allclose(robot.model.lowerPositionLimit, -np.pi)  # model and Robot agree


def _with_mesh(filename: str) -> str:
    text = shipped_models()["planar2"].read_text()
    visual = f'<visual><geometry><mesh filename="{filename}"/></geometry></visual>'
    return text.replace("</inertial>", "</inertial>" + visual, 1)


def test_missing_mesh_is_dropped_and_the_dynamics_are_unchanged(tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(_with_mesh("package://nowhere/mesh.stl"))
    with pytest.warns(PdgWarning, match="nowhere/mesh.stl"):
        document = read_urdf(path)
    assert document.missing_meshes == ("package://nowhere/mesh.stl",)
    assert "nowhere" not in document.text
    model = build_model(document)
    reference = pin.buildModelFromXML(shipped_models()["planar2"].read_text())
    for a, b in zip(model.inertias, reference.inertias):
        assert np.allclose(a.toDynamicParameters(), b.toDynamicParameters())
    # the temporary file used to capture urdfdom's output is gone and fd 2 works
    os.write(2, b"")


def test_mesh_uris_resolve(tmp_path, monkeypatch):
    package = tmp_path / "share" / "my_robot" / "meshes"
    package.mkdir(parents=True)
    (package / "link.stl").write_bytes(b"solid")
    base = tmp_path / "urdf"
    base.mkdir()
    assert resolve_mesh("package://my_robot/meshes/link.stl", base, [tmp_path / "share"]) == package / "link.stl"
    assert resolve_mesh("package://my_robot/meshes/link.stl", base, [tmp_path / "share" / "my_robot"]) is not None
    assert resolve_mesh("package://my_robot/meshes/link.stl", base) is None
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "share"))
    assert resolve_mesh("package://my_robot/meshes/link.stl", base) == package / "link.stl"
    assert resolve_mesh(f"file://{package / 'link.stl'}", base) == package / "link.stl"
    assert resolve_mesh("../share/my_robot/meshes/link.stl", base) is not None
    assert resolve_mesh("model://my_robot/link.stl", base) is None
    path = base / "arm.urdf"
    path.write_text(_with_mesh("../share/my_robot/meshes/link.stl"))
    with warnings.catch_warnings():
        warnings.simplefilter("error", PdgWarning)
        assert read_urdf(path).missing_meshes == ()


@pytest.mark.parametrize(
    "inertia, accepted",
    [
        ("1e-09 0 0 1e-09 0 1e-09", True),  # the shipped point masses
        ("0 0 0 0 0 0", True),  # an ideal point mass
        # (on planar2's 0.5 kg link1: 1e-2 kg m^2 keeps the radius of gyration plausible)
        ("1e-2 0 0 1e-2 0 2e-2", True),  # a flat disc: exactly on the triangle inequality
        ("1e-2 0 0 1e-2 0 2.00001e-2", True),  # ... and CAD rounding (1e-5 of the trace) above it
        ("1e-2 0 0 1e-2 0 2.01e-2", "triangle"),  # 0.5 % above: warned
        ("-1e-8 0 0 1e-2 0 1e-2", True),  # rounding below zero (1e-6 of the trace)
        ("-1e-4 0 0 1e-2 0 1e-2", "semi-definite"),
    ],
)
def test_inertia_tolerances(inertia, accepted, tmp_path):
    ixx, ixy, ixz, iyy, iyz, izz = inertia.split()
    text = (
        shipped_models()["planar2"]
        .read_text()
        .replace(
            '<inertia ixx="1e-09" ixy="0" ixz="0" iyy="1e-09" iyz="0" izz="1e-09"/>',
            f'<inertia ixx="{ixx}" ixy="{ixy}" ixz="{ixz}" iyy="{iyy}" iyz="{iyz}" izz="{izz}"/>',
            1,
        )
    )
    path = tmp_path / "planar2.urdf"
    path.write_text(text)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PdgWarning)
        parse_urdf(text)  # the numbers only: what enters M(q) is checked once the locks are known
        assert caught == []
        if accepted == "semi-definite":
            with pytest.raises(UrdfError, match=r"link 'link1'.*semi-definite"):
                load_robot(path)
            return
        load_robot(path)
    messages = [str(w.message) for w in caught]
    if accepted is True:
        assert messages == []
    else:
        assert len(messages) == 1 and accepted in messages[0] and "link 'link1'" in messages[0]


def test_urdfdom_diagnostics_become_one_error_and_do_not_leak(capfd):
    text = re.sub(r'<sphere radius="[^"]*"/>', "<sphere/>", shipped_models()["planar2"].read_text(), count=1)
    assert "<sphere/>" in text
    document = parse_urdf(text)  # our checks pass: a sphere's radius is urdfdom's business
    with pytest.raises(UrdfError, match=r"Pinocchio cannot build a model .*phere"):
        build_model(document)
    out, err = capfd.readouterr()
    assert err == "" and out == ""  # nothing reached the real stderr
