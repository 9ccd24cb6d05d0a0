"""The control-rate limit: the sampled controller (zero-order hold)
against a DOP853 twin integrated period by period, period_limit against Jury's closed
form and a brute-force spectral-radius scan, max_control_period against a
reference limit and a dense grid, and convergence tests (0.9x the limit converges, 2x does not)."""

from __future__ import annotations

import dataclasses
import math
import pickle
import warnings

import numpy as np
import pytest
from _reference import sampled_reference

from pdg_pin import (
    Gains,
    InputError,
    Manual,
    PdgWarning,
    SimulationDiverged,
    compute_bounds,
    evaluate,
    load_robot,
    simulate,
    tune,
)
from pdg_pin.drives.control_rate import max_control_period, period_limit, worst_posture, zoh_matrix
from pdg_pin.model.robot import Robot

PLANAR2_QD = (math.pi / 3, math.pi / 4)
PLANAR6_QD = (math.pi / 4, math.pi / 6, math.pi / 2, 0.0, math.pi / 3, math.pi / 3)
PLANAR6_KP = (450.0, 300.0, 200.0, 100.0, 50.0, 25.0)  # Table 5's Method 1
#: planar2 Method 4's exact ZOH limit at the worst posture (a dense scan of the sampled loop's
#: spectral radius over the period).
PLANAR2_M4_LIMIT = 17.05e-3
#: "Converges": the final error below this [rad] ...
CONVERGED = 1e-2
#: ... from this many plant steps per control period (the plant's integration error within
#: a period stays at ~5 % of the held torque's effect).
STEPS_PER_PERIOD = 20


def _radius(mass, kp, kd, period):
    return np.abs(np.linalg.eigvals(zoh_matrix(mass, np.asarray(kp, float), np.asarray(kd, float), period))).max()


# ----------------------------------------------------------------------------- the sampled run


@pytest.mark.parametrize("scheme, steps, tolerance", [("rk4", 10, 1e-9), ("semi-implicit", 100, 3e-4)])
def test_sampled_run_matches_a_period_by_period_dop853_twin(planar2, b2, scheme, steps, tolerance):
    """RK4 under the held torque is the plant's exact flow to 1e-11 (measured); semi-implicit
    Euler is first order in the plant's dt (1.3e-4 rad at T / 100, measured)."""
    gains = tune(planar2, 4, bounds=b2)
    period = 0.01
    run = simulate(planar2, gains, qd=PLANAR2_QD, duration=1.0, dt=period / steps, scheme=scheme, control_period=period)
    qs, _ = sampled_reference(
        planar2, gains, qd=PLANAR2_QD, q0=(0, 0), period=period, periods=100, rtol=1e-11, atol=1e-13
    )
    assert np.abs(run.q[::steps] - qs).max() < tolerance
    assert run.control_period == pytest.approx(period)


def test_sampled_torque_is_held_over_each_period(planar2, b2):
    gains = tune(planar2, 4, bounds=b2)
    run = simulate(planar2, gains, qd=PLANAR2_QD, duration=0.5, dt=1e-3, control_period=5e-3)
    held = run.tau[:500].reshape(100, 5, 2)
    np.testing.assert_array_equal(held, np.repeat(held[:, :1], 5, axis=1))  # constant within each period
    assert np.abs(np.diff(held[:, 0], axis=0)).max() > 0  # and changing between them


def test_sampled_clamped_closed_chain_runs():
    """A closed chain under a held, clamped torque: within its limits and converging."""
    robot = load_robot("fourbar")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        gains = tune(robot, 4)
    limit = max_control_period(robot, gains, samples=64)
    period = 0.5 * limit
    run = simulate(
        robot,
        gains,
        qd=(math.pi / 2, -math.pi / 4),
        q0=(0.0, math.pi / 2),
        duration=2.0,
        dt=period / 4,
        control_period=period,
        saturate=True,
        effort_limit=[2.0, 2.0],
    )
    m = evaluate(run)
    assert np.all(m.peak_tau <= 2.0) and m.saturated_time.max() > 0 and m.final_error < CONVERGED


