"""The four-bar with slider as a closed chain: URDF extension, kinematics, reduced
dynamics, bounds, constrained PD+G simulation."""

from __future__ import annotations

import copy
import dataclasses
import json
import math

import numpy as np
import pinocchio as pin
import pytest

from pdg_pin import ModelError, UrdfError, compute_bounds, load_robot, simulate, tune
from pdg_pin.bounds.compute import DynamicsBounds
from pdg_pin.cli import main
from pdg_pin.intake.loop_closure import parse_loop_closures
from pdg_pin.intake.registry import shipped_models
from pdg_pin.model.closed_chain import ClosedChain
from pdg_pin.model.closed_chain_mechanism import ClosedChainMechanism
from pdg_pin.paper import errata
from pdg_pin.paper.fourbar import PAPER_KG, Q0, QD, PaperGravityDynamics, coupler, paper_gravity, table6_gains
from pdg_pin.simulation.controller import Controller
from pdg_pin.simulation.steppers import stepper_for
from pdg_pin.tuning.gains import Gains

#: The tolerances: closure after projection and over a run [m]; eq. 47 [rad, m].
CLOSURE_TOL = 1e-9
KINEMATICS_TOL = 1e-9
#: Final error of a controlled run [rad].
CONVERGED = 1e-3
#: Relative energy drift over 2 s of free motion.
ENERGY_RTOL = 1e-4
#: Samples for bounds in tests: a 2-D box; refinement closes the gap to the supremum.
SAMPLES = 256


@pytest.fixture(scope="module")
def fourbar():
    return load_robot("fourbar")


@pytest.fixture(scope="module")
def chain(fourbar) -> ClosedChain:
    return fourbar.closed_chain


@pytest.fixture(scope="module")
def bounds(fourbar) -> DynamicsBounds:
    return compute_bounds(fourbar, samples=SAMPLES)


def _grid(chain: ClosedChain, count: int = 5) -> list[np.ndarray]:
    lo, hi = chain.lower, chain.upper
    return [np.array([a, b]) for a in np.linspace(lo[0], hi[0], count) for b in np.linspace(lo[1], hi[1], count)]


# ----------------------------------------------------------------------------- URDF


def test_fourbar_loads_as_closed_chain(fourbar):
    assert fourbar.is_closed_chain
    assert fourbar.actuated_joints == ("crank1_joint", "crank2_joint")
    assert fourbar.passive_joints == ("coupler_joint", "slider_joint")
    assert [c.name for c in fourbar.closures] == ["slider_pin"]
    closure = fourbar.closures[0]
    assert (closure.parent, closure.child, closure.kind) == ("crank2", "slider_block", "revolute")
    np.testing.assert_allclose(closure.placement.translation, [0, 0.24, 0])


def test_other_urdf_tools_ignore_the_extension():
    path = str(shipped_models()["fourbar"])
    model = pin.buildModelFromUrdf(path)  # Pinocchio: the tree only, the closure ignored
    assert model.nv == 4 and list(model.names[1:]) == ["crank1_joint", "coupler_joint", "slider_joint", "crank2_joint"]
    import yourdfpy

    assert len(yourdfpy.URDF.load(path, load_meshes=False).joint_names) == 4


def test_open_chains_have_no_closure(planar2):
    assert not planar2.is_closed_chain
    assert planar2.actuated_joints == planar2.joint_names and planar2.passive_joints == ()


_GENERIC = """<?xml version="1.0"?>
<robot name="parallelogram" xmlns:pdg="urn:pdg_pin:urdf-extensions:1">
  <link name="base"/>
  {links}
  <joint name="a" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="1 0 0"/><limit lower="0.5" upper="2.5" effort="10" velocity="10"/></joint>
  <joint name="b" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0.2 0"/>
    <axis xyz="1 0 0"/><limit lower="-3.0" upper="-0.1" effort="10" velocity="10"/></joint>
  <joint name="tip" type="fixed"><parent link="l2"/><child link="l2_tip"/><origin xyz="0 0.3 0"/></joint>
  <link name="l2_tip"/>
  <joint name="c" type="revolute"><parent link="base"/><child link="l3"/><origin xyz="0 0.3 0"/>
    <axis xyz="1 0 0"/><limit lower="0.1" upper="3.0" effort="10" velocity="10"/></joint>
  <pdg:loop_closure name="cut" type="{kind}">
    <pdg:parent link="l3"/><pdg:child link="l2_tip"/><pdg:origin xyz="0 0.2 0"/>
  </pdg:loop_closure>
  {transmission}
</robot>"""
_LINK = (
    '<link name="{0}"><inertial><origin xyz="0 0.1 0"/><mass value="0.1"/>'
    '<inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-4"/></inertial></link>'
)
_TRANSMISSION = '<transmission name="t"><joint name="a"/><actuator name="m"/></transmission>'


