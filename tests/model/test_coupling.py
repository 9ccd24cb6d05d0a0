"""Mimic joints follow their masters (pdg_pin/model/coupling.py): the reduced dynamics against
Pinocchio's own mimic model (an independent algorithm where Pinocchio 4.1 is exact: CRBA,
RNEA, gravity), derivatives against finite differences, and closed-loop runs in which the
mimic joint never leaves its coupling."""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest

from pdg_pin import ModelError, PdgWarning, compute_bounds, evaluate, load_robot, simulate, simulate_batch, tune

#: Two links on one axis plus a finger that mimics joint 1 with a scale and an offset,
#: and a prismatic slide that mimics joint 2 (metres per radian).
URDF = """<?xml version="1.0"?>
<robot name="coupled">
  <link name="base"/>
  {links}
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="1 0 0"/>
    <limit lower="-2" upper="2" effort="50" velocity="5"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0.3 0"/><axis xyz="1 0 0"/>
    <limit lower="-2" upper="2" effort="50" velocity="5"/></joint>
  <joint name="finger" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0 0.25 0"/>
    <axis xyz="1 0 0"/><limit lower="-3" upper="3" effort="5" velocity="5"/>
    <mimic joint="j1" multiplier="-0.5" offset="0.2"/></joint>
  <joint name="slide" type="prismatic"><parent link="l1"/><child link="l4"/><origin xyz="0 0.1 0"/>
    <axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="5" velocity="1"/>
    <mimic joint="j2" multiplier="0.05" offset="0.0"/></joint>
</robot>"""
_LINK = (
    '<link name="{0}"><inertial><origin xyz="0 0.1 0.02"/><mass value="{1}"/>'
    '<inertia ixx="2e-3" ixy="1e-4" ixz="0" iyy="1e-3" iyz="0" izz="2e-3"/></inertial></link>'
)
#: Pinocchio's mimic model and ours evaluate the same sums in another order.
SAME = 1e-12


@pytest.fixture(scope="module")
def coupled(tmp_path_factory):
    links = "".join(_LINK.format(name, mass) for name, mass in (("l1", 1.0), ("l2", 0.7), ("l3", 0.3), ("l4", 0.2)))
    path = tmp_path_factory.mktemp("coupled") / "coupled.urdf"
    path.write_text(URDF.format(links=links))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        robot = load_robot(path)
    return robot, pin.buildModelFromUrdf(str(path), mimic=True)


def _configurations(robot, count=6, seed=0):
    rng = np.random.default_rng(seed)
    return [rng.uniform(robot.sample_lower, robot.sample_upper) for _ in range(count)]


def test_the_independent_joints_are_tuned(coupled):
    robot, _ = coupled
    assert robot.n == 2 and robot.joint_names == ("j1", "j2")
    assert set(robot.passive_joints) == {"finger", "slide"}
    x = np.array([0.4, -0.3])
    tree = robot.tree_coordinates(robot.configuration(x))
    names = list(robot.tree.names)
    assert tree[names.index("finger")] == pytest.approx(-0.5 * 0.4 + 0.2)
    assert tree[names.index("slide")] == pytest.approx(0.05 * -0.3)
    np.testing.assert_allclose(robot.coordinates(robot.configuration(x)), x)


def test_reduced_dynamics_equal_pinocchios_mimic_model(coupled):
    robot, mimic = coupled
    mech, data = robot.mechanism, mimic.createData()
    for x in _configurations(robot):
        q = x.copy()  # the mimic model's coordinates are the independent joints'
        m = pin.crba(mimic, data, q)
        np.testing.assert_allclose(mech.mass_matrix(x), np.triu(m) + np.triu(m, 1).T, atol=SAME)
        np.testing.assert_allclose(mech.gravity(x), pin.computeGeneralizedGravity(mimic, data, q), atol=SAME)


def test_derivatives_equal_finite_differences(coupled):
    robot, _ = coupled
    mech = robot.mechanism
    h = 1e-6  # central differences: truncation ~h^2, round-off ~1e-10
    rng = np.random.default_rng(1)
    for x in _configurations(robot, 4):
        fd = np.stack([(mech.gravity(x + e) - mech.gravity(x - e)) / (2 * h) for e in np.eye(2) * h], axis=1)
        np.testing.assert_allclose(mech.gravity_jacobian(x), fd, atol=1e-7)
        # the Christoffel form: C_a(x, xd) xd is the reduced bias without gravity (RNEA)
        xd = rng.normal(size=2)
        c = np.stack([mech.christoffel_column(x, i) for i in range(2)])  # [i][k, j]
        coriolis = np.einsum("ikj,i,j->k", c, xd, xd)
        coupling = mech.coupling
        _, _, bias = coupling.bias(robot.configuration(x), xd)
        np.testing.assert_allclose(coriolis, bias - mech.gravity(x), atol=1e-10)
        # dM_a/dx_i = C_a(e_i) + C_a(e_i)^T (Mdot = C + C^T)
        for i in range(2):
            e = np.eye(2)[i] * h
            dm = (mech.mass_matrix(x + e) - mech.mass_matrix(x - e)) / (2 * h)
            np.testing.assert_allclose(dm, c[i] + c[i].T, atol=1e-7)


