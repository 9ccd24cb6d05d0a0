"""Runs cut where the rest cannot change their verdict, against the same runs simulated to
the end: the largest peak-to-limit ratio and its joint must be the full run's; and the
interpolating ramp search against a bisection of full runs."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from pdg_pin import PdgWarning, compute_bounds, evaluate, load_robot, simulate, tune
from pdg_pin.analysis.gate import TORQUE, check
from pdg_pin.analysis.peaks import peak_run
from pdg_pin.analysis.ramp import shortest_ramp
from pdg_pin.drives.actuators import effort_limits

UR5_QD = (0.5, -1.0, 1.2, 0.0, 0.5, 0.0)
PANDA_Q0 = (0.0, 0.0, 0.0, -1.5, 0.0, 1.5, 0.0)
PANDA_QD = (0.5, -0.5, 0.3, -2.0, 0.2, 2.0, 0.5)
PLANAR6_QD = (math.pi / 4, math.pi / 6, math.pi / 2, 0.0, math.pi / 3, math.pi / 3)


def _arm(name):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)  # mimic fingers, the bandwidth floor
        robot = load_robot(name, lock=["panda_finger_joint1"] if name == "panda" else [])
        bounds = compute_bounds(robot, samples=1024)
        gains = tune(robot, 4, bounds=bounds)
    return robot, bounds, gains


#: (arm, q0, qd, ramp, control period, duration): steps and ramps, continuous and sampled.
CASES = [
    ("ur5", None, UR5_QD, None, None, 4.0),
    ("ur5", None, UR5_QD, 0.1, None, 4.0),
    ("ur5", None, UR5_QD, 0.1, 0.004, 4.0),
    ("ur5", None, UR5_QD, 0.3, 0.002, 4.0),
    ("panda", PANDA_Q0, PANDA_QD, 0.06, None, 4.0),
    ("panda", PANDA_Q0, PANDA_QD, 0.06, 0.001, 4.0),
    ("planar6", None, PLANAR6_QD, 0.5, None, 6.0),
]


@pytest.mark.parametrize("name, q0, qd, ramp, period, duration", CASES)
def test_a_cut_run_has_the_full_runs_largest_ratio(name, q0, qd, ramp, period, duration):
    robot, bounds, gains = _arm(name)
    dt = period / 20 if period else 1e-3
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        cut = peak_run(
            robot, gains, qd=qd, q0=q0, ramp=ramp, duration=duration, dt=dt, control_period=period, bounds=bounds
        )
        full = simulate(robot, gains, qd=qd, q0=q0, ramp=ramp, duration=duration, dt=dt, control_period=period)
    ratio = evaluate(full).peak_tau / effort_limits(robot)
    assert cut.cut, "the run should have been cut"
    assert int(np.argmax(cut.ratio)) == int(np.argmax(ratio))
    assert cut.ratio.max() == pytest.approx(ratio.max(), rel=1e-12)
    assert np.all(cut.tail <= cut.effort_limit * cut.ratio.max())  # what allowed the cut
    # the bound holds over the rest of the full run, on every joint
    rest = full.t >= cut.simulated
    assert np.all(np.abs(full.tau[rest]).max(axis=0) <= cut.tail * (1 + 1e-12))


def test_without_bounds_a_run_goes_to_its_end():
    robot, _, gains = _arm("ur5")
    run = peak_run(robot, gains, qd=UR5_QD, ramp=0.1, duration=2.0)
    assert not run.cut and run.tail is None


def test_a_candidate_over_its_limit_ends_early_with_a_ratio_above_one():
    robot, bounds, gains = _arm("ur5")
    run = peak_run(robot, gains, qd=UR5_QD, ramp=0.05, duration=4.0, bounds=bounds, stop_over=True)
    assert run.over and not run.fits and run.ratio.max() > 1 and run.simulated < 0.5


def _bisection(robot, gains, *, qd, q0, duration, dt, period, tol=0.01):
    """The ramp search as it was: full runs, a bracket from duration / 16, bisection."""
    limits = effort_limits(robot)

    def fits(ramp):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", PdgWarning)
            run = simulate(robot, gains, qd=qd, q0=q0, duration=duration, dt=dt, ramp=ramp, control_period=period)
        return bool(np.all(evaluate(run).peak_tau <= limits))

    low, high = 0.0, duration / 16
    while not fits(high):
        low, high = high, 2 * high
    while low == 0.0:
        if not fits(high / 2):
            low = high / 2
        else:
            high /= 2
    while high - low > tol * high:
        middle = math.sqrt(low * high)
        low, high = (low, middle) if fits(middle) else (middle, high)
    return high


@pytest.mark.parametrize(
    "name, q0, qd, period",
    [("ur5", None, UR5_QD, None), ("ur5", None, UR5_QD, 0.004), ("panda", PANDA_Q0, PANDA_QD, None)],
)
def test_the_search_finds_the_bisections_ramp_in_fewer_runs(name, q0, qd, period):
    """Both answers are ramps that fit within 1 % of one that does not: they agree to 2 %."""
    robot, bounds, gains = _arm(name)
    dt = period / 20 if period else 1e-3
    reference = _bisection(robot, gains, qd=qd, q0=q0, duration=3.0, dt=dt, period=period)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        search = shortest_ramp(robot, gains, qd=qd, q0=q0, duration=3.0, dt=dt, control_period=period, bounds=bounds)
    assert search.duration == pytest.approx(reference, rel=0.02)
    assert search.lower is not None and search.duration - search.lower <= 0.01 * search.duration
    assert search.runs <= 8
    assert search.run is not None and search.run.fits


def test_check_reuses_the_searchs_run(monkeypatch):
    """Given the search, check simulates nothing again for the torque check (peak_run is
    not called) and finds what a fresh run of the same ramp finds."""
    import pdg_pin.analysis.gate as gate

    robot, bounds, gains = _arm("ur5")
    calls = []
    fresh_run = gate.peak_run
    monkeypatch.setattr(gate, "peak_run", lambda *a, **k: calls.append(1) or fresh_run(*a, **k))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        search = shortest_ramp(robot, gains, qd=UR5_QD, duration=3.0, dt=2e-4, control_period=0.004, bounds=bounds)
        reused = check(robot, gains, bounds=bounds, qd=UR5_QD, ramp=search, control_period=0.004, duration=3.0)
        assert calls == []  # the search's run was reused
        again = check(robot, gains, bounds=bounds, qd=UR5_QD, ramp=search.duration, control_period=0.004, duration=3.0)
        assert calls == [1]  # a bare ramp length is simulated
    assert reused[TORQUE].value == pytest.approx(search.run.ratio.max(), rel=1e-15)
    assert reused[TORQUE].value == pytest.approx(again[TORQUE].value, rel=1e-12)


def test_search_and_check_choose_the_same_step_for_a_control_period(monkeypatch):
    """Without dt, shortest_ramp steps a twentieth of the control period as check does, so
    a period that is no whole number of milliseconds is accepted and check reuses the run."""
    import pdg_pin.analysis.gate as gate

    robot, bounds, gains = _arm("ur5")
    calls = []
    fresh_run = gate.peak_run
    monkeypatch.setattr(gate, "peak_run", lambda *a, **k: calls.append(1) or fresh_run(*a, **k))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        search = shortest_ramp(robot, gains, qd=UR5_QD, duration=2.0, control_period=0.0015, bounds=bounds)
        report = check(robot, gains, bounds=bounds, qd=UR5_QD, ramp=search, control_period=0.0015, duration=2.0)
    assert calls == [] and report[TORQUE].value == pytest.approx(search.run.ratio.max(), rel=1e-15)
