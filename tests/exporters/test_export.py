"""pdg_pin.export: each format read back by its own engine or parser (round trips)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import types
import warnings
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import pdg_pin
from pdg_pin import (
    Gains,
    InputError,
    Manual,
    ModelError,
    PdgWarning,
    evaluate,
    load_robot,
    simulate,
    tune,
)
from pdg_pin.exporters import GAINS_FORMAT, export_text, read_gains

#: The exported MJCF and pdg_pin's default scheme are one integrator: semi-implicit
#: Euler with the damping implicit (MuJoCo's implicitfast solves (M + dt kv) dv = dt f,
#: pdg_pin's step raises the armature by dt Kd: the same linear system). They agree to
#: rounding accumulated over the run: 2e-16 relative on planar2/planar6, 2e-15 on ur5
#: (measured); 1e-9 leaves room for another BLAS and fails on any modelling change.
SAME_SCHEME_RTOL = 1e-9
#: Against pdg_pin's RK4 (accurate to < 0.001 %), the first-order scheme's own error:
#: 0.04-0.08 % of L2 on these runs (benchmarks/simulation_accuracy.py measures it).
OTHER_SCHEME_RTOL = 5e-3
#: Drake's discrete plant takes the controller's torque at the start of each step
#: (explicit in PD and G), pdg_pin's damping is implicit: both first order in dt, they
#: differ by about dt times the velocities (7e-5 rad on ur5 after 2 s, measured).
DRAKE_ATOL = 1e-3

UR5_START = np.array([0.0, -1.57, 0.0, -1.57, 0.0, 0.0])  # upright: the torques stay within the URDF limits


def _gains(robot):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)  # bandwidth floor on ur5
        return tune(robot, 4)


@pytest.fixture(scope="module")
def g2(planar2):
    return _gains(planar2)


@pytest.fixture(scope="module")
def ur5_locked():
    return load_robot("ur5", lock={"elbow_joint": 0.3})


def _mjcf(robot, gains, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)  # .dae meshes left out
        return export_text(robot, gains, "mjcf", **kwargs)


def _mujoco_rollout(xml: str, duration: float):
    """(t, q) of the exported model run from its 'start' keyframe with its own ctrl."""
    mujoco = pytest.importorskip("mujoco")
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("start").id)
    steps = round(duration / model.opt.timestep)
    q = np.empty((steps + 1, model.nq))
    q[0] = data.qpos
    for k in range(steps):
        mujoco.mj_step(model, data)
        q[k + 1] = data.qpos
    return np.arange(steps + 1) * model.opt.timestep, q


def _l2_and_final(t, q, qd):
    """eq. (44) and the final error, as pdg_pin.analysis.metrics defines them."""
    error = np.asarray(qd) - q
    return float(np.sqrt(np.trapezoid(np.sum(error**2, axis=1), t) / (t[-1] - t[0]))), float(np.linalg.norm(error[-1]))


@pytest.mark.parametrize(
    ("name", "lock", "q0", "step", "duration"),
    [
        ("planar2", {}, [0.0, 0.0], [0.5, 1.0], 10.0),
        ("planar6", {}, [0.0] * 6, [0.3, 0.6, 0.9, 0.3, -0.4, 0.2], 10.0),
        ("ur5", {}, UR5_START, [0.2] * 6, 5.0),
        ("ur5", {"elbow_joint": 0.3}, np.delete(UR5_START, 2), [0.2] * 5, 5.0),
    ],
)
def test_mjcf_round_trip_matches_pdg_pin_simulation(name, lock, q0, step, duration):
    robot = load_robot(name, lock=lock)
    gains = _gains(robot)
    q0 = np.asarray(q0, float)
    qd = q0 + np.asarray(step)
    t, q = _mujoco_rollout(_mjcf(robot, gains, qd=qd, q0=q0), duration)
    l2, final = _l2_and_final(t, q, qd)
    ours = simulate(robot, gains, qd=qd, q0=q0, duration=duration)
    metrics = evaluate(ours)
    assert np.max(metrics.peak_tau / robot.effort_limit) < 1  # MuJoCo clamps at the limits, pdg_pin does not
    assert l2 == pytest.approx(metrics.l2_error, rel=SAME_SCHEME_RTOL)
    assert final == pytest.approx(metrics.final_error, rel=SAME_SCHEME_RTOL, abs=1e-12)
    assert np.max(np.abs(q - ours.x)) < 1e-9
    reference = evaluate(simulate(robot, gains, qd=qd, q0=q0, duration=duration, scheme="rk4"))
    assert l2 == pytest.approx(reference.l2_error, rel=OTHER_SCHEME_RTOL)


def test_mjcf_is_pd_plus_gravity_at_full_precision(ur5_locked):
    gains = _gains(ur5_locked)
    qd = np.array([0.1, -1.2, -1.0, 0.3, 0.2])
    with pytest.warns(PdgWarning, match=r"\.dae"):
        xml = export_text(ur5_locked, gains, "mjcf", qd=qd, control_period=0.002)
    root = ET.fromstring(xml)
    assert root.find("option").get("integrator") == "implicitfast"
    assert float(root.find("option").get("timestep")) == 0.002
    bodies = [b for b in root.iter("body") if b.find("joint") is not None]
    assert len(bodies) == 5 and all(b.get("gravcomp") == "1" for b in bodies)
    joints = {j.get("name"): j for j in root.iter("joint")}
    assert list(joints) == list(ur5_locked.joint_names)  # elbow_joint locked: welded, not written
    actuators = root.find("actuator").findall("position")
    assert [a.get("joint") for a in actuators] == list(ur5_locked.joint_names)
    for actuator, kp, kd, limit in zip(actuators, gains.kp, gains.kd, ur5_locked.effort_limit):
        assert float(actuator.get("kp")) == kp and float(actuator.get("kv")) == kd  # bit for bit
        assert actuator.get("dampratio") is None and actuator.get("forcerange") is None
        joint = joints[actuator.get("joint")]
        assert joint.get("actuatorgravcomp") == "true"
        assert [float(v) for v in joint.get("actuatorfrcrange").split()] == [-limit, limit]
    key = root.find("keyframe/key[@name='target']")
    assert [float(v) for v in key.get("ctrl").split()] == qd.tolist()
    assert [float(v) for v in key.get("qpos").split()] == qd.tolist()
    assert root.find("keyframe/key[@name='start']") is None  # no start given
    meshes = [m.get("file") for m in root.iter("mesh")]
    assert meshes and all(m.endswith(".stl") for m in meshes)  # collision .stl kept, visual .dae dropped


def test_mjcf_dynamics_equal_pinocchio_with_locked_joints(ur5_locked):
    """The exported model's G and M equal Pinocchio's (the locked joint welded at 0.3)."""
    mujoco = pytest.importorskip("mujoco")
    model = mujoco.MjModel.from_xml_string(_mjcf(ur5_locked, _gains(ur5_locked)))
    check = pdg_pin.crosscheck(ur5_locked, mujoco_model=model)
    assert check.passed, check.to_dict()
    wrong = load_robot("ur5", lock={"elbow_joint": 0.0})  # the same joints, another weld angle
    assert not pdg_pin.crosscheck(wrong, mujoco_model=model).passed


def test_mjcf_of_point_masses_loads(planar2, g2, tmp_path):
    """Zero inertia (a point mass) gets MuJoCo's floors; the paper's 1e-9 does not need them."""
    mujoco = pytest.importorskip("mujoco")
    assert "boundinertia" not in export_text(planar2, g2, "mjcf")
    text = planar2.urdf.text
    for axis in ("ixx", "iyy", "izz"):
        text = text.replace(f'{axis}="1e-09"', f'{axis}="0"')
    path = tmp_path / "point.urdf"
    path.write_text(text)
    robot = load_robot(path)
    xml = export_text(robot, Gains.manual(g2.kp, g2.kd, robot.joint_names), "mjcf")
    assert "boundinertia" in xml
    mujoco.MjModel.from_xml_string(xml)


def test_ros2_control_yaml_lists_the_gains(planar2, g2):
    yaml = pytest.importorskip("yaml")
    text = export_text(planar2, g2, "ros2_control", qd=[0.5, 1.0], control_period=0.002)
    data = yaml.safe_load(text)
    assert data["controller_manager"]["ros__parameters"]["update_rate"] == 500
    assert data["controller_manager"]["ros__parameters"]["joint_trajectory_controller"]["type"] == (
        "joint_trajectory_controller/JointTrajectoryController"
    )
    params = data["joint_trajectory_controller"]["ros__parameters"]
    assert params["joints"] == list(planar2.joint_names)
    assert params["command_interfaces"] == ["effort"]
    for joint, kp, kd in zip(planar2.joint_names, g2.kp, g2.kd):
        assert params["gains"][joint] == {"p": kp, "d": kd, "i": 0.0, "ff_velocity_scale": 0.0}
    assert "'effort' field of each trajectory" in text and "G(q_d)" in text
    gravity = planar2.dynamics().gravity(np.array([0.5, 1.0]))
    for joint, value in zip(planar2.joint_names, gravity):
        assert f"#   {joint}: {float(value)!r}" in text


def test_ros2_control_default_period_and_tiny_numbers_stay_doubles(planar2):
    yaml = pytest.importorskip("yaml")
    gains = Gains.manual([1e-9, 100.0], [2e-10, 3.0], planar2.joint_names)  # 1e-09 is a string in YAML 1.1
    data = yaml.safe_load(export_text(planar2, gains, "ros2_control"))
    assert data["controller_manager"]["ros__parameters"]["update_rate"] == 1000
    table = data["joint_trajectory_controller"]["ros__parameters"]["gains"]
    assert table["joint1"] == {"p": 1e-9, "d": 2e-10, "i": 0.0, "ff_velocity_scale": 0.0}
    assert all(isinstance(v, float) for entry in table.values() for v in entry.values())


def test_ros2_control_gravity_compensation_pd_controller(ur5):
    yaml = pytest.importorskip("yaml")
    gains = _gains(ur5)
    text = export_text(ur5, gains, "ros2_control", ros2_controller="gravity_compensation_pd_controller")
    data = yaml.safe_load(text)
    params = data["gravity_compensation_pd_controller"]["ros__parameters"]
    assert params["joints"] == list(ur5.joint_names)
    assert params["p_gains"] == gains.kp.tolist() and params["d_gains"] == gains.kd.tolist()
    assert params["compensate_gravity"] is True
    assert params["dynamics_solver"]["root"] == "world" and params["dynamics_solver"]["tip"] == "wrist_3_link"
    assert params["dynamics_solver"]["dynamics_solver_plugin"]
    assert "not yet in a ros2_controllers release" in text
    assert "update_rate" in data["controller_manager"]["ros__parameters"]


def test_ros2_control_warns_when_the_joints_are_not_one_chain():
    fourbar = load_robot("fourbar")  # its two cranks hang from the base side by side
    with pytest.warns(PdgWarning, match="not one chain"):
        export_text(fourbar, _gains(fourbar), "ros2_control", ros2_controller="gravity_compensation_pd_controller")


def _run_drake(text: str, tmp_path, duration: float):
    script = tmp_path / "pdg_drake.py"
    script.write_text(text)
    return subprocess.run(
        [sys.executable, str(script), str(duration)], capture_output=True, text=True, timeout=300, check=False
    )


@pytest.mark.parametrize(("lock", "step"), [({}, [0.2] * 6), ({"elbow_joint": 0.3}, [0.2] * 5)])
def test_drake_script_runs_and_matches(lock, step, tmp_path):
    pytest.importorskip("pydrake", reason="Drake is the optional [drake] extra (pip install drake)")
    robot = load_robot("ur5", lock=lock)
    gains = _gains(robot)
    q0 = np.delete(UR5_START, 2) if lock else UR5_START
    qd = q0 + np.asarray(step)
    done = _run_drake(export_text(robot, gains, "drake", qd=qd, q0=q0), tmp_path, 2.0)
    assert done.returncode == 0, done.stderr[-2000:]
    final = {line.split()[0]: float(line.split()[1]) for line in done.stdout.splitlines()[1:]}
    ours = simulate(robot, gains, qd=qd, q0=q0, duration=2.0).x[-1]
    assert list(final) == list(robot.joint_names)
    np.testing.assert_allclose(list(final.values()), ours, atol=DRAKE_ATOL, rtol=0)


def test_drake_script_checks_the_joint_names(planar2, g2, tmp_path):
    pytest.importorskip("pydrake", reason="Drake is the optional [drake] extra (pip install drake)")
    text = export_text(planar2, g2, "drake").replace("JOINTS = ('joint1', 'joint2')", "JOINTS = ('joint1', 'elbow')")
    done = _run_drake(text, tmp_path, 0.01)
    assert done.returncode != 0 and "not the tuned joints" in done.stderr


def test_drake_script_compiles_and_lists_the_numbers(planar2, g2):
    """Always (no Drake needed): the constants the script runs on are the gains."""
    namespace: dict = {}
    text = export_text(planar2, g2, "drake", qd=[0.5, 1.0])
    code = (
        text.split("\ndef _weld")[0].split("from pydrake")[0] + text[text.index("URDF = ") : text.index("\ndef _weld")]
    )
    exec(compile(code, "drake_export", "exec"), namespace)
    compile(text, "drake_export", "exec")
    assert namespace["JOINTS"] == planar2.joint_names
    assert namespace["KP"] == tuple(g2.kp) and namespace["KD"] == tuple(g2.kd)
    assert namespace["TARGET"] == (0.5, 1.0) and namespace["ROOT_LINK"] == "base"


def test_isaaclab_snippet_compiles_and_lists_the_numbers(ur5, monkeypatch):
    """Isaac Lab is not installable here (it needs Isaac Sim): the snippet runs against a
    stand-in ImplicitActuatorCfg that records its arguments."""
    gains = _gains(ur5)
    text = export_text(ur5, gains, "isaaclab", qd=UR5_START)
    assert "NO gravity term" in text and "disable_gravity=True" in text

    def implicit_actuator_cfg(**kwargs):
        return kwargs

    module = types.ModuleType("isaaclab.actuators")
    module.ImplicitActuatorCfg = implicit_actuator_cfg  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "isaaclab", types.ModuleType("isaaclab"))
    monkeypatch.setitem(sys.modules, "isaaclab.actuators", module)
    namespace: dict = {}
    exec(compile(text, "isaaclab_export", "exec"), namespace)
    actuators = namespace["ACTUATORS"]
    assert list(actuators) == list(ur5.joint_names)
    for name, kp, kd, limit in zip(ur5.joint_names, gains.kp, gains.kd, ur5.effort_limit):
        cfg = actuators[name]
        assert cfg["stiffness"] == kp and cfg["damping"] == kd and cfg["effort_limit"] == limit
        assert [name for name in ur5.joint_names if re.fullmatch(cfg["joint_names_expr"][0], name)] == [name]
    assert list(namespace["JOINT_TARGETS"].values()) == UR5_START.tolist()


def test_json_round_trip(ur5_locked, tmp_path):
    bounds = pdg_pin.compute_bounds(ur5_locked)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        gains = tune(ur5_locked, 4, bounds=bounds, alpha=1.5)
    path = pdg_pin.export(ur5_locked, gains, "json", tmp_path / "gains.json", bounds=bounds, options={"alpha": 1.5})
    data = json.loads(path.read_text())
    assert data["format"] == GAINS_FORMAT
    assert data["provenance"]["locked"] == {"elbow_joint": 0.3}
    assert data["provenance"]["options"] == {"alpha": 1.5}
    assert len(data["provenance"]["urdf_sha256"]) == 64
    assert data["bounds"]["k_gi"] == bounds.k_gi.tolist()
    back = read_gains(path, ur5_locked)
    assert back.kp.tolist() == gains.kp.tolist() and back.kd.tolist() == gains.kd.tolist()
    assert (back.method, back.equation, back.alpha, back.floored) == (4, "eq. (41)", 1.5, gains.floored)
    assert back.conditions == gains.conditions
    simulate(ur5_locked, back, qd=np.delete(UR5_START, 2), duration=0.05)  # usable as it is


def test_json_reader_refuses_other_joints_and_versions(planar2, planar6, g2, tmp_path):
    path = pdg_pin.export(planar2, g2, "json", tmp_path / "planar2.json")
    with pytest.raises(InputError, match=r"gains of planar2 for joints \(joint1, joint2\), but planar6 tunes") as info:
        read_gains(path, planar6)
    assert info.value.expected == planar6.joint_names
    later = json.loads(path.read_text()) | {"format": "pdg_pin.gains/2"}
    (tmp_path / "later.json").write_text(json.dumps(later))
    with pytest.raises(InputError, match="later pdg_pin"):
        read_gains(tmp_path / "later.json", planar2)
    (tmp_path / "other.json").write_text(json.dumps({"format": "something/1"}))
    with pytest.raises(InputError, match="not a pdg_pin gains file"):
        read_gains(tmp_path / "other.json", planar2)
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(InputError, match="is not JSON"):
        read_gains(tmp_path / "bad.json", planar2)


def test_json_reader_warns_about_another_urdf(planar2, g2, tmp_path):
    path = pdg_pin.export(planar2, g2, "json", tmp_path / "gains.json")
    data = json.loads(path.read_text())
    data["provenance"]["urdf_sha256"] = "0" * 64
    path.write_text(json.dumps(data))
    with pytest.warns(PdgWarning, match="SHA-256 000000000000"):
        read_gains(path, planar2)


def test_json_reader_reads_pdg_tune_json(planar2, capsys, tmp_path):
    from pdg_pin.cli import main

    assert main(["tune", "planar2", "--method", "4", "--json"]) == 0
    printed = capsys.readouterr().out
    (tmp_path / "tune.json").write_text(printed)
    gains = read_gains(tmp_path / "tune.json", planar2)
    assert gains.kp.tolist() == json.loads(printed)["kp"] and gains.method == 4


def test_export_checks_format_suffix_and_closed_chains(planar2, g2, tmp_path):
    with pytest.raises(InputError, match="unknown export format 'urdf'"):
        pdg_pin.export(planar2, g2, "urdf", tmp_path / "x.urdf")
    with pytest.raises(InputError, match=r"must end in \.yaml, \.yml for the ros2_control format"):
        pdg_pin.export(planar2, g2, "ros2_control", tmp_path / "x.json")
    with pytest.raises(InputError, match="unknown ros2_control controller"):
        pdg_pin.export(planar2, g2, "ros2_control", tmp_path / "x.yaml", ros2_controller="pid")
    with pytest.raises(InputError, match="the gains are for joints"):
        pdg_pin.export(load_robot("planar6"), g2, "json", tmp_path / "x.json")
    fourbar = load_robot("fourbar")
    gains = tune(fourbar, 4)
    for fmt, name in (("mjcf", "x.xml"), ("drake", "x.py"), ("isaaclab", "x.py")):
        with pytest.raises(ModelError, match="closed chain"):
            pdg_pin.export(fourbar, gains, fmt, tmp_path / name)
    assert not list(tmp_path.iterdir())  # nothing written, not even a temporary
    pdg_pin.export(fourbar, gains, "ros2_control", tmp_path / "fourbar.yaml")
    assert (
        read_gains(pdg_pin.export(fourbar, gains, "json", tmp_path / "fourbar.json"), fourbar).kp.tolist()
        == gains.kp.tolist()
    )


# ----------------------------------------------------------------------------- effort limits and targets

#: Limits given in place of ur5's URDF ones (150, 150, 150, 28, 28, 28 N m): each one
#: differs from the URDF's, and 0 (no limit) on the elbow.
UR5_LIMITS = [100.0, 90.0, 0.0, 20.0, 15.0, 10.0]


def _limits_of(fmt: str, text: str, joints, monkeypatch) -> list[float]:
    """The effort limit per joint as each format's reader sees it (inf: none)."""
    if fmt == "mjcf":
        found = {j.get("name"): j.get("actuatorfrcrange") for j in ET.fromstring(text).iter("joint")}
        return [float(found[name].split()[1]) if found[name] else np.inf for name in joints]
    if fmt == "json":
        return [np.inf if v is None else v for v in json.loads(text)["effort_limit"]]
    if fmt == "drake":
        namespace: dict = {}
        exec(compile(text[text.index("URDF = ") : text.index("\ndef _weld")], "drake_export", "exec"), namespace)
        return list(namespace["EFFORT_LIMIT"])
    module = types.ModuleType("isaaclab.actuators")
    module.ImplicitActuatorCfg = lambda **kwargs: kwargs  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "isaaclab", types.ModuleType("isaaclab"))
    monkeypatch.setitem(sys.modules, "isaaclab.actuators", module)
    namespace = {}
    exec(compile(text, "isaaclab_export", "exec"), namespace)
    return [np.inf if cfg["effort_limit"] is None else cfg["effort_limit"] for cfg in namespace["ACTUATORS"].values()]


