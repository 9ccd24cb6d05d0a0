"""The simulator against a slow, obviously-correct twin (DOP853) and closed-form facts."""

from __future__ import annotations

import dataclasses
import math
import pickle
import warnings

import numpy as np
import pinocchio as pin
import pytest
from _reference import CONTINUOUS_PENDULUM, reference_trajectory

from pdg_pin import SimulationDiverged, compute_bounds, load_robot, simulate, simulate_batch, tune
from pdg_pin.analysis.metrics import evaluate
from pdg_pin.exceptions import InputError, PdgWarning
from pdg_pin.paper import EXPERIMENTS
from pdg_pin.simulation.steppers import stepping_model
from pdg_pin.tuning.gains import Gains

#: The accuracy contract: metrics of the paper's runs within 0.5 % of the reference.
ACCURACY = 5e-3
#: DOP853 tolerances: moderate for speed, yet resolving 0.05 % on the metrics (checked:
#: tightening to rtol 1e-9 changes them by < 1e-5 relative).
REF_RTOL, REF_ATOL = 1e-7, 1e-9
#: RK4 at 1 kHz is within 1e-4 relative of the reference on these runs (measured < 4e-5).
RK4_ACCURACY = 1e-4
#: The convergence criterion: final error after 10 s.
CONVERGED = 1e-3  # [rad]
#: Two paths through floating point doing the same arithmetic in another order.
ROUNDING = 1e-9

_ROBOTS: dict = {}


def _robot(name: str, lock=()):
    key = (name, tuple(lock))
    if key not in _ROBOTS:
        robot = load_robot(name, lock=list(lock))
        _ROBOTS[key] = (robot, compute_bounds(robot))
    return _ROBOTS[key]


def _paper_gains(exp_name: str, method: int):
    exp = EXPERIMENTS[exp_name]
    robot, bounds = _robot(exp.robot)
    setup = next(s for s in exp.methods if s.method == method)
    return exp, robot, tune(robot, setup.rule, bounds=bounds)


PAPER_RUNS = [(e, m) for e in ("planar2", "planar6") for m in (1, 2, 3, 4)]


@pytest.mark.slow
@pytest.mark.parametrize("exp_name,method", PAPER_RUNS)
def test_paper_runs_match_dop853(exp_name, method):
    exp, robot, gains = _paper_gains(exp_name, method)
    ours = evaluate(simulate(robot, gains, qd=exp.qd, q0=exp.q0, duration=exp.duration))
    ref = evaluate(
        reference_trajectory(
            robot, gains, qd=exp.qd, q0=exp.q0, duration=exp.duration, dt=1e-3, rtol=REF_RTOL, atol=REF_ATOL
        )
    )
    for name in ("l2_error", "tau_rms", "tau_mean"):
        assert getattr(ours, name) == pytest.approx(getattr(ref, name), rel=ACCURACY), name


def test_rk4_matches_dop853_closely():
    exp, robot, gains = _paper_gains("planar6", 4)
    duration = 2.0  # the transient, where the error is made
    ours = evaluate(simulate(robot, gains, qd=exp.qd, q0=exp.q0, duration=duration, scheme="rk4"))
    ref = evaluate(
        reference_trajectory(robot, gains, qd=exp.qd, q0=exp.q0, duration=duration, dt=1e-3, rtol=1e-9, atol=1e-11)
    )
    assert ours.l2_error == pytest.approx(ref.l2_error, rel=RK4_ACCURACY)
    assert ours.tau_rms == pytest.approx(ref.tau_rms, rel=RK4_ACCURACY)


def test_stepping_model_aba_is_the_implicit_damping_solve():
    """ABA of the scaled model = dt^2 (M + dt Kd)^-1 (tau - C v) with v = w / dt."""
    robot, _ = _robot("planar6")
    rng = np.random.default_rng(1)
    dt, kd = 1e-3, rng.uniform(1, 50, robot.n)
    q, v, tau = rng.uniform(-1, 1, robot.n), rng.uniform(-2, 2, robot.n), rng.uniform(-5, 5, robot.n)
    scaled = stepping_model(robot.model, dt, kd, gravity=True)
    dw = pin.aba(scaled, scaled.createData(), q, v * dt, tau)
    data = robot.model.createData()
    mass = pin.crba(robot.model, data, q)
    mass = np.triu(mass) + np.triu(mass, 1).T
    h = pin.nonLinearEffects(robot.model, data, q, v)  # C v + G
    expected = dt**2 * np.linalg.solve(mass + np.diag(dt * kd), tau - h)
    np.testing.assert_allclose(dw, expected, rtol=1e-10, atol=1e-16)


