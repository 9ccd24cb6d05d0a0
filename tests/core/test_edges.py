"""Values at the edges of their types, one test per class of input: each is
refused at the boundary with an InputError naming the parameter (never a TypeError,
OverflowError or AttributeError from deep inside), or works as the number it is."""

from __future__ import annotations

import json
from decimal import Decimal
from fractions import Fraction

import numpy as np
import pytest

from pdg_pin import (
    Gains,
    InputError,
    Method1,
    Method4,
    compare,
    compute_bounds,
    crosscheck,
    evaluate,
    simulate,
    simulate_batch,
    tune,
)
from pdg_pin.cli import main
from pdg_pin.validation import finite_number, real_array

FAST = ["--samples", "16", "--no-refine", "--quiet"]


@pytest.fixture(scope="module")
def setup(planar2):
    bounds = compute_bounds(planar2, samples=64, refine=False)
    return planar2, bounds, Gains.manual([4.0, 1.0], [1.0, 0.25], planar2.joint_names)


def _refused(call, *fragments):
    with pytest.raises(InputError) as caught:
        call()
    for fragment in fragments:
        assert fragment in str(caught.value), str(caught.value)
    return caught.value


@pytest.mark.parametrize("text", ["3", "2.5", "1e3", " 4 "])
def test_numbers_given_as_text_are_refused(setup, text):
    robot, bounds, gains = setup
    _refused(lambda: Gains.manual([text, 1.0], [1.0, 1.0], robot.joint_names), "kp must be numbers", "(str)")
    _refused(lambda: simulate(robot, gains, qd=[text, 1.0], duration=0.1), "qd must be numbers")
    _refused(lambda: simulate(robot, gains, qd=[1.0, 1.0], dt=text), "dt must be a number")
    _refused(lambda: tune(robot, Method4(alpha=text), bounds=bounds), "alpha must be a number")
    _refused(lambda: Gains.manual(np.array([text, "1"]), [1.0, 1.0], robot.joint_names), "array of <U")


def test_booleans_none_and_complex_are_not_numbers(setup):
    robot, bounds, gains = setup
    for value in (True, np.bool_(True), None, 1 + 0j):
        _refused(lambda v=value: Gains.manual([v, 1.0], [1.0, 1.0], robot.joint_names), "kp must be numbers")
        _refused(lambda v=value: simulate(robot, gains, qd=[1.0, 1.0], duration=v), "duration must be a number")
    for flag in ("per_joint", "eq45", "certified"):
        _refused(lambda f=flag: tune(robot, 3, bounds=bounds, **{f: "no"}), f"{flag} must be True or False")


def test_nested_lists_and_matrices_are_not_vectors(setup):
    robot, _, gains = setup
    _refused(lambda: simulate(robot, gains, qd=[[1.0, 1.0]], duration=0.1), "qd must be a vector", "(1, 2)")
    _refused(lambda: Gains.manual([[4.0, 1.0]], [[1.0, 1.0]], robot.joint_names), "kp must be a vector")
    _refused(lambda: simulate(robot, gains, qd=[1.0, [1.0]], duration=0.1), "qd must be numbers")  # ragged
    deep: list = [1.0]
    for _ in range(10_000):  # no RecursionError on the way in
        deep = [deep]
    _refused(lambda: real_array(deep, "qd"), "nested")
    assert simulate_batch(robot, gains, qd=[[0.5, 0.5], [0.2, 0.1]], duration=0.05)[1].qd.tolist() == [0.2, 0.1]


@pytest.mark.parametrize(
    ("dt", "duration", "fragment"),
    [
        (5e-324, 1.0, "steps, above the limit"),
        (1e-3, 1e308, "steps, above the limit"),
        (float("nan"), 1.0, "dt must be a finite number"),
        (1e-3, 10**400, "duration must be a finite number"),
        (-0.0, 1.0, "dt must be > 0"),
    ],
)
def test_huge_tiny_nan_and_negative_zero_time_steps(setup, dt, duration, fragment):
    robot, _, gains = setup
    _refused(lambda: simulate(robot, gains, qd=[1.0, 1.0], dt=dt, duration=duration), fragment)


