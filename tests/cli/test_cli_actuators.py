"""The CLI's drive options, in-process: pdg simulate --saturate / --ramp /
--control-period / --effort-limit, pdg tune's max_step and max_control_period, pdg check
(exit 0 passed, 1 not, 2 bad input)."""

from __future__ import annotations

import json
import math

import pytest

from pdg_pin import compute_bounds, load_robot, read_gains, tune
from pdg_pin.analysis.gate import EQ33_BEST, EQ33_CERTIFIED, PERIOD, TORQUE
from pdg_pin.cli import main
from pdg_pin.drives import drive_limits, max_control_period

UR5_QD = ["0.5", "-1.0", "1.2", "0", "0.5", "0"]
PLANAR2_QD = [str(math.pi / 3), str(math.pi / 4)]
FAST = ["--samples", "256", "--quiet"]  # the bounds' samples: these tests check the plumbing, not the bounds


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_simulate_saturate_json(capsys):
    code, out, err = run(
        capsys, "simulate", "ur5", "--method", "4", "--qd", *UR5_QD, "--duration", "2", "--saturate", "--json", *FAST
    )
    assert code == 0, err
    data = json.loads(out)
    assert data["saturate"] is True and data["effort_limit"] == [150, 150, 150, 28, 28, 28]
    peak, limit = data["metrics"]["peak_tau"], data["effort_limit"]
    assert all(p <= lim * (1 + 1e-12) for p, lim in zip(peak, limit))
    assert data["metrics"]["saturated_time"][1] > 0  # the shoulder sat at its limit
    assert data["effort_limit_exceeded"] == [] and "effort limit" not in err  # clamped: never beyond


def test_simulate_effort_limit_overrides_and_is_checked(capsys):
    code, out, err = run(
        capsys,
        "simulate",
        "planar2",
        "--method",
        "4",
        "--qd",
        *PLANAR2_QD,
        "--duration",
        "1",
        "--effort-limit",
        "2.5",
        "0",
        "--json",
        *FAST,
    )
    assert code == 0, err
    data = json.loads(out)
    assert data["effort_limit"] == [2.5, None]  # 0: unlimited
    assert data["effort_limit_exceeded"] == ["joint1"] and data["metrics"]["saturated_time"][1] == 0
    code, _, err = run(
        capsys, "simulate", "planar2", "--method", "4", "--qd", *PLANAR2_QD, "--effort-limit", "1", *FAST
    )
    assert code == 2 and "--effort-limit has 1 value(s) but planar2 tunes 2 joint(s)" in err


def test_simulate_ramp_auto_json(capsys):
    code, out, err = run(
        capsys,
        "simulate",
        "ur5",
        "--method",
        "4",
        "--qd",
        *UR5_QD,
        "--duration",
        "4",
        "--ramp",
        "auto",
        "--json",
        *FAST,
    )
    assert code == 0, err
    data = json.loads(out)
    assert 0 < data["ramp_duration"] < 4 and data["ramp_search"]["runs"] >= 5
    assert all(p <= lim for p, lim in zip(data["metrics"]["peak_tau"], data["effort_limit"]))
    assert data["metrics"]["final_error"] < 1e-2  # settled (the floored base joint takes ~2.2 s)


def test_simulate_ramp_auto_says_when_gravity_alone_is_too_much(capsys):
    code, out, err = run(
        capsys,
        "simulate",
        "ur5",
        "--method",
        "4",
        "--qd",
        *UR5_QD,
        "--ramp",
        "auto",
        "--effort-limit",
        "150",
        "40",
        "150",
        "28",
        "28",
        "28",
        *FAST,
    )
    assert code == 2 and out == ""
    (line,) = [line for line in err.splitlines() if "error" in line]
    assert "gravity load alone exceeds the effort limit of shoulder_lift_joint" in line
    assert "no gain can hold that posture" in line


