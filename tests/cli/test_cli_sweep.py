"""``pdg sweep``: the files, the printed grids, and one-line errors before any computation."""

from __future__ import annotations

import csv
import json

import pytest

import pdg_pin.bounds.compute
import pdg_pin.cli._options
from pdg_pin.cli import main

#: A small sample count: the sweep's plumbing does not depend on how tight the bounds are.
FAST_BOUNDS = ["--samples", "256", "--no-refine"]
SWEEP = ["sweep", "planar2", "--method", "4", "--duration", "0.5", "--workers", "1", "--quiet", *FAST_BOUNDS]


def run(capsys, argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def no_bounds(monkeypatch):
    """Fail the test if the (seconds-long) bounds are computed."""

    def refuse(*args, **kwargs):
        raise AssertionError("the bounds were computed before the inputs were checked")

    monkeypatch.setattr(pdg_pin.cli._options, "compute_bounds", refuse)


def test_two_parameters(capsys, tmp_path):
    out_dir = tmp_path / "s"
    code, out, err = run(
        capsys, [*SWEEP, "--param", "alpha=1.2:2.0:3", "--param", "mass_scale=0.9:1.1:2", "--out", str(out_dir)]
    )
    assert code == 0, err
    assert sorted(p.name for p in out_dir.iterdir()) == ["sweep.csv", "sweep.json", "sweep.png"]
    with open(out_dir / "sweep.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [(float(r["alpha"]), float(r["mass_scale"])) for r in rows] == [
        (1.2, 0.9),
        (1.2, 1.1),
        (1.6, 0.9),
        (1.6, 1.1),
        (2.0, 0.9),
        (2.0, 1.1),
    ]
    assert "final error ||q~(t_f)|| [rad], rows alpha, columns mass_scale" in out
    assert "static prediction" in out and f"to {out_dir}" in out


def test_one_parameter_json(capsys, tmp_path):
    code, out, err = run(capsys, [*SWEEP, "--param", "payload=0:0.2:3", "--out", str(tmp_path / "s"), "--json"])
    assert code == 0, err
    report = json.loads(out)
    assert report["shape"] == [3] and report["files"] == ["sweep.csv", "sweep.json", "sweep.png"]
    assert report["summary"]["cells"] == 3 and report["summary"]["diverged"] == 0


def test_diverged_cells_warn(capsys, tmp_path):
    code, out, err = run(capsys, [*SWEEP, "--param", "kp_scale=1:1000000:2", "--out", str(tmp_path / "s")])
    assert code == 0  # a diverged cell is a result
    assert "1 of 2 cells diverged" in err
    assert "div" in out


@pytest.mark.parametrize(
    ("extra", "says"),
    [
        (["--param", "mass=0.8:1.2:3"], "--param: unknown parameter 'mass'; did you mean mass_scale?"),
        (["--param", "mass_scale=0.8:1.2"], "--param 'mass_scale=0.8:1.2' has 2 ':'-separated fields"),
        (["--param", "mass_scale=0.8:1.2:x"], "COUNT must be a whole number >= 1"),
        (["--param", "mass_scale=-1:1.2:3"], "--param mass_scale must be finite and >= 1e-06"),
        (["--param", "alpha=1:2:2", "--param", "alpha=3"], "alpha is given twice"),
        (["--param", "alpha=1:2:2", "--alpha", "1.5"], "--alpha and --param alpha=... are both given"),
        (["--param", "mass_scale=1", "--workers", "0"], "workers must be between 1"),
        (["--param", "mass_scale=1", "--dt", "1"], "--dt (1 s) must be smaller than --duration"),
    ],
)
def test_bad_requests_are_one_line_before_the_bounds(capsys, tmp_path, no_bounds, extra, says):
    argv = [a for a in SWEEP if a not in ("--workers", "1")] if "--workers" in extra else SWEEP
    code, _out, err = run(capsys, [*argv, *extra, "--out", str(tmp_path / "s")])
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("pdg: error: "), err
    assert says in err
    assert not (tmp_path / "s").exists()


def test_alpha_on_another_method(capsys, tmp_path, no_bounds):
    code, _, err = run(
        capsys, ["sweep", "planar2", "--method", "3", "--param", "alpha=1:2:2", "--quiet", "--out", str(tmp_path / "s")]
    )
    assert code == 2 and "alpha is Method 4's factor" in err and err.count("\n") == 1


def test_set_point_needed_off_the_paper(capsys, tmp_path, no_bounds):
    code, _, err = run(
        capsys, ["sweep", "ur5", "--method", "4", "--param", "payload=0:1:2", "--quiet", "--out", str(tmp_path / "s")]
    )
    assert code == 2 and "--qd is required for ur5" in err


def test_executor_flags_exclusive(capsys, tmp_path):
    code, _, err = run(
        capsys, [*SWEEP, "--param", "alpha=1.5", "--dask-scheduler", "tcp://127.0.0.1:1", "--out", str(tmp_path / "s")]
    )
    assert code == 2 and "not allowed with argument" in err


def test_unreachable_scheduler(capsys, tmp_path):
    pytest.importorskip("distributed", reason="--dask-scheduler needs distributed (pdg_pin[dask])")
    argv = [a for a in SWEEP if a not in ("--workers", "1")]
    code, _, err = run(
        capsys,
        [
            *argv,
            "--param",
            "alpha=1.5",
            "--dask-scheduler",
            "tcp://127.0.0.1:9",
            "--dask-timeout",
            "1",
            "--out",
            str(tmp_path / "s"),
        ],
    )
    assert code == 2 and "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in err
    assert err.strip().splitlines()[-1].startswith("pdg: error: ")


def test_tuned_subset_reaches_the_workers(capsys, tmp_path):
    """--tune locks the other joints (at their --q0 values); the workers load the same robot."""
    out_dir = tmp_path / "s"
    code, _, err = run(
        capsys,
        [
            SWEEP[0],
            "planar6",
            *SWEEP[2:],
            "--tune",
            "joint1",
            "joint2",
            "--q0",
            "0",
            "0",
            "0.3",
            "0",
            "0",
            "0",
            "--qd",
            "0.5",
            "0.5",
            "--param",
            "payload=0:0.5:2",
            "--out",
            str(out_dir),
            "--json",
        ],
    )
    assert code == 0, err
    data = json.loads((out_dir / "sweep.json").read_text())
    assert data["joint_names"] == ["joint1", "joint2"] and data["q0"] == [0.0, 0.0]
    from pdg_pin import load_robot, simulate, tune
    from pdg_pin.sweeps import perturbed_robot

    robot = load_robot("planar6", lock=["joint3=0.3", "joint4", "joint5", "joint6"])
    gains = tune(robot, 4, bounds=pdg_pin.bounds.compute.compute_bounds(robot, samples=256, refine=False))
    run_here = simulate(
        perturbed_robot(robot, payload=0.5), gains, qd=[0.5, 0.5], duration=0.5, gravity_model=robot.model
    )
    assert data["cells"][1]["final_error_per_joint"] == pytest.approx(run_here.error()[-1].tolist(), abs=1e-12)


def test_effort_limit_option(capsys, tmp_path):
    out_dir = tmp_path / "s"
    code, _, err = run(capsys, [*SWEEP, "--param", "kp_scale=1", "--effort-limit", "0.5", "0", "--out", str(out_dir)])
    assert code == 0, err
    data = json.loads((out_dir / "sweep.json").read_text())
    assert data["effort_limit"] == [0.5, None]
    assert data["cells"][0]["effort_excess"] == pytest.approx(data["cells"][0]["peak_tau_per_joint"][0] / 0.5 - 1)
    assert "1 of 1 cells exceed the effort limits" in err


def test_effort_limit_checked_before_the_bounds(capsys, tmp_path, no_bounds):
    code, _, err = run(capsys, [*SWEEP, "--param", "kp_scale=1", "--effort-limit", "5", "--out", str(tmp_path / "s")])
    assert code == 2 and err.startswith("pdg: error: --effort-limit has 1 value(s)") and err.count("\n") == 1
    assert not (tmp_path / "s").exists()
