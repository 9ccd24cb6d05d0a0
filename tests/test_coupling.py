"""Mimic joints follow their masters (pdg_pin/coupling.py): the reduced dynamics against
Pinocchio's own mimic model (an independent algorithm where Pinocchio 4.1 is exact: CRBA,
RNEA, gravity), derivatives against finite differences, and closed-loop runs in which the
mimic joint never leaves its coupling."""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest

from pdg_pin import PdgWarning, compute_bounds, evaluate, load_robot, simulate, simulate_batch, tune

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
_LINK = ('<link name="{0}"><inertial><origin xyz="0 0.1 0.02"/><mass value="{1}"/>'
         '<inertia ixx="2e-3" ixy="1e-4" ixz="0" iyy="1e-3" iyz="0" izz="2e-3"/></inertial></link>')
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
        np.testing.assert_allclose(tree[:, names.index("finger")], -0.5 * tree[:, names.index("j1")] + 0.2,
                                   atol=1e-12)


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
    from pdg_pin import ModelError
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
