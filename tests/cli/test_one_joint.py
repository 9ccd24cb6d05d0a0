"""A one-joint robot through every command: a pendulum, whose bounds are known in
closed form and whose closed loop a reference integrator (SciPy's DOP853) solves; ``check``,
``sweep``, ``export`` and ``crosscheck`` against the same closed forms and against MuJoCo.

The 3-D views (``--html``, ``--view``) are the views' part and are tested there."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from pdg_pin import load_robot, read_gains
from pdg_pin.cli import main

MASS, LENGTH, INERTIA = 1.0, 0.3, 0.01  # kg, m (to the centre of mass), kg m^2 about it
G_ACC = 9.81
#: M = I + m l^2 and k_g = sup |dG/dq| = m g l for a pendulum on a horizontal axis.
M_PENDULUM = INERTIA + MASS * LENGTH**2
K_G = MASS * G_ACC * LENGTH
#: Few samples suffice: the suprema of a pendulum are reached on a grid of a few points,
#: and the refinement finds them exactly.
BOUNDS = ["--samples", "32"]
#: A step of 0.5 rad simulated for 2 s.
TASK = ["--qd", "0.5", "--duration", "2"]


def _pendulum(kind: str) -> str:
    limit = (
        '<limit lower="-3.14159" upper="3.14159" effort="50" velocity="10"/>'
        if kind == "revolute"
        else ('<limit effort="50" velocity="10"/>')
    )
    return f"""<?xml version="1.0"?>
<robot name="pendulum">
  <link name="base"/>
  <joint name="shoulder" type="{kind}">
    <parent link="base"/><child link="arm"/><axis xyz="1 0 0"/>{limit}
  </joint>
  <link name="arm">
    <inertial>
      <origin xyz="0 {LENGTH} 0"/><mass value="{MASS}"/>
      <inertia ixx="{INERTIA}" ixy="0" ixz="0" iyy="{INERTIA}" iyz="0" izz="{INERTIA}"/>
    </inertial>
    <visual><origin xyz="0 0.15 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.02" length="0.3"/></geometry></visual>
  </link>
</robot>
"""


@pytest.fixture(params=["revolute", "continuous"])
def pendulum(request, tmp_path):
    path = tmp_path / "pendulum.urdf"
    path.write_text(_pendulum(request.param))
    return path


def _run(capsys, *argv):
    code = main([*map(str, argv), "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out)


def test_bounds_are_the_pendulum_closed_form(pendulum, capsys):
    bounds = _run(capsys, "bounds", pendulum, *BOUNDS)
    assert bounds["n"] == 1 and bounds["joint_names"] == ["shoulder"]
    assert bounds["lambda_min"] == pytest.approx(M_PENDULUM, rel=1e-12)  # M is constant
    assert bounds["beta"] == pytest.approx(M_PENDULUM, rel=1e-12)
    assert bounds["k_c"] == pytest.approx(0.0, abs=1e-12)  # one joint: no Coriolis
    assert bounds["k_g"] == pytest.approx(K_G, rel=1e-9)  # the refinement reaches the supremum


@pytest.mark.parametrize("method, gains", [(1, ["--kp", "10"]), (2, ["--kd", "3"]), (3, []), (4, [])])
def test_tune_every_method(method, gains, pendulum, capsys):
    result = _run(capsys, "tune", pendulum, "--method", method, *gains, *BOUNDS)
    kp, kd = result["kp"], result["kd"]
    assert len(kp) == len(kd) == 1
    expected_kp = {1: 10.0, 2: 3.0**2 / 2, 3: K_G, 4: 1.2 * K_G}[method]  # Table 2
    assert kp[0] == pytest.approx(expected_kp, rel=1e-9)


def _reference_final(kp: float, kd: float, qd: float, duration: float) -> float:
    """M q'' = -kp (q - qd) - kd q' (G cancels), from rest at 0: the final angle."""
    solution = solve_ivp(
        lambda t, y: [y[1], (-kp * (y[0] - qd) - kd * y[1]) / M_PENDULUM],
        (0.0, duration),
        [0.0, 0.0],
        method="DOP853",
        rtol=1e-11,
        atol=1e-12,
    )
    return float(solution.y[0, -1])


def test_simulate_matches_a_reference_integration_and_plots(pendulum, capsys, tmp_path):
    plot = tmp_path / "run.png"
    result = _run(capsys, "simulate", pendulum, "--method", "4", *TASK, "--scheme", "rk4", *BOUNDS, "--plot", plot)
    final = _reference_final(result["kp"][0], result["kd"][0], 0.5, 2.0)
    # RK4 at 1 ms on a 1-DOF linear loop: far below 1e-8 rad from the reference
    assert result["q_final"][0] == pytest.approx(final, abs=1e-8)
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_compare_writes_its_report(pendulum, capsys, tmp_path):
    out = tmp_path / "report"
    result = _run(capsys, "compare", pendulum, "--kp", "10", "--kd", "3", *TASK, *BOUNDS, "--out", out)
    report = json.loads((out / "report.json").read_text())
    assert [run["method"] for run in report["runs"]] == [1, 2, 3, 4]
    assert all(len(run["kp"]) == 1 and not run["diverged"] for run in report["runs"])
    assert {"report.md", "positions.png"} <= {p.name for p in out.iterdir()}
    assert result["out"] == str(out)