def test_simulate_fixed_ramp_and_bad_ramp(capsys):
    code, out, err = run(
        capsys,
        "simulate",
        "planar2",
        "--method",
        "4",
        "--qd",
        *PLANAR2_QD,
        "--duration",
        "3",
        "--ramp",
        "1.5",
        "--json",
        *FAST,
    )
    assert code == 0 and json.loads(out)["ramp_duration"] == 1.5
    code, _, err = run(capsys, "simulate", "planar2", "--method", "4", "--qd", *PLANAR2_QD, "--ramp", "soon", *FAST)
    assert code == 2 and "--ramp" in err


def test_simulate_control_period_warns_beyond_the_limit(capsys):
    code, out, err = run(
        capsys,
        "simulate",
        "planar2",
        "--method",
        "4",
        "--qd",
        *PLANAR2_QD,
        "--duration",
        "2",
        "--control-period",
        "0.03",
        "--json",
        *FAST,
    )
    assert code == 0
    data = json.loads(out)
    assert data["max_control_period"] == pytest.approx(0.01705, rel=1e-3)
    assert data["dt"] == pytest.approx(0.03 / 20)  # no --dt: the period / 20
    assert "--control-period 0.03 s is beyond max_control_period" in err
    code, out, err = run(
        capsys,
        "simulate",
        "planar2",
        "--method",
        "4",
        "--qd",
        *PLANAR2_QD,
        "--duration",
        "2",
        "--control-period",
        "0.01",
        "--json",
        *FAST,
    )
    assert code == 0 and "beyond" not in err and json.loads(out)["metrics"]["final_error"] < 1e-3


def test_simulate_control_period_not_a_multiple_of_dt(capsys):
    code, _, err = run(
        capsys,
        "simulate",
        "planar2",
        "--method",
        "4",
        "--qd",
        *PLANAR2_QD,
        "--dt",
        "0.001",
        "--control-period",
        "0.0025",
        *FAST,
    )
    assert code == 2
    assert "--control-period 0.0025 s is not a whole multiple of --dt 0.001 s" in err


def test_tune_json_has_max_step_and_max_control_period(capsys):
    code, out, err = run(
        capsys, "tune", "ur5", "--method", "4", "--effort-limit", "0", "150", "150", "28", "28", "28", "--json", *FAST
    )
    assert code == 0, err
    data = json.loads(out)
    assert data["max_step"][0] is None  # unlimited
    kp, load = data["kp"], data["gravity_load"]
    for i in range(1, 6):
        assert kp[i] * data["max_step"][i] + load[i] == pytest.approx(data["effort_limit"][i], rel=1e-9)
    assert 1e-3 < data["max_control_period"] < 1e-2


def test_tune_json_drive_keys_are_the_librarys_drive_limits(capsys, tmp_path):
    """The CLI renders pdg_pin.drives.drive_limits; read_gains of its record gives the same period."""
    code, out, err = run(capsys, "tune", "planar2", "--method", "4", "--seed", "2", "--json", *FAST)
    assert code == 0, err
    data = json.loads(out)
    robot = load_robot("planar2")
    gains = tune(robot, 4, bounds=compute_bounds(robot, samples=256, seed=2))
    drives = drive_limits(robot, gains, seed=2).to_dict()
    assert set(drives) == {"effort_limit", "gravity_load", "max_step", "max_control_period"}
    assert {key: data[key] for key in drives} == drives
    assert data["max_control_period"] == max_control_period(robot, gains, seed=2)
    path = tmp_path / "tuned.json"
    path.write_text(out)
    assert read_gains(path, robot).max_control_period == data["max_control_period"]  # the record's seed


def _tune_file(capsys, tmp_path, *options):
    code, out, err = run(capsys, "tune", "planar2", *options, "--json", *FAST)
    assert code == 0, err
    path = tmp_path / "gains.json"
    path.write_text(out)
    return path