def _generic(tmp_path, *, kind="spherical", transmission=_TRANSMISSION):
    text = _GENERIC.format(
        links="".join(_LINK.format(n) for n in ("l1", "l2", "l3")), kind=kind, transmission=transmission
    )
    path = tmp_path / "parallelogram.urdf"
    path.write_text(text)
    return path


def test_any_urdf_with_a_closure_loads_the_same_way(tmp_path):
    """A 1-DOF parallelogram (crank 0.2 m, coupler 0.3 m, rocker 0.2 m, ground 0.3 m):
    the rocker angle equals the crank angle, the coupler stays parallel to the ground."""
    robot = load_robot(_generic(tmp_path))
    assert robot.actuated_joints == ("a",) and set(robot.passive_joints) == {"b", "c"}
    chain = robot.closed_chain
    for angle in (0.7, 1.3, 2.2):
        x = robot.tree_coordinates(chain.assemble([angle]))
        names = robot.tree.names
        assert chain.closure_error(chain.assemble([angle])) < CLOSURE_TOL
        assert x[names.index("c")] == pytest.approx(angle, abs=1e-9)
        assert x[names.index("b")] == pytest.approx(-angle, abs=1e-9)
    assert compute_bounds(robot, samples=16, refine=False).n == 1


def test_closed_chain_without_transmission_is_refused(tmp_path):
    with pytest.raises(ModelError, match="transmission"):
        load_robot(_generic(tmp_path, transmission=""))


def test_malformed_closure_is_refused(tmp_path):
    with pytest.raises(UrdfError, match="type"):
        load_robot(_generic(tmp_path, kind="weld"))
    from pdg_pin.intake.urdf import parse_urdf

    text = _generic(tmp_path).read_text().replace('<pdg:child link="l2_tip"/>', '<pdg:child link="nope"/>')
    with pytest.raises(UrdfError, match="nope"):
        parse_loop_closures(parse_urdf(text).root)


def test_mobility_must_match_the_actuated_joints(tmp_path):
    text = shipped_models()["fourbar"].read_text()
    start = text.index('<transmission name="crank2_transmission">')
    path = tmp_path / "fourbar_one_motor.urdf"
    path.write_text(text[:start] + text[text.index("</transmission>", start) + len("</transmission>") :])
    with pytest.raises(ModelError, match="2 degree"):
        _ = load_robot(path).closed_chain  # the mobility is checked when the chain is built


# ----------------------------------------------------------------------------- kinematics


def test_kinematics_agree_with_eq47(fourbar, chain):
    names = fourbar.tree.names
    for x_a in [*_grid(chain), np.array(Q0), np.array(QD)]:
        q = chain.assemble(x_a)
        x = fourbar.tree_coordinates(q)
        a, b = coupler(*x_a)
        angle = x[names.index("crank1_joint")] + x[names.index("coupler_joint")]
        assert math.remainder(angle - a, 2 * math.pi) == pytest.approx(0.0, abs=KINEMATICS_TOL)
        assert x[names.index("slider_joint")] == pytest.approx(b, abs=KINEMATICS_TOL)
        assert chain.closure_error(q) < CLOSURE_TOL


def test_the_paper_start_is_degenerate_only_in_the_printed_formula(chain):
    """q0 = (0, pi/2): X = 0, so the printed B = X / cos(A) is 0/0; the mechanism stands
    there with a vertical coupler, A = pi/2, B = C2 = 0.24 m."""
    x = 0.1 + 0.24 * math.cos(Q0[1]) - 0.1 * math.cos(Q0[0])
    assert abs(x) < 1e-15
    a, b = coupler(*Q0)
    assert a == pytest.approx(math.pi / 2) and b == pytest.approx(0.24)
    q = chain.assemble(Q0)
    assert chain.closure_error(q) < CLOSURE_TOL
    assert np.isfinite(chain.basis(q)).all()