@pytest.mark.parametrize("period, dt", [(0.0025, 1e-3), (0.5e-3, 1e-3), (-1.0, 1e-3)])
def test_a_period_that_is_not_a_whole_number_of_steps_is_refused(planar2, b2, period, dt):
    gains = tune(planar2, 4, bounds=b2)
    with pytest.raises(InputError) as info:
        simulate(planar2, gains, qd=PLANAR2_QD, duration=0.1, dt=dt, control_period=period)
    assert info.value.parameter == "control_period"


def test_a_period_within_rounding_of_a_multiple_is_accepted(planar2, b2):
    gains = tune(planar2, 4, bounds=b2)
    run = simulate(planar2, gains, qd=PLANAR2_QD, duration=0.1, dt=1e-3, control_period=0.1 * 3 / 100)  # 0.003000...04
    assert run.control_period == pytest.approx(3e-3, rel=1e-12)


def test_a_period_beyond_the_limit_at_q0_qd_is_warned(planar2, b2):
    gains = tune(planar2, 4, bounds=b2)
    with pytest.warns(PdgWarning, match="beyond the sampled loop's stability limit"):
        simulate(planar2, gains, qd=PLANAR2_QD, duration=0.2, dt=1e-3, control_period=0.04)


# ----------------------------------------------------------------------------- period_limit


@pytest.mark.parametrize("m, k, d", [(1.0, 4.0, 1.0), (0.01, 3.0, 0.2), (2.0, 100.0, 50.0), (0.5, 1.0, 0.01)])
def test_period_limit_of_one_joint_is_jurys_closed_form(m, k, d):
    """m e'' = -k e_k - d e'_k sampled: stable iff T d / m < 2 and T k / 2 < d."""
    assert period_limit(np.array([[m]]), [k], [d]) == pytest.approx(min(2 * m / d, 2 * d / k), rel=1e-9)


def test_period_limit_is_the_first_unstable_period_of_a_brute_force_scan():
    """Random 3-joint inertias and gains (both regimes: T_flip and the complex crossing):
    every period of a 2000-point scan below the limit is stable, just above it is not."""
    rng = np.random.default_rng(7)
    regimes = set()
    for _ in range(12):
        a = rng.normal(size=(3, 3))
        mass = a @ a.T + 0.1 * np.eye(3)
        kp, kd = rng.uniform(1, 10, 3), rng.uniform(0.05, 3, 3)
        limit = period_limit(mass, kp, kd)
        scan = np.linspace(1e-4, 1.0, 2000) * limit
        assert max(_radius(mass, kp, kd, t) for t in scan[:-1]) < 1.0
        assert _radius(mass, kp, kd, limit * 1.001) > 1.0
        flip = 2.0 / np.linalg.eigvals(np.linalg.solve(mass, np.diag(kd))).real.max()
        regimes.add(bool(np.isclose(limit, flip, rtol=1e-9)))
    assert regimes == {True, False}  # both regimes were exercised


# ----------------------------------------------------------------------------- max_control_period


@pytest.fixture(scope="module")
def planar2_m4(planar2, b2):
    return tune(planar2, 4, bounds=b2)


def test_planar2_method4_limit_is_measured_mds(planar2, planar2_m4):
    assert max_control_period(planar2, planar2_m4) == pytest.approx(PLANAR2_M4_LIMIT, rel=1e-3)


def test_max_control_period_is_the_minimum_over_a_dense_grid(planar2, planar2_m4):
    """planar2's box is 2-D: a 201 x 201 grid of period_limit(M(x)) (the grid's best is at
    most 1e-4 above the true minimum; sampling + refinement must be within it)."""
    grid = np.linspace(-math.pi, math.pi, 201)
    dense = min(
        period_limit(planar2.mechanism.mass_matrix(np.array([a, b])), planar2_m4.kp, planar2_m4.kd)
        for a in grid[:1]
        for b in grid
    )  # M depends on q2 only
    found, where = worst_posture(planar2, planar2_m4)
    assert found <= dense * (1 + 1e-9)
    assert found >= dense * (1 - 1e-4)
    assert period_limit(planar2.mechanism.mass_matrix(where), planar2_m4.kp, planar2_m4.kd) == pytest.approx(found)


