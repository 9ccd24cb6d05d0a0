"""`pdg export` and `pdg crosscheck` (in-process)."""

from __future__ import annotations

import json

import pytest

import pdg_pin.cli._options
from pdg_pin import load_robot
from pdg_pin.cli import main
from pdg_pin.exporters import read_gains

pytest.importorskip("mujoco", reason="MuJoCo is the optional [mujoco] extra")


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize(
    ("fmt", "name"),
    [
        ("mjcf", "arm.xml"),
        ("ros2_control", "arm.yaml"),
        ("drake", "arm.py"),
        ("isaaclab", "arm.py"),
        ("json", "arm.json"),
    ],
)
def test_export_every_format(capsys, tmp_path, fmt, name):
    target = tmp_path / name
    code, out, err = run(
        capsys, "export", "planar2", "--method", "4", "--format", fmt, "-o", str(target), "--qd", "0.5", "1.0", "--json"
    )
    assert code == 0, err
    data = json.loads(out)
    assert data["file"] == str(target) and data["format"] == fmt and target.is_file()
    if fmt == "json":
        gains = read_gains(target, load_robot("planar2"))
        assert gains.kp.tolist() == data["kp"]
        provenance = json.loads(target.read_text())["provenance"]
        assert provenance["options"]["method"] == 4 and provenance["options"]["alpha"] == 1.2


def test_export_ros2_options_and_text_output(capsys, tmp_path):
    yaml = pytest.importorskip("yaml")
    target = tmp_path / "pdg.yaml"
    code, out, _ = run(
        capsys,
        "export",
        "planar2",
        "--method",
        "3",
        "--format",
        "ros2_control",
        "-o",
        str(target),
        "--control-period",
        "0.004",
        "--ros2-controller",
        "gravity_compensation_pd_controller",
    )
    assert code == 0 and out.startswith(f"wrote {target} (ros2_control: planar2, Method 3")
    data = yaml.safe_load(target.read_text())
    assert data["controller_manager"]["ros__parameters"]["update_rate"] == 250
    assert data["gravity_compensation_pd_controller"]["ros__parameters"]["compensate_gravity"] is True


def test_export_refuses_a_wrong_suffix_before_computing(capsys, tmp_path):
    code, _, err = run(capsys, "export", "planar2", "--method", "4", "--format", "mjcf", "-o", str(tmp_path / "a.json"))
    assert code == 2 and "-o" in err and ".xml" in err
    assert not list(tmp_path.iterdir())


def test_crosscheck_exit_codes(capsys):
    code, out, _ = run(capsys, "crosscheck", "planar6")
    assert code == 0 and "the engines agree" in out
    code, out, _ = run(capsys, "crosscheck", "planar6", "--samples", "20", "--json")
    data = json.loads(out)
    assert code == 0 and data["passed"] is True and data["samples"] == 20 and len(data["gravity_error"]) == 6
    # rounding (~1e-15) is above an absurd tolerance: the disagreement path, exit 1
    code, out, _ = run(capsys, "crosscheck", "planar6", "--tolerance", "1e-30", "--json")
    assert code == 1 and json.loads(out)["passed"] is False


def test_export_effort_limit_and_default_target(capsys, tmp_path, monkeypatch):
    target = tmp_path / "arm.json"
    code, _, err = run(
        capsys,
        "export",
        "planar2",
        "--method",
        "4",
        "--format",
        "json",
        "-o",
        str(target),
        "--qd",
        "0.5",
        "1.0",
        "--effort-limit",
        "5",
        "0",
        "--quiet",
    )
    assert code == 0, err
    data = json.loads(target.read_text())
    assert data["effort_limit"] == [5.0, None] and data["provenance"]["effort_limit"] == "given"
    assert data["provenance"]["options"]["effort_limit"] == [5.0, 0.0]

    def refuse(*args, **kwargs):
        raise AssertionError("the bounds were computed before the inputs were checked")

    monkeypatch.setattr(pdg_pin.cli._options, "compute_bounds", refuse)
    code, _, err = run(
        capsys,
        "export",
        "planar2",
        "--method",
        "4",
        "--format",
        "mjcf",
        "-o",
        str(tmp_path / "a.xml"),
        "--effort-limit",
        "5",
        "--quiet",
    )
    assert code == 2 and err.startswith("pdg: error: --effort-limit has 1 value(s)") and err.count("\n") == 1
    assert not (tmp_path / "a.xml").exists()


def test_export_warns_about_a_default_target_outside_the_limits(capsys, tmp_path):
    code, _, err = run(
        capsys,
        "export",
        "panda",
        "--method",
        "4",
        "--format",
        "json",
        "-o",
        str(tmp_path / "p.json"),
        "--samples",
        "256",
        "--no-refine",
        "--quiet",
    )
    assert code == 0, err
    lines = [line for line in err.splitlines() if "outside the joint limits" in line]
    assert len(lines) == 1 and "default target qd = 0" in lines[0] and "panda_joint4" in lines[0]