def test_huge_values_in_vectors(setup):
    robot, _, gains = setup
    _refused(lambda: Gains.manual([10**400, 1], [1, 1], robot.joint_names), "beyond the float range")
    _refused(lambda: evaluate(simulate(robot, gains, qd=[0.5, 0.5], duration=0.05), qd=[1e300, 0.0]), "absurdly large")
    run = simulate(robot, gains, qd=[-0.0, 0.5], duration=0.05)  # -0.0 is 0.0
    assert run.qd.tolist() == [0.0, 0.5]


def test_numpy_and_other_number_types_work_and_stay_json(setup):
    robot, bounds, _ = setup
    gains = tune(robot, np.int64(4), bounds=bounds)
    record = json.dumps(gains.to_dict(), allow_nan=False)  # no np.int64 in it
    assert json.loads(record)["method"] == 4 and type(gains.to_dict()["method"]) is int
    for alpha in (np.float32(1.5), np.int64(2), Fraction(3, 2), Decimal("1.5"), np.array(1.5)):
        assert json.loads(json.dumps(tune(robot, Method4(alpha=alpha), bounds=bounds).to_dict()))["alpha"] > 1
    b = compute_bounds(robot, samples=np.int64(16), seed=np.uint8(3), refine=False)
    assert json.loads(json.dumps(b.to_dict(), allow_nan=False))["samples"] == 16
    kp = np.array([4.0, 1.0], dtype=np.float16)
    manual = Gains.manual(kp, np.array([1, 1], dtype=np.int32), robot.joint_names)
    run = simulate(
        robot, manual, qd=np.array([0.5, 0.5], dtype=np.float32), duration=np.float32(0.05), dt=np.float64(1e-3)
    )
    assert run.steps == 50 and manual.kp.dtype == np.float64
    assert tune(robot, Method1(kp=np.array([3.5, 1])), bounds=bounds).kp.tolist() == [3.5, 1.0]


def test_gains_manual_with_strings(setup):
    robot, _, _ = setup
    _refused(lambda: Gains.manual([4.0, 1.0], [1.0, 1.0], "ab"), "joint_names must be a sequence of joint names")
    _refused(lambda: Gains.manual([4.0, 1.0], [1.0, 1.0], [1, 2]), "joint_names must be")
    _refused(lambda: Gains.manual("4 1", "1 1", robot.joint_names), "kp must be numbers")
    _refused(lambda: Gains.manual(b"41", [1.0], ["joint1"]), "kp must be numbers")


def test_objects_of_the_wrong_kind(setup):
    robot, bounds, gains = setup
    _refused(lambda: tune("planar2", 4), "robot must be a Robot", "load_robot('planar2')")
    _refused(lambda: compute_bounds("planar2"), "robot must be a Robot")
    _refused(lambda: tune(robot, 4, bounds="b"), "bounds must be a DynamicsBounds")
    _refused(lambda: simulate(robot, gains, qd=[1, 1], duration=0.1, progress="x"), "progress must be None")
    _refused(lambda: evaluate("x"), "trajectory must be a Trajectory")
    _refused(lambda: compare(robot, [4], bounds=bounds, qd=[1, 1], duration=0.1), "give rule objects")
    _refused(lambda: simulate(None, gains, qd=[1, 1]), "robot must be a Robot")
    assert finite_number(np.array(2.0), "x") == 2.0


def test_crosscheck_arguments(setup):
    pytest.importorskip("mujoco", reason="crosscheck needs MuJoCo")
    robot, _, _ = setup
    for tolerance in (float("nan"), -1.0, 0.0, None, [1e-6]):
        _refused(lambda t=tolerance: crosscheck(robot, samples=4, tolerance=t), "tolerance must be")
    _refused(lambda: crosscheck(robot, samples=4, seed=-1), "seed must be a non-negative integer")


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["simulate", "planar2", "--method", "4", "--qd", "1", "1", "--dt", "5e-324"], "steps, above the limit"),
        (["simulate", "planar2", "--method", "4", "--qd", "1", "1", "--duration", "1e308"], "above the limit"),
        (["simulate", "planar2", "--method", "4", "--qd", "1e400", "1"], "--qd contains NaN or inf"),
        (["tune", "planar2", "--method", "1", "--kp", "-0", "1"], "--kp must be positive"),
        (["tune", "planar2", "--method", "4", "--alpha", "nan"], "--alpha must be a finite number"),
        (["tune", "planar2", "--method", "4", "--samples", "99999999999999999999"], "--samples must be between"),
        (
            [
                "export",
                "planar2",
                "--format",
                "ros2_control",
                "--method",
                "4",
                "-o",
                "x.yaml",
                "--control-period",
                "1e-320",
            ],
            "s is below 1e-06 s",
        ),
        (["crosscheck", "planar2", "--seed", "-1"], "--seed must be a non-negative integer"),
    ],
)
def test_cli_flags_at_the_edges_are_one_line_errors(capsys, tmp_path, monkeypatch, argv, fragment):
    if argv[0] == "crosscheck":
        pytest.importorskip("mujoco", reason="crosscheck needs MuJoCo")
    monkeypatch.chdir(tmp_path)
    code = main([*argv, "--quiet"])  # each is refused before anything is computed
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and err.count("\n") == 1, err
    assert err.startswith("pdg: error: ") and fragment in err, err
    assert list(tmp_path.iterdir()) == []