def test_projection_from_a_perturbed_configuration(fourbar, chain):
    rng = np.random.default_rng(3)
    for x_a in _grid(chain, 3):
        q = chain.assemble(x_a)
        noisy = pin.integrate(chain.model, q, 1e-3 * rng.standard_normal(chain.nv))
        projected = chain.assemble(x_a, guess=noisy)
        assert chain.closure_error(projected) < CLOSURE_TOL
        np.testing.assert_allclose(projected, q, atol=1e-9)


def test_the_fourbar_assembles_on_the_whole_turn(fourbar, chain):
    """The crank-2 tip circle stays 0.14 m from O1, crank 1 is 0.1 m: B >= 0.04 m, never 0."""
    q = chain.assemble([math.pi, math.pi])
    assert fourbar.tree_coordinates(q)[fourbar.tree.names.index("slider_joint")] == pytest.approx(0.04, abs=1e-9)


def test_outside_the_assembly_range_is_a_clear_error(tmp_path):
    chain = load_robot(_generic(tmp_path)).closed_chain
    # the path from the reference crosses the collinear singularity at a = 0, and the
    # rocker would be at -1.0 rad, below its limit 0.1: either way a one-line error
    with pytest.raises(ModelError, match=r"cannot be assembled|outside their limits"):
        chain.assemble([-1.0])


def test_jacobian_and_basis(chain):
    rng = np.random.default_rng(0)
    h = 1e-6  # central differences: error ~h^2
    for x_a in _grid(chain, 3):
        q = chain.assemble(x_a)
        v = rng.standard_normal(chain.nv)
        fd = (
            chain.residual(pin.integrate(chain.model, q, h * v)) - chain.residual(pin.integrate(chain.model, q, -h * v))
        ) / (2 * h)
        np.testing.assert_allclose(chain.jacobian(q) @ v, fd, atol=1e-8)
        s = chain.basis(q)
        np.testing.assert_allclose(chain.jacobian(q) @ s, 0.0, atol=1e-12)
        # S = dq/dx_a: compare with assemblies at x_a +- h
        for i in range(chain.na):
            e = np.zeros(chain.na)
            e[i] = 1e-6
            dq = pin.difference(chain.model, chain.assemble(x_a - e, guess=q), chain.assemble(x_a + e, guess=q)) / 2e-6
            np.testing.assert_allclose(s[:, i], dq, atol=1e-7)


# ----------------------------------------------------------------------------- dynamics


def test_reduced_gravity_is_the_gradient_of_the_potential(fourbar, chain):
    dyn = fourbar.mechanism
    h = 1e-5  # central difference of U along the manifold: error ~h^2 U''' ~ 1e-10
    for x_a in _grid(chain, 4):
        g = dyn.gravity(x_a)
        for i in range(2):
            e = np.zeros(2)
            e[i] = h
            du = (chain.potential_energy(chain.assemble(x_a + e)) - chain.potential_energy(chain.assemble(x_a - e))) / (
                2 * h
            )
            assert g[i] == pytest.approx(du, abs=1e-8)


@pytest.mark.parametrize("frame", [pin.ReferenceFrame.LOCAL, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED])
def test_reduced_acceleration_equals_pinocchio_constraint_dynamics(chain, frame):
    """Independent algorithm: Pinocchio's constraintDynamics with CONTACT_3D (its zero
    out-of-plane row regularised by the proximal mu > 0)."""
    models, datas = chain.constraint_models(frame)
    prox = pin.ProximalSettings(1e-14, 1e-10, 100)  # accuracy, mu, max iterations
    rng = np.random.default_rng(1)
    for x_a in _grid(chain, 3):
        q = chain.assemble(x_a)
        v_a, tau_a = rng.standard_normal(2), rng.standard_normal(2) * 0.3
        tau = np.zeros(chain.nv)
        tau[chain.ia] = tau_a
        ddq = pin.constraintDynamics(chain.model, chain.data, q, chain.basis(q) @ v_a, tau, models, datas, prox)
        np.testing.assert_allclose(chain.acceleration(q, v_a, tau_a), ddq[chain.ia], rtol=1e-7, atol=1e-7)


