"""How the CLI fails: outputs all or none, inputs checked before any computation,
divergences and effort limits reported, warnings before the error line, a closed pipe."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from pdg_pin import load_robot
from pdg_pin.cli import main

#: A small sample count: what is tested here does not depend on how tight the bounds are.
FAST_BOUNDS = ["--samples", "256", "--no-refine"]
SIM = ["simulate", "planar2", "--method", "4", "--qd", "1", "1", "--duration", "1", "--quiet", *FAST_BOUNDS]
COMPARE = ["compare", "planar2", "--kp", "3.5", "1", "--kd", "3", "2", "--quiet", *FAST_BOUNDS]
#: Every run of planar2's four rules diverges at this step with rk4 (stability numbers
#: dt sqrt(lambda_max(M^-1 Kp)) of 3.9-6.0, above rk4's 2.83, on every rule).
DIVERGING = ["--qd", "1", "1", "--dt", "0.2", "--duration", "20", "--scheme", "rk4"]


def run(capsys, argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _entries(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir())


@pytest.fixture
def no_bounds(monkeypatch):
    """Fail the test if the (seconds-long) bounds are computed, wherever a command calls
    them from (each module holds its own name for the function)."""
    import pdg_pin.cli._options
    import pdg_pin.cli.check
    import pdg_pin.paper.studies
    import pdg_pin.tuning.gains

    def refuse(*args, **kwargs):
        raise AssertionError("the bounds were computed before the inputs were checked")

    for module in (
        pdg_pin.bounds.compute,
        pdg_pin.cli._options,
        pdg_pin.cli.check,
        pdg_pin.paper.studies,
        pdg_pin.tuning.gains,
    ):
        monkeypatch.setattr(module, "compute_bounds", refuse)


# ----------------------------------------------------------------------------- B3, M7: files


@pytest.mark.parametrize("html", ["DIR", "/proc/x.html", "anim.png"])
def test_simulate_writes_no_plot_when_the_html_is_refused(capsys, tmp_path, no_bounds, html):
    (tmp_path / "u").mkdir()
    html = str(tmp_path / "u") if html == "DIR" else html
    code, _out, err = run(capsys, [*SIM, "--plot", str(tmp_path / "p1.png"), "--html", html])
    assert code == 2
    assert _entries(tmp_path) == ["u"] and _entries(tmp_path / "u") == []  # no p1.png, no temporary
    assert err.count("\n") == 1 and err.startswith("pdg: error: ") and "--html" in err


@pytest.mark.parametrize("plot", ["run.txt", "run", "run.jpeg"])
def test_plot_suffix_outside_the_formats_is_refused(capsys, tmp_path, no_bounds, plot):
    code, _, err = run(capsys, [*SIM, "--plot", str(tmp_path / plot)])
    assert code == 2 and ".png, .pdf, .svg" in err
    assert _entries(tmp_path) == []


@pytest.mark.parametrize(("suffix", "magic"), [(".pdf", b"%PDF"), (".svg", b"<?xml"), (".PNG", b"\x89PNG")])
def test_plot_format_follows_the_suffix(capsys, tmp_path, suffix, magic):
    plot = tmp_path / "deep" / f"run{suffix}"
    code, _, err = run(capsys, [*SIM, "--plot", str(plot), "--html", str(tmp_path / "deep" / "a.htm")])
    assert code == 0, err
    assert plot.read_bytes().startswith(magic)
    assert _entries(tmp_path / "deep") == sorted(["a.htm", f"run{suffix}"])  # no temporary left


def test_a_diverged_run_writes_no_figure(capsys, tmp_path):
    argv = [
        "simulate",
        "planar2",
        "--method",
        "2",
        "--kd",
        "300",
        "300",
        "--qd",
        "1",
        "1",
        "--dt",
        "0.01",
        "--scheme",
        "rk4",
        "--quiet",
        "--plot",
        str(tmp_path / "out" / "run.png"),
        *FAST_BOUNDS,
    ]
    assert main(argv) == 1
    assert _entries(tmp_path) == []  # not even the parent directory it would have made


# ----------------------------------------------------------------------------- B4: --out


@pytest.mark.parametrize(
    "bad",
    [
        ["--qd", "1"],
        ["--qd", "1", "1", "--kp", "3.5"],
        ["--qd", "1", "1", "--kd", "3", "-2"],
        ["--qd", "1", "1", "--gravity", "paper"],
        ["--qd", "1", "1", "--q0", "1e9", "0"],
    ],
)
def test_compare_bad_input_leaves_no_directory(capsys, tmp_path, no_bounds, bad):
    code, out, err = run(capsys, [*COMPARE, *bad, "--out", str(tmp_path / "new1")])
    assert code == 2 and out == "" and err.startswith("pdg: error: ")
    assert _entries(tmp_path) == []


def test_reproduce_bad_gravity_leaves_no_directory(capsys, tmp_path, no_bounds):
    code, _, err = run(capsys, ["reproduce", "planar2", "--gravity", "paper", "--out", str(tmp_path / "r")])
    assert code == 2 and "--gravity paper" in err
    assert _entries(tmp_path) == []


def test_out_that_cannot_be_made_is_refused_first(capsys, tmp_path, no_bounds):
    (tmp_path / "file").write_text("x")
    code, _, err = run(capsys, [*COMPARE, "--qd", "1", "1", "--out", str(tmp_path / "file" / "sub")])
    assert code == 2 and "is a file" in err
    assert (tmp_path / "file").read_text() == "x"


def test_existing_out_with_force_keeps_the_users_files(capsys, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "mine.txt").write_text("keep")
    code, _, err = run(capsys, [*COMPARE, "--qd", "0.5", "0.5", "--duration", "1", "--out", str(out), "--force"])
    assert code == 0, err
    assert (out / "mine.txt").read_text() == "keep"
    assert {"report.json", "report.md", "positions.png", "mine.txt"} <= set(_entries(out))
    assert [p for p in _entries(tmp_path) if p != "out"] == []  # no staging directory left


# ----------------------------------------------------------------------------- B5, M8: divergence


def test_compare_every_run_diverged_is_an_error(capsys, tmp_path):
    out = tmp_path / "div1"
    code, _stdout, err = run(capsys, [*COMPARE, *DIVERGING, "--out", str(out)])
    lines = err.strip().splitlines()
    assert code == 1
    for k in (1, 2, 3, 4):
        assert any(line.startswith(f"pdg: warning: Method {k} diverged: ") and "dt <=" in line for line in lines)
    assert lines[-1].startswith("pdg: error: every run diverged") and "still written" in lines[-1]
    assert all(not line.startswith("pdg: error") for line in lines[:-1])
    assert _entries(out) == ["report.json", "report.md"]  # written anyway, as the error line says
    report = json.loads((out / "report.json").read_text())
    assert all(r["diverged"] and 0 < r["divergence_time"] <= 20 and r["suggested_dt"] < 0.2 for r in report["runs"])


def test_compare_json_every_run_diverged(capsys, tmp_path):
    code, stdout, err = run(capsys, [*COMPARE, *DIVERGING, "--out", str(tmp_path / "d"), "--json"])
    assert code == 1
    assert stdout.count("\n") == 1 and all(r["diverged"] for r in json.loads(stdout)["runs"])
    assert err.strip().splitlines()[-1].startswith("pdg: error: every run diverged")


def test_reproduce_every_run_diverged_is_an_error(capsys, tmp_path):
    code, _, err = run(
        capsys, ["reproduce", "planar2", "--dt", "0.5", "--scheme", "rk4", "--quiet", "--out", str(tmp_path / "r")]
    )
    lines = err.strip().splitlines()
    assert code == 1 and lines[-1].startswith("pdg: error: every run diverged")
    assert sum("diverged: " in line and line.startswith("pdg: warning:") for line in lines) == 4


def test_some_runs_diverged_is_a_warning(capsys, tmp_path):
    # Method 2 with kd = 300 diverges at dt = 0.01 (rk4, explicit damping); the others do not
    argv = [
        "compare",
        "planar2",
        "--kp",
        "3.5",
        "1",
        "--kd",
        "300",
        "300",
        "--qd",
        "1",
        "1",
        "--dt",
        "0.01",
        "--duration",
        "2",
        "--scheme",
        "rk4",
        "--quiet",
        "--out",
        str(tmp_path / "c"),
        *FAST_BOUNDS,
    ]
    code, _, err = run(capsys, argv)
    assert code == 0
    assert "pdg: warning: Method 2 diverged: " in err and "pdg: error" not in err
    for k in (1, 3, 4):
        assert f"Method {k} diverged" not in err


def test_simulate_json_divergence_warnings_before_error_and_simulated_duration(capsys):
    argv = [
        "simulate",
        "planar2",
        "--method",
        "2",
        "--kd",
        "300",
        "300",
        "--qd",
        "1.047",
        "0.785",
        "--dt",
        "0.01",
        "--duration",
        "20",
        "--scheme",
        "rk4",
        "--json",
        *FAST_BOUNDS,
    ]
    code, out, err = run(capsys, argv)
    lines = err.strip().splitlines()
    assert code == 1
    assert lines[0].startswith("pdg: warning: ") and "stability region" in lines[0]
    assert lines[-1].startswith("pdg: error: ") and "diverged" in lines[-1]
    result = json.loads(out)
    assert result["duration_requested"] == pytest.approx(20.0)
    assert result["duration"] == pytest.approx(result["divergence"]["time"]) and result["duration"] < 20
    assert result["steps"] == round(result["duration"] / 0.01)


# ----------------------------------------------------------------------------- B6: closed pipe


def test_closed_stdout_ends_quietly():
    """The reader of stdout is gone before the JSON is written (as ``| head -c 100``)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "pdg_pin", "tune", "planar2", "--method", "4", "--json", *FAST_BOUNDS],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        cwd=Path(__file__).resolve().parents[2],
    )
    proc.stdout.close()  # the only reading end: every write of the child now fails (EPIPE)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1
    assert err.decode() == ""  # no "internal error", no "Exception ignored", no traceback


