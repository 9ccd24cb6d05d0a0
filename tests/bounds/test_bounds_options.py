"""compute_bounds' options: quantities, progress, --certify, the joint limit, and the
planar chains whose k_gi is known in closed form (paper eq. 46) at any length."""

import json

import numpy as np
import pytest
from random_chains import planar_chain

from pdg_pin import InputError, ModelError, compute_bounds
from pdg_pin.bounds.compute import MAX_JOINTS, QUANTITIES
from pdg_pin.cli import main


def test_quantities_compute_only_what_is_asked(planar6, b6):
    b = compute_bounds(planar6, quantities={"k_g", "inertia_max"})  # what Methods 3/4 need
    np.testing.assert_allclose(b.k_gi, b6.k_gi, rtol=1e-12)
    np.testing.assert_allclose(b.inertia_max, b6.inertia_max, rtol=1e-12)
    assert b.lambda_min is b.beta is b.k_c is b.q_lambda_min is b.q_k_c is None
    assert b.quantities == ("k_g", "inertia_max")
    d = b.to_dict()
    assert d["lambda_min"] is None and d["k_c"] is None and d["where"]["beta"] is None
    json.dumps(d)  # JSON-ready with nulls
    method1 = compute_bounds(planar6, quantities={"k_c", "beta"})  # eq. 29
    assert method1.k_c == pytest.approx(b6.k_c, rel=1e-12) and method1.beta == pytest.approx(b6.beta, rel=1e-12)
    assert method1.k_gi is None and method1.inertia_max is None and method1.k_g is None
    assert compute_bounds(planar6, quantities={"k_gi"}).quantities == ("k_g",)  # accepted alias
    assert compute_bounds(planar6, samples=64).quantities == QUANTITIES  # the default: all


@pytest.mark.parametrize("bad", [{"k_q"}, "gravity", {"k_g", "lambda"}])
def test_unknown_quantities_are_refused(planar2, bad):
    with pytest.raises(InputError, match="choose from") as raised:
        compute_bounds(planar2, quantities=bad)
    assert raised.value.parameter == "quantities"


def test_progress_reports_every_phase(planar2):
    calls = []
    compute_bounds(planar2, samples=600, certify=True, progress=lambda *call: calls.append(call))
    phases = [phase for phase, _, _ in calls]
    assert phases[0] == "sampling" and "refining" in phases and phases[-1] == "certifying"
    assert phases == sorted(phases, key=["sampling", "refining", "certifying"].index)  # in order
    for phase in ("sampling", "refining"):
        done, total = [(d, t) for p, d, t in calls if p == phase][-1]
        assert done == total > 0
    assert ("sampling", 600, 600) in calls


def test_planar_chain_k_gi_equal_the_closed_form(tmp_path):
    robot, k_gi = planar_chain(tmp_path, 12)
    b = compute_bounds(robot, quantities={"k_g"})
    np.testing.assert_allclose(b.k_gi, k_gi, rtol=1e-12)


@pytest.mark.slow
def test_long_planar_chain_bounds(tmp_path):
    """24 joints with every quantity: k_gi exact, every other bound found at a point where
    it holds (Pinocchio), the inertia bounds consistent."""
    robot, k_gi = planar_chain(tmp_path, 24)
    b = compute_bounds(robot)
    np.testing.assert_allclose(b.k_gi, k_gi, rtol=1e-12)
    dyn = robot.dynamics()
    assert np.linalg.eigvalsh(dyn.mass_matrix(b.q_beta))[-1] == pytest.approx(b.beta, rel=1e-12)
    assert np.linalg.eigvalsh(dyn.mass_matrix(b.q_lambda_min))[0] == pytest.approx(b.lambda_min, rel=1e-12)
    assert np.abs(dyn.christoffel(b.q_k_c)).max() * 24**2 == pytest.approx(b.k_c, rel=1e-12)
    assert 0 < b.lambda_min <= b.inertia_max.min() and b.inertia_max.max() <= b.beta


def test_more_joints_than_the_limit_are_refused_before_any_work(tmp_path):
    robot, _ = planar_chain(tmp_path, MAX_JOINTS + 1)
    with pytest.raises(ModelError, match=f"limit of {MAX_JOINTS}"):
        compute_bounds(robot)


def test_cli_certify_prints_best_certified_and_gap(capsys):
    assert main(["bounds", "planar2", "--certify", "--samples", "500"]) == 0
    out = capsys.readouterr().out
    assert "certified" in out and "gap" in out
    assert main(["bounds", "planar2", "--certify", "--samples", "500", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert len(data["k_gi_upper"]) == 2 and data["k_g_upper"] >= data["k_g"] and data["certify_seconds"] > 0
    assert main(["bounds", "fourbar", "--certify", "--samples", "64"]) == 2  # a closed chain: refused
    assert "closed chain" in capsys.readouterr().err
