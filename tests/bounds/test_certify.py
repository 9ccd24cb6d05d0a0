"""The certified upper bound of k_gi (pdg_pin.bounds.certify) against independent references.

- Every cell bound holds: |dG_ij/dq| from Pinocchio (computeGeneralizedGravityDerivatives,
  independent of pdg_pin.kernels.tree) at dense points of random cells never exceeds it.
- On random serial chains the certified k_gi is never below a dense search (Pinocchio,
  sampled then refined) and is below the closed-form bound g sum_k m_k r_k.
- On the real arms (slow): k_g_upper within 1 % of the best found, which is within
  0.01 % of the supremum for every seed.
"""

import warnings

import numpy as np
import pinocchio as pin
import pytest
from random_chains import G, random_chain, random_coupled_chain
from scipy.optimize import minimize

from pdg_pin import InputError, ModelError, PdgWarning, compute_bounds, load_robot
from pdg_pin.bounds.certify import _CellBounds, certify_gravity, closed_form_k_gi
from pdg_pin.kernels.coupled import CoupledBatch
from pdg_pin.kernels.tree import TreeBatch

#: Random chains of the property tests: 2-4 joints, every joint kind; the cell bounds
#: and an early-stopped certificate are also tested on 5-7 joints (random axes make
#: chains harder to certify than real arms, whose consecutive axes are parallel or
#: orthogonal: 5 random joints can take 60 000 cells).
CHAINS = [(seed, 2 + seed % 3) for seed in range(20)]
LARGER = [(seed, 5 + seed % 3) for seed in range(20, 26)]
#: Cell budget of the certificates on the random chains (<= 1 s each): enough to get
#: below the closed form on every one.
CELLS = 20_000
#: A small budget: the certificate stops early on most rows, and must hold anyway.
FEW_CELLS = 500


def _chain(tmp_path_factory, seed, n):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        return random_chain(tmp_path_factory.mktemp(f"chain{seed}"), seed, n)


def _jacobians(robot, xs):
    """|dG/dq| at each configuration, from Pinocchio (computeGeneralizedGravityDerivatives;
    for mimic joints S^T (.) S, :class:`pdg_pin.model.coupling.CoupledMechanism`), shape (N, n, n)."""
    mechanism = robot.mechanism
    return np.abs(np.array([mechanism.gravity_jacobian(x) for x in xs]))


@pytest.mark.parametrize("seed,n", CHAINS[:10] + LARGER)
def test_every_cell_bound_holds(tmp_path_factory, seed, n):
    robot = _chain(tmp_path_factory, seed, n)
    bounds = _CellBounds(TreeBatch(robot.model), robot.sample_lower, robot.sample_upper)
    pairs = bounds.tables.pairs
    rng = np.random.default_rng(seed)
    lo, hi = robot.sample_lower, robot.sample_upper
    for size in (1.0, 0.3, 0.05, 1e-3):  # the whole box, then cells down to tiny ones
        half = (hi - lo) / 2 * (size if size == 1.0 else rng.uniform(0.2, 1.0, n) * size)
        centre = lo + half + (hi - lo - 2 * half) * rng.random(n)
        _, bound, _ = bounds.evaluate(centre[None], half[None], np.arange(len(pairs)))
        points = centre + half * rng.uniform(-1.0, 1.0, (600, n))
        points[:16] = centre + half * np.sign(rng.uniform(-1.0, 1.0, (16, n)))  # corners
        reached = _jacobians(robot, points)[:, pairs[:, 0], pairs[:, 1]].max(axis=0)
        assert np.all(reached <= bound[0]), (size, (reached / bound[0]).max())


def _dense_k_gi(robot, seed):
    """A dense search: 3000 samples, the best 3 per row refined by L-BFGS-B (Pinocchio,
    finite differences), as k_gi = n max_j |dG_i/dq_j|."""
    n = robot.n
    rng = np.random.default_rng(seed + 1000)
    lo, hi = robot.sample_lower, robot.sample_upper
    xs = lo + (hi - lo) * rng.random((3000, n))
    rows = _jacobians(robot, xs).max(axis=2)  # (N, n)
    best = rows.max(axis=0)
    mechanism = robot.mechanism
    box = [(None, None) if p else (a, b) for a, b, p in zip(lo, hi, robot.periodic)]
    for i in range(n):
        for s in np.argsort(-rows[:, i])[:3]:

            def fun(x, i=i):
                return -np.abs(mechanism.gravity_jacobian(x)[i]).max()

            best[i] = max(best[i], -minimize(fun, xs[s], method="L-BFGS-B", bounds=box).fun)
    return n * best, xs