# ----------------------------------------------------------------------------- M1: effort limits


def test_effort_limit_exceeded_skips_joints_without_a_limit():
    from pdg_pin.analysis import effort_limit_exceeded

    robot = SimpleNamespace(joint_names=("a", "b", "c", "d", "e"), effort_limit=np.array([10.0, 0.0, np.inf, 5.0, 7.0]))
    tau = np.array([[11.0, 100.0, 100.0, 5.0, 1.0], [-3.0, 0.0, 0.0, -4.0, -7.5]])
    traj = SimpleNamespace(tau=tau, joint_names=("a", "b", "c", "d", "e"), effort_limit=None)  # no recorded limits
    found = effort_limit_exceeded(robot, traj)
    # a: 11 > 10; b: limit 0 (none); c: limit inf (none); d: 5 = 5 is within; e: |-7.5| > 7
    assert [(e.joint, e.peak, e.limit) for e in found] == [("a", 11.0, 10.0), ("e", 7.5, 7.0)]


def test_simulate_warns_about_the_effort_limit(capsys):
    argv = [
        "simulate",
        "ur5",
        "--method",
        "4",
        "--qd",
        "0.5",
        "-0.5",
        "0.5",
        "0.3",
        "0.2",
        "0.1",
        "--duration",
        "1",
        "--json",
        *FAST_BOUNDS,
    ]
    code, out, err = run(capsys, argv)
    assert code == 0
    result = json.loads(out)
    ur5 = load_robot("ur5")
    over = [
        name
        for name, peak, limit in zip(ur5.joint_names, result["metrics"]["peak_tau"], ur5.effort_limit)
        if limit > 0 and peak > limit
    ]
    assert over == ["shoulder_lift_joint"]  # 273 N m against 150 N m (the reviewer's run)
    assert result["effort_limit_exceeded"] == over
    line = next(line for line in err.splitlines() if "effort limit" in line)
    assert line.startswith("pdg: warning: ") and "shoulder_lift_joint" in line and "limit 150" in line


