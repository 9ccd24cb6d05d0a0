"""Gains that fit the actuators: effort limits, the clamp, set-point
ramps, max_step and the shortest ramp within the limits; each against an independent
reference (DOP853 on the clamped or ramped law, a dense grid, the law at t = 0)."""

from __future__ import annotations

import math
import re
import warnings

import numpy as np
import pinocchio as pin
import pytest
from _reference import reference_trajectory

from pdg_pin import Gains, InputError, PdgWarning, evaluate, load_robot, simulate, tune
from pdg_pin.analysis import shortest_ramp
from pdg_pin.analysis.metrics import effort_limit_exceeded
from pdg_pin.drives import effort_limits, gravity_load, max_step
from pdg_pin.simulation import MinimumJerk
from pdg_pin.simulation.setpoints import PEAK_VELOCITY_FACTOR

PLANAR2_QD = (math.pi / 3, math.pi / 4)
UR5_QD = (0.5, -1.0, 1.2, 0.0, 0.5, 0.0)  # the reference task (docs/real-arm.md)
#: planar2 Method 4's limits for the clamp tests: below its step's peaks (6.07, 1.22 N m),
#: above its gravity load at qd (~1.4, ~0.3 N m), so the clamp acts and the arm still gets there.
PLANAR2_LIMITS = (2.5, 0.5)
#: Two runs of one closed loop along different code paths: equal to rounding (the
#: steps differ by the order of the floating-point operations only).
ROUNDING = 1e-12
#: Semi-implicit Euler is first order: 1.6e-3 rad from DOP853 on the clamped planar2 run
#: at dt = 1e-3 and 1.6e-4 at 1e-4 (measured); RK4 on the clamped law 8e-7 at dt = 1e-3
#: (the clamp's kinks cost it its fourth order), 1.5e-11 on the smooth ramped law.
SEMI_IMPLICIT_CLAMPED = 3e-3
RK4_CLAMPED = 5e-6
RK4_SMOOTH = 1e-9


def _quiet_tune(robot, method, **options):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)  # the bandwidth floor on ur5's wrist
        return tune(robot, method, **options)


@pytest.fixture(scope="module")
def g2(planar2, b2):
    return tune(planar2, 4, bounds=b2)


@pytest.fixture(scope="module")
def g_ur5(ur5):
    return _quiet_tune(ur5, 4)


# ----------------------------------------------------------------------------- effort limits


def test_effort_limits_come_from_the_urdf_and_none_or_zero_is_unlimited(ur5, tmp_path):
    np.testing.assert_array_equal(effort_limits(ur5), [150, 150, 150, 28, 28, 28])  # ur5's <limit effort>
    urdf = tmp_path / "two.urdf"
    link = (
        '<link name="{}"><inertial><mass value="1"/><origin xyz="0.1 0 0"/><inertia ixx="0.01" iyy="0.01" '
        'izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>'
    )
    urdf.write_text(
        '<robot name="two"><link name="base"/>'
        + link.format("l1")
        + link.format("l2")
        + '<joint name="j1" type="continuous"><parent link="base"/><child link="l1"/><axis xyz="0 1 0"/></joint>'
        '<joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.2 0 0"/>'
        '<axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="0" velocity="1"/></joint></robot>'
    )
    robot = load_robot(str(urdf))
    assert np.all(np.isinf(effort_limits(robot)))  # no <limit> on j1, effort="0" on j2
    np.testing.assert_array_equal(effort_limits(robot, [5.0, 0.0]), [5.0, np.inf])


@pytest.mark.parametrize(
    "bad, says",
    [
        ([1.0, 2.0], "has 2 value(s) but ur5 tunes 6"),
        ([1, 1, 1, -1, 1, 1], "must be >= 0 on every joint"),
        ([1, 1, 1, float("nan"), 1, 1], "must be >= 0 on every joint"),
    ],
)
def test_effort_limit_override_is_checked(ur5, bad, says):
    with pytest.raises(InputError, match=re.escape(says)) as info:
        effort_limits(ur5, bad)
    assert info.value.parameter == "effort_limit"


# ----------------------------------------------------------------------------- the clamp


def test_an_unreached_clamp_is_the_unclamped_run(ur5, g_ur5, fourbar_setup):
    """The clamped step (active set) with limits never reached is the implicit step itself,
    on a tree (fast path vs clamped path) and on a closed chain."""
    free = simulate(ur5, g_ur5, qd=UR5_QD, duration=1.0)
    clamped = simulate(ur5, g_ur5, qd=UR5_QD, duration=1.0, saturate=True, effort_limit=[1e5] * 6)
    np.testing.assert_allclose(clamped.q, free.q, atol=ROUNDING)
    assert clamped.saturated and not free.saturated
    fourbar, gains, task = fourbar_setup
    free = simulate(fourbar, gains, duration=0.3, **task)
    clamped = simulate(fourbar, gains, duration=0.3, saturate=True, effort_limit=[1e5, 1e5], **task)
    np.testing.assert_allclose(clamped.q, free.q, atol=ROUNDING)