def test_reduced_coriolis_is_the_christoffel_form_of_m_a(fourbar, chain):
    """b_a - G_a (Lagrange on the manifold) = C_a(x, xd) xd with c_ijk of M_a (FD)."""
    dyn = fourbar.mechanism
    rng = np.random.default_rng(2)
    for x_a in _grid(chain, 3):
        q = chain.assemble(x_a)
        v_a = rng.standard_normal(2)
        _, m_a, b_a = chain.bias(q, v_a)
        c = dyn.christoffel(x_a)  # [i, j, k]
        coriolis = np.einsum("ijk,i,j->k", c, v_a, v_a)
        np.testing.assert_allclose(b_a - dyn.gravity(x_a), coriolis, rtol=1e-6, atol=1e-8)
        np.testing.assert_allclose(dyn.mass_matrix(x_a), m_a, atol=1e-15)
        np.testing.assert_allclose(c, np.transpose(c, (1, 0, 2)), atol=1e-9)  # c_ijk = c_jik


def test_closure_derivatives_on_every_row(chain):
    """J = dr/dv and H(u, w) (polarised drift) = d/dt J(q + t w) u on all six rows of the
    revolute cut, at random configurations off the manifold. On the planar four-bar the
    axis rows vanish identically, so the cut's axis is tilted here (a copy of the chain):
    the axis-alignment formulas are exercised too."""
    tilted = copy.copy(chain)
    tilted.closures = (dataclasses.replace(chain.closures[0], axis=np.array([0.6, 0.0, 0.8])),)
    tilted._set_active(np.ones(chain.m, dtype=bool))  # every row, structural zeros kept
    rng = np.random.default_rng(7)
    h = 1e-5  # central differences: error ~h^2 |d3r| ~ 1e-10
    for _ in range(5):
        q = tilted.tree_configuration(rng.uniform(-2, 2, tilted.nv))
        basis = rng.standard_normal((tilted.nv, 3))
        jac, hess = tilted.jacobian(q), tilted.closure_hessian(q, basis)
        assert np.abs(hess[3:]).max() > 1e-2 and np.abs(jac[3:]).max() > 1e-2  # the axis rows are there
        for j in range(3):
            plus, minus = (
                pin.integrate(tilted.model, q, h * basis[:, j]),
                pin.integrate(tilted.model, q, -h * basis[:, j]),
            )
            np.testing.assert_allclose(
                jac @ basis[:, j], (tilted.residual(plus) - tilted.residual(minus)) / (2 * h), atol=1e-8
            )
            np.testing.assert_allclose(
                hess[:, :, j], (tilted.jacobian(plus) - tilted.jacobian(minus)) / (2 * h) @ basis, atol=1e-8
            )
    assert chain.jacobian(chain.reference_q).shape == (2, chain.nv)  # the original is untouched


def test_basis_derivative_is_the_second_derivative_of_the_assembly(chain):
    """dS/dx_a (implicit function of J S = 0) against central differences of S between
    assemblies at x_a +- h e_j."""
    h = 1e-5  # error ~h^2 |d3q/dx3| ~ 1e-10
    for x_a in _grid(chain, 3):
        q = chain.assemble(x_a)
        ds = chain.basis_derivative(q)
        for j in range(chain.na):
            e = np.zeros(chain.na)
            e[j] = h
            fd = (chain.basis(chain.assemble(x_a + e, guess=q)) - chain.basis(chain.assemble(x_a - e, guess=q))) / (
                2 * h
            )
            np.testing.assert_allclose(ds[:, :, j], fd, atol=1e-8)
        np.testing.assert_allclose(ds, np.transpose(ds, (0, 2, 1)), atol=1e-12)  # d2q/dx_i dx_j


def _potential_hessian(chain, x_a, h):
    """d2U/dx_a2 by central second differences of the potential energy at assemblies."""
    n, out = chain.na, np.empty((chain.na, chain.na))
    step = np.eye(n) * h
    for i in range(n):
        for j in range(n):
            u = [
                chain.potential_energy(chain.assemble(x_a + a * step[i] + b * step[j]))
                for a, b in ((1, 1), (1, -1), (-1, 1), (-1, -1))
            ]
            out[i, j] = (u[0] - u[1] - u[2] + u[3]) / (4 * h * h)
    return out


def _box_points(chain):
    if chain.na == 2:
        return _grid(chain, 4)
    return [np.array([v]) for v in np.linspace(chain.lower[0], chain.upper[0], 5)]