def test_no_effort_warning_within_the_limits(capsys, tmp_path):
    code, out, err = run(capsys, [*SIM, "--json"])
    assert code == 0 and json.loads(out)["effort_limit_exceeded"] == [] and "effort" not in err
    code, _, err = run(capsys, [*COMPARE, "--qd", "0.5", "0.5", "--duration", "1", "--out", str(tmp_path / "c")])
    report = json.loads((tmp_path / "c" / "report.json").read_text())
    assert code == 0 and [r["effort_limit_exceeded"] for r in report["runs"]] == [[], [], [], []]


# ----------------------------------------------------------------------------- M6: early checks


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["simulate", "ur5", "--method", "4", "--qd", "1"], "--qd has 1 value(s)"),
        (["simulate", "ur5", "--method", "4", "--qd", "1", "1", "1", "1", "1", "1", "--q0", "0"], "--q0 has 1"),
        (["simulate", "ur5", "--method", "4", "--qd", "1e9", "1", "1", "1", "1", "1"], "absurdly large"),
        (["simulate", "ur5", "--method", "1", "--kp", "1", "--qd", "1", "1", "1", "1", "1", "1"], "--kp has 1"),
        (["tune", "ur5", "--method", "2", "--kd", "1", "0", "1", "1", "1", "1"], "--kd must be positive"),
        (["tune", "fourbar", "--method", "1"], "Method 1 needs kp"),
        (["simulate", "fourbar", "--method", "3", "--kp", "1", "1", "--qd", "0.5", "0.5"], "derives kp itself"),
        (["tune", "ur5", "--method", "4", "--eq45"], "eq45 applies to Method 1 only"),
    ],
)
def test_bad_targets_fail_before_the_bounds(capsys, no_bounds, argv, fragment):
    code, out, err = run(capsys, [*argv, "--json"])
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and fragment in err


