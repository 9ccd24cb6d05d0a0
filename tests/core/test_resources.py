"""Resource limits, each refused or bounded up front with a message naming
the limit: simulate_batch's memory, an animation's playback and keyframes, the visual
geometry it draws; a suggested dt that works (or the target named as the cause); metrics
of models near the float limits."""

from __future__ import annotations

import dataclasses
import json
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

import pdg_pin.bounds.compute
import pdg_pin.resources
from pdg_pin import (
    Gains,
    InputError,
    ModelError,
    PdgWarning,
    SimulationDiverged,
    evaluate,
    simulate,
    simulate_batch,
    tune,
)
from pdg_pin.cli import main
from pdg_pin.resources import (
    DEFAULT_BATCH_MEMORY,
    MAX_FRAMES,
    MAX_KEYFRAMES,
    MAX_PLAYBACK,
    MAX_VISUALS,
    animation_rate,
    batch_memory,
    check_mesh_bytes,
)

ROOT = Path(__file__).resolve().parents[2]
FAST = ["--samples", "64", "--no-refine", "--quiet"]


@pytest.fixture
def no_bounds(monkeypatch):
    """Fail the test if the (seconds-long) bounds are computed: the refusal must come first."""

    def refuse(*args, **kwargs):
        raise AssertionError("the bounds were computed before the limit was checked")

    monkeypatch.setattr(pdg_pin.bounds.compute, "compute_bounds", refuse)


def _one_line(capsys, code, expected=2):
    out, err = capsys.readouterr()
    assert code == expected, err
    assert err.count("\n") == 1 and err.startswith("pdg: error: ") and out == "", err
    return err


# ----------------------------------------------------------------------------- simulate_batch memory


def test_batch_memory_is_refused_before_allocating(planar2):
    gains = Gains.manual([4.0, 1.0], [1.0, 0.25], planar2.joint_names)
    began = time.perf_counter()
    with pytest.raises(InputError, match=r"100,000 rollouts .* need .* GiB, above the budget of 4 GiB \(max_memory\)"):
        simulate_batch(planar2, gains, qd=np.ones((100_000, 2)), duration=10.0)
    assert time.perf_counter() - began < 30  # refused from the shapes, not after filling memory
    with pytest.raises(InputError, match="max_memory"):
        simulate_batch(planar2, gains, qd=[0.5, 0.5], duration=1.0, max_memory=1000)


def test_batch_memory_estimate_is_what_the_results_hold(planar2):
    """The estimate counts the batch's arrays and each rollout's copy: twice the results' q and qdot."""
    gains = Gains.manual([4.0, 1.0], [1.0, 0.25], planar2.joint_names)
    runs = simulate_batch(planar2, gains, qd=np.full((3, 2), 0.5), duration=0.2, dt=1e-3)
    held = sum(run.q.nbytes + run.qdot.nbytes for run in runs)
    assert batch_memory(3, 200, planar2.nq, planar2.nv) == 2 * held
    assert DEFAULT_BATCH_MEMORY == 4 * 2**30


# ----------------------------------------------------------------------------- animation playback


def test_speed_far_too_slow_is_refused_up_front(capsys, tmp_path, no_bounds):
    for speed in ("1e-300", "1e-5"):
        argv = [
            "simulate",
            "planar2",
            "--method",
            "4",
            "--qd",
            "1",
            "1",
            "--html",
            str(tmp_path / "a.html"),
            "--speed",
            speed,
            *FAST,
        ]
        err = _one_line(capsys, main(argv))
        assert "--speed" in err and f"limit of {MAX_PLAYBACK:g} s" in err and "internal error" not in err
    err = _one_line(capsys, main(["reproduce", "planar2", "--html", "--speed", "1e-300", "--out", str(tmp_path / "r")]))
    assert "--speed" in err
    assert list(tmp_path.iterdir()) == []