@pytest.mark.parametrize("scheme", ["semi-implicit", "rk4"])
def test_a_run_keeps_the_coupling_and_converges(coupled, scheme):
    robot, _ = coupled
    gains = tune(robot, 4, bounds=compute_bounds(robot, samples=256), min_bandwidth=0.0)
    run = simulate(robot, gains, qd=[0.5, -0.4], duration=4.0, dt=1e-3, scheme=scheme)
    names = list(robot.tree.names)
    tree = np.array([robot.tree_coordinates(q) for q in run.q[::100]])
    np.testing.assert_allclose(tree[:, names.index("finger")], -0.5 * tree[:, names.index("j1")] + 0.2, atol=1e-12)
    np.testing.assert_allclose(tree[:, names.index("slide")], 0.05 * tree[:, names.index("j2")], atol=1e-12)
    assert evaluate(run).final_error < 1e-3
    assert run.tau.shape == (run.t.size, 2)


def test_a_batch_equals_one_simulate_per_rollout(coupled):
    robot, _ = coupled
    gains = tune(robot, 4, bounds=compute_bounds(robot, samples=256), min_bandwidth=0.0)
    targets = np.array([[0.5, -0.4], [-0.3, 0.2]])
    batch = simulate_batch(robot, gains, qd=targets, duration=0.5)
    names = list(robot.tree.names)
    for run, qd in zip(batch, targets):
        alone = simulate(robot, gains, qd=qd, duration=0.5)
        np.testing.assert_array_equal(run.q, alone.q)
        tree = np.array([robot.tree_coordinates(q) for q in run.q[::50]])
        np.testing.assert_allclose(tree[:, names.index("finger")], -0.5 * tree[:, names.index("j1")] + 0.2, atol=1e-12)


def test_semi_implicit_agrees_with_rk4(coupled):
    robot, _ = coupled
    gains = tune(robot, 4, bounds=compute_bounds(robot, samples=256))
    a = evaluate(simulate(robot, gains, qd=[0.5, -0.4], duration=2.0))
    b = evaluate(simulate(robot, gains, qd=[0.5, -0.4], duration=2.0, dt=5e-4, scheme="rk4"))
    assert a.l2_error == pytest.approx(b.l2_error, rel=2e-3)


def test_panda_fingers_are_one_tuned_joint():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PdgWarning)
        panda = load_robot("panda")
    assert panda.n == 8 and panda.joint_names[-1] == "panda_finger_joint1"
    assert any("follows its master" in str(w.message) for w in caught)
    # locking the master locks the follower with it, at the coupled value
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        arm = load_robot("panda", lock={"panda_finger_joint1": 0.02})
    assert arm.n == 7 and arm.locked["panda_finger_joint2"] == pytest.approx(0.02)


def test_exports_keep_or_refuse_the_coupling(coupled):
    """MJCF couples the mimic joints with joint equalities (MuJoCo's are soft, hence the
    tolerance) and reproduces the run; Drake's JointStiffnessController cannot leave a
    joint unactuated, so the drake export refuses with the fix."""
    mujoco = pytest.importorskip("mujoco", reason="the MJCF round trip needs MuJoCo (the test extra installs it)")
    from pdg_pin.exporters import export_text

    robot, _ = coupled
    gains = tune(robot, 4, bounds=compute_bounds(robot, samples=256))
    qd, q0 = np.array([0.5, -0.4]), np.array([0.1, 0.2])
    model = mujoco.MjModel.from_xml_string(export_text(robot, gains, "mjcf", qd=qd, q0=q0))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("start").id)
    steps = 2000
    for _ in range(steps):
        mujoco.mj_step(model, data)
    run = simulate(robot, gains, qd=qd, q0=q0, duration=steps * model.opt.timestep)
    assert model.neq == 2
    np.testing.assert_allclose(data.qpos, robot.tree_coordinates(run.q[-1]), atol=1e-4)
    with pytest.raises(ModelError, match="follows 'j1'"):
        export_text(robot, gains, "drake")


# ----------------------------------------------------------------------------- bounds


def _batch(robot):
    from pdg_pin.kernels.coupled import CoupledBatch
    from pdg_pin.kernels.tree import TreeBatch

    coupling = robot.mechanism.coupling
    return CoupledBatch(TreeBatch(robot.model), coupling.s, coupling.b)