@pytest.fixture(scope="module")
def fourbar_setup():
    robot = load_robot("fourbar")
    return robot, _quiet_tune(robot, 4), {"qd": (math.pi / 2, -math.pi / 4), "q0": (0.0, math.pi / 2)}


@pytest.mark.parametrize(
    "scheme, dt, tolerance", [("semi-implicit", 1e-3, SEMI_IMPLICIT_CLAMPED), ("rk4", 1e-3, RK4_CLAMPED)]
)
def test_clamped_run_matches_dop853_on_the_clamped_law(planar2, g2, scheme, dt, tolerance):
    ours = simulate(
        planar2, g2, qd=PLANAR2_QD, duration=3.0, dt=dt, scheme=scheme, saturate=True, effort_limit=PLANAR2_LIMITS
    )
    ref = reference_trajectory(
        planar2, g2, qd=PLANAR2_QD, q0=(0, 0), duration=3.0, dt=dt, rtol=1e-10, atol=1e-12, effort_limit=PLANAR2_LIMITS
    )
    assert np.abs(ours.q - ref.q).max() < tolerance
    m, m_ref = evaluate(ours), evaluate(ref)
    np.testing.assert_array_equal(m.peak_tau, PLANAR2_LIMITS)  # both joints reach their limit ...
    assert np.all(m.saturated_time > 0.05)  # ... for a while, as in the reference
    np.testing.assert_allclose(m.saturated_time, m_ref.saturated_time, atol=5 * dt)


def test_clamped_closed_chain_stays_within_its_limits(fourbar_setup):
    fourbar, gains, task = fourbar_setup
    free = evaluate(simulate(fourbar, gains, duration=1.0, **task))
    run = simulate(fourbar, gains, duration=1.0, saturate=True, effort_limit=[0.3, 0.3], **task)
    m = evaluate(run)
    assert np.all(free.peak_tau > 1.0)  # unclamped, the step asks for several times the limit
    np.testing.assert_allclose(m.peak_tau, [0.3, 0.3], rtol=1e-12)
    assert np.all(m.saturated_time > 0.1)


def test_a_ramp_on_a_closed_chain_lowers_its_peak_and_converges(fourbar_setup):
    fourbar, gains, task = fourbar_setup
    step = evaluate(simulate(fourbar, gains, duration=2.0, **task))
    ramped = simulate(fourbar, gains, duration=2.0, ramp=1.0, **task)
    m = evaluate(ramped)
    assert np.all(m.peak_tau < 0.5 * step.peak_tau) and m.final_error < 1e-2  # 1 s after the ramp
    np.testing.assert_allclose(ramped.x[0], task["q0"], atol=1e-9)


def test_lazy_tau_is_the_applied_clamped_torque(planar2, g2):
    """The trace is clip(Kp e - Kd v + G) at each sample, recomputed here from the states."""
    run = simulate(planar2, g2, qd=PLANAR2_QD, duration=1.0, saturate=True, effort_limit=PLANAR2_LIMITS)
    data = planar2.model.createData()
    law = np.array(
        [
            g2.kp * (np.asarray(PLANAR2_QD) - q) - g2.kd * v + pin.computeGeneralizedGravity(planar2.model, data, q)
            for q, v in zip(run.q, run.qdot)
        ]
    )
    np.testing.assert_allclose(run.tau, np.clip(law, -np.asarray(PLANAR2_LIMITS), PLANAR2_LIMITS), atol=1e-12)
    assert np.abs(law).max(axis=0)[0] > PLANAR2_LIMITS[0]  # the clamp did act


def test_saturated_time_of_an_unclamped_run_counts_the_samples_beyond(planar2, g2):
    run = simulate(planar2, g2, qd=PLANAR2_QD, duration=2.0, effort_limit=PLANAR2_LIMITS)
    beyond = (np.abs(run.tau[:-1]) >= np.asarray(PLANAR2_LIMITS)).sum(axis=0) * run.dt
    np.testing.assert_allclose(evaluate(run).saturated_time, beyond, rtol=1e-12)
    assert np.all(beyond > 0)
    assert [e.joint for e in effort_limit_exceeded(planar2, run)] == ["joint1", "joint2"]  # the override counts
    assert evaluate(run).to_dict()["saturated_time"] == pytest.approx(beyond.tolist())


