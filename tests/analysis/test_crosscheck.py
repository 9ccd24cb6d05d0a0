"""pdg_pin.crosscheck: Pinocchio's G and M against MuJoCo's import of the same URDF."""

from __future__ import annotations

import warnings

import pytest

from pdg_pin import InputError, ModelError, PdgWarning, crosscheck, load_robot
from pdg_pin.analysis import CrossCheck
from pdg_pin.analysis.crosscheck import DEFAULT_TOLERANCE, mujoco_model_of

mujoco = pytest.importorskip("mujoco", reason="MuJoCo is the optional [mujoco] extra")

#: Two parsers of one text agree to rounding (measured: < 3e-15 on G and M of the
#: shipped models, < 1e-9 on ur5/panda where a vertical joint's G is noise over the
#: floored scale): far inside the tolerance.
AGREE = 1e-8


def _robot(name, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)  # panda's mimic fingers
        return load_robot(name, **kwargs)


@pytest.mark.parametrize("name", ["planar2", "planar6", "ur5", "panda", "fourbar"])
def test_shipped_models_and_real_arms_agree(name):
    result = crosscheck(_robot(name), samples=100, seed=1)
    assert isinstance(result, CrossCheck) and result.passed, result.to_dict()
    assert result.largest < AGREE and result.tolerance == DEFAULT_TOLERANCE
    assert result.gravity_error.shape == result.inertia_error.shape == (len(result.joint_names),)
    assert result.engine.startswith("mujoco ")


def test_locked_joints_are_held_at_their_values():
    robot = _robot("ur5", lock={"elbow_joint": 0.7, "wrist_3_joint": -1.0})
    result = crosscheck(robot, samples=50)
    assert result.passed and result.joint_names == robot.joint_names


def test_a_mass_changed_in_mujoco_is_caught():
    robot = _robot("ur5")
    model = mujoco_model_of(robot)
    forearm = model.body("forearm_link").id
    model.body_mass[forearm] *= 1.001  # one link, 0.1 %
    result = crosscheck(robot, mujoco_model=model, samples=50)
    assert not result.passed
    # the forearm loads the joints before it, not the wrist after it
    assert set(result.failing) >= {"shoulder_lift_joint", "elbow_joint"}
    assert result.gravity_error[robot.joint_names.index("wrist_1_joint")] < AGREE
    assert 1e-4 < result.largest < 1e-2


def test_a_mass_changed_in_pinocchio_is_caught():
    robot = _robot("planar6")
    robot.model.inertias[4].mass *= 1.01  # after loading: only Pinocchio's copy changes
    result = crosscheck(robot, samples=50)
    assert not result.passed and "joint4" in result.failing and "joint6" not in result.failing


def test_a_centre_of_mass_in_the_wrong_frame_is_caught():
    """ur5's forearm centre of mass, 0.25 m along the link's z, read in a frame turned
    by 90 degrees about x (the classic frame mistake): 0.25 m along y instead."""
    robot = _robot("ur5")
    model = mujoco_model_of(robot)
    forearm = model.body("forearm_link").id
    assert model.body_ipos[forearm].tolist() == [0.0, 0.0, 0.25]
    model.body_ipos[forearm] = [0.0, 0.25, 0.0]
    result = crosscheck(robot, mujoco_model=model, samples=50)
    assert result.failing == ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint")
    assert result.inertia_error.max() > 0.1 and result.gravity_error.max() > 0.05


def test_another_robots_model_is_refused():
    with pytest.raises(ModelError, match="has no joint"):
        crosscheck(_robot("planar2"), mujoco_model=mujoco_model_of(_robot("ur5")))
    with pytest.raises(ModelError, match="joint3, joint4, joint5, joint6 that planar2 neither tunes nor locks"):
        crosscheck(_robot("planar2"), mujoco_model=mujoco_model_of(_robot("planar6")))  # same names, more joints


def test_result_is_frozen_and_serialisable():
    result = crosscheck(_robot("planar2"), samples=10, seed=3)
    with pytest.raises(AttributeError):
        result.tolerance = 1.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        result.gravity_error[0] = 1.0
    data = result.to_dict()
    assert data["passed"] is True and data["samples"] == 10 and data["seed"] == 3
    assert data["failing"] == [] and len(data["gravity_error"]) == 2


def test_seeded_and_checked_arguments():
    robot = _robot("planar6")
    a, b = crosscheck(robot, samples=20, seed=5), crosscheck(robot, samples=20, seed=5)
    assert a.gravity_error.tolist() == b.gravity_error.tolist()
    with pytest.raises(InputError):
        crosscheck(robot, samples=0)


def test_a_point_mass_urdf_that_mujoco_refuses_is_reported(tmp_path):
    text = _robot("planar2").urdf.text
    for axis in ("ixx", "iyy", "izz"):
        text = text.replace(f'{axis}="1e-09"', f'{axis}="0"')
    path = tmp_path / "point.urdf"
    path.write_text(text)
    with pytest.raises(ModelError, match="give it a small <inertia>"):
        crosscheck(load_robot(path))