def test_the_batched_coupled_terms_equal_the_mechanism(coupled):
    """CoupledBatch (vectorised, S contracted in NumPy) against CoupledMechanism (Pinocchio's
    CRBA, gravity derivatives and Coriolis matrix, one configuration at a time)."""
    robot, _ = coupled
    mech, batch = robot.mechanism, _batch(robot)
    xs = np.array(_configurations(robot))
    frames = batch.frames(xs)
    M, c = batch.christoffel(frames)
    dG = batch.gravity_jacobian(frames)
    for s, x in enumerate(xs):
        np.testing.assert_allclose(M[s], mech.mass_matrix(x), atol=SAME)
        np.testing.assert_allclose(dG[s], mech.gravity_jacobian(x), atol=1e-11)
        for i in range(robot.n):  # christoffel_column(x, i)[k, j] = c_ijk
            np.testing.assert_allclose(c[s, i].T, mech.christoffel_column(x, i), atol=1e-11)
    np.testing.assert_allclose(batch.gravity(frames), [mech.gravity(x) for x in xs], atol=SAME)


def test_the_batched_coupled_gradients_equal_finite_differences(coupled):
    """The exact gradients the refinement uses (quadratic forms of M_a, entries of dM_a and
    of dG_a with their Hessians) against central differences of the batched values."""
    robot, _ = coupled
    batch, n = _batch(robot), robot.n
    xs = np.array(_configurations(robot, 3, seed=2))
    h = 1e-6  # central differences: truncation ~h^2, round-off ~1e-10 relative

    def central(f):
        return np.stack([(f(xs + e) - f(xs - e)) / (2 * h) for e in np.eye(n) * h], axis=-1)

    u = np.random.default_rng(3).normal(size=(len(xs), n))
    fd = central(lambda x: np.einsum("si,sij,sj->s", u, batch.mass_matrix(batch.frames(x)), u))
    np.testing.assert_allclose(batch.quadratic_form_gradient(batch.frames(xs), u), fd, atol=1e-7)
    k, a, b = np.array([0, 1, 1, 0]), np.array([1, 0, 1, 0]), np.array([1, 1, 0, 1])
    values, gradients = batch.mass_derivative_entries_gradient(batch.frames(xs), k, a, b)
    _, dM = batch.mass_matrix_and_derivative(batch.frames(xs))
    np.testing.assert_allclose(values, dM[:, k, a, b], atol=1e-12)
    np.testing.assert_allclose(
        gradients, central(lambda x: batch.mass_matrix_and_derivative(batch.frames(x))[1][:, k, a, b]), atol=1e-7
    )
    for i, j in ((0, 0), (0, 1), (1, 1)):
        index = batch.entry_index(np.full(len(xs), i), np.full(len(xs), j))
        value, gradient, hessian = batch.gravity_entry_derivatives(batch.frames(xs), index)
        np.testing.assert_allclose(value, batch.gravity_jacobian(batch.frames(xs))[:, i, j], atol=1e-12)
        np.testing.assert_allclose(
            gradient, central(lambda x, i=i, j=j: batch.gravity_jacobian(batch.frames(x))[:, i, j]), atol=1e-7
        )
        np.testing.assert_allclose(
            hessian,
            central(lambda x, index=index: batch.gravity_entry_derivatives(batch.frames(x), index, hessian=False)[1]),
            atol=1e-6,
        )


def _same_bounds(fast, slow, rtol):
    for key in ("lambda_min", "beta", "k_c", "k_g"):
        assert getattr(fast, key) == pytest.approx(getattr(slow, key), rel=rtol), key
    np.testing.assert_allclose(fast.k_gi, slow.k_gi, rtol=rtol, atol=1e-9 * slow.k_g)
    np.testing.assert_allclose(fast.inertia_max, slow.inertia_max, rtol=rtol)


def test_coupled_bounds_take_the_vectorised_path_and_equal_the_slow_one(coupled, monkeypatch):
    """compute_bounds on a mimic coupling runs on CoupledBatch (never one configuration at a
    time) and gives the numbers of the mechanism's path (PointObjectives, L-BFGS-B with
    finite differences) from the same samples: both refine to the same maxima (1e-9)."""
    robot, _ = coupled
    slow = compute_bounds(robot, dynamics=robot.mechanism)
    from pdg_pin.bounds import objectives

    def refuse(*args, **kwargs):
        raise AssertionError("the coupled robot took the one-configuration path")

    monkeypatch.setattr(objectives.PointObjectives, "evaluate", refuse)
    fast = compute_bounds(robot)
    _same_bounds(fast, slow, 1e-9)