def test_keyframe_rate_comes_from_the_run():
    t = np.linspace(0.0, 10.0, 10_001)
    assert animation_rate(t, speed=1.0, fps=30, nodes=4) == 30  # 301 keyframes: within every limit
    slow = animation_rate(t, speed=0.01, fps=30, nodes=4)  # 1000 s of playback
    assert slow == pytest.approx((MAX_FRAMES - 1) / 1000.0)
    many = animation_rate(t, speed=1.0, fps=30, nodes=1000)  # 1000 moving elements
    assert many * 10.0 + 1 <= MAX_KEYFRAMES / 1000 + 1e-9
    coarse = np.linspace(0.0, 10.0, 11)  # sampled at 1 Hz: no more keyframes than samples
    assert animation_rate(coarse, speed=1.0, fps=30, nodes=4) == pytest.approx(1.0)
    assert animation_rate(t, speed=1e300, fps=30, nodes=4) == 30  # a still: one frame
    with pytest.raises(InputError, match="speed"):
        animation_rate(t, speed=1e-300, fps=30, nodes=4)


def test_a_slow_playback_stays_small(planar2):
    from pdg_pin.views import animation_html

    t = np.linspace(0.0, 10.0, 1001)
    q = np.linspace(0.0, 1.0, 1001)[:, None] * np.ones(2)
    normal = animation_html(planar2, t, q, speed=1.0)  # 301 keyframes
    slow = animation_html(planar2, t, q, speed=10.0 / MAX_PLAYBACK)  # one hour: 3000 keyframes, not 108 000
    per_frame = (len(slow) - len(normal)) / (MAX_FRAMES - 301)
    assert 0 < per_frame < 2000 and len(slow) < len(normal) + 2000 * MAX_FRAMES


def test_visual_elements_beyond_the_limit_are_refused_before_computing(capsys, tmp_path, no_bounds):
    text = (ROOT / "urdf" / "planar2.urdf").read_text()
    spheres = "".join(
        f'<visual><origin xyz="0 {i * 1e-4} 0"/><geometry><sphere radius="0.01"/></geometry></visual>'
        for i in range(MAX_VISUALS)
    )
    heavy = tmp_path / "spheres.urdf"
    heavy.write_text(text.replace('<link name="link1">', '<link name="link1">' + spheres, 1))
    argv = ["simulate", str(heavy), "--method", "4", "--qd", "1", "1", "--html", str(tmp_path / "a.html"), *FAST]
    err = _one_line(capsys, main(argv))
    assert f"{MAX_VISUALS + 4:,} <visual> elements" in err and f"above the {MAX_VISUALS:,}" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spheres.urdf"]


def test_mesh_bytes_beyond_the_limit_are_refused(tmp_path, monkeypatch, ur5):
    meshes = [tmp_path / f"m{i}.stl" for i in range(3)]
    for mesh in meshes:
        mesh.write_bytes(b"\0" * 1000)
    assert check_mesh_bytes("arm", [str(meshes[0]), str(meshes[0]), str(meshes[1]), "", "box"]) == 2000
    monkeypatch.setattr(pdg_pin.resources, "MAX_MESH_BYTES", 2500)
    with pytest.raises(ModelError, match=r"arm's mesh files total 2.93 kiB, above the 2.44 kiB"):
        check_mesh_bytes("arm", map(str, meshes))
    from pdg_pin.views import animation_html

    with pytest.raises(ModelError, match="ur5's mesh files total"):  # ur5's meshes are ~9 MB
        animation_html(ur5, [0.0, 1.0], np.zeros((2, 6)))


# ----------------------------------------------------------------------------- targets and time steps


def test_a_target_far_outside_a_joints_limits_is_refused(capsys, no_bounds):
    # z1's joint2 is limited to [0, 2.97] rad (not a whole turn: not periodic)
    argv = ["simulate", "z1", "--method", "4", "--qd", "0", "1e6", "-1", "0", "0", "0", "-0.5", *FAST]
    err = _one_line(capsys, main(argv))
    assert "--qd is more than a turn" in err and "joint2 = 1e+06 not in [0, 2.967]" in err


def test_a_divergence_the_target_causes_names_it_and_suggests_no_dt(planar2):
    """planar2's joints span a whole turn (periodic: any angle is a configuration): the
    target 1e6 rad is accepted, and no time step can follow it."""
    gains = tune(planar2, 4, bounds=pdg_pin.bounds.compute.compute_bounds(planar2, samples=64, refine=False))
    with pytest.raises(SimulationDiverged) as caught:
        simulate(planar2, gains, qd=[1e6, 1e6], duration=1.0)
    error = caught.value
    assert error.suggested_dt is None and error.joint == "joint1"
    assert "the time step is not the cause" in str(error) and "largest 1e+06" in str(error)