def _closed_form_k_gi(robot, xs):
    """|dG_ij/dq| <= g sum_k m_k r_k: the masses beyond the deeper of joints i, j (its
    subtree) times their centre of mass's distance from its axis (times 1 for a prismatic
    joint, which lifts them whole; 0 when the shallower joint is prismatic, which turns
    nothing). r_k is the largest distance over the dense samples xs, a lower estimate of
    the supremum: the bound computed so is at most the true closed-form bound."""
    model, data = robot.model, robot.model.createData()
    n = robot.n
    lever = np.zeros(n)  # sum_k m_k r_k per joint
    distances = np.zeros((n, n))  # [joint, body]
    for x in xs[:500]:
        pin.computeJointJacobians(model, data, robot.configuration(x))
        for j in range(n):
            placement = data.oMi[j + 1]
            axis = placement.rotation @ np.asarray(pin.getJointJacobian(model, data, j + 1, pin.LOCAL)[3:, j])
            for k in range(j, n):  # a serial chain: the bodies after j
                com = data.oMi[k + 1].act(model.inertias[k + 1].lever)
                offset = com - placement.translation
                distances[j, k] = max(distances[j, k], np.linalg.norm(offset - (offset @ axis) * axis))
    prismatic = [t == "prismatic" for t in robot.joint_types]
    for j in range(n):
        reach = [1.0 if prismatic[j] else distances[j, k] for k in range(j, n)]
        lever[j] = sum(model.inertias[k + 1].mass * d for k, d in zip(range(j, n), reach))
    entry = np.array([[0.0 if prismatic[min(i, j)] else lever[max(i, j)] for j in range(n)] for i in range(n)])
    return n * G * entry.max(axis=1)


@pytest.mark.parametrize("seed,n", CHAINS)
def test_certified_bound_is_above_a_dense_search_and_below_the_closed_form(tmp_path_factory, seed, n):
    robot = _chain(tmp_path_factory, seed, n)
    tree = TreeBatch(robot.model)
    found = compute_bounds(robot, quantities={"k_g"})
    certificate = certify_gravity(
        tree, robot.sample_lower, robot.sample_upper, found.k_gi, found.q_k_gi, max_cells=CELLS
    )
    dense, xs = _dense_k_gi(robot, seed)
    # Rounding slack: both sides evaluate the same sums in double precision.
    assert np.all(certificate.k_gi_upper >= dense - 1e-9 * (1 + dense.max())), certificate.k_gi_upper - dense
    assert np.all(certificate.k_gi_upper >= certificate.k_gi_best)
    # Tighter than the closed form: k_g against it with the distances sampled (a lower
    # estimate of the closed form, so a strict test), every row against it with the
    # distances bounded along the chain (the triangle inequality: a true upper bound).
    assert certificate.k_g_upper < _closed_form_k_gi(robot, xs).max()
    closed = closed_form_k_gi(tree, robot.sample_lower, robot.sample_upper)
    assert np.all(certificate.k_gi_upper <= closed + 1e-6 * closed.max())


@pytest.mark.parametrize("seed,n", LARGER[:3])
def test_an_incomplete_certificate_still_holds(tmp_path_factory, seed, n):
    robot = _chain(tmp_path_factory, seed, n)
    found = compute_bounds(robot, samples=256, quantities={"k_g"})
    tree = TreeBatch(robot.model)
    certificate = certify_gravity(
        tree, robot.sample_lower, robot.sample_upper, found.k_gi, found.q_k_gi, max_cells=FEW_CELLS
    )
    assert not certificate.complete
    dense, _ = _dense_k_gi(robot, seed)
    assert np.all(certificate.k_gi_upper >= dense - 1e-9 * (1 + dense.max()))


# ----------------------------------------------------------------------------- mimic couplings

#: Random chains of 2-5 tree joints with mimic joints (1-3 tuned coordinates).
COUPLED = [(seed, 2 + seed % 4) for seed in range(12)]


def _coupled(tmp_path_factory, seed, n):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        return random_coupled_chain(tmp_path_factory.mktemp(f"coupled{seed}"), seed, n)


def _coupled_batch(robot):
    coupling = robot.mechanism.coupling
    return CoupledBatch(TreeBatch(robot.model), coupling.s, coupling.b)