def test_coupled_bounds_equal_a_dense_search_on_pinocchios_mimic_model(coupled):
    """Independent reference: Pinocchio's own mimic model (CRBA and gravity, exact in 4.1),
    on a dense grid of the 2-D box, polished by SciPy; the gravity Jacobian by central
    differences of its gravity."""
    from scipy.optimize import minimize

    robot, mimic = coupled
    data = mimic.createData()
    b = compute_bounds(robot)
    h = 1e-6

    def mass(x):
        m = pin.crba(mimic, data, np.asarray(x, float))
        return np.triu(m) + np.triu(m, 1).T

    def jacobian(x):
        x = np.asarray(x, float)
        return np.stack(
            [
                (pin.computeGeneralizedGravity(mimic, data, x + e) - pin.computeGeneralizedGravity(mimic, data, x - e))
                / (2 * h)
                for e in np.eye(2) * h
            ],
            axis=1,
        )

    grid = np.stack(
        np.meshgrid(*(np.linspace(lo, hi, 61) for lo, hi in zip(robot.sample_lower, robot.sample_upper))), -1
    )
    grid = grid.reshape(-1, 2)
    box = list(zip(robot.sample_lower, robot.sample_upper))

    def sup(f, values=None):  # the grid's maximum, polished from its 4 best points (several
        # basins) by Nelder-Mead: derivative-free, so the finite differences' noise does not stop it
        values = np.array([f(x) for x in grid]) if values is None else values
        starts = grid[np.argsort(-values)[:4]]
        options = {"xatol": 1e-10, "fatol": 1e-15, "maxiter": 2000}
        return max(
            values.max(),
            *(-minimize(lambda x: -f(x), x0, method="Nelder-Mead", bounds=box, options=options).fun for x0 in starts),
        )

    def found(bound, reference):
        assert bound == pytest.approx(reference, rel=1e-8)

    on_grid = np.array([jacobian(x) for x in grid])
    found(-b.lambda_min, sup(lambda x: -np.linalg.eigvalsh(mass(x))[0]))
    found(b.beta, sup(lambda x: np.linalg.eigvalsh(mass(x))[-1]))
    for i in range(2):
        found(b.inertia_max[i], sup(lambda x, i=i: mass(x)[i, i]))
        # each entry with each sign; the central differences are good to ~1e-9 relative
        found(
            b.k_gi[i],
            2
            * max(
                sup(lambda x, i=i, j=j, sign=sign: sign * jacobian(x)[i, j], sign * on_grid[:, i, j])
                for j in range(2)
                for sign in (1, -1)
            ),
        )
        assert b.k_gi[i] == pytest.approx(2 * np.abs(jacobian(b.q_k_gi[i])[i]).max(), rel=1e-9)


def test_panda_bounds_on_the_vectorised_path_equal_the_slow_one():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        panda = load_robot("panda")
    fast = compute_bounds(panda)
    slow = compute_bounds(panda, dynamics=panda.mechanism)
    # the same 4096 samples refined by Newton/BFGS (exact gradients, 16 starts per row) and
    # by L-BFGS-B (finite differences, 1 start): every maximum found by both, to 1e-9 (with
    # 1024 samples the slow path's one start per row misses k_g by 0.4 %; the fast finds it)
    _same_bounds(fast, slow, 1e-9)


@pytest.mark.parametrize("multiplier,periodic", [("-0.5", False), ("-1.0", True), ("2.0", True)])
def test_a_continuous_master_is_periodic_only_if_its_followers_repeat_with_it(tmp_path, multiplier, periodic):
    """x + 2 pi is the same posture only when every follower turns a whole number of turns:
    otherwise the bounds take the master over its one-turn box, not as periodic (the
    search would wrap a point it found outside the box back into it)."""
    links = "".join(_LINK.format(name, mass) for name, mass in (("l1", 1.0), ("l2", 0.7), ("l3", 0.3), ("l4", 0.2)))
    text = URDF.format(links=links).replace('<joint name="j1" type="revolute">', '<joint name="j1" type="continuous">')
    text = text.replace('multiplier="-0.5"', f'multiplier="{multiplier}"')
    path = tmp_path / "continuous.urdf"
    path.write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        robot = load_robot(path)
    assert robot.periodic.tolist() == [periodic, False]
    b = compute_bounds(robot, samples=256, quantities={"k_g"})
    assert np.all(np.abs(b.q_k_gi[:, 0]) <= np.pi)
    slow = compute_bounds(robot, samples=256, quantities={"k_g"}, dynamics=robot.mechanism)
    assert np.all(b.k_gi >= slow.k_gi * (1 - 1e-9))
    if not periodic:  # no box of the master holds every posture: nothing to certify over
        with pytest.raises(ModelError, match="continuous joint 'j1' has a mimic follower"):
            compute_bounds(robot, samples=256, certify=True)
    else:
        assert compute_bounds(robot, samples=256, certify=True).k_g_upper >= b.k_g * (1 - 1e-12)