def test_check_passes_and_fails_with_exit_codes(capsys, tmp_path):
    code, out, err = run(
        capsys,
        "check",
        "planar2",
        "--method",
        "4",
        "--qd",
        *PLANAR2_QD,
        "--duration",
        "2",
        "--control-period",
        "0.01",
        "--json",
        *FAST,
    )
    assert code == 0, err
    data = json.loads(out)
    # pdg check certifies k_gi on an open chain: the certified set shows stability
    assert data["passed"] is True and data["stability_shown_by"] == "eqs. 33-35 + 38 (certified k_gi)"
    checks = {c["name"]: c for c in data["checks"]}
    assert set(checks[TORQUE]) == {"name", "value", "limit", "holds", "detail", "needs"}
    assert checks[PERIOD]["holds"] is True and checks[EQ33_CERTIFIED]["holds"] is True
    code, out, _ = run(capsys, "check", "planar2", "--method", "3", "--json", *FAST)  # on eqs. 33-35's boundary
    assert code == 1
    data = json.loads(out)
    assert data["passed"] is False and data["stability_shown_by"] is None
    assert {c["name"]: c["holds"] for c in data["checks"]}[EQ33_BEST] is False


def test_check_reads_the_gains_of_tune_json_and_of_export_json(capsys, tmp_path):
    path = _tune_file(capsys, tmp_path, "--method", "4")
    code, out, err = run(capsys, "check", "planar2", "--gains", path, "--json", *FAST)
    data = json.loads(out)
    assert data["gains"]["source"] == str(path)
    # no task and no period (a tune record has none): stable, but the drives are unchecked
    assert code == 1 and data["passed"] is False and data["stability_shown_by"] is not None
    needs = {c["name"]: c["needs"] for c in data["checks"]}
    assert needs[TORQUE] == "--qd" and needs[PERIOD] == "--control-period"
    assert {c["name"]: c["detail"] for c in data["checks"]}[TORQUE].endswith("give --qd")
    code, out, err = run(
        capsys,
        "check",
        "planar2",
        "--gains",
        path,
        "--qd",
        *PLANAR2_QD,
        "--duration",
        "2",
        "--control-period",
        "0.01",
        "--json",
        *FAST,
    )
    assert code == 0, err
    exported = tmp_path / "export.json"
    code, _, err = run(
        capsys,
        "export",
        "planar2",
        "--method",
        "4",
        "--format",
        "json",
        "-o",
        exported,
        "--control-period",
        "0.03",
        *FAST,
    )
    assert code == 0, err
    code, out, _ = run(capsys, "check", "planar2", "--gains", exported, "--json", *FAST)
    data = json.loads(out)
    checks = {c["name"]: c for c in data["checks"]}
    assert checks[PERIOD]["value"] == 0.03 and checks[PERIOD]["holds"] is False  # the file's period, too long
    assert code == 1


def test_check_bad_input_is_exit_2(capsys, tmp_path):
    path = _tune_file(capsys, tmp_path, "--method", "4")
    code, _, err = run(capsys, "check", "planar2", "--gains", path, "--method", "4", *FAST)
    assert code == 2 and "either --gains FILE.json or --method M" in err
    code, _, err = run(capsys, "check", "planar2", *FAST)
    assert code == 2
    code, _, err = run(capsys, "check", "ur5", "--gains", path, *FAST)  # planar2's gains for ur5
    assert code == 2 and "gains of planar2" in err
    code, _, err = run(capsys, "check", "planar2", "--gains", tmp_path / "missing.json", *FAST)
    assert code == 2 and "does not exist" in err


def test_check_text_report(capsys):
    code, out, _ = run(capsys, "check", "ur5", "--method", "4", "--qd", *UR5_QD, "--duration", "2", *FAST)
    assert code == 1  # the step asks 3x the shoulder's limit
    assert "[NO] torque margin" in out and "passed: no" in out
    assert "[ok] eqs. 33-35: kp_i > k_gi_upper (certified)" in out  # certified on an open chain
    assert "[--] control period <= max_control_period: not computed: no control period; give --control-period" in out