def test_saturated_time_is_zero_without_limits(planar2, g2):
    run = simulate(planar2, g2, qd=PLANAR2_QD, duration=1.0, effort_limit=[0.0, 0.0])
    np.testing.assert_array_equal(evaluate(run).saturated_time, [0.0, 0.0])


# ----------------------------------------------------------------------------- ramps


def test_minimum_jerk_path_rests_at_both_ends():
    path = MinimumJerk(np.array([0.0, 1.0]), np.array([2.0, -1.0]), 0.8)
    t = np.linspace(0, 0.8, 8001)
    x = path.position(t)
    np.testing.assert_allclose(x[0], [0.0, 1.0], atol=0)
    np.testing.assert_allclose(x[-1], [2.0, -1.0], atol=1e-15)
    np.testing.assert_allclose(path.position(5.0), [2.0, -1.0], atol=1e-15)  # held after the ramp
    v = np.gradient(x, t, axis=0)
    np.testing.assert_allclose(v[[0, -1]], 0.0, atol=1e-6)
    np.testing.assert_allclose(np.abs(v).max(axis=0), PEAK_VELOCITY_FACTOR * np.array([2.0, 2.0]) / 0.8, rtol=1e-6)
    h, peak_acceleration = 1e-6, 5.7735 * 2.0 / 0.8**2  # 10 / sqrt(3) |step| / T^2
    for end in (0.0, 0.8):  # central second differences across each end (the path is held outside)
        a = (path.position(end + h) - 2 * path.position(end) + path.position(end - h)) / h**2
        assert np.abs(a).max() < 1e-4 * peak_acceleration


@pytest.mark.parametrize("scheme, tolerance", [("semi-implicit", 1e-3), ("rk4", RK4_SMOOTH)])
def test_ramped_run_matches_dop853(planar2, g2, scheme, tolerance):
    ours = simulate(planar2, g2, qd=PLANAR2_QD, duration=3.0, scheme=scheme, ramp=1.5)
    ref = reference_trajectory(
        planar2, g2, qd=PLANAR2_QD, q0=(0, 0), duration=3.0, dt=1e-3, rtol=1e-10, atol=1e-12, ramp=1.5
    )
    assert np.abs(ours.q - ref.q).max() < tolerance
    assert ours.ramp == 1.5


def test_ramp_fast_path_equals_the_general_path(ur5, g_ur5):
    fast = simulate(ur5, g_ur5, qd=UR5_QD, duration=1.5, ramp=1.0)
    general = simulate(ur5, g_ur5, qd=UR5_QD, duration=1.5, ramp=1.0, gravity_model=ur5.model.copy())
    np.testing.assert_allclose(fast.q, general.q, atol=ROUNDING)


def test_ramped_metrics_are_against_the_final_set_point(planar2, g2):
    run = simulate(planar2, g2, qd=PLANAR2_QD, duration=4.0, ramp=2.0)
    np.testing.assert_array_equal(run.qd, PLANAR2_QD)
    m = evaluate(run)
    step = evaluate(simulate(planar2, g2, qd=PLANAR2_QD, duration=4.0))
    assert m.final_error < 1e-4 and step.final_error < 1e-4  # both converge (the ramp 2 s later)
    assert m.l2_error > step.l2_error  # the ramp arrives later ...
    assert np.all(m.peak_tau < step.peak_tau)  # ... asking for less torque
    assert all(s is not None and s > 1.0 for s in m.settling_time)  # settled only after most of the ramp


def test_a_ramp_takes_the_short_way_round_on_continuous_joints(tmp_path):
    """From -pi + 0.1 to pi - 0.1 on a continuous joint the ramp goes through pi (0.2 rad),
    in the general path (continuous joints) and in RK4."""
    from _reference import CONTINUOUS_PENDULUM

    path = tmp_path / "pendulum.urdf"
    path.write_text(CONTINUOUS_PENDULUM)
    robot = load_robot(path)
    gains = Gains.manual([20.0], [5.0], robot.joint_names)
    for scheme in ("semi-implicit", "rk4"):
        run = simulate(robot, gains, qd=[math.pi - 0.1], q0=[-math.pi + 0.1], duration=4.0, ramp=1.0, scheme=scheme)
        assert np.abs(run.error()[:, 0]).max() <= 0.2 + 1e-9  # never the long way
        assert evaluate(run).final_error < 1e-6


@pytest.mark.parametrize("bad", [0.0, -1.0, float("inf"), "auto"])
def test_bad_ramps_are_input_errors(planar2, g2, bad):
    with pytest.raises(InputError) as info:
        simulate(planar2, g2, qd=PLANAR2_QD, duration=1.0, ramp=bad)
    assert info.value.parameter == "ramp"


