"""Table 2's rules against Tables 3 and 5, their conditions, and the bandwidth floor."""

import warnings

import numpy as np
import pytest

from pdg_pin import Gains, InputError, Manual, PdgWarning, TuningError, compute_bounds, load_robot, tune
from pdg_pin.paper import errata

# Table 3, to the 4 digits printed.
TABLE3 = {
    1: (dict(kp=[3.5, 1.0]), [3.5, 1.0], [1.2862, 0.6875]),
    2: (dict(kd=[3.0, 2.0]), [4.5, 2.0], [3.0, 2.0]),
    3: ({}, [3.4531, 0.7063], [0.8633, 0.1766]),
    4: ({}, [4.1437, 0.8476], [1.0359, 0.2119]),
}


@pytest.mark.parametrize("method", [1, 2, 3, 4])
def test_table3(planar2, b2, method):
    kwargs, kp, kd = TABLE3[method]
    gains = tune(planar2, method, bounds=b2, **kwargs)
    np.testing.assert_allclose(gains.kp, kp, rtol=6e-5)
    np.testing.assert_allclose(gains.kd, kd, rtol=3e-4)  # 0.1766 is printed for 0.176580
    assert gains.floored == ()


def test_table2_literal_method1_is_not_table3(b2):
    """Errata: the square root over the whole product gives (1.5512, 0.8292), not Table 3."""
    literal = np.sqrt(np.array([3.5, 1.0]) * (0.5 + b2.k_c + 3 * b2.beta))
    np.testing.assert_allclose(literal, errata.TABLE2_LITERAL_METHOD1_KD, rtol=1e-4)


TABLE5_KP1 = [450, 300, 200, 100, 50, 25]
TABLE5_KD2 = [30, 25, 20, 15, 10, 5]


def test_table5_methods_1_and_2(planar6, b6):
    m1 = tune(planar6, 1, bounds=b6, kp=TABLE5_KP1, eq45=True)
    np.testing.assert_allclose(m1.kd, [21.2132, 17.3205, 14.1421, 10, 7.0711, 5], rtol=5e-6)
    assert m1.equation == "eq. (45)"
    m2 = tune(planar6, 2, bounds=b6, kd=TABLE5_KD2)
    np.testing.assert_allclose(m2.kp, [450, 312.5, 200, 112.5, 50, 12.5], rtol=1e-12)


def test_table5_methods_3_and_4(planar6, b6):
    # Table 5 rounds k_gi and uses g = 9.8 in places: ERRATA allows 0.2 %.
    m3 = tune(planar6, 3, bounds=b6)
    np.testing.assert_allclose(m3.kp, [444.36, 282.48, 158.88, 85.32, 49.98, 14.7], rtol=2e-3)
    np.testing.assert_allclose(m3.kd, [111.09, 70.62, 39.72, 21.33, 12.495, 3.675], rtol=2e-3)
    m4 = tune(planar6, 4, bounds=b6)
    np.testing.assert_allclose(m4.kp, [533.232, 338.98, 190.66, 102.384, 59.98, 17.64], rtol=2e-3)
    # Table 5 prints Kd2 as "840744": it is 84.744 (errata).
    np.testing.assert_allclose(m4.kd, errata.TABLE5_METHOD4_KD, rtol=2e-3)
    assert m4.alpha == 1.2 and m3.alpha is None


def _condition(gains, fragment):
    (c,) = [c for c in gains.conditions if fragment in c.name]
    return c


def test_conditions_are_evaluated_not_assumed(planar2, b2, planar6, b6):
    m3 = tune(planar2, 3, bounds=b2)
    assert not _condition(m3, "kp_i > k_gi").holds  # exactly on the boundary (ERRATA)
    assert "boundary" in _condition(m3, "kp_i > k_gi").detail
    m4 = tune(planar2, 4, bounds=b2)
    assert _condition(m4, "kp_i > k_gi").holds
    # Eq. 29 on planar6 makes eq. 27 hold by construction but breaks eq. 28 (Kd ~ 1000).
    m1 = tune(planar6, 1, bounds=b6, kp=TABLE5_KP1)
    assert _condition(m1, "eq. 27").holds and not _condition(m1, "eq. 28").holds
    assert m1.kd.min() > 900
    # Eq. 45 on planar6 breaks eq. 27 (1/2 + k_c + 3 beta >> 1).
    m45 = tune(planar6, 1, bounds=b6, kp=TABLE5_KP1, eq45=True)
    assert not _condition(m45, "eq. 27").holds
    for gains in (m3, m4, m1, m45):
        assert _condition(gains, "Kp > 0").holds


def test_uniform_gain_from_k_g(planar2, b2):
    gains = tune(planar2, 4, bounds=b2, per_joint=False, alpha=2.0)
    np.testing.assert_allclose(gains.kp, [2 * b2.k_g] * 2)
    np.testing.assert_allclose(gains.kd, gains.kp / 4)