def test_fast_path_equals_general_path():
    """G cancelling (gravity-free fast loop) vs the controller's G from an equal model copy
    (general loop with gravity): the same closed loop."""
    exp, robot, gains = _paper_gains("planar6", 3)
    fast = simulate(robot, gains, qd=exp.qd, duration=1.0)
    general = simulate(robot, gains, qd=exp.qd, duration=1.0, gravity_model=robot.model.copy())
    np.testing.assert_allclose(fast.q, general.q, atol=ROUNDING)
    np.testing.assert_allclose(fast.tau, general.tau, atol=ROUNDING * 1e3)  # torques ~ 1e2 N m


def test_payload_error_leaves_the_predicted_offset():
    """A controller G from a model 20 % lighter settles where Kp e = G_plant(q) - G_c(q)."""
    exp, robot, gains = _paper_gains("planar2", 4)
    light = robot.model.copy()
    for i in range(1, light.njoints):
        light.inertias[i] = pin.Inertia(
            0.8 * light.inertias[i].mass, light.inertias[i].lever, light.inertias[i].inertia
        )
    traj = simulate(robot, gains, qd=exp.qd, duration=30.0, gravity_model=light)
    q_end = traj.q[-1]
    g_plant = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q_end)
    g_ctrl = pin.computeGeneralizedGravity(light, light.createData(), q_end)
    offset = traj.error()[-1]
    assert np.linalg.norm(offset) > 10 * CONVERGED  # the error is real ...
    np.testing.assert_allclose(gains.kp * offset, g_plant - g_ctrl, rtol=1e-4, atol=1e-7)  # ... and predicted


def test_batch_equals_single_runs():
    robot, bounds = _robot("ur5")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)  # the bandwidth floor on ur5's wrist
        gains = tune(robot, 4, bounds=bounds)
    other = Gains.manual(gains.kp * 1.5, gains.kd * 1.5, robot.joint_names)
    rng = np.random.default_rng(2)
    q0 = rng.uniform(-1, 1, (3, robot.n))
    qd = rng.uniform(-1, 1, robot.n)
    batch = simulate_batch(robot, [gains, other, gains], qd=qd, q0=q0, duration=0.5, num_threads=2)
    for b, g in enumerate([gains, other, gains]):
        single = simulate(robot, g, qd=qd, q0=q0[b], duration=0.5)
        np.testing.assert_allclose(batch[b].q, single.q, atol=ROUNDING)
        np.testing.assert_allclose(batch[b].tau, single.tau, atol=ROUNDING * 1e3)


@pytest.mark.parametrize("name,lock", [("ur5", ()), ("panda", ("panda_finger_joint1", "panda_finger_joint2"))])
@pytest.mark.parametrize("method", [3, 4])
def test_methods_3_4_converge_on_real_arms(name, lock, method):
    robot, bounds = _robot(name, lock)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)  # the bandwidth floor on wrist joints
        gains = tune(robot, method, bounds=bounds)
    rng = np.random.default_rng(3)
    low, high = np.maximum(robot.lower, -math.pi), np.minimum(robot.upper, math.pi)
    span = high - low
    starts = low + span * rng.uniform(0.1, 0.9, (3, robot.n))
    target = low + span * rng.uniform(0.1, 0.9, robot.n)
    for traj in simulate_batch(robot, gains, qd=target, q0=starts, duration=10.0):
        assert evaluate(traj).final_error < CONVERGED


def test_unstable_setup_raises_with_time_and_suggestion():
    exp, robot, _ = _paper_gains("planar2", 4)
    stiff = Gains.manual([4e4, 4e4], [1.0, 1.0], robot.joint_names)
    with pytest.warns(PdgWarning, match="stability region"):
        with pytest.raises(SimulationDiverged) as info:
            simulate(robot, stiff, qd=exp.qd, dt=1e-2, duration=5.0)
    assert 0 < info.value.time < 5.0
    assert info.value.suggested_dt is not None and info.value.suggested_dt < 1e-2
    # the suggestion works
    with warnings.catch_warnings():
        warnings.simplefilter("error", PdgWarning)
        traj = simulate(robot, stiff, qd=exp.qd, dt=info.value.suggested_dt, duration=0.5)
    assert np.isfinite(traj.q).all()