@pytest.mark.parametrize("robot", ["fourbar", "parallelogram"])
def test_analytic_derivatives_equal_finite_differences(robot, fourbar, tmp_path):
    """dG_a/dx_a and dM_a/dx_a (analytic, at one assembly) against the slow reference, the
    central differences of G_a and M_a between assemblies (step FD_STEP = 1e-4: truncation
    ~h^2/6 |d3| ~ 1e-9), and dG_a against the Hessian of the potential energy alone (second
    differences, h = 1e-3: truncation ~h^2/12 |d4 U| ~ 1e-7), which is symmetric."""
    mech = (fourbar if robot == "fourbar" else load_robot(_generic(tmp_path))).mechanism
    chain = mech.chain
    for x_a in _box_points(chain):
        dg = mech.gravity_jacobian(x_a)
        np.testing.assert_allclose(dg, mech.gravity_jacobian_fd(x_a), rtol=1e-6, atol=1e-8)
        np.testing.assert_allclose(dg, dg.T, atol=1e-12)
        np.testing.assert_allclose(dg, _potential_hessian(chain, x_a, 1e-3), atol=1e-5)
        dm = mech.mass_derivatives(x_a)
        np.testing.assert_allclose(dm, mech.mass_derivatives_fd(x_a), rtol=1e-6, atol=1e-10)


def test_assembly_from_anchors_is_the_continuation_from_the_reference(chain):
    """The mechanism starts Newton from the nearest known assembly (anchors over the box):
    in random order and revisited, it lands on the same configuration (same branch) as a
    continuation from the reference."""
    mech = ClosedChainMechanism(chain)
    rng = np.random.default_rng(11)
    xs = chain.lower + (chain.upper - chain.lower) * rng.random((40, 2))
    for x_a in np.vstack([xs, xs[::-1], xs + 1e-6]):
        np.testing.assert_allclose(mech.configuration(x_a), chain.assemble(x_a), atol=1e-10)
    assert len(mech._anchors) > 10


#: Batched against one-at-a-time terms: both assemble to the Newton tolerance (residual
#: < 1e-13 m; J_p's smallest singular value ~0.1 on these loops: q within ~1e-12 rad of
#: each other), so the terms agree to ~1e-12 relative; 1e-9 leaves room, and a wrong
#: formula (a missing term of dS or of dM/dq) is off by far more.
BATCH_RTOL = 1e-9


@pytest.mark.parametrize("robot", ["fourbar", "parallelogram", "parallelogram-revolute"])
def test_batched_terms_equal_one_at_a_time(robot, fourbar, tmp_path):
    """M_a, dG_a/dx_a and the Christoffel symbols of a batch (vectorised assembly and
    terms, :mod:`pdg_pin.model.closed_chain_batch`) equal the mechanism's one at a time."""
    if robot == "fourbar":
        chain = fourbar.closed_chain
    else:
        chain = load_robot(
            _generic(tmp_path, kind="revolute" if robot.endswith("revolute") else "spherical")
        ).closed_chain
    batched, single = ClosedChainMechanism(chain), ClosedChainMechanism(chain)
    rng = np.random.default_rng(5)
    xs = chain.lower + (chain.upper - chain.lower) * rng.random((64, chain.na))
    mass, gravity, symbols = batched.batch_terms(xs)
    assert batched._batch is not None  # the vectorised path ran
    for k, x_a in enumerate(xs):
        inertia = np.abs(mass[k]).max()  # the scale of M_a and of its derivatives (c_ijk)
        for got, want, scale in (
            (mass[k], single.mass_matrix(x_a), inertia),
            (gravity[k], single.gravity_jacobian(x_a), np.abs(gravity[k]).max()),
            (symbols[k], single.christoffel(x_a), inertia),
        ):
            np.testing.assert_allclose(got, want, rtol=BATCH_RTOL, atol=BATCH_RTOL * scale)
    # the batch's assemblies became anchors: later single queries start from them
    assert len(batched._anchors) > 10
    np.testing.assert_allclose(batched.configuration(xs[3]), chain.assemble(xs[3]), atol=1e-10)