def test_one_joint_left_by_tune_runs_like_the_pendulum(capsys):
    """--tune down to one joint of planar2: the same as locking the other."""
    tuned = _run(
        capsys,
        "simulate",
        "planar2",
        "--tune",
        "joint2",
        "--q0",
        "0.3",
        "0",
        "--method",
        "4",
        "--qd",
        "0.5",
        "--duration",
        "0.5",
        *BOUNDS,
    )
    locked = _run(
        capsys,
        "simulate",
        "planar2",
        "--lock",
        "joint1=0.3",
        "--method",
        "4",
        "--qd",
        "0.5",
        "--duration",
        "0.5",
        *BOUNDS,
    )
    assert tuned["metrics"] == locked["metrics"] and tuned["q0"] == [0.0]
    robot = load_robot("planar2", tune=["joint2"], lock={"joint1": 0.3})
    assert robot.n == 1 and math.isclose(robot.locked["joint1"], 0.3)
    assert np.isfinite(tuned["q_final"][0])


def test_check_holds_on_the_closed_form(pendulum, capsys):
    report = _run(capsys, "check", pendulum, "--method", "4", *TASK, *BOUNDS, "--control-period", "0.002")
    assert report["joint_names"] == ["shoulder"] and report["passed"] is True
    checks = {c["name"]: c for c in report["checks"]}
    kp, kd = report["gains"]["kp"], report["gains"]["kd"]
    assert kp[0] == pytest.approx(1.2 * K_G, rel=1e-4)  # Method 4, printed to 4 decimals
    # eq. 27 with k_c = 0 and beta = M: its limit is sqrt(kp) (1/2 + 3 M)
    eq27 = checks["eq. 27: min(kd) >= sqrt(min(kp)) (1/2 + k_c + 3 beta)"]
    assert eq27["limit"] == pytest.approx(math.sqrt(kp[0]) * (0.5 + 3 * M_PENDULUM), rel=1e-9)
    assert checks["eq. 28: min(kp) >= min(kd)^2 / 2"]["limit"] == pytest.approx(kd[0] ** 2 / 2, rel=1e-12)
    margin = checks["eqs. 33-35: kp_i > k_gi (best-found)"]["value"]
    assert margin == pytest.approx(kp[0] - K_G, abs=1e-9)


def test_sweep_predicts_the_static_error_of_the_closed_form(pendulum, capsys, tmp_path):
    """A 2 x 2 grid (alpha, gravity_scale) of 0.5 s runs; the predicted static error against
    kp (qd - q) = (s - 1) m g l cos(q) solved here (the controller compensates the nominal G)."""
    out = tmp_path / "sweep"
    result = _run(
        capsys,
        "sweep",
        pendulum,
        "--method",
        "4",
        "--param",
        "alpha=1.2:2:2",
        "--param",
        "gravity_scale=0.9:1.1:2",
        "--qd",
        "0.5",
        "--duration",
        "0.5",
        "--workers",
        "1",
        "--quiet",
        *BOUNDS,
        "--out",
        out,
    )
    assert result["shape"] == [2, 2] and result["summary"]["cells"] == 4 and result["summary"]["diverged"] == 0
    assert {"sweep.csv", "sweep.json", "sweep.png"} <= {p.name for p in out.iterdir()}
    cells = json.loads((out / "sweep.json").read_text())["cells"]
    assert len(cells) == 4
    for cell in cells:
        alpha, scale = cell["params"]["alpha"], cell["params"]["gravity_scale"]
        kp = cell["kp"][0]
        assert kp == pytest.approx(alpha * K_G, rel=1e-4)
        q = brentq(
            lambda x, kp=kp, scale=scale: kp * (0.5 - x) - (scale - 1) * K_G * math.cos(x), -1.0, 2.0, xtol=1e-14
        )
        assert cell["predicted_error_per_joint"][0] == pytest.approx(0.5 - q, abs=1e-9)


def test_export_json_and_mjcf(pendulum, capsys, tmp_path):
    mujoco = pytest.importorskip("mujoco")
    robot = load_robot(pendulum)
    gains = tmp_path / "gains.json"
    result = _run(capsys, "export", pendulum, "--format", "json", "-o", gains, "--method", "4", *BOUNDS)
    assert result["joint_names"] == ["shoulder"]
    read = read_gains(gains, robot)
    assert read.kp.shape == (1,) and read.kp[0] == pytest.approx(1.2 * K_G, rel=1e-4)
    scene = tmp_path / "pendulum.xml"
    _run(capsys, "export", pendulum, "--format", "mjcf", "-o", scene, "--method", "4", *BOUNDS)
    model = mujoco.MjModel.from_xml_path(str(scene))
    data = mujoco.MjData(model)
    assert model.nv == 1 and model.nu == 1
    mujoco.mj_forward(model, data)
    column = np.zeros(1)
    mujoco.mj_mulM(model, data, column, np.ones(1))  # M e_1
    assert column[0] == pytest.approx(M_PENDULUM, rel=1e-12)  # MuJoCo's M of the exported body
    assert model.actuator_gainprm[0, 0] == pytest.approx(read.kp[0], rel=1e-12)  # the same kp in both files


def test_crosscheck_agrees_with_mujoco(pendulum, capsys):
    pytest.importorskip("mujoco")
    result = _run(capsys, "crosscheck", pendulum, "--samples", "20")
    assert result["joint_names"] == ["shoulder"] and result["passed"] is True and result["failing"] == []
    assert len(result["gravity_error"]) == len(result["inertia_error"]) == 1
    assert result["largest"] < 1e-12  # two engines on one body: rounding only
