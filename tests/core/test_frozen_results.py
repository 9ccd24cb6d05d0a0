"""Results are frozen all the way down: their arrays are read-only and never alias an
array the caller still holds."""

from __future__ import annotations

import numpy as np
import pytest

from pdg_pin import compute_bounds, evaluate, load_robot, simulate, simulate_batch, tune
from pdg_pin.simulation.trajectory import Trajectory
from pdg_pin.tuning.gains import Gains


@pytest.fixture(scope="module")
def planar2():
    robot = load_robot("planar2")
    return robot, compute_bounds(robot, samples=256)


def test_inputs_are_copied(planar2):
    robot, bounds = planar2
    kp = np.array([3.5, 1.0])
    gains = tune(robot, 1, bounds=bounds, kp=kp)
    kp[0] = 100.0
    assert gains.kp.tolist() == [3.5, 1.0]
    manual_kp, manual_kd = np.array([3.5, 1.0]), np.array([3.0, 2.0])
    manual = Gains.manual(manual_kp, manual_kd, robot.joint_names)
    manual_kp[:], manual_kd[:] = 0.0, 0.0
    assert manual.kp.tolist() == [3.5, 1.0] and manual.kd.tolist() == [3.0, 2.0]
    qd, q0 = np.array([1.0, 0.5]), np.array([0.1, 0.0])
    traj = simulate(robot, gains, qd=qd, q0=q0, duration=0.5)
    before = evaluate(traj).l2_error
    qd[:], q0[:] = 0.0, 0.0
    assert traj.qd.tolist() == [1.0, 0.5] and traj.q0.tolist() == [0.1, 0.0]
    assert evaluate(traj).l2_error == before


def test_result_arrays_are_read_only(planar2):
    robot, bounds = planar2
    gains = tune(robot, 4, bounds=bounds)
    traj = simulate(robot, gains, qd=[1.0, 0.5], duration=0.2)
    batch = simulate_batch(robot, gains, qd=[1.0, 0.5], q0=[[0.0, 0.0], [0.2, 0.1]], duration=0.2)
    arrays = {
        "robot.lower": robot.lower,
        "bounds.k_gi": bounds.k_gi,
        "gains.kp": gains.kp,
        "traj.q": traj.q,
        "traj.tau": traj.tau,
        "batch[0].t": batch[0].t,
        "batch[1].tau": batch[1].tau,
        "metrics.peak_tau": evaluate(traj).peak_tau,
    }
    for name, array in arrays.items():
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 0.0
        assert not array.flags.writeable, name


def test_a_callers_arrays_stay_writable():
    """Constructing a result marks a view read-only, not the caller's array."""
    t = np.linspace(0.0, 1.0, 5)
    x = np.zeros((5, 1))
    traj = Trajectory(
        t=t,
        q=x,
        qdot=x,
        tau=x,
        x=x,
        qd=np.zeros(1),
        q0=np.zeros(1),
        continuous=np.zeros(1, bool),
        joint_names=("j",),
        robot="r",
        dt=0.25,
        scheme="exact",
    )
    x[0, 0] = 1.0
    assert traj.q[0, 0] == 1.0  # the caller chose to share it
    assert not traj.q.flags.writeable