def test_batch_falls_back_to_one_at_a_time(tmp_path):
    """A configuration the batch cannot settle (outside the passive limits) is done one at
    a time: the same one-line error as :meth:`ClosedChain.assemble`."""
    chain = load_robot(_generic(tmp_path)).closed_chain
    with pytest.raises(ModelError, match=r"cannot be assembled|outside their limits"):
        ClosedChainMechanism(chain).batch_terms(np.array([[0.7], [-1.0]]))


def test_bounds_with_and_without_the_batch(fourbar):
    """compute_bounds on the vectorised sampling equals the one-at-a-time sampling (the
    refinement runs one at a time in both)."""
    fast = compute_bounds(fourbar, samples=SAMPLES)
    robot = load_robot("fourbar")
    robot.mechanism._batch = None  # no batch: one configuration at a time
    slow = compute_bounds(robot, samples=SAMPLES)
    for key in ("lambda_min", "beta", "k_c", "k_g"):
        assert getattr(fast, key) == pytest.approx(getattr(slow, key), rel=BATCH_RTOL)
    np.testing.assert_allclose(fast.k_gi, slow.k_gi, rtol=BATCH_RTOL)
    np.testing.assert_allclose(fast.inertia_max, slow.inertia_max, rtol=BATCH_RTOL)


def _free_motion(fourbar, chain, x0, *, duration, dt):
    """The mechanism's own stepper with no control at all: zero gains and a gravity-free
    controller model (G_c = 0), so tau = 0."""
    free = fourbar.model.copy()
    free.gravity = pin.Motion.Zero()
    zero = np.zeros(chain.na)
    controller = Controller(zero, zero, zero, chain.reference_q, np.zeros(chain.na, bool), free)
    steps = round(duration / dt)
    q = np.empty((steps + 1, chain.model.nq))
    v = np.zeros((steps + 1, chain.nv))
    q[0] = chain.assemble(x0)
    assert stepper_for(fourbar.mechanism, controller, dt, "rk4").run(q[0], v[0], q[1:], v[1:], lambda k: True) == steps
    return q, v


def test_free_motion_conserves_energy(fourbar, chain):
    """2 s of uncontrolled, undamped motion (RK4, dt = 5e-4, closure projected)."""
    qs, vs = _free_motion(fourbar, chain, (0.6, 0.4), duration=2.0, dt=5e-4)
    energy = np.array([chain.kinetic_energy(q, v) + chain.potential_energy(q) for q, v in zip(qs[::50], vs[::50])])
    x = np.array([chain.actuated(q) for q in qs[::50]])
    assert np.ptp(x[:, 0]) > 0.5  # it really moved
    swing = chain.potential_energy(qs[0]) - min(chain.potential_energy(q) for q in qs[::50])
    assert np.max(np.abs(energy - energy[0])) < ENERGY_RTOL * swing
    assert max(chain.closure_error(q) for q in qs[::50]) < CLOSURE_TOL


# ----------------------------------------------------------------------------- bounds, tuning


def test_bounds_are_of_the_reduced_dynamics(fourbar, chain, bounds):
    assert bounds.joint_names == fourbar.actuated_joints
    assert 0 < bounds.lambda_min < bounds.beta
    dyn = fourbar.mechanism
    rng = np.random.default_rng(5)
    xs = chain.lower + (chain.upper - chain.lower) * rng.random((64, 2))
    sampled = max(np.abs(dyn.gravity_jacobian(x)).max(axis=1).max() for x in xs)
    assert 2 * sampled <= bounds.k_g * (1 + 1e-9)  # a supremum is above any sample


def test_table6_bounds_of_our_model(fourbar):
    """docs/paper.md's numbers (default samples, seed and refinement), to the printed digits."""
    b = compute_bounds(fourbar)
    assert f"{b.k_g:.4g}" == "2.672" and [f"{k:.3g}" for k in b.k_gi] == ["0.95", "2.67"]
    assert (f"{b.lambda_min:.3g}", f"{b.beta:.3g}", f"{b.k_c:.3g}") == ("0.000616", "0.0406", "0.136")


def test_closed_chain_gets_one_gain_by_default(fourbar, bounds):
    uniform = tune(fourbar, 3, bounds=bounds)
    np.testing.assert_allclose(uniform.kp, [bounds.k_g, bounds.k_g])
    per_joint = tune(fourbar, 3, bounds=bounds, per_joint=True)
    np.testing.assert_allclose(per_joint.kp, bounds.k_gi)
    assert uniform.joint_names == fourbar.actuated_joints