@pytest.mark.parametrize("seed,n", COUPLED[:8])
def test_every_coupled_cell_bound_holds(tmp_path_factory, seed, n):
    """Cells in the tuned coordinates of a coupled chain: the reduced |dG_a| (Pinocchio's
    tree derivatives through S) at dense points of each never exceeds its bound."""
    robot = _coupled(tmp_path_factory, seed, n)
    bounds = _CellBounds(_coupled_batch(robot), robot.sample_lower, robot.sample_upper)
    pairs, m = bounds.pairs, robot.n
    rng = np.random.default_rng(seed)
    lo, hi = robot.sample_lower, robot.sample_upper
    for size in (1.0, 0.3, 0.05, 1e-3):
        half = (hi - lo) / 2 * (size if size == 1.0 else rng.uniform(0.2, 1.0, m) * size)
        centre = lo + half + (hi - lo - 2 * half) * rng.random(m)
        H, bound, _ = bounds.evaluate(centre[None], half[None], np.arange(len(pairs)))
        np.testing.assert_allclose(H[0], robot.mechanism.gravity_jacobian(centre)[pairs[:, 0], pairs[:, 1]], atol=1e-10)
        points = centre + half * rng.uniform(-1.0, 1.0, (400, m))
        points[:8] = centre + half * np.sign(rng.uniform(-1.0, 1.0, (8, m)))  # corners
        reached = _jacobians(robot, points)[:, pairs[:, 0], pairs[:, 1]].max(axis=0)
        assert np.all(reached <= bound[0]), (size, (reached / bound[0]).max())


@pytest.mark.parametrize("seed,n", COUPLED)
def test_coupled_certified_bound_is_above_a_dense_search(tmp_path_factory, seed, n):
    """compute_bounds(certify=True) on a chain with mimic joints: never below a dense
    search of the reduced dG_a (Pinocchio), never above the closed form through |S|."""
    robot = _coupled(tmp_path_factory, seed, n)
    b = compute_bounds(robot, quantities={"k_g"}, certify=True)
    dense, _ = _dense_k_gi(robot, seed)
    assert np.all(b.k_gi_upper >= dense - 1e-9 * (1 + dense.max())), b.k_gi_upper - dense
    assert np.all(b.k_gi_upper >= b.k_gi) and np.all(b.k_gi >= dense * (1 - 1e-6) - 1e-9 * dense.max())
    closed = robot.n * _CellBounds(_coupled_batch(robot), robot.sample_lower, robot.sample_upper).closed_form_rows()
    assert np.all(b.k_gi_upper <= closed + 1e-6 * closed.max())  # the rounding margin


def test_compute_bounds_certify_fields_and_json(planar2, b2):
    b = compute_bounds(planar2, certify=True)
    np.testing.assert_allclose(b.k_gi, b2.k_gi, rtol=1e-12)
    assert np.all(b.k_gi_upper >= b.k_gi) and b.k_g_upper >= b.k_g
    assert b.k_g_upper <= b.k_g * 1.01 and b.certificate_complete
    d = b.to_dict()
    for key in ("k_gi_upper", "k_g_upper", "certify_seconds", "k_gi_gap"):
        assert d[key] is not None, key
    assert len(d["k_gi_upper"]) == 2 and d["certify_seconds"] > 0
    assert b2.to_dict()["k_gi_upper"] is None and b2.k_g_upper is None


def test_certify_refuses_what_it_cannot_prove(planar2, tmp_path):
    with pytest.raises(InputError, match="k_g"):
        compute_bounds(planar2, certify=True, quantities={"beta"})
    with pytest.raises(ModelError, match="own dynamics"):
        compute_bounds(planar2, certify=True, dynamics=planar2.dynamics())
    fourbar = load_robot("fourbar")
    with pytest.raises(ModelError, match="closed chain"):
        compute_bounds(fourbar, certify=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        big = random_chain(tmp_path, 0, 13, prismatic=False)
    with pytest.raises(ModelError, match="up to 12"):
        compute_bounds(big, certify=True)


#: The arms: k_g_upper at most 1 % above the best found (panda also as loaded,
#: with its mimic fingers).
ARMS = [("ur5", []), ("ur10", []), ("z1", []), ("panda", ["panda_finger_joint1", "panda_finger_joint2"]), ("panda", [])]


@pytest.mark.slow
def test_real_arms_certificate_and_best_found():
    for name, lock in ARMS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", PdgWarning)  # panda's mimic fingers
            robot = load_robot(name, lock=lock)
        b = compute_bounds(robot, certify=True)
        assert b.k_g_upper <= 1.01 * b.k_g, name
        assert np.all(b.k_gi_upper >= b.k_gi), name
    # The best found within 0.01 % of the supremum for every seed (7-DOF arms): each
    # seed's k_g against the largest over all seeds and a 60 000-sample run.
    for name, lock in [("panda", ["panda_finger_joint1", "panda_finger_joint2"]), ("xarm7", [])]:
        robot = load_robot(name, lock=lock)
        found = [compute_bounds(robot, seed=seed, quantities={"k_g"}).k_g for seed in range(6)]
        best = max(max(found), compute_bounds(robot, samples=60_000, seed=99, quantities={"k_g"}).k_g)
        assert min(found) >= (1 - 1e-4) * best, (name, found)
