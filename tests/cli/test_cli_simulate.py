"""`pdg simulate`, `pdg compare` and `pdg reproduce`, in-process."""

from __future__ import annotations

import json
import math

import pytest

from pdg_pin.cli import main
from pdg_pin.paper import EXPERIMENTS

#: A small sample count: the CLI contract does not depend on how tight the bounds are.
FAST_BOUNDS = ["--samples", "256", "--no-refine"]
METRIC_KEYS = {
    "l2_error",
    "tau_rms",
    "tau_mean",
    "overshoot_percent",
    "settling_time",
    "peak_tau",
    "final_error",
    "saturated_time",
}
SIMULATE_KEYS = {"robot", "method", "kp", "kd", "qd", "q0", "duration", "dt", "steps", "q_final", "diverged", "metrics"}


def _json(capsys, argv, code=0):
    assert main(argv) == code
    out = capsys.readouterr().out
    assert out.count("\n") == 1, "exactly one JSON object on stdout"
    return json.loads(out)


def test_simulate_json_contract(capsys, tmp_path):
    plot = tmp_path / "run.png"
    result = _json(
        capsys,
        [
            "simulate",
            "planar2",
            "--method",
            "4",
            "--qd",
            "1.0472",
            "0.7854",
            "--duration",
            "3",
            "--plot",
            str(plot),
            "--json",
            *FAST_BOUNDS,
        ],
    )
    assert SIMULATE_KEYS <= set(result)
    assert set(result["metrics"]) == METRIC_KEYS
    assert result["diverged"] is False and result["steps"] == 3000 and result["q0"] == [0.0, 0.0]
    assert result["q_final"] == pytest.approx([1.0472, 0.7854], abs=1e-3)
    assert plot.stat().st_size > 0


def test_simulate_divergence_json_exit_1(capsys):
    argv = [
        "simulate",
        "planar2",
        "--method",
        "1",
        "--kp",
        "40000",
        "40000",
        "--eq45",
        "--qd",
        "1",
        "1",
        "--dt",
        "0.01",
        "--duration",
        "5",
        "--scheme",
        "rk4",
        "--json",
        *FAST_BOUNDS,
    ]
    assert main(argv) == 1
    captured = capsys.readouterr()
    result = json.loads(captured.out)
    assert result["diverged"] is True and result["metrics"] is None and result["q_final"] is None
    assert 0 < result["divergence"]["time"] < 5 and result["divergence"]["suggested_dt"] < 0.01
    assert "pdg: error: simulation diverged" in captured.err
    assert "pdg: warning:" in captured.err  # the stability warning before the run
    assert "NaN" not in captured.out


def test_simulate_bad_qd_is_input_error(capsys):
    assert main(["simulate", "planar2", "--method", "3", "--qd", "1", *FAST_BOUNDS]) == 2
    assert "--qd has 1 value(s)" in capsys.readouterr().err


def test_compare_requires_method_1_2_gains(capsys, tmp_path):
    assert main(["compare", "planar2", "--qd", "1", "1", "--out", str(tmp_path / "c")]) == 2
    assert "--kp" in capsys.readouterr().err


def test_compare_writes_report(capsys, tmp_path):
    out = tmp_path / "cmp"
    result = _json(
        capsys,
        [
            "compare",
            "planar2",
            "--qd",
            "0.5",
            "0.5",
            "--kp",
            "3.5",
            "1",
            "--kd",
            "3",
            "2",
            "--duration",
            "2",
            "--out",
            str(out),
            "--json",
            *FAST_BOUNDS,
        ],
    )
    assert [r["method"] for r in result["runs"]] == [1, 2, 3, 4]
    for name in result["files"]:
        assert (out / name).stat().st_size > 0
    assert "![" in (out / "report.md").read_text()


def test_reproduce_planar2_writes_all_files(capsys, tmp_path):
    out = tmp_path / "p2"
    result = _json(capsys, ["reproduce", "planar2", "--out", str(out), "--json"])
    expected = {"report.json", "report.md", "positions.png", "l2.png", "tau.png", "torques.png"}
    assert set(result["files"]) == expected
    assert {p.name for p in out.iterdir()} == expected
    report = json.loads((out / "report.json").read_text())
    assert len(report["claims"]) == len(EXPERIMENTS["planar2"].claims)
    assert all(isinstance(c["holds"], bool) for c in report["claims"])
    runs = {r["method"]: r for r in report["runs"]}
    assert runs[3]["kp"] == pytest.approx([3.4531, 0.7063], rel=2e-4)  # Table 3
    assert runs[1]["kd"] == pytest.approx([1.2862, 0.6875], rel=2e-4)  # eq. 29
    assert runs[4]["q_final"] == pytest.approx([math.pi / 3, math.pi / 4], abs=1e-6)
    md = (out / "report.md").read_text()
    assert "Paper says / we measure" in md and "Fig. 2" in md
    # a second run refuses the non-empty directory, --force overwrites
    assert main(["reproduce", "planar2", "--out", str(out), "--json"]) == 2
    assert "not empty" in capsys.readouterr().err


def test_warnings_that_explain_a_runtime_failure_are_kept(capsys):
    """A diverged run (exit 1) keeps the pre-run stability warning before the error line."""
    code = main(
        [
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
            "--scheme",
            "rk4",
            "--quiet",
        ]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1
    assert err[0].startswith("pdg: warning: ") and "stability region" in err[0]
    assert err[-1].startswith("pdg: error: ") and "diverged" in err[-1]
