"""The paper's bounds (ERRATA.md values) from compute_bounds, and its reproducibility."""

import numpy as np
import pytest
from planar_analytic import PLANAR6, PlanarArm

from pdg_pin import DynamicsBounds, InputError, compute_bounds


def test_planar2_bounds_match_errata(b2):
    # ERRATA: lambda_min 0.0024494 (5 digits), beta 0.0529, k_c 0.0288, k_gi (3.4531, 0.7063).
    assert b2.lambda_min == pytest.approx(0.0024494, rel=2e-5)
    assert b2.beta == pytest.approx(0.0529, rel=5e-4)  # printed with 3 digits: 0.05291
    assert b2.k_c == pytest.approx(0.0288, rel=1e-6)
    np.testing.assert_allclose(b2.k_gi, [3.4531, 0.7063], rtol=5e-5)
    assert b2.k_g == pytest.approx(3.4531, rel=5e-5)
    assert isinstance(b2, DynamicsBounds) and b2.n == 2


def test_planar2_bounds_closed_forms(b2):
    """The paper's closed forms: k_c = n^2 m2 l1 l2, k_g = n((m1 + m2) l1 + m2 l2) g."""
    l1, l2, m1, m2, g = 0.2, 0.18, 0.5, 0.2, 9.81
    assert b2.k_c == pytest.approx(4 * m2 * l1 * l2, rel=1e-9)
    assert b2.k_g == pytest.approx(2 * ((m1 + m2) * l1 + m2 * l2) * g, rel=1e-9)
    # Both eigenvalue extremes are reached with the arm stretched (q2 = 0), where the
    # coupling M12 is largest; M does not depend on q1.
    assert abs(b2.q_lambda_min[1]) < 1e-3
    assert abs(b2.q_beta[1]) < 1e-3
    assert abs(abs(b2.q_k_c[1]) - np.pi / 2) < 1e-3  # |c_ijk| ~ |sin q2|


def test_planar6_k_gi_equal_eq46(b6):
    expected = PlanarArm(PLANAR6["lengths"], PLANAR6["masses"]).eq46_k_gi()
    np.testing.assert_allclose(b6.k_gi, expected, rtol=1e-6)
    assert b6.k_g == pytest.approx(444.393, rel=1e-6)
    # ERRATA's per-joint values, printed to 3 decimals.
    np.testing.assert_allclose(b6.k_gi, [444.393, 282.528, 158.922, 85.347, 50.031, 14.715], rtol=2e-6)


def test_reported_configurations_reach_the_bounds(planar6, b6):
    dyn = planar6.dynamics()
    n = planar6.n
    for i in range(n):
        row = np.abs(dyn.gravity_jacobian(b6.q_k_gi[i]))[i]
        assert n * row.max() == pytest.approx(b6.k_gi[i], rel=1e-12)
    assert np.linalg.eigvalsh(dyn.mass_matrix(b6.q_beta))[-1] == pytest.approx(b6.beta, rel=1e-12)
    assert np.linalg.eigvalsh(dyn.mass_matrix(b6.q_lambda_min))[0] == pytest.approx(b6.lambda_min, rel=1e-12)


def test_same_seed_same_numbers(planar6):
    a = compute_bounds(planar6, samples=300, seed=7)
    b = compute_bounds(planar6, samples=300, seed=7)
    for field in ("lambda_min", "beta", "k_c", "k_g"):
        assert getattr(a, field) == getattr(b, field)
    np.testing.assert_array_equal(a.k_gi, b.k_gi)
    np.testing.assert_array_equal(a.q_k_gi, b.q_k_gi)


def test_sampling_alone_underestimates_and_refinement_does_not(planar6, b6):
    raw = compute_bounds(planar6, samples=300, seed=3, refine=False)
    assert np.all(raw.k_gi <= b6.k_gi * (1 + 1e-12))
    assert raw.k_g < b6.k_g  # 300 samples in 6-D never hit the exact stretched-up pose
    refined = compute_bounds(planar6, samples=300, seed=3)
    np.testing.assert_allclose(refined.k_gi, b6.k_gi, rtol=1e-6)


def test_bounds_of_continuous_and_prismatic_arms():
    from pdg_pin import load_robot

    kinova = load_robot("kinova")  # continuous joints: nq = 9, nv = 6
    assert kinova.nq != kinova.n
    b = compute_bounds(kinova, samples=256)
    assert b.n == 6 and np.all(np.isfinite(b.k_gi)) and b.lambda_min > 0
    from pdg_pin import PdgWarning

    with pytest.warns(PdgWarning, match="follows its master"):  # finger 2 mimics finger 1
        panda = load_robot("panda")  # two prismatic finger joints, one tuned
    b = compute_bounds(panda, samples=256)
    assert b.n == 8 and b.lambda_min > 0
    # Box of the bounds: the fingers' range, not a full turn.
    assert panda.sample_upper[-1] == pytest.approx(0.04)


@pytest.mark.parametrize("samples", [0, -5, 10**9, 2.5, True])
def test_bad_sample_counts_are_refused(planar2, samples):
    with pytest.raises(InputError):
        compute_bounds(planar2, samples=samples)