def test_default_start_outside_the_limits_says_it_is_the_default(capsys):
    # panda's joint 4 has range [-3.07, -0.07]: the default start q0 = 0 is outside it
    qd = ["0", "0", "0", "-1.5", "0", "1.5", "0"]
    argv = [
        "simulate",
        "panda",
        "--lock",
        "panda_finger_joint1",
        "panda_finger_joint2",
        "--method",
        "4",
        "--qd",
        *qd,
        "--duration",
        "0.2",
        "--quiet",
        "--samples",
        "64",
        "--no-refine",
    ]
    code, _, err = run(capsys, argv)
    assert code == 0
    limit_lines = [line for line in err.splitlines() if "joint limits" in line]
    assert len(limit_lines) == 1
    assert "default start q0 = 0 (no --q0 given)" in limit_lines[0] and "panda_joint4" in limit_lines[0]
    assert "with --q0" in limit_lines[0]


@pytest.mark.parametrize(("flag", "value"), [("--min-bandwidth", "-1"), ("--floor-damping", "0")])
def test_tuning_option_errors_name_the_one_flag(capsys, flag, value):
    code, _, err = run(capsys, ["tune", "planar2", "--method", "3", flag, value])
    other = ({"--min-bandwidth", "--floor-damping"} - {flag}).pop()
    assert code == 2 and flag in err and other not in err and other.lstrip("-").replace("-", "_") not in err


# ----------------------------------------------------------------------------- low


@pytest.mark.parametrize("command", ["compare", "reproduce"])
def test_help_of_report_commands(capsys, command):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--view" not in text


def test_reproduce_help_names_both_sections(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "Sections IV and V" in text


@pytest.mark.parametrize(
    ("method", "options", "named"),
    [
        ("1", ["--kp", "3.5", "1", "--alpha", "2"], ["--alpha"]),
        ("2", ["--kd", "3", "2", "--uniform", "--min-bandwidth", "1"], ["--uniform", "--min-bandwidth"]),
        ("3", ["--alpha", "1.5"], ["--alpha"]),
    ],
)
def test_options_a_method_ignores_are_warned(capsys, method, options, named):
    code, _, err = run(capsys, ["tune", "planar2", "--method", method, *options, "--quiet", *FAST_BOUNDS])
    assert code == 0
    line = next(line for line in err.splitlines() if "do not apply" in line or "does not apply" in line)
    assert all(flag in line for flag in named) and f"Method {method}" in line


def test_options_of_the_method_are_not_warned(capsys):
    code, _, err = run(
        capsys, ["tune", "planar2", "--method", "4", "--alpha", "2", "--min-bandwidth", "1", "--quiet", *FAST_BOUNDS]
    )
    assert code == 0 and "apply" not in err


def test_a_failure_after_the_plot_was_made_leaves_no_plot(capsys, tmp_path, monkeypatch):
    """The plot is staged: when the animation fails after it, neither file appears."""
    import pdg_pin.views

    def broken(*args, **kwargs):
        raise pdg_pin.ModelError("the animation could not be made")

    monkeypatch.setattr(pdg_pin.views, "export_html", broken)
    code, _, err = run(capsys, [*SIM, "--plot", str(tmp_path / "p.png"), "--html", str(tmp_path / "a.html")])
    assert code != 0 and "animation could not be made" in err
    assert _entries(tmp_path) == []  # no p.png, no a.html, no temporary


def test_a_report_file_name_taken_by_a_directory_moves_nothing(capsys, tmp_path):
    """--force replaces the report's files; a directory in the way of one is refused
    before any file is moved (and the user's directory is kept)."""
    out = tmp_path / "rep"
    (out / "report.md").mkdir(parents=True)
    code, _, err = run(capsys, [*COMPARE, "--qd", "0.5", "0.5", "--duration", "1", "--out", str(out), "--force"])
    assert code == 2 and err.count("\n") == 1 and "report.md" in err and "in the way" in err
    assert _entries(out) == ["report.md"] and (out / "report.md").is_dir()
    assert _entries(tmp_path) == ["rep"]  # no staging directory left
