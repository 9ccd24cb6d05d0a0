"""Loading robots: shipped names, example-robot-data names, paths, locks, joint kinds."""

import shutil
import subprocess
import sys

import numpy as np
import pytest

from pdg_pin import InputError, ModelError, PdgWarning, load_robot
from pdg_pin.intake.registry import shipped_models


def test_shipped_models_load(planar2, planar6):
    assert planar2.n == 2 and planar2.joint_names == ("joint1", "joint2")
    assert planar6.n == 6 and planar6.nq == 6
    assert np.all(planar2.periodic)  # [-pi, pi] is a full turn
    assert set(shipped_models()) >= {"planar2", "planar6"}


def test_load_by_path(tmp_path):
    path = tmp_path / "arm.urdf"
    shutil.copy(shipped_models()["planar2"], path)
    robot = load_robot(path)
    assert robot.name == "planar2" and robot.n == 2
    assert load_robot(str(path)).n == 2


def test_example_robot_data_names(ur5):
    assert ur5.n == 6 and ur5.joint_names[0] == "shoulder_pan_joint"
    np.testing.assert_allclose(ur5.effort_limit, [150, 150, 150, 28, 28, 28])
    assert np.all(ur5.velocity_limit > 0)


def test_continuous_joints_use_integrate_and_difference():
    robot = load_robot("kinova")
    assert robot.nq == 9 and robot.n == 6
    assert "continuous" in robot.joint_types
    x = np.array([3.0, 1.0, 2.0, -3.0, 1.5, 2.5])
    q = robot.configuration(x)
    assert q.shape == (9,)
    np.testing.assert_allclose(robot.coordinates(q), x, atol=1e-12)


def test_lock_joints_with_values():
    with pytest.warns(PdgWarning, match="mimics"):
        full = load_robot("panda")
    assert full.n == 8 and full.joint_types[-1] == "prismatic"  # finger 2 follows finger 1
    locked = load_robot("panda", lock=["panda_finger_joint1=0.02", "panda_finger_joint2"])
    assert locked.n == 7 and locked.locked == {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.0}
    with pytest.raises(ModelError, match="did you mean"):
        load_robot("panda", lock=["panda_finger_joint"])


def test_floating_base_robot_is_refused():
    with pytest.raises(ModelError, match="floating-base"):
        load_robot("talos")


def test_importing_pdg_pin_is_light():
    """No server, no plotting or viewer library at import (their imports are lazy)."""
    code = (
        "import sys, pdg_pin; "
        "heavy = [m for m in ('meshcat', 'matplotlib', 'mujoco', 'zmq', 'scipy.optimize') if m in sys.modules]; "
        "print(heavy)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_lock_given_as_one_name_or_a_dict():
    """lock="joint" is one joint (not its characters); a dict value must be a number."""
    one = load_robot("planar6", lock="joint6")
    assert "joint6" not in one.joint_names and one.n == 5
    both = load_robot("planar6", lock={"joint5": 0.1, "joint6": 0.2})
    assert both.n == 4 and both.locked == {"joint5": 0.1, "joint6": 0.2}
    for text in ("0.2", "a"):  # text is the NAME=VALUE form's, as everywhere a number goes
        with pytest.raises(InputError, match=r"joint6.*given as text.*as a number"):
            load_robot("planar6", lock={"joint6": text})
    assert load_robot("planar6", lock=["joint6=0.2"]).locked == {"joint6": 0.2}