@pytest.mark.parametrize("fmt", ["mjcf", "drake", "isaaclab", "json"])
def test_given_effort_limits_replace_the_urdf_ones(ur5, fmt, monkeypatch):
    gains = _gains(ur5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)  # .dae meshes left out of the MJCF
        default = export_text(ur5, gains, fmt, qd=UR5_START)
        given = export_text(ur5, gains, fmt, qd=UR5_START, effort_limit=UR5_LIMITS)
    assert _limits_of(fmt, default, ur5.joint_names, monkeypatch) == ur5.effort_limit.tolist()
    assert _limits_of(fmt, given, ur5.joint_names, monkeypatch) == [100.0, 90.0, np.inf, 20.0, 15.0, 10.0]
    if fmt == "json":
        assert json.loads(given)["provenance"]["effort_limit"] == "given"
        assert json.loads(default)["provenance"]["effort_limit"] == "urdf"
    else:  # the comment beside the limits says where they come from
        assert "given at export" in given and "given at export" not in default
    with pytest.raises(InputError, match="effort_limit has 2 value"):
        export_text(ur5, gains, fmt, effort_limit=[1.0, 2.0])
    with pytest.raises(InputError, match="effort_limit must be >= 0"):
        export_text(ur5, gains, fmt, effort_limit=[1.0, 2.0, -3.0, 1.0, 1.0, 1.0])


