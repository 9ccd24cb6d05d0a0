"""The CLI contract of pdg robots / bounds / tune, in-process."""

import json
import subprocess
import sys

import pytest

from pdg_pin.cli import main

BOUNDS_KEYS = {"robot", "n", "joint_names", "lambda_min", "beta", "k_c", "k_gi", "k_g", "samples", "seed"}
TUNE_KEYS = {"robot", "method", "kp", "kd", "conditions", "bounds"}


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_robots_json(capsys):
    code, out, _err = run(capsys, "robots", "--json")
    assert code == 0
    data = json.loads(out)
    assert {"planar2", "planar6"} <= set(data["shipped"])
    assert {"ur5", "panda", "z1", "ur10"} <= set(data["example_robot_data"])


def test_bounds_json_contract(capsys):
    code, out, _err = run(capsys, "bounds", "planar2", "--samples", "500", "--seed", "3", "--json")
    assert code == 0
    data = json.loads(out)  # exactly one JSON object, nothing else on stdout
    assert BOUNDS_KEYS <= set(data)
    assert data["robot"] == "planar2" and data["n"] == 2 and data["samples"] == 500 and data["seed"] == 3
    assert data["k_gi"] == pytest.approx([3.4531, 0.7063], rel=5e-5)
    assert data["k_g"] == pytest.approx(3.4531, rel=5e-5)


def test_tune_json_contract_table3_method3(capsys):
    code, out, _ = run(capsys, "tune", "planar2", "--method", "3", "--json")
    assert code == 0
    data = json.loads(out)
    assert TUNE_KEYS <= set(data)
    assert data["method"] == 3
    assert data["kp"] == pytest.approx([3.4531, 0.7063], rel=6e-5)
    assert data["kd"] == pytest.approx([0.8633, 0.1766], rel=3e-4)
    assert BOUNDS_KEYS <= set(data["bounds"])
    for c in data["conditions"]:
        assert set(c) == {"name", "holds", "detail"} and isinstance(c["holds"], bool)


def test_tune_method1_and_2_with_given_gains(capsys):
    code, out, _ = run(capsys, "tune", "planar2", "--method", "1", "--kp", "3.5", "1", "--json")
    assert code == 0 and json.loads(out)["kd"] == pytest.approx([1.2862, 0.6875], rel=1e-4)
    code, out, _ = run(capsys, "tune", "planar2", "--method", "1", "--kp", "3.5", "1", "--eq45", "--json")
    assert json.loads(out)["kd"] == pytest.approx([3.5**0.5, 1.0])
    code, out, _ = run(capsys, "tune", "planar2", "--method", "2", "--kd", "3", "2", "--json")
    assert code == 0 and json.loads(out)["kp"] == pytest.approx([4.5, 2.0])


def test_lock_reduces_the_joints(capsys):
    code, out, _ = run(
        capsys,
        "bounds",
        "panda",
        "--lock",
        "panda_finger_joint1",
        "panda_finger_joint2",
        "--samples",
        "200",
        "--json",
    )
    assert code == 0
    data = json.loads(out)
    assert data["n"] == 7 and "panda_finger_joint1" not in data["joint_names"]


@pytest.mark.parametrize(
    "argv,fragment",
    [
        (["tune", "planar2", "--method", "1"], "needs kp"),
        (["tune", "planar2", "--method", "2"], "needs kd"),
        (["tune", "planar2", "--method", "1", "--kp", "1", "2", "3"], "3 value(s)"),
        (["tune", "planar2", "--method", "2", "--kd", "1"], "1 value(s)"),
        (["tune", "planar2", "--method", "1", "--kp", "nan", "1"], "NaN"),
        (["tune", "planar2", "--method", "7"], "invalid choice"),
        (["tune", "planar2", "--method", "1", "--kp", "one", "1"], "'one' is not a number"),
        (["bounds", "ur55"], "did you mean ur5"),
        (["bounds", "planar2", "--samples", "0"], "samples"),
        (["bounds", "planar2", "--lock", "elbow"], "no such joint"),
        (["bounds", "missing/robot.urdf"], "does not exist"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(capsys, argv, fragment):
    code, out, err = run(capsys, *argv, "--json") if argv[0] != "frobnicate" else run(capsys, *argv)
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pdg: error: ")
    assert fragment in lines[0]
    assert "Traceback" not in err


def test_human_output_is_a_table(capsys):
    code, out, _ = run(capsys, "tune", "planar2", "--method", "4")
    assert code == 0
    assert "joint1" in out and "4.14374" in out and "Conditions:" in out


def test_python_dash_m_entry_point():
    result = subprocess.run(
        [sys.executable, "-m", "pdg_pin", "tune", "planar2", "--method", "4", "--json"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["kp"] == pytest.approx([4.1437, 0.8476], rel=6e-5)


def test_floor_warning_goes_to_stderr_not_json(capsys):
    code, out, err = run(capsys, "tune", "ur5", "--method", "3", "--samples", "512", "--json")
    assert code == 0
    data = json.loads(out)
    assert "shoulder_pan_joint" in data["floored"]
    assert "pdg: warning:" in err and "shoulder_pan_joint" in err