def test_implicit_damping_survives_what_rk4_cannot():
    """Huge Kd (eq. 29 style) at 1 kHz: explicit RK4 is warned about and diverges, the
    default scheme (damping implicit) stays finite."""
    exp, robot, _ = _paper_gains("planar2", 1)
    damped = Gains.manual([3.5, 1.0], [300.0, 300.0], robot.joint_names)
    with pytest.warns(PdgWarning, match="Kd"):
        with pytest.raises(SimulationDiverged):
            simulate(robot, damped, qd=exp.qd, duration=2.0, scheme="rk4")
    traj = simulate(robot, damped, qd=exp.qd, duration=2.0)
    assert np.isfinite(traj.q).all() and np.isfinite(traj.tau).all()


def test_bad_inputs_are_input_errors():
    exp, robot, gains = _paper_gains("planar2", 3)
    with pytest.raises(InputError, match="qd"):
        simulate(robot, gains, qd=[1.0])
    with pytest.raises(InputError, match="dt"):
        simulate(robot, gains, qd=exp.qd, dt=0.0)
    with pytest.raises(InputError, match="scheme"):
        simulate(robot, gains, qd=exp.qd, scheme="euler")
    with pytest.raises(InputError, match="gravity_model"):
        simulate(robot, gains, qd=exp.qd, gravity_model=_robot("planar6")[0])


def test_continuous_joint_takes_the_short_way_round(tmp_path):
    """From -pi + 0.1 to pi - 0.1 the error is -0.2 rad through pi, not 2 pi - 0.2."""
    path = tmp_path / "pendulum.urdf"
    path.write_text(CONTINUOUS_PENDULUM)
    robot = load_robot(path)
    assert robot.nq == 2 and robot.n == 1
    gains = Gains.manual([20.0], [5.0], robot.joint_names)
    traj = simulate(robot, gains, qd=[math.pi - 0.1], q0=[-math.pi + 0.1], duration=5.0)
    assert traj.error()[0, 0] == pytest.approx(-0.2)
    assert np.abs(traj.error()[:, 0]).max() <= 0.2 + 1e-9  # never the long way
    assert evaluate(traj).final_error < CONVERGED


def test_batch_names_the_diverged_rollout():
    """Rollouts are stepped grouped by Kd (here 0, 2 then 1): the report names the caller's index."""
    exp, robot, gains = _paper_gains("planar2", 4)
    stiff = Gains.manual([4e4, 4e4], [1.0, 1.0], robot.joint_names)
    with pytest.raises(SimulationDiverged, match="rollout 1"):
        simulate_batch(robot, [gains, stiff, gains], qd=exp.qd, dt=1e-2, duration=3.0, check_stability=False)


def test_batch_with_continuous_joints_equals_single_runs(tmp_path):
    """The batch's pin.difference / pin.integrate path (nq != nv) against simulate."""
    path = tmp_path / "pendulum.urdf"
    path.write_text(CONTINUOUS_PENDULUM)
    robot = load_robot(path)
    gains = [Gains.manual([20.0], [5.0], robot.joint_names), Gains.manual([30.0], [4.0], robot.joint_names)]
    starts = [[-math.pi + 0.1], [1.0]]
    batch = simulate_batch(robot, gains, qd=[math.pi - 0.1], q0=starts, duration=1.0)
    for b in range(2):
        single = simulate(robot, gains[b], qd=[math.pi - 0.1], q0=starts[b], duration=1.0)
        np.testing.assert_allclose(batch[b].q, single.q, atol=ROUNDING)
        np.testing.assert_allclose(batch[b].x, single.x, atol=ROUNDING)
        np.testing.assert_allclose(batch[b].tau, single.tau, atol=ROUNDING * 1e3)


def _law(robot_model, gravity_model, gains, traj):
    """tau = Kp (qd - x) - Kd qdot + G_c(q) at every recorded sample, written out again."""
    data = gravity_model.createData()
    gravity = np.array([pin.computeGeneralizedGravity(gravity_model, data, q) for q in traj.q])
    return gains.kp * traj.error() - gains.kd * traj.qdot + gravity