def test_ros2_control_says_it_carries_no_effort_limits(planar2, g2):
    with pytest.warns(PdgWarning, match="carry no effort limits"):
        export_text(planar2, g2, "ros2_control", qd=[0.5, 1.0], effort_limit=[5.0, 5.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error", PdgWarning)
        export_text(planar2, g2, "ros2_control", qd=[0.5, 1.0])


def test_mjcf_clamps_at_the_given_limits(planar2, g2):
    """With limits at half the peak of the run under the URDF's (1000 N m, never reached),
    MuJoCo's actuator force (PD + G, clamped together) stays within them."""
    mujoco = pytest.importorskip("mujoco")

    def peak(effort_limit):
        model = mujoco.MjModel.from_xml_string(
            _mjcf(planar2, g2, qd=[0.5, 1.0], q0=[0.0, 0.0], effort_limit=effort_limit)
        )
        data = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, data, 1)  # 'start'
        largest = np.zeros(planar2.n)
        for _ in range(500):
            mujoco.mj_step(model, data)
            largest = np.maximum(largest, np.abs(data.qfrc_actuator))
        return largest

    free = peak(None)
    limits = free / 2
    clamped = peak(limits.tolist())
    assert np.all(clamped <= limits * (1 + 1e-12)) and np.all(clamped >= limits * (1 - 1e-12))  # reached, not passed


def test_drake_actuators_get_the_given_limits(ur5, tmp_path):
    """ur5's URDF has <transmission>s, so Drake parses actuators with the URDF's limits:
    the script sets the given ones on them."""
    pytest.importorskip("pydrake", reason="Drake is the optional [drake] extra (pip install drake)")
    script = tmp_path / "ur5_drake.py"
    script.write_text(export_text(ur5, _gains(ur5), "drake", qd=UR5_START, effort_limit=UR5_LIMITS))
    probe = (
        "import importlib.util, json, sys\n"
        "from pydrake.systems.framework import DiagramBuilder\n"
        f"spec = importlib.util.spec_from_file_location('exported', {str(script)!r})\n"
        "module = importlib.util.module_from_spec(spec); spec.loader.exec_module(module)\n"
        "plant, _ = module.build(DiagramBuilder())\n"
        "print(json.dumps({plant.get_joint_actuator(i).joint().name(): str(plant.get_joint_actuator(i).effort_limit())"
        " for i in plant.GetJointActuatorIndices()}))\n"
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    limits = {name: float(value) for name, value in json.loads(done.stdout.splitlines()[-1]).items()}
    assert limits == dict(zip(ur5.joint_names, [100.0, 90.0, np.inf, 20.0, 15.0, 10.0]))


def _by_hand(robot):
    """Gains without bounds (the export does not look at how they were tuned)."""
    kp, kd = np.full(robot.n, 100.0), np.full(robot.n, 20.0)
    return Gains(kp=kp, kd=kd, rule=Manual(kp=kp, kd=kd), conditions=(), joint_names=robot.joint_names)


def test_a_default_target_outside_the_limits_warns():
    """panda's joint 4 has range [-3.07, -0.07]: the default target qd = 0 is outside it."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)  # the mimic fingers
        panda = load_robot("panda")
    gains = _by_hand(panda)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PdgWarning)
        export_text(panda, gains, "json")
        inside = np.clip(np.zeros(panda.n), panda.lower, panda.upper)
        export_text(panda, gains, "json", qd=inside)
    messages = [str(w.message) for w in caught if issubclass(w.category, PdgWarning)]
    assert len(messages) == 1, messages
    assert "default target qd = 0" in messages[0] and "panda_joint4: [-3.072, -0.0698]" in messages[0]
    with pytest.warns(PdgWarning, match=r"q0 is outside the joint limits \(panda_joint4 = 0"):
        export_text(panda, gains, "json", qd=inside, q0=np.zeros(panda.n))


def test_drake_refuses_a_mimic_coupling_and_runs_with_the_follower_locked(tmp_path):
    """panda's finger joint 2 mimics finger joint 1: the refusal names the lock that works,
    and that lock gives a script Drake runs (8 joints: finger 1 tuned on its own)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        coupled = load_robot("panda")
        locked = load_robot("panda", lock=["panda_finger_joint2"])
        gains = _gains(locked)
    with pytest.raises(ModelError, match=r"lock the follower\(s\) \(lock panda_finger_joint2: ") as refused:
        export_text(coupled, _by_hand(coupled), "drake", qd=np.clip(np.zeros(coupled.n), coupled.lower, coupled.upper))
    assert "(--lock panda_finger_joint2: " in refused.value.render(lambda name: "--" + name)
    assert locked.n == 8 and "panda_finger_joint1" in locked.joint_names
    qd = np.clip(np.zeros(locked.n), locked.lower, locked.upper)
    text = export_text(locked, gains, "drake", qd=qd, q0=qd)
    assert "HAS_MIMIC = True" in text
    pytest.importorskip("pydrake", reason="Drake is the optional [drake] extra (pip install drake)")
    done = _run_drake(text, tmp_path, 0.05)
    assert done.returncode == 0, done.stderr[-2000:]
    assert [line.split()[0] for line in done.stdout.splitlines()[1:]] == list(locked.joint_names)