# ----------------------------------------------------------------------------- max_step


def test_gravity_load_is_the_maximum_over_a_dense_grid(planar2):
    load = gravity_load(planar2)
    grid = np.linspace(-math.pi, math.pi, 301)
    dense = np.abs(np.array([planar2.mechanism.gravity(np.array([a, b])) for a in grid for b in grid])).max(axis=0)
    assert np.all(load.load >= dense * (1 - 1e-12))  # at least the grid's best ...
    assert np.all(load.load <= dense * (1 + 1e-3))  # ... and the grid's spacing away from it
    for i in range(planar2.n):
        assert abs(planar2.mechanism.gravity(load.where[i])[i]) == pytest.approx(load.load[i], rel=1e-12)


def test_max_step_is_the_step_whose_first_torque_meets_the_limit(ur5, g_ur5):
    """At t = 0 the law gives kp_i s_i + G_i(q0): from the box's worst posture (where
    |G_i| is largest, the step along G's sign) a step of max_step reaches the limit, 1 %
    more exceeds it (the simulated run's first torque sample)."""
    load = gravity_load(ur5)
    steps = max_step(ur5, g_ur5, load=load)
    limits = effort_limits(ur5)
    np.testing.assert_allclose(g_ur5.kp * steps + load.load, limits, rtol=1e-12)
    i = 1  # the shoulder: the largest gravity load
    q0 = load.where[i]
    sign = np.sign(ur5.mechanism.gravity(q0)[i])
    for factor, within in ((0.99, True), (1.01, False)):
        qd = q0.copy()
        qd[i] += sign * factor * steps[i]
        run = simulate(ur5, g_ur5, qd=qd, q0=q0, duration=0.01)
        assert bool(abs(run.tau[0, i]) <= limits[i]) == within


def test_max_step_is_inf_where_unlimited_and_zero_where_gravity_alone_exceeds(ur5, g_ur5):
    load = gravity_load(ur5)
    steps = max_step(ur5, g_ur5, effort_limit=[0, 10, 150, 28, 28, 28], load=load)
    assert steps[0] == np.inf and steps[1] == 0.0  # shoulder: G up to 59 N m > 10
    assert 0 < steps[2] < np.inf


# ----------------------------------------------------------------------------- shortest ramp


@pytest.fixture(scope="module")
def ur5_search(ur5, g_ur5):
    return shortest_ramp(ur5, g_ur5, qd=UR5_QD, duration=3.0)


def test_shortest_ramp_fits_and_one_percent_less_does_not(ur5, g_ur5, ur5_search):
    s = ur5_search
    limits = effort_limits(ur5)
    assert 0 < s.duration < 3.0 and s.lower is not None
    assert s.duration - s.lower <= 0.01 * s.duration
    at = evaluate(simulate(ur5, g_ur5, qd=UR5_QD, duration=3.0, ramp=s.duration)).peak_tau
    below = evaluate(simulate(ur5, g_ur5, qd=UR5_QD, duration=3.0, ramp=s.lower)).peak_tau
    np.testing.assert_allclose(at, s.peak_tau, rtol=1e-12)
    assert np.all(at <= limits) and not np.all(below <= limits)
    step = evaluate(simulate(ur5, g_ur5, qd=UR5_QD, duration=3.0)).peak_tau
    assert step[1] > 3 * limits[1]  # 486 N m against 150
    assert s.runs <= 16


def test_shortest_ramp_is_zero_when_the_step_fits(planar2, g2):
    s = shortest_ramp(planar2, g2, qd=PLANAR2_QD, duration=2.0)  # planar2's limits are 1000 N m
    assert s.duration == 0.0 and s.lower is None and s.runs == 1


def test_shortest_ramp_says_when_gravity_alone_exceeds_a_limit(ur5, g_ur5):
    with pytest.raises(InputError, match="gravity load alone exceeds the effort limit of shoulder_lift_joint") as info:
        shortest_ramp(ur5, g_ur5, qd=UR5_QD, effort_limit=[150, 40, 150, 28, 28, 28], duration=3.0)
    assert "no gain can hold that posture" in str(info.value) and info.value.joint == "shoulder_lift_joint"
    assert "\n" not in str(info.value)


def test_shortest_ramp_needs_a_limit(planar2, g2):
    with pytest.raises(InputError, match="no joint of planar2 has an effort limit"):
        shortest_ramp(planar2, g2, qd=PLANAR2_QD, effort_limit=[0, 0], duration=2.0)