def test_torque_trace_is_the_law_of_the_models_at_simulation_time():
    """Trajectory.tau is computed on first read, from the models as they were when the
    run was made: changing the controller's model afterwards changes nothing."""
    exp, robot, gains = _paper_gains("planar2", 4)
    light = robot.model.copy()
    traj = simulate(robot, gains, qd=exp.qd, duration=1.0, gravity_model=light)
    batch = simulate_batch(robot, gains, qd=exp.qd, q0=[[0.0, 0.0], [0.3, -0.2]], duration=1.0)
    expected = _law(robot.model, light, gains, traj)
    for i in range(1, light.njoints):  # after the run, before the first read
        light.inertias[i] = pin.Inertia(
            0.5 * light.inertias[i].mass, light.inertias[i].lever, light.inertias[i].inertia
        )
    np.testing.assert_allclose(traj.tau, expected, atol=1e-12)
    assert traj.tau is traj.tau  # computed once, then kept
    for run in batch:
        np.testing.assert_allclose(run.tau, _law(robot.model, robot.model, gains, run), atol=1e-12)
    copy = pickle.loads(pickle.dumps(batch[1]))
    np.testing.assert_array_equal(copy.tau, batch[1].tau)
    assert not (copy.q.flags.writeable or copy.tau.flags.writeable)  # frozen after unpickling too
    assert np.shares_memory(copy.x, copy.q)  # x is q's array (no continuous joint), stored once
    with pytest.raises(dataclasses.FrozenInstanceError):
        traj.tau = expected


def test_bad_batch_and_gain_inputs_are_input_errors():
    """Each is one InputError naming the argument, never a numpy/Boost exception."""
    exp, robot, gains = _paper_gains("planar2", 4)
    other_robot = _robot("planar6")[0]
    six = tune(other_robot, 4, bounds=_robot("planar6")[1])
    cases = [
        (dict(qd=[[1.0, 1.0], [0.5]]), "qd"),  # ragged
        (dict(qd=np.ones((2, 2, 1))), "qd has shape"),
        (dict(qd=np.zeros((0, 2))), "qd has shape"),
        (dict(qd=exp.qd, num_threads=-1), "num_threads"),
        (dict(qd=exp.qd, num_threads=1.5), "num_threads"),
        (dict(qd=exp.qd, q0=np.zeros((3, 2)), gains=[gains, gains]), "2 gains for a batch of 3"),
        (dict(qd=exp.qd, gains=[]), "empty"),
        (dict(qd=exp.qd, gains={"kp": [1, 1]}), "gains must be a Gains"),
        (dict(qd=exp.qd, gains=Gains.manual([1.0, 1.0], [1.0, 1.0], ["a", "b"])), "the gains are for joints"),
        (dict(qd=exp.qd, gains=six), "the gains are for joints"),
    ]
    for kwargs, match in cases:
        g = kwargs.pop("gains", gains)
        with pytest.raises(InputError, match=match):
            simulate_batch(robot, g, duration=0.1, **kwargs)
    with pytest.raises(InputError, match="gains must be a Gains"):
        simulate(robot, {"kp": [1, 1], "kd": [1, 1]}, qd=exp.qd)
    with pytest.raises(InputError, match="kp must be positive"):  # refused when the gains are made
        Gains.manual([-1.0, -1.0], [1.0, 1.0], robot.joint_names)
    with pytest.raises(InputError, match="kd must be positive"):
        Gains.manual([1.0, 1.0], [0.0, 1.0], robot.joint_names)
    # an array of Gains is a sequence like any other
    runs = simulate_batch(robot, np.array([gains, gains], dtype=object), qd=exp.qd, duration=0.1)
    assert len(runs) == 2


def test_a_legal_far_target_is_not_taken_for_divergence():
    """Targets up to validation.MAX_COORDINATE are accepted; reaching one is no explosion."""
    _exp, robot, _ = _paper_gains("planar2", 4)
    gains = Gains.manual([50.0, 50.0], [20.0, 20.0], robot.joint_names)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)  # outside planar2's joint limits
        single = simulate(robot, gains, qd=[2e4, 0.0], q0=[2e4 - 0.5, 0.0], duration=1.0)
        (batch,) = simulate_batch(robot, gains, qd=[2e4, 0.0], q0=[2e4 - 0.5, 0.0], duration=1.0)
    for traj in (single, batch):
        assert abs(traj.x[-1, 0] - 2e4) < 0.1  # from 0.5 away: it converges, it does not "diverge"