def test_a_suggested_dt_works(planar2):
    """A run that diverges because of its time step: the suggested one does not."""
    gains = Gains.manual([3.5, 1.0], [1.2862, 0.6875], planar2.joint_names)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        with pytest.raises(SimulationDiverged) as caught:
            simulate(planar2, gains, qd=[1.0472, 0.7854], dt=0.05, scheme="rk4", duration=20.0)
    suggested = caught.value.suggested_dt
    assert suggested is not None and suggested < 0.05 and f"use dt <= {suggested:.3g} s" in str(caught.value)
    run = simulate(planar2, gains, qd=[1.0472, 0.7854], dt=suggested, scheme="rk4", duration=20.0)
    assert np.all(np.isfinite(run.q))  # the whole run, not only the check's first seconds


def test_the_cli_says_the_target_is_the_problem(capsys):
    code = main(["simulate", "ur5", "--method", "4", "--qd", "1e5", "0", "0", "0", "0", "0", "--duration", "1", *FAST])
    err = capsys.readouterr().err
    assert code == 1 and "time step is not the cause" in err.splitlines()[-1] and "shoulder_pan_joint" in err


# ----------------------------------------------------------------------------- near the float limits


@pytest.fixture
def huge_inertia(tmp_path):
    text = (ROOT / "urdf" / "planar2.urdf").read_text()
    for axis in ("ixx", "iyy", "izz"):
        text = text.replace(f'{axis}="1e-09"', f'{axis}="1e200"')
    path = tmp_path / "huge.urdf"
    path.write_text(text)
    return path


def test_metrics_of_huge_inertias_are_finite(capsys, huge_inertia):
    code = main(["simulate", str(huge_inertia), "--method", "4", "--qd", "1", "1", "--duration", "1", *FAST, "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    metrics = json.loads(out)["metrics"]
    assert all(metrics[k] is not None for k in ("tau_rms", "tau_mean", "l2_error"))  # no silent null
    assert 1e199 < metrics["tau_rms"] < 1e203


def test_tau_rms_against_extended_precision(huge_inertia):
    from pdg_pin import load_robot

    robot = load_robot(str(huge_inertia))
    gains = Gains.manual([1e200, 1e200], [1e200, 1e200], robot.joint_names)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        run = simulate(robot, gains, qd=[1.0, 1.0], duration=0.5, check_stability=False)
        metrics = evaluate(run)
    tau = run.tau.astype(np.longdouble)  # 80-bit on x86-64: squares of 1e200 do not overflow
    if np.finfo(np.longdouble).maxexp < 1400:  # a double's is 1024: 1e200 squared would overflow
        pytest.skip("no extended precision on this platform")
    span = run.t[-1] - run.t[0]
    reference = np.sqrt(np.trapezoid(np.sum(tau**2, axis=1), run.t) / span)
    assert metrics.tau_rms == pytest.approx(float(reference), rel=1e-12)  # rounding of a 500-sample sum


def test_a_metric_that_is_not_finite_is_a_warning(planar2):
    gains = Gains.manual([4.0, 1.0], [1.0, 0.25], planar2.joint_names)
    run = simulate(planar2, gains, qd=[0.5, 0.5], duration=0.1)
    overflowed = dataclasses.replace(run, tau=np.full_like(run.tau, np.inf))
    with pytest.warns(PdgWarning, match="tau_rms, tau_mean, peak_tau of the run are not finite"):
        evaluate(overflowed)


def test_inertias_that_overflow_the_step_are_a_model_error(capsys, tmp_path):
    text = (ROOT / "urdf" / "planar2.urdf").read_text().replace('ixx="1e-09"', 'ixx="1e305"')
    path = tmp_path / "h.urdf"
    path.write_text(text)
    code = main(["simulate", str(path), "--method", "4", "--qd", "1", "1", "--duration", "0.1", *FAST])
    err = capsys.readouterr().err
    assert code == 2 and "overflows the semi-implicit step" in err and "internal error" not in err
