"""Pinocchio's dynamics on the shipped arms against an independent hand-derived model,
and identities between Pinocchio's own independent algorithms."""

import numpy as np
import pinocchio as pin
import pytest
from planar_analytic import PLANAR2, PLANAR6, PlanarArm, planar2_eq42

#: Both sides are exact formulas in double precision; entries are O(1e-2..1e2).
TOL = 1e-10
CONFIGS = 20


def _pinocchio_terms(robot, x, v):
    model, data = robot.model, robot.model.createData()
    q = robot.configuration(x)
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    C = pin.computeCoriolisMatrix(model, data, q, v).copy()
    G = pin.computeGeneralizedGravity(model, data, q).copy()
    dG = pin.computeGeneralizedGravityDerivatives(model, data, q).copy()
    return M, C, G, dG


@pytest.mark.parametrize("name,params", [("planar2", PLANAR2), ("planar6", PLANAR6)])
def test_pinocchio_matches_hand_derived_planar_model(name, params, request):
    robot = request.getfixturevalue(name)
    arm = PlanarArm(params["lengths"], params["masses"])
    rng = np.random.default_rng(1)
    for _ in range(CONFIGS):
        x = rng.uniform(-np.pi, np.pi, arm.n)
        v = rng.normal(size=arm.n)
        M, C, G, dG = _pinocchio_terms(robot, x, v)
        np.testing.assert_allclose(M, arm.mass_matrix(x), rtol=0, atol=TOL)
        np.testing.assert_allclose(G, arm.gravity(x), rtol=0, atol=TOL)
        np.testing.assert_allclose(dG, arm.gravity_jacobian(x), rtol=0, atol=TOL)
        np.testing.assert_allclose(C, arm.coriolis_matrix(x, v), rtol=0, atol=TOL)


def test_planar2_matches_corrected_eq42_43(planar2):
    rng = np.random.default_rng(2)
    for _ in range(CONFIGS):
        x = rng.uniform(-np.pi, np.pi, 2)
        v = rng.normal(size=2)
        M, C, G, _ = _pinocchio_terms(planar2, x, v)
        M42, C43, G42 = planar2_eq42(x, v)
        np.testing.assert_allclose(M, M42, rtol=0, atol=TOL)
        np.testing.assert_allclose(C, C43, rtol=0, atol=TOL)
        np.testing.assert_allclose(G, G42, rtol=0, atol=TOL)


def test_eq42_as_printed_is_not_positive_definite():
    """ERRATA: with m1 in M11 (as printed) M is indefinite at q2 = pi; with m2 it is not."""
    l1, l2 = PLANAR2["lengths"]
    m1, m2 = PLANAR2["masses"]
    c2 = np.cos(np.pi)
    printed = np.array(
        [
            [(m1 + m2) * l1**2 + 2 * m1 * l1 * l2 * c2 + m2 * l2**2, m2 * l1 * l2 * c2 + m2 * l2**2],
            [m2 * l1 * l2 * c2 + m2 * l2**2, m2 * l2**2],
        ]
    )
    assert np.linalg.eigvalsh(printed)[0] < 0
    corrected, _, _ = planar2_eq42([0.0, np.pi], [0.0, 0.0])
    assert np.linalg.eigvalsh(corrected)[0] > 0


@pytest.mark.parametrize("name", ["ur5", "panda", "kinova"])
def test_rnea_crba_gravity_identities(name):
    """RNEA(q, v, a) = M a + C v + G, from three independent Pinocchio algorithms;
    and finite differences of G against computeGeneralizedGravityDerivatives."""
    from pdg_pin import load_robot

    robot = load_robot(name, lock=["panda_finger_joint2"] if name == "panda" else ())
    model, data = robot.model, robot.model.createData()
    rng = np.random.default_rng(3)
    for _ in range(5):
        x = rng.uniform(robot.sample_lower, robot.sample_upper)
        q = robot.configuration(x)
        v, a = rng.normal(size=robot.n), rng.normal(size=robot.n)
        tau = pin.rnea(model, data, q, v, a).copy()
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        C = pin.computeCoriolisMatrix(model, data, q, v).copy()
        G = pin.computeGeneralizedGravity(model, data, q).copy()
        np.testing.assert_allclose(tau, M @ a + C @ v + G, rtol=1e-9, atol=1e-9)
        # Skew symmetry (P2, eq. 4): Mdot - 2C is skew, Mdot = C + C^T (eq. 5).
        eps = 1e-6
        Mdot = (
            pin.crba(model, data, pin.integrate(model, q, eps * v)).copy()
            - pin.crba(model, data, pin.integrate(model, q, -eps * v)).copy()
        ) / (2 * eps)
        Mdot = np.triu(Mdot) + np.triu(Mdot, 1).T
        np.testing.assert_allclose(Mdot, C + C.T, atol=1e-6)
        dG = pin.computeGeneralizedGravityDerivatives(model, data, q).copy()
        fd = np.empty_like(dG)
        for j in range(robot.n):
            e = np.zeros(robot.n)
            e[j] = eps
            fd[:, j] = (
                pin.computeGeneralizedGravity(model, data, pin.integrate(model, q, e)).copy()
                - pin.computeGeneralizedGravity(model, data, pin.integrate(model, q, -e)).copy()
            ) / (2 * eps)
        # Central differences: error ~ eps^2 |G'''| ~ 1e-12 relative, plus rounding 1e-10/eps.
        np.testing.assert_allclose(dG, fd, rtol=1e-6, atol=1e-6)