@pytest.fixture
def workers_for_any_size(monkeypatch):
    """simulate_batch forks its worker processes however short the batch."""
    import pdg_pin.simulation.rollouts

    monkeypatch.setattr(pdg_pin.simulation.rollouts, "MIN_SHARE", 1)
    return pdg_pin.simulation.rollouts


def _ur5_gains():
    robot, bounds = _robot("ur5")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)  # the bandwidth floor on ur5's wrist
        return robot, tune(robot, 4, bounds=bounds)


def test_batch_results_do_not_depend_on_the_processes(workers_for_any_size, monkeypatch):
    """1, 2 and 3 processes (shares cutting through the two Kd groups), and no fork at
    all, give bitwise the same rollouts, equal to single runs; progress counts every step."""
    robot, gains = _ur5_gains()
    other = Gains.manual(gains.kp * 1.5, gains.kd * 1.5, robot.joint_names)
    rng = np.random.default_rng(5)
    starts, target = rng.uniform(-1, 1, (7, robot.n)), rng.uniform(-1, 1, robot.n)
    gain_list = [gains, other, gains, other, other, gains, gains]
    # An OpenMP team of 2 threads in this process first (a torque trace's rneaInParallel):
    # workers forked after it must still step (libgomp's pool does not survive a fork).
    _ = simulate_batch(robot, gains, qd=target, duration=0.01, num_threads=2)[0].tau
    runs, reports = {}, {}
    for threads in (1, 2, 3):
        steps: list[int] = []
        runs[threads] = simulate_batch(
            robot, gain_list, qd=target, q0=starts, duration=0.6, num_threads=threads, progress=steps.append
        )
        reports[threads] = steps
    monkeypatch.setattr(workers_for_any_size, "_MAX_MAPS", 2)  # the workers' 4 or 5 rollouts in one map
    runs["one map"] = simulate_batch(robot, gain_list, qd=target, q0=starts, duration=0.6, num_threads=3)
    monkeypatch.setattr(workers_for_any_size, "_FORK", None)
    runs["no fork"] = simulate_batch(robot, gain_list, qd=target, q0=starts, duration=0.6, num_threads=3)
    for key in (2, 3, "one map", "no fork"):
        for a, b in zip(runs[1], runs[key]):
            np.testing.assert_array_equal(a.q, b.q)
            np.testing.assert_array_equal(a.qdot, b.qdot)
        for run in runs[key]:  # the workers' rollouts too: each its own memory, read-only
            assert run is runs[key][0] or not np.shares_memory(run.q, runs[key][0].q)
            for array in (run.q, run.qdot):
                assert array.base.size == array.size
                with pytest.raises(ValueError):
                    array.setflags(write=True)
    for threads in (1, 2, 3):
        assert sum(reports[threads]) == 600 and all(n > 0 for n in reports[threads])
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(runs[3][-1])).q, runs[1][-1].q)  # a worker's rollout
    for b in (1, 6):
        single = simulate(robot, gain_list[b], qd=target, q0=starts[b], duration=0.6)
        np.testing.assert_allclose(runs[3][b].q, single.q, atol=ROUNDING)
        np.testing.assert_allclose(runs[3][b].qdot, single.qdot, atol=ROUNDING * 1e3)  # qdot = w / dt


@pytest.mark.parametrize("unstable", [0, 2])
def test_batch_names_the_rollout_that_diverged_first_in_any_process(workers_for_any_size, unstable):
    """The diverged rollout in the caller's share (0) or a worker's (2 of 3, one share each),
    while the other shares run stable rollouts to the end or stop early."""
    exp, robot, gains = _paper_gains("planar2", 4)
    stiff = Gains.manual([4e4, 4e4], [1.0, 1.0], robot.joint_names)
    gain_list = [stiff if b == unstable else gains for b in range(3)]
    with pytest.raises(SimulationDiverged, match=f"rollout {unstable}") as info:
        simulate_batch(robot, gain_list, qd=exp.qd, dt=1e-2, duration=3.0, check_stability=False, num_threads=3)
    with pytest.raises(SimulationDiverged) as alone:
        simulate(robot, stiff, qd=exp.qd, dt=1e-2, duration=3.0, check_stability=False)
    assert info.value.time == alone.value.time  # the same first diverged step as the single run


def _batch_in_a_pool_worker(robot, gains, qd):
    return simulate_batch(robot, gains, qd=qd, q0=np.zeros((2, 2)), duration=0.1, num_threads=2)[1].q