def test_bandwidth_floor_on_ur5(ur5):
    bounds = compute_bounds(ur5)
    with pytest.warns(PdgWarning, match="shoulder_pan_joint"):
        gains = tune(ur5, 4, bounds=bounds)
    # Base axis and wrist joints 5, 6 have k_gi ~ 1e-13: floored, the others not.
    assert {"shoulder_pan_joint", "wrist_2_joint", "wrist_3_joint"} <= set(gains.floored)
    assert "shoulder_lift_joint" not in gains.floored and "elbow_joint" not in gains.floored
    low = np.array([name in gains.floored for name in ur5.joint_names])
    omega = np.pi
    np.testing.assert_allclose(gains.kp[low], omega**2 * bounds.inertia_max[low])
    np.testing.assert_allclose(gains.kd[low], 2 * omega * bounds.inertia_max[low])
    np.testing.assert_allclose(gains.kp[~low], 1.2 * bounds.k_gi[~low])
    assert np.all(gains.kp >= bounds.k_gi)
    (note,) = gains.notes
    assert all(name in note for name in gains.floored)
    # The floor is overridable and can be switched off.
    with warnings.catch_warnings():
        warnings.simplefilter("error", PdgWarning)
        off = tune(ur5, 4, bounds=bounds, min_bandwidth=0.0)
    np.testing.assert_allclose(off.kp, 1.2 * bounds.k_gi)
    assert off.floored == ()


@pytest.mark.parametrize("name", ["ur5", "planar6"])
def test_a_floor_applied_is_a_note_and_no_condition_fails_for_it(name):
    """Method 4's conditions all hold where the floor raised joints: the floor is not
    among the conditions, it is a note naming the joints it raised."""
    robot = load_robot(name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        gains = tune(robot, 4, bounds=compute_bounds(robot, samples=512))
    assert all(c.holds for c in gains.conditions)
    assert not any("floor" in c.name for c in gains.conditions)
    if gains.floored:
        (note,) = gains.notes
        assert note.startswith("bandwidth floor applied on ") and all(j in note for j in gains.floored)
    else:
        assert gains.notes == ()
    assert gains.to_dict()["notes"] == list(gains.notes)


def test_a_failed_condition_stays_a_failure_beside_the_floor(ur5):
    """Method 3 (kp_i = k_gi) is on the boundary of kp_i > k_gi: that condition fails, floor or not."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        gains = tune(ur5, 3, bounds=compute_bounds(ur5, samples=512))
    assert gains.floored and gains.notes
    assert [c.holds for c in gains.conditions if "eqs. 33-35" in c.name] == [False]


def test_the_floor_warning_names_the_parameter_and_the_cli_its_flag(ur5, capsys):
    from pdg_pin.cli import main

    with pytest.warns(PdgWarning) as caught:
        tune(ur5, 4, bounds=compute_bounds(ur5, samples=512))
    (message,) = [str(w.message) for w in caught if "bandwidth floor" in str(w.message)]
    assert "min_bandwidth=" in message and "--min-bandwidth" not in message
    assert main(["tune", "ur5", "--method", "4", "--samples", "512", "--quiet"]) == 0
    out, err = capsys.readouterr()
    assert "with --min-bandwidth to change it" in err and "min_bandwidth=" not in err
    assert "[NO]" not in out and "[floor] bandwidth floor applied on shoulder_pan_joint" in out


@pytest.mark.parametrize(
    "method,kwargs,error",
    [
        (1, {}, TuningError),  # Method 1 needs kp
        (2, {}, TuningError),  # Method 2 needs kd
        (3, {"kp": [1, 1]}, TuningError),  # Method 3 derives kp
        (1, {"kp": [1, 2, 3]}, InputError),  # wrong length
        (1, {"kp": [1, float("nan")]}, InputError),
        (1, {"kp": [1, -1]}, InputError),
        (2, {"kd": [0, 1]}, InputError),
        (4, {"alpha": -1}, InputError),
        (5, {}, InputError),
        (2, {"kd": [1, 1], "eq45": True}, TuningError),
    ],
)
def test_bad_tuning_requests(planar2, b2, method, kwargs, error):
    with pytest.raises(error):
        tune(planar2, method, bounds=b2, **kwargs)


def test_alpha_not_above_one_warns(planar2, b2):
    with pytest.warns(PdgWarning, match="alpha"):
        tune(planar2, 4, bounds=b2, alpha=0.9)


def test_manual_gains():
    g = Gains.manual([1, 2], [0.5, 0.5], ["a", "b"])
    assert g.method is None and g.equation == "manual" and g.conditions[0].holds
    assert isinstance(g.rule, Manual) and g.to_dict()["method"] is None
    with pytest.raises(InputError, match="kd must be positive"):
        Gains.manual([1, 2], [0.0, 0.5], ["a", "b"])


def test_argument_mistakes_name_the_argument(planar2, b2, planar6, b6):
    with pytest.raises(InputError, match="bounds are for joints"):
        tune(planar2, 3, bounds=b6)  # another robot's bounds
    with pytest.raises(InputError, match="unknown method True"):
        tune(planar2, True, bounds=b2, kp=[1.0, 1.0])
    with pytest.raises(InputError, match="min_bandwidth must be >= 0"):
        tune(planar2, 3, bounds=b2, min_bandwidth=-1.0)
    with pytest.raises(InputError, match="floor_damping must be > 0"):
        tune(planar2, 3, bounds=b2, floor_damping=0.0)


def test_one_gain_for_all_joints_is_checked_against_k_g(planar2, b2):
    """per_joint=False: the condition is kp_i > k_g, and says so."""
    m3 = tune(planar2, 3, bounds=b2, per_joint=False)
    (c,) = [c for c in m3.conditions if "eqs. 33-35" in c.name]
    assert c.name.startswith("kp_i > k_g ") and "k_gi" not in c.detail and not c.holds  # kp = k_g exactly