_LONG = "a" * 300  # one name above the 255 bytes a file system allows


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["simulate", "planar2", "--method", "4", "--qd", "1", "1", "--plot", _LONG + ".png"], "--plot"),
        (["simulate", "planar2", "--method", "4", "--qd", "1", "1", "--html", _LONG + ".html"], "--html"),
        (["reproduce", "planar2", "--out", _LONG], "--out"),
        (["export", "planar2", "--method", "4", "--format", "json", "-o", _LONG + ".json"], "--output"),
        (["check", "planar2", "--gains", _LONG + ".json", "--qd", "1", "1"], "--gains"),
        (["bounds", "./" + _LONG + ".urdf"], "robot"),
    ],
)
def test_names_too_long_for_the_file_system_are_one_line_errors(capsys, tmp_path, monkeypatch, argv, flag):
    monkeypatch.chdir(tmp_path)
    code = main([*argv, "--quiet"])
    out, err = capsys.readouterr()
    assert out == ""
    assert code == 2 and err.count("\n") == 1 and "too long for the file system" in err and flag in err, err
    assert len(err) < 600 and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("flag", ["--plot", "--html"])
def test_an_empty_output_name_is_refused_not_ignored(capsys, tmp_path, monkeypatch, flag):
    monkeypatch.chdir(tmp_path)
    code = main(["simulate", "planar2", "--method", "4", "--qd", "1", "1", flag, "", "--quiet", *FAST])
    assert code == 2 and f"{flag} is empty" in capsys.readouterr().err


def test_hostile_gains_files_are_one_line_errors(capsys, tmp_path, planar2):
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    named = tmp_path / "named.json"
    named.write_text(
        json.dumps(
            {
                "format": "pdg_pin.gains/1",
                "robot": "r" * 10**6,
                "joint_names": ["j" * 10**6],
                "kp": [1, 1],
                "kd": [1, 1],
            }
        )
    )
    for path, fragment in ((deep, "nests its JSON too deeply"), (named, "holds gains of")):
        code = main(["check", "planar2", "--gains", str(path), "--qd", "1", "1", "--quiet", *FAST])
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1 and fragment in err and len(err) < 1000, err[:300]


def test_numpy_float_time_steps_of_any_width(setup):
    robot, _, gains = setup
    for dt in (np.float32(0.01), np.float16(0.01)):
        assert simulate(robot, gains, qd=[1, 1], duration=0.1, dt=dt).q.shape[0] == 11
        assert simulate_batch(robot, gains, qd=[[1, 1]], duration=0.1, dt=dt)[0].q.shape[0] == 11


def test_a_huge_step_count_is_a_short_message(setup):
    robot, _, gains = setup
    error = _refused(lambda: simulate(robot, gains, qd=[1, 1], duration=1.0, dt=1e-300), "steps, above the limit")
    assert len(str(error)) < 200


def test_lock_values_of_a_mapping_are_numbers(planar2):
    from pdg_pin import load_robot

    with pytest.raises(InputError, match="given as text"):
        load_robot("planar6", lock={"joint1": "0.3"})
    assert load_robot("planar6", lock={"joint1": 0.3}).n == 5


def test_a_memory_budget_may_be_written_as_a_float(setup):
    robot, _, gains = setup
    assert len(simulate_batch(robot, gains, qd=[[1, 1]], duration=0.1, max_memory=8e9)) == 1
    with pytest.raises(InputError, match="max_memory must be an integer"):
        simulate_batch(robot, gains, qd=[[1, 1]], duration=0.1, max_memory=8.5e9 + 0.5)