def _final_error(robot, gains, period, *, qd, q0, duration):
    """The final error [rad] of the sampled run, inf if it diverged."""
    try:
        run = simulate(
            robot,
            gains,
            qd=qd,
            q0=q0,
            duration=duration,
            dt=period / STEPS_PER_PERIOD,
            control_period=period,
            check_stability=False,
        )
    except SimulationDiverged:
        return math.inf
    return evaluate(run).final_error


def test_planar2_method4_converges_at_0_9x_and_not_at_2x(planar2, planar2_m4):
    """Table 3's task from rest at 0 (it converges at 15 and 20 ms and ends 0.2-0.66 rad away at 26 and 34)."""
    limit = max_control_period(planar2, planar2_m4)
    assert _final_error(planar2, planar2_m4, 0.9 * limit, qd=PLANAR2_QD, q0=(0, 0), duration=10.0) < CONVERGED
    assert _final_error(planar2, planar2_m4, 2.0 * limit, qd=PLANAR2_QD, q0=(0, 0), duration=10.0) > CONVERGED


def test_ur5_method4_converges_at_0_9x_and_not_at_2x(ur5):
    """A task ending at the box's worst posture (a start 0.1 rad away on every joint): the
    linearised limit there is the box's. (The reference task ends where the limit is 2.85x
    longer: the next test holds it to its own limit at qd.)"""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        gains = tune(ur5, 4)
    limit, worst = worst_posture(ur5, gains)
    task = {"qd": worst, "q0": worst - 0.1, "duration": 10.0}
    assert _final_error(ur5, gains, 0.9 * limit, **task) < CONVERGED
    assert _final_error(ur5, gains, 2.0 * limit, **task) > CONVERGED


#: The reference ur5 task (docs/real-arm.md), from rest at 0.
UR5_QD = (0.5, -1.0, 1.2, 0.0, 0.5, 0.0)