def test_a_daemonic_process_runs_its_batch_alone(workers_for_any_size):
    """A multiprocessing pool's worker may not have children: the batch runs in it alone."""
    import multiprocessing

    exp, robot, gains = _paper_gains("planar2", 4)
    expected = simulate_batch(robot, gains, qd=exp.qd, q0=np.zeros((2, 2)), duration=0.1, num_threads=2)[1].q
    with multiprocessing.get_context("fork").Pool(1) as pool:  # its workers are daemonic
        got = pool.apply(_batch_in_a_pool_worker, (robot, gains, exp.qd))
    np.testing.assert_array_equal(got, expected)


def test_a_failed_worker_process_is_an_error(workers_for_any_size, monkeypatch):
    def broken(*args):
        raise MemoryError("made up")

    monkeypatch.setattr(workers_for_any_size, "_work", broken)
    exp, robot, gains = _paper_gains("planar2", 4)
    with pytest.raises(RuntimeError, match="worker process failed"):
        simulate_batch(robot, gains, qd=exp.qd, q0=np.zeros((2, 2)), duration=0.1, num_threads=2)


def test_batch_rollouts_own_their_memory_and_take_scalars_on_one_joint(tmp_path):
    """Keeping one rollout of a batch does not keep the batch; a 1-DOF robot takes qd = 0.5."""
    path = tmp_path / "pendulum.urdf"
    path.write_text(
        CONTINUOUS_PENDULUM.replace('type="continuous"', 'type="revolute"').replace(
            '<limit effort="50" velocity="10"/>', '<limit lower="-3" upper="3" effort="50" velocity="10"/>'
        )
    )
    robot = load_robot(path)
    gains = Gains.manual([20.0], [5.0], robot.joint_names)
    runs = simulate_batch(robot, gains, qd=0.5, q0=[[0.0], [0.2], [0.4]], duration=0.2)
    single = simulate(robot, gains, qd=0.5, q0=[0.4], duration=0.2)
    np.testing.assert_allclose(runs[2].q, single.q, atol=ROUNDING)
    for run in runs:
        assert run.q.base is None or run.q.base.size == run.q.size  # its own (N, nq) block
        assert not np.shares_memory(run.q, runs[0].q) or run is runs[0]
        with pytest.raises(ValueError):
            run.q.setflags(write=True)  # read-only all the way down


def test_a_monitor_ends_the_run_and_sees_the_applied_torque():
    """The run a monitor ends is the full run's first samples, bitwise; the monitor is
    shown the torque the trajectory records at each control instant."""
    import pdg_pin
    from pdg_pin.simulation.driver import CHECK_EVERY

    robot = pdg_pin.load_robot("planar2")
    gains = pdg_pin.tune(robot, 4)
    task = {"qd": (1.0, 0.5), "duration": 1.0, "dt": 5e-4, "control_period": 5e-3, "ramp": 0.2}
    full = pdg_pin.simulate(robot, gains, **task)
    seen = []

    def monitor(samples):
        seen.append(samples)
        return len(seen) == 3

    cut = pdg_pin.simulate(robot, gains, monitor=monitor, **task)
    assert cut.steps == 3 * CHECK_EVERY
    assert np.array_equal(cut.q, full.q[: cut.steps + 1]) and np.array_equal(cut.qdot, full.qdot[: cut.steps + 1])
    times = np.concatenate([s.t for s in seen])
    rows = np.round(times / task["dt"]).astype(int)
    assert np.array_equal(rows, np.arange(0, cut.steps + 1, 10))  # every control instant, once
    np.testing.assert_allclose(np.concatenate([s.tau for s in seen]), full.tau[rows], rtol=1e-12, atol=1e-12)


def test_the_in_place_zero_order_hold_is_the_general_loop_bitwise(monkeypatch):
    import pdg_pin
    from pdg_pin.simulation import steppers

    robot = pdg_pin.load_robot("ur5")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", pdg_pin.PdgWarning)
        gains = pdg_pin.tune(robot, 4)
    task = {"qd": (0.5, -1.0, 1.2, 0.0, 0.5, 0.0), "duration": 0.3, "dt": 2e-4, "control_period": 4e-3, "ramp": 0.1}
    fast = pdg_pin.simulate(robot, gains, **task)
    monkeypatch.setattr(steppers, "is_vector_space", lambda model: False)
    general = pdg_pin.simulate(robot, gains, **task)
    assert np.array_equal(fast.q, general.q) and np.array_equal(fast.qdot, general.qdot)
