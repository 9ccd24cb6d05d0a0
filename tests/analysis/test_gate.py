"""pdg_pin.check: every check of a set of gains, each of them failing
once, the sufficient set named, and the certificate superseding the best-found estimate."""

from __future__ import annotations

import dataclasses
import math
import warnings
from types import SimpleNamespace

import numpy as np
import pytest

from pdg_pin import Gains, Manual, PdgWarning, check, tune
from pdg_pin.analysis.gate import EQ21, EQ27, EQ28, EQ33_BEST, EQ33_CERTIFIED, EQ38, PERIOD, STABILITY_SETS, TORQUE
from pdg_pin.drives.control_rate import max_control_period
from pdg_pin.tuning.rules import positivity

PLANAR2_QD = (math.pi / 3, math.pi / 4)
UR5_QD = (0.5, -1.0, 1.2, 0.0, 0.5, 0.0)


def _certified(bounds, factor):
    """The bounds with a stand-in certified k_gi_upper = factor * k_gi: it puts the certified
    bound exactly where a test needs it relative to kp (the real certificate,
    compute_bounds(robot, certify=True), is tested in tests/bounds/test_certify.py and used in
    test_a_real_certificate_shows_stability below); the check reads only the attributes."""
    fields = {f.name: getattr(bounds, f.name) for f in dataclasses.fields(bounds)}
    fields.update(k_gi_upper=np.asarray(bounds.k_gi) * factor, k_g_upper=float(bounds.k_g) * factor)
    return SimpleNamespace(**fields)


def _holds(report):
    return {c.name: c.holds for c in report.checks}


def test_method4_on_planar2_passes_through_the_best_found_set(planar2, b2):
    gains = tune(planar2, 4, bounds=b2)
    report = check(planar2, gains, bounds=b2, qd=PLANAR2_QD, control_period=0.01)
    holds = _holds(report)
    assert holds[EQ21] and holds[EQ33_BEST] and holds[EQ38] and holds[TORQUE] and holds[PERIOD]
    assert holds[EQ33_CERTIFIED] is None  # no certificate in these bounds: "not computed"
    assert "not computed" in report[EQ33_CERTIFIED].detail
    assert report.stability_shown_by == "eqs. 33-35 + 38 (best-found k_gi)" and report.passed
    c = report[EQ33_BEST]
    assert c.value == pytest.approx(np.min(gains.kp - b2.k_gi)) and c.limit == 0.0


def test_the_values_and_limits_are_the_inequalities_sides(planar2, b2):
    gains = tune(planar2, 2, kd=[3.0, 2.0], bounds=b2)  # Table 3's Method 2
    report = check(planar2, gains, bounds=b2)
    c27, c28 = report[EQ27], report[EQ28]
    assert c27.value == pytest.approx(2.0)
    assert c27.limit == pytest.approx(math.sqrt(2.0) * (0.5 + b2.k_c + 3 * b2.beta))
    assert c28.value == pytest.approx(2.0) and c28.limit == pytest.approx(2.0)  # kp = kd^2 / 2: equality holds
    assert report.stability_shown_by == "eqs. 27-28"  # the paper: Method 2's gains satisfy (27) and (28)


def test_a_task_check_not_computed_fails_the_report_and_names_what_computes_it(planar2, b2):
    """Stability is shown, but without qd and control_period the drives were not checked:
    the report does not pass (a deployment gate must not pass on what it did not check)."""
    gains = tune(planar2, 2, kd=[3.0, 2.0], bounds=b2)
    report = check(planar2, gains, bounds=b2)
    assert report.stability_shown_by == "eqs. 27-28" and not report.passed
    assert report[TORQUE].holds is None and report[TORQUE].needs == "qd"
    assert report[PERIOD].holds is None and report[PERIOD].needs == "control_period"
    assert report[TORQUE].detail.endswith("give qd") and report[PERIOD].detail.endswith("give control_period")
    no_period = check(planar2, gains, bounds=b2, qd=PLANAR2_QD, duration=2.0)
    assert no_period[TORQUE].holds and no_period[TORQUE].needs is None and not no_period.passed
    both = check(planar2, gains, bounds=b2, qd=PLANAR2_QD, duration=2.0, control_period=0.002)  # limit 2.35 ms
    assert both[PERIOD].holds and both.passed


def test_a_joint_without_an_effort_limit_is_unlimited_and_holds(planar2, b2):
    """0 is "no limit": that joint's ratio is 0 (it holds), the others are still checked,
    and a robot with no limit at all passes the torque check rather than skipping it."""
    gains = tune(planar2, 4, bounds=b2)
    task = {"bounds": b2, "qd": PLANAR2_QD, "duration": 2.0, "control_period": 0.01}
    second = planar2.joint_names[1]
    one = check(planar2, gains, effort_limit=[0.0, 1000.0], **task)
    assert one[TORQUE].holds is True and second in one[TORQUE].detail and 0 < one[TORQUE].value < 1
    tiny = check(planar2, gains, effort_limit=[0.0, 1e-6], **task)
    assert tiny[TORQUE].holds is False and second in tiny[TORQUE].detail and not tiny.passed
    none = check(planar2, gains, effort_limit=[0.0, 0.0], **task)
    assert none[TORQUE].holds is True and none[TORQUE].value == 0.0 and none[TORQUE].needs is None
    assert "unlimited" in none[TORQUE].detail and none.passed


def test_eq21_fails_on_a_zero_gain_and_the_task_is_not_run(planar2, b2):
    kp, kd = np.array([4.0, 1.0]), np.array([1.0, 0.0])
    gains = Gains(kp, kd, Manual([4.0, 1.0], [1.0, 1.0]), (positivity(kp, kd),), planar2.joint_names)
    report = check(planar2, gains, bounds=b2, qd=PLANAR2_QD, control_period=0.01)
    assert report[EQ21].holds is False and report[EQ21].value == 0.0
    assert report[TORQUE].holds is None and report[PERIOD].holds is None
    assert report.stability_shown_by is None and not report.passed