def test_ur5_method4_on_the_reference_task_converges_at_0_9x_and_not_at_2x_of_its_own_limit(ur5):
    """The reference task ends where the loop linearised at qd is stable up to 15.87 ms
    (measured: it stops converging at 16.0-16.1 ms): 0.9x of max_control_period(at=qd)
    converges (2.5e-4 rad left after 5 s, measured), 2x diverges. The box-wide limit
    (5.58 ms) is 2.85x shorter: at 2x of it this task still converges."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        gains = tune(ur5, 4)
    at_qd = max_control_period(ur5, gains, at=UR5_QD)
    assert 1.4e-2 < at_qd < 1.8e-2
    task = {"qd": UR5_QD, "q0": None, "duration": 5.0}
    assert _final_error(ur5, gains, 0.9 * at_qd, **task) < CONVERGED
    assert _final_error(ur5, gains, 2.0 * at_qd, **task) > CONVERGED
    assert _final_error(ur5, gains, 2.0 * max_control_period(ur5, gains), **task) < CONVERGED  # the box's: conservative


def test_planar6_method1_eq29_tracks_the_continuous_loop_at_0_9x_and_diverges_at_2x(planar6, b6):
    """Eq. 29's damping is so large that the continuous loop itself needs minutes to
    converge (1.36 rad left after 10 s): at 0.9x the sampled loop follows it (to 1e-5 rad
    over 20 ms, 1400 periods), at 2x it diverges within them."""
    gains = tune(planar6, 1, kp=PLANAR6_KP, bounds=b6)
    limit = max_control_period(planar6, gains)
    assert 1e-5 < limit < 2e-5  # 14 us: 2 / lambda_max(M^-1 Kd) with kd ~ 4000
    period = 0.9 * limit
    continuous = simulate(planar6, gains, qd=PLANAR6_QD, duration=0.02, dt=period / 10)
    sampled = simulate(planar6, gains, qd=PLANAR6_QD, duration=0.02, dt=period / 10, control_period=period)
    assert np.abs(sampled.x[-1] - continuous.x[-1]).max() < 1e-5
    assert evaluate(sampled).final_error < np.linalg.norm(PLANAR6_QD)  # on its way
    with pytest.raises(SimulationDiverged):
        simulate(
            planar6,
            gains,
            qd=PLANAR6_QD,
            duration=0.02,
            dt=2 * limit / 10,
            control_period=2 * limit,
            check_stability=False,
        )


def test_max_control_period_at_a_posture(planar2, planar2_m4):
    at_qd = max_control_period(planar2, planar2_m4, at=PLANAR2_QD)
    assert at_qd == pytest.approx(
        period_limit(planar2.mechanism.mass_matrix(np.array(PLANAR2_QD)), planar2_m4.kp, planar2_m4.kd)
    )
    assert at_qd > max_control_period(planar2, planar2_m4)  # the box's worst is another posture


# ----------------------------------------------------------------------------- Gains.max_control_period


def test_gains_hold_no_robot_and_a_recorded_limit_belongs_to_its_own_gains(planar2, b2):
    """Gains are plain data (no Robot inside: they pickle without one); a limit recorded for
    one kp, kd (read_gains does it) reads as None once the gains change."""
    gains = tune(planar2, 4, bounds=b2)
    assert not any(isinstance(value, Robot) for value in vars(gains).values())
    assert gains.max_control_period is None  # tune does not compute it: the function does
    limit = max_control_period(planar2, gains, seed=b2.seed)
    recorded = gains.with_control_period(limit)
    assert recorded.max_control_period == limit
    assert pickle.loads(pickle.dumps(recorded)).max_control_period == limit
    assert b"Robot" not in pickle.dumps(recorded)
    halved = dataclasses.replace(recorded, kd=recorded.kd / 2)
    assert halved.max_control_period is None  # recorded for the other kd
    assert max_control_period(planar2, halved) == pytest.approx(2 * limit, rel=1e-6)  # 2 / lambda_max(M^-1 Kd)
    with pytest.raises(dataclasses.FrozenInstanceError):
        recorded.max_control_period = 1.0  # type: ignore[misc]


def test_read_gains_records_the_limit_with_the_files_seed(planar2, tmp_path):
    from pdg_pin import export, read_gains

    bounds = compute_bounds(planar2, samples=256, seed=3)
    gains = tune(planar2, 4, bounds=bounds)
    path = tmp_path / "g.json"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        export(planar2, gains, "json", path, bounds=bounds)
    assert read_gains(path, planar2).max_control_period == max_control_period(planar2, gains, seed=3)


def test_manual_gains_get_it_from_the_function(planar2):
    kp, kd = [4.0, 1.0], [1.0, 0.25]
    assert Gains.manual(kp, kd, planar2.joint_names).max_control_period is None  # no robot to take M from
    tuned = tune(planar2, Manual(kp, kd))
    assert max_control_period(planar2, tuned) == pytest.approx(
        2
        / max(
            np.linalg.eigvalsh(
                np.diag(np.sqrt(kd)) @ np.linalg.inv(planar2.mechanism.mass_matrix(x)) @ np.diag(np.sqrt(kd))
            )[-1]
            for x in [worst_posture(planar2, tuned)[1]]
        ),
        rel=1e-9,
    )


# ----------------------------------------------------------------------------- the batched search


@pytest.mark.parametrize("name", ["ur5", "planar6", "panda"])
def test_batched_mass_matrices_are_pinocchios(name):
    from pdg_pin.drives.control_rate import batch_mass_matrices

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)  # panda's coupled fingers
        robot = load_robot(name)
    mech = robot.mechanism
    xs = np.random.default_rng(2).uniform(mech.lower, mech.upper, (40, robot.n))
    reference = np.array([mech.mass_matrix(x) for x in xs])
    assert np.abs(batch_mass_matrices(mech, xs) - reference).max() <= 1e-12 * np.abs(reference).max()


@pytest.mark.parametrize("name", ["ur5", "planar6", "panda"])
def test_the_batched_search_gives_the_one_posture_at_a_time_searchs_limit(name, monkeypatch):
    """The search as it was (one CRBA per sample) against the batched one: the same
    samples and starts, so the same limit to rounding (1e-9 relative)."""
    from pdg_pin.drives import control_rate

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)  # panda's coupled fingers
        robot = load_robot(name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        gains = tune(robot, 4)
    fast = max_control_period(robot, gains)
    monkeypatch.setattr(
        control_rate, "batch_mass_matrices", lambda mech, xs: np.array([mech.mass_matrix(x) for x in xs])
    )
    slow = max_control_period(robot, gains)
    assert fast == pytest.approx(slow, rel=1e-9)
