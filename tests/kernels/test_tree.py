"""The vectorised dynamics terms of pdg_pin.kernels.tree against Pinocchio and finite differences.

Pinocchio is the independent reference for M (CRBA), G (RNEA), dG/dq
(computeGeneralizedGravityDerivatives) and the Christoffel symbols (computeCoriolisMatrix
at unit velocities, pdg_pin.kernels.dynamics); the higher derivatives, which Pinocchio 4.1's
bindings do not give, are checked against central differences of the lower ones.
Tolerances: 1e-12 relative where both sides are exact formulas (rounding of sums of ~n
products), 1e-6 against central differences (step 1e-6: truncation ~1e-12, rounding
~1e-10 of the values, relative to the derivative's size).
"""

import warnings

import numpy as np
import pytest
from random_chains import random_chain

from pdg_pin import PdgWarning, load_robot
from pdg_pin.kernels.tree import TreeBatch

EXACT = 1e-12
DIFFERENCE = 1e-6
STEP = 1e-6

#: Trees with every joint kind: continuous (kinova), prismatic (tiago's torso, baxter's
#: fingers), branches (tiago's arm, head and wheels; baxter's two arms).
ROBOTS = ["planar2", "ur5", "kinova", "tiago_no_hand", "baxter"]


@pytest.fixture(scope="module", params=[*ROBOTS, "random"])
def robot(request, tmp_path_factory):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        if request.param == "random":  # unaligned axes, unbounded and prismatic joints
            return random_chain(tmp_path_factory.mktemp("random"), 3, 6)
        coupled = load_robot(request.param)  # baxter's fingers mimic each other: lock the followers
        return load_robot(request.param, lock=[m.joint for m in coupled.mimic]) if coupled.mimic else coupled


def _points(robot, count=4, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-2.0, 2.0, (count, robot.n)) * np.where(np.array(robot.joint_types) == "prismatic", 0.05, 1.0)


def _relative(a, b):
    return np.abs(a - b).max() / max(np.abs(b).max(), 1e-300)


def test_inertia_gravity_and_christoffel_equal_pinocchio(robot):
    tree, dyn = TreeBatch(robot.model), robot.dynamics()
    xs = _points(robot)
    frames = tree.frames(xs)
    M, c = tree.christoffel(frames)
    G, H = tree.gravity(frames), tree.gravity_jacobian(frames)
    for s, x in enumerate(xs):
        assert _relative(M[s], dyn.mass_matrix(x)) < EXACT
        assert _relative(G[s], dyn.gravity(x)) < EXACT
        assert _relative(H[s], dyn.gravity_jacobian(x)) < EXACT
        assert _relative(c[s], dyn.christoffel(x)) < EXACT
    np.testing.assert_array_equal(tree.mass_matrix(frames), M)


def test_one_configuration_path_equals_the_batch_path(robot):
    tree = TreeBatch(robot.model)
    xs = _points(robot, 2)
    single, batch = tree.frames(xs[:1]), tree.frames(xs)
    for field in ("z", "o", "h", "lever", "rotation", "com"):
        np.testing.assert_allclose(getattr(single, field)[0], getattr(batch, field)[0], atol=1e-12)


def test_higher_gravity_derivatives_equal_central_differences(robot):
    tree, n = TreeBatch(robot.model), robot.n
    x = _points(robot, 1, seed=1)
    frames = tree.frames(x)
    T = tree.gravity_jacobian_derivative(frames)[0]
    F = tree.potential_derivative(frames, 4)[0]
    for l in range(n):
        e = STEP * np.eye(n)[l]
        dH = (tree.gravity_jacobian(tree.frames(x + e)) - tree.gravity_jacobian(tree.frames(x - e)))[0] / (2 * STEP)
        dT = (
            tree.gravity_jacobian_derivative(tree.frames(x + e)) - tree.gravity_jacobian_derivative(tree.frames(x - e))
        )[0]
        assert np.abs(T[:, :, l] - dH).max() <= DIFFERENCE * max(1.0, np.abs(T).max())
        assert np.abs(F[:, :, :, l] - dT / (2 * STEP)).max() <= DIFFERENCE * max(1.0, np.abs(F).max())
    assert np.abs(T - np.transpose(T, (1, 2, 0))).max() < EXACT * np.abs(T).max() + 1e-300  # symmetric


def test_entry_derivatives_equal_the_full_tensors(robot):
    tree, n = TreeBatch(robot.model), robot.n
    rng = np.random.default_rng(2)
    xs = _points(robot, 6, seed=2)
    i, j = rng.integers(0, n, 6), rng.integers(0, n, 6)
    frames = tree.frames(xs)
    value, gradient, hessian = tree.gravity_entry_derivatives(frames, tree.entry_index(i, j))
    s = np.arange(6)
    np.testing.assert_allclose(value, tree.gravity_jacobian(frames)[s, i, j], atol=1e-12)
    np.testing.assert_allclose(gradient, tree.gravity_jacobian_derivative(frames)[s, i, j], atol=1e-12)
    np.testing.assert_allclose(hessian, tree.potential_derivative(frames, 4)[s, i, j], atol=1e-12)


def test_mass_derivatives_and_their_gradients(robot):
    tree, n = TreeBatch(robot.model), robot.n
    rng = np.random.default_rng(3)
    xs = _points(robot, 2, seed=3)
    frames = tree.frames(xs)
    _, dM = tree.mass_matrix_and_derivative(frames)
    k, a, b = rng.integers(0, n, (3, 25))
    np.testing.assert_allclose(tree.mass_derivative_entries(frames, k, a, b), dM[:, k, a, b], atol=1e-12)
    value, gradient = tree.mass_derivative_entries_gradient(frames, k, a, b)
    np.testing.assert_allclose(value, dM[:, k, a, b], atol=1e-12)
    scale = max(1.0, np.abs(gradient).max())
    for l in range(n):
        e = STEP * np.eye(n)[l]
        plus = tree.mass_derivative_entries(tree.frames(xs + e), k, a, b)
        minus = tree.mass_derivative_entries(tree.frames(xs - e), k, a, b)
        assert np.abs(gradient[:, :, l] - (plus - minus) / (2 * STEP)).max() <= DIFFERENCE * scale
        dplus = tree.mass_matrix(tree.frames(xs + e))
        dminus = tree.mass_matrix(tree.frames(xs - e))
        assert np.abs(dM[:, l] - (dplus - dminus) / (2 * STEP)).max() <= DIFFERENCE * max(1.0, np.abs(dM).max())
    u = rng.normal(size=(2, n))
    np.testing.assert_allclose(
        tree.quadratic_form_gradient(frames, u),
        np.einsum("skab,sa,sb->sk", dM, u, u),
        atol=1e-12 * max(1.0, np.abs(dM).max()),
    )