def test_paper_gravity_is_not_a_gradient_and_gives_erratas_kg(fourbar):
    """Errata: dg1/dq2 != dg2/dq1; k_g with n = 2 is about 5.7 over the q0-qd box."""
    dyn = PaperGravityDynamics(fourbar.mechanism)
    jac = dyn.gravity_jacobian(np.array([0.7, 0.3]))
    assert abs(jac[0, 1] - jac[1, 0]) > 0.1
    dyn.lower, dyn.upper = np.array([0.0, -math.pi / 4]), np.array([math.pi / 2, math.pi / 2])
    b = compute_bounds(fourbar, samples=SAMPLES, dynamics=dyn)
    assert b.k_g == pytest.approx(errata.FOURBAR_PRINTED_G_KG_ON_TASK_BOX, rel=0.02)
    assert b.k_g != pytest.approx(PAPER_KG, rel=0.1)
    np.testing.assert_allclose(paper_gravity(np.array(QD)), dyn.gravity(np.array(QD)))


# ----------------------------------------------------------------------------- simulation


@pytest.mark.parametrize("method", [1, 2, 3, 4])
def test_every_method_converges_from_the_paper_start(fourbar, chain, bounds, method):
    gains = table6_gains(fourbar, method, bounds)
    run = simulate(fourbar, gains, qd=QD, q0=Q0, duration=10.0, dt=1e-3)
    assert np.max(np.abs(run.x[-1] - np.array(QD))) < CONVERGED
    assert run.closure_error.max() < CLOSURE_TOL
    # recorded states are assembled configurations: check them independently
    for q in run.q[:: len(run.q) // 20]:
        assert chain.closure_error(q) < CLOSURE_TOL
    np.testing.assert_allclose(run.x, np.array([chain.actuated(q) for q in run.q]), atol=1e-12)


# ----------------------------------------------------------------------------- CLI


def test_cli_bounds_and_tune(capsys):
    assert main(["bounds", "fourbar", "--samples", "64", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["joint_names"] == ["crank1_joint", "crank2_joint"]
    assert out["closed_chain"]["passive"] == ["coupler_joint", "slider_joint"]
    assert main(["tune", "fourbar", "--method", "3", "--samples", "64", "--no-refine", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["kp"][0] == out["kp"][1]
    assert main(["tune", "fourbar", "--method", "3", "--per-joint", "--samples", "64", "--no-refine", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["kp"][0] != out["kp"][1]
    assert main(["bounds", "planar2", "--gravity", "paper", "--samples", "8"]) == 2


def test_semi_implicit_agrees_with_rk4(fourbar, bounds):
    """The default scheme against RK4 (4 stages, closure projected at each) over the first
    second, where the transient is: Method 4's Kd / lambda_min(M_a) ~ 2200 1/s makes the
    damping mode faster than dt = 1 ms, so the first-order scheme's torque is ~2 % off
    there (L2 ~0.1 %); RK4 at dt/2 is the reference."""
    from pdg_pin import evaluate, simulate

    gains = table6_gains(fourbar, 4, bounds)
    fast = evaluate(simulate(fourbar, gains, qd=QD, q0=Q0, duration=1.0, dt=1e-3))
    slow = evaluate(simulate(fourbar, gains, qd=QD, q0=Q0, duration=1.0, dt=5e-4, scheme="rk4"))
    assert fast.l2_error == pytest.approx(slow.l2_error, rel=3e-3)
    assert fast.tau_rms == pytest.approx(slow.tau_rms, rel=4e-2)


def test_cli_simulate_fourbar_json(capsys):
    argv = [
        "simulate",
        "fourbar",
        "--method",
        "3",
        "--q0",
        "0",
        "1.5708",
        "--qd",
        "1.5708",
        "-0.7854",
        "--duration",
        "2",
        "--samples",
        "64",
        "--json",
    ]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    for key in (
        "robot",
        "method",
        "kp",
        "kd",
        "qd",
        "q0",
        "duration",
        "dt",
        "steps",
        "q_final",
        "diverged",
        "metrics",
        "q_final_full",
        "closure_error_max",
    ):
        assert key in out, key
    assert len(out["q_final"]) == len(out["kp"]) == len(out["kd"]) == 2
    assert len(out["q_final_full"]) == 4 and out["steps"] == 2000
    assert out["closure_error_max"] < CLOSURE_TOL and not out["diverged"]


def test_cli_reproduce_fourbar_writes_table6(tmp_path, capsys):
    """table6.md beside the report, and Table 6 inside report.md and report.html too (the
    page is self-contained: it names no other file for its content)."""
    from pdg_pin.views._markdown import markdown_html

    assert (
        main(
            [
                "reproduce",
                "fourbar",
                "--out",
                str(tmp_path / "r"),
                "--samples",
                "64",
                "--no-refine",
                "--html",
                "--speed",
                "4",
                "--json",
            ]
        )
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert {"positions.png", "l2.png", "tau.png", "table6.md", "report.md"} <= set(out["files"])
    heading, _, body = (tmp_path / "r" / "table6.md").read_text(encoding="utf-8").partition("\n")
    assert heading.startswith("# Table 6") and "| 4 | 5.85 | 1.4618 |" in body
    assert f"## {heading[2:]}\n{body}" in (tmp_path / "r" / "report.md").read_text(encoding="utf-8")
    assert markdown_html(body.strip()) in (tmp_path / "r" / "report.html").read_text(encoding="utf-8")
    rows = {row["method"]: row for row in out["table6"]["rows"]}
    assert rows[4]["paper"] == [5.85, 1.4618]
    assert rows[3]["ours"][0] == pytest.approx(out["table6"]["k_g"]["ours"])
    assert all(not run["diverged"] for run in out["runs"])


def _constraint_dynamics_run(chain, kp, kd, qd, q0, *, duration, dt):
    """Slow, independent twin: RK4 on the full (q, v) with Pinocchio's constraintDynamics
    (CONTACT_3D, proximal mu > 0, Baumgarte stabilisation only, no projection)."""
    models, datas = chain.constraint_models(pin.ReferenceFrame.LOCAL)
    models[0].setBaumgarteCorrectorParameters(pin.BaumgarteCorrectorParameters(400.0, 40.0))  # Kp, Kd [1/s^2, 1/s]
    prox = pin.ProximalSettings(1e-12, 1e-10, 100)
    qd = np.asarray(qd)

    def accel(q, v):
        g_a = chain.basis(q).T @ pin.computeGeneralizedGravity(chain.model, chain.data, q)
        tau = np.zeros(chain.nv)
        tau[chain.ia] = kp * (qd - chain.actuated(q)) - kd * v[chain.ia] + g_a
        return pin.constraintDynamics(chain.model, chain.data, q, v, tau, models, datas, prox).copy()

    q, v, h = chain.assemble(q0), np.zeros(chain.nv), dt / 2
    worst = 0.0
    for _ in range(round(duration / dt)):
        a1 = accel(q, v)
        v2 = v + h * a1
        a2 = accel(pin.integrate(chain.model, q, h * v), v2)
        v3 = v + h * a2
        a3 = accel(pin.integrate(chain.model, q, h * v2), v3)
        v4 = v + dt * a3
        a4 = accel(pin.integrate(chain.model, q, dt * v3), v4)
        q = pin.integrate(chain.model, q, dt / 6 * (v + 2 * v2 + 2 * v3 + v4))
        v = v + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        worst = max(worst, chain.closure_error(q))
    return chain.actuated(q), worst


def test_reduced_run_equals_pinocchio_constraint_dynamics_run(fourbar, chain):
    """1 s of Method 4 (alpha = 2, our k_g) from the paper's start: the reduced-coordinate
    RK4 and the full-coordinate constraintDynamics RK4 end at the same crank angles."""
    kp, kd = np.full(2, 5.34), np.full(2, 1.335)
    x_ref, drift = _constraint_dynamics_run(chain, kp, kd, QD, Q0, duration=1.0, dt=2.5e-4)
    run = simulate(
        fourbar, Gains.manual(kp, kd, fourbar.actuated_joints), qd=QD, q0=Q0, duration=1.0, dt=5e-4, scheme="rk4"
    )
    np.testing.assert_allclose(run.x[-1], x_ref, atol=1e-7)  # measured 5e-10
    assert drift < 1e-6  # Baumgarte alone drifts (measured 2e-9 m here); ours is projected
    assert run.closure_error.max() < CLOSURE_TOL
