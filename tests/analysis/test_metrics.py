"""Metrics on hand-made trajectories whose indexes are known in closed form."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from pdg_pin.analysis.metrics import SETTLING_BAND, evaluate
from pdg_pin.exceptions import InputError
from pdg_pin.simulation.trajectory import Trajectory

#: Sample step of the hand-made trajectories [s]: the trapezoid rule's error is
#: O(dt^2 / tau^2) ~ 1e-8 relative for the time constants used here.
DT = 1e-4
#: Tolerance on integrals by the trapezoid rule at DT (well above its 1e-8 error).
QUADRATURE = 1e-6


def _trajectory(t, x, qd, tau=None):
    x = np.asarray(x, float).reshape(t.size, -1)
    n = x.shape[1]
    tau = np.zeros_like(x) if tau is None else np.asarray(tau, float).reshape(t.size, -1)
    return Trajectory(
        t=t,
        q=x.copy(),
        qdot=np.gradient(x, t, axis=0),
        tau=tau,
        x=x,
        qd=np.asarray(qd, float),
        q0=x[0].copy(),
        continuous=np.zeros(n, bool),
        joint_names=tuple(f"j{i}" for i in range(n)),
        robot="hand-made",
        dt=float(t[1] - t[0]),
        scheme="exact",
    )


def test_pure_exponential():
    """x = qd (1 - exp(-t/T)): L2^2 = qd^2 T / (2 tf) (1 - exp(-2 tf / T)), no overshoot,
    settling at T ln(1 / 0.02)."""
    time_constant, tf, qd = 0.5, 5.0, 1.2
    t = np.arange(0.0, tf + DT / 2, DT)
    traj = _trajectory(t, qd * (1 - np.exp(-t / time_constant)), [qd])
    m = evaluate(traj, np.array([qd]))
    l2 = qd * math.sqrt(time_constant / (2 * tf) * (1 - math.exp(-2 * tf / time_constant)))
    assert m.l2_error == pytest.approx(l2, rel=QUADRATURE)
    assert m.overshoot_percent == (0.0,)
    assert m.settling_time[0] == pytest.approx(time_constant * math.log(1 / SETTLING_BAND), abs=DT)
    assert m.final_error == pytest.approx(qd * math.exp(-tf / time_constant))


def test_underdamped_step_overshoot():
    """Second-order step response: overshoot = 100 exp(-zeta pi / sqrt(1 - zeta^2)) at
    t = pi / omega_d; a joint without a step has no overshoot or settling time (None)."""
    zeta, omega, tf = 0.3, 4.0, 15.0
    t = np.arange(0.0, tf + DT / 2, DT)
    wd = omega * math.sqrt(1 - zeta**2)
    response = 1 - np.exp(-zeta * omega * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))
    start, step = 0.2, -0.7  # a downward step from 0.2 to -0.5
    x = np.column_stack([start + step * response, 0.1 * np.sin(t) * np.exp(-t)])
    m = evaluate(_trajectory(t, x, [start + step, 0.0]))
    expected = 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    assert m.overshoot_percent[0] == pytest.approx(expected, rel=1e-6)
    assert m.overshoot_percent[1] is None and m.settling_time[1] is None
    # settling: the last time the envelope-bounded error leaves the 2 % band
    err = np.abs(x[:, 0] - (start + step))
    last_out = t[np.flatnonzero(err > SETTLING_BAND * abs(step))[-1]]
    assert m.settling_time[0] == pytest.approx(last_out + DT, abs=1e-12)
    envelope_bound = -math.log(SETTLING_BAND * math.sqrt(1 - zeta**2)) / (zeta * omega)
    assert m.settling_time[0] <= envelope_bound


def test_torque_norms():
    """tau = (A sin(w t), A cos(w t)): ||tau|| = A constant; a single joint A sin over whole
    periods: RMS A / sqrt 2, mean 2A / pi, peak A."""
    amplitude, omega = 3.0, 2 * math.pi
    t = np.arange(0.0, 4.0 + DT / 2, DT)
    x = np.zeros((t.size, 2))
    both = _trajectory(
        t, x, [0.0, 0.0], np.column_stack([amplitude * np.sin(omega * t), amplitude * np.cos(omega * t)])
    )
    m = evaluate(both)
    assert m.tau_rms == pytest.approx(amplitude, rel=QUADRATURE)
    assert m.tau_mean == pytest.approx(amplitude, rel=QUADRATURE)
    np.testing.assert_allclose(m.peak_tau, [amplitude, amplitude], rtol=1e-8)
    one = evaluate(_trajectory(t, x[:, :1], [0.0], amplitude * np.sin(omega * t)))
    assert one.tau_rms == pytest.approx(amplitude / math.sqrt(2), rel=QUADRATURE)
    assert one.tau_mean == pytest.approx(2 * amplitude / math.pi, rel=QUADRATURE)
    assert one.l2_error == 0.0 and one.overshoot_percent == (None,)


def test_never_settling_joint_has_no_settling_time():
    t = np.arange(0.0, 1.0 + DT / 2, DT)
    m = evaluate(_trajectory(t, 0.5 * t, [1.0]))  # reaches only half the step
    assert m.settling_time == (None,)
    assert m.overshoot_percent == (0.0,)
    assert m.to_dict()["settling_time"] == [None]


def test_continuous_joint_error_wraps():
    t = np.arange(0.0, 1.0 + DT / 2, DT)
    x = np.full((t.size, 1), -math.pi + 0.05)
    traj = _trajectory(t, x, [math.pi - 0.05])
    traj = dataclasses.replace(traj, continuous=np.array([True]))
    assert evaluate(traj).final_error == pytest.approx(0.1)


@pytest.mark.parametrize(
    "qd,match", [([1.0, 1.0], "shape"), ([[1.0]], "shape"), ([math.nan], "NaN"), (["one"], "numbers")]
)
def test_a_bad_set_point_is_refused(qd, match):
    """No silent broadcast of a wrong-length qd, no NaN metrics."""
    t = np.arange(0.0, 1.0 + DT / 2, DT)
    with pytest.raises(InputError, match=match):
        evaluate(_trajectory(t, np.zeros(t.size), [1.0]), qd)