def test_eq27_fails_for_method4(planar2, b2):
    report = check(planar2, tune(planar2, 4, bounds=b2), bounds=b2)
    assert report[EQ27].holds is False and report[EQ27].value < report[EQ27].limit


def test_eq28_fails_for_method1_eq29_on_planar6(planar6, b6):
    """planar6's 1/2 + k_c + 3 beta is ~190: eq. 29 meets 27 with a kd far too large for 28."""
    report = check(planar6, tune(planar6, 1, kp=[450, 300, 200, 100, 50, 25], bounds=b6), bounds=b6)
    assert report[EQ27].holds and report[EQ28].holds is False
    assert report[EQ28].value < report[EQ28].limit


def test_eqs33_35_fail_for_method3_on_its_boundary(planar2, b2):
    report = check(planar2, tune(planar2, 3, bounds=b2), bounds=b2)
    assert report[EQ33_BEST].holds is False and report[EQ33_BEST].value == pytest.approx(0.0, abs=1e-12)
    assert report.stability_shown_by is None and not report.passed


def test_eq38_fails_when_kd_exceeds_kp(planar2, b2):
    gains = Gains.manual([5.0, 1.0], [6.0, 0.5], planar2.joint_names)
    report = check(planar2, gains, bounds=b2)
    assert report[EQ38].holds is False and report[EQ38].value == pytest.approx(1.0)  # max(kd) - max(kp)


def test_the_certificate_supersedes_the_best_found_estimate(planar2, b2):
    """kp_i 0.5 % above the best-found k_gi but below a certified bound 1 % above it: the
    estimate's set holds, and does not count; nothing else shows stability (Method 4 fails 27)."""
    certified = _certified(b2, 1.01)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        gains = tune(planar2, 4, alpha=1.005, bounds=b2)
    report = check(planar2, gains, bounds=certified)
    assert report[EQ33_BEST].holds and report[EQ33_CERTIFIED].holds is False
    assert report.stability_shown_by is None and not report.passed
    proven = check(
        planar2,
        tune(planar2, 4, alpha=1.2, bounds=b2),
        bounds=certified,
        qd=PLANAR2_QD,
        duration=2.0,
        control_period=0.01,
    )
    assert proven.stability_shown_by == "eqs. 33-35 + 38 (certified k_gi)" and proven.passed


def test_the_torque_margin_fails_for_a_step_beyond_the_limits_and_holds_with_the_ramp(ur5):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        gains = tune(ur5, 4)
        from pdg_pin import compute_bounds

        bounds = compute_bounds(ur5, samples=512)
    step = check(ur5, gains, bounds=bounds, qd=UR5_QD, duration=2.0)
    assert step[TORQUE].holds is False and step[TORQUE].value > 3  # 486 N m against 150
    assert "shoulder_lift_joint" in step[TORQUE].detail
    assert step.stability_shown_by is not None and not step.passed  # stable, but not for these drives
    ramped = check(ur5, gains, bounds=bounds, qd=UR5_QD, duration=2.0, ramp=0.5)
    assert ramped[TORQUE].holds and not ramped.passed and ramped[PERIOD].needs == "control_period"
    sampled = check(ur5, gains, bounds=bounds, qd=UR5_QD, duration=2.0, ramp=0.5, control_period=0.004)
    assert sampled[TORQUE].holds and sampled[PERIOD].holds and sampled.passed


def test_the_control_period_fails_beyond_the_limit(planar2, b2):
    gains = tune(planar2, 4, bounds=b2)
    limit = max_control_period(planar2, gains)
    report = check(planar2, gains, bounds=b2, control_period=1.5 * limit, period_limit=limit)
    assert report[PERIOD].holds is False and report[PERIOD].limit == limit
    assert not report.passed and report.stability_shown_by is not None


def test_the_report_as_json(planar2, b2):
    report = check(planar2, tune(planar2, 4, bounds=b2), bounds=b2, qd=PLANAR2_QD)
    data = report.to_dict()
    assert [c["name"] for c in data["checks"]] == [EQ21, EQ27, EQ28, EQ33_BEST, EQ33_CERTIFIED, EQ38, TORQUE, PERIOD]
    assert set(data["checks"][0]) == {"name", "value", "limit", "holds", "detail", "needs"}
    assert data["checks"][-1]["needs"] == "control_period"  # no period given ...
    assert data["stability_shown_by"] == report.stability_shown_by and data["passed"] is False  # ... no pass
    assert list(data["stability_sets"]) == [name for name, _ in STABILITY_SETS]


def test_a_real_certificate_shows_stability(planar2):
    """compute_bounds(certify=True): Method 4 from the certified bounds passes through the
    certified set; Method 3 on them sits on its boundary and shows nothing."""
    from pdg_pin import Method3, Method4, compute_bounds

    bounds = compute_bounds(planar2, samples=256, certify=True)
    task = {"bounds": bounds, "qd": PLANAR2_QD, "duration": 2.0, "control_period": 0.01}
    report = check(planar2, tune(planar2, Method4(certified=True), bounds=bounds), **task)
    assert report[EQ33_CERTIFIED].holds and report.stability_shown_by == "eqs. 33-35 + 38 (certified k_gi)"
    assert report.passed
    boundary = check(planar2, tune(planar2, Method3(certified=True), bounds=bounds), **task)
    assert boundary[EQ33_CERTIFIED].holds is False and boundary[EQ33_CERTIFIED].value == 0.0
    assert boundary.stability_shown_by is None and not boundary.passed