def test_the_effort_warning_names_the_commands_own_ways_out(capsys):
    """pdg simulate says --ramp auto and --saturate; pdg compare, which has neither flag, names none."""
    code, _, err = run(capsys, "simulate", "ur5", "--method", "4", "--qd", *UR5_QD, "--duration", "0.5", *FAST)
    assert code == 0, err
    (line,) = [w for w in err.splitlines() if "exceeds the effort limit" in w]
    assert "--ramp auto" in line and "--saturate" in line and "ramp=" not in line


def test_the_effort_warning_of_a_command_without_those_flags(capsys, tmp_path):
    _, _, err = run(
        capsys,
        "compare",
        "ur5",
        "--kp",
        "400",
        "400",
        "400",
        "3",
        "3",
        "1",
        "--kd",
        "20",
        "20",
        "20",
        "1",
        "1",
        "1",
        "--qd",
        *UR5_QD,
        "--duration",
        "0.2",
        "--out",
        tmp_path / "r",
        *FAST,
    )
    lines = [w for w in err.splitlines() if "exceeds the effort limit" in w]
    assert lines, err
    assert all("--ramp" not in w and "ramp=" not in w and "--saturate" not in w for w in lines)


@pytest.mark.parametrize("terminal", [True, False])
def test_the_ramp_search_bar_never_passes_its_total(capsys, monkeypatch, terminal):
    """A search that makes more runs than the bar's usual total moves the bar's end: never
    '13run' of 12 (a tqdm bar on a terminal, plain lines elsewhere)."""
    import sys

    from pdg_pin.analysis import ramp
    from pdg_pin.cli import _options

    seen = []
    real_bar, real_search = _options._bar, ramp.shortest_ramp

    def recording_bar(**kwargs):
        bar = real_bar(**kwargs)
        update = bar.update

        def recorded(n=1):
            update(n)
            seen.append((bar.n, bar.total, kwargs["desc"]))

        bar.update = recorded
        return bar

    def long_search(*args, progress=None, **kwargs):  # the real search, and 20 more runs on the bar
        for _ in range(20):
            progress(1)
        return real_search(*args, progress=progress, **kwargs)

    monkeypatch.setattr(_options, "_bar", recording_bar, raising=False)
    monkeypatch.setattr(ramp, "shortest_ramp", long_search)
    monkeypatch.setattr(sys.stderr, "isatty", lambda: terminal, raising=False)
    code, _, err = run(
        capsys,
        "check",
        "planar2",
        "--method",
        "4",
        "--qd",
        *PLANAR2_QD,
        "--ramp",
        "auto",
        "--effort-limit",
        "2",
        "2",
        "--duration",
        "2",
        "--samples",
        "256",
    )
    assert code in (0, 1), err
    bar = [(n, total) for n, total, desc in seen if desc.startswith("ramp search")]
    assert len(bar) > 20 and all(n <= total for n, total in bar)


def test_check_ramp_auto_without_a_fitting_ramp_is_a_failed_check(capsys):
    """When no ramp fits the effort limits (here gravity alone exceeds them), pdg check
    still reports: the torque check fails (exit 1, the JSON report printed), and a warning
    says the search found no ramp and why; it is not a bad-input error (exit 2)."""
    code, out, err = run(
        capsys,
        "check",
        "planar2",
        "--method",
        "4",
        "--qd",
        "0.5",
        "0.5",
        "--ramp",
        "auto",
        "--effort-limit",
        "0.5",
        "0.5",
        "--json",
    )
    assert code == 1
    data = json.loads(out)
    torque = next(c for c in data["checks"] if c["name"] == TORQUE)
    assert data["passed"] is False and torque["holds"] is False and data["ramp_duration"] is None
    assert "--ramp auto found no ramp within the effort limits" in err and "gravity load alone" in err
