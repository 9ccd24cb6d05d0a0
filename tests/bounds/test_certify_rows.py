"""Every row of the certificate to its own tolerance, on third-party arms, and what it
buys: Method 4's default gains pass the deployment gate (pdg_pin.check).

- Every row with k_gi >= 1e-3 k_g has a gap (upper - best) / upper of at most 1 %, the
  rows below it upper - best <= tolerance * floor * k_g, and ``certificate_complete``.
- Method 4's default gains (kp = 1.2 k_gi from the best found) pass ``check`` with the
  certified bounds on a small task: stability shown by the certified eqs. 33-35 + 38.
- The options (tolerance, floor, budget) are parameters; a certificate stopped by its
  budget says per row how much is open, and still holds.
- The joint limit counts tuned coordinates: mimic followers add none.
"""

import warnings
from pathlib import Path

import numpy as np
import pytest
from random_chains import random_coupled_chain_urdf

from pdg_pin import InputError, PdgWarning, check, compute_bounds, load_robot, tune
from pdg_pin.bounds.certify import DEFAULT_FLOOR, DEFAULT_TOLERANCE, CertifyOptions
from pdg_pin.bounds.compute import MAX_CERTIFIED_JOINTS
from pdg_pin.drives import max_control_period

ARMS_DIR = Path(__file__).parents[1] / "corpus" / "arms"
#: The arms, as a user loads them (panda with its mimic fingers); the pybullet ones from
#: their inertial-only copies.
ARMS = {
    "ur5": "ur5",
    "panda": "panda",
    "kuka_iiwa": str(ARMS_DIR / "pybullet_kuka_iiwa.urdf"),
    "xarm6": str(ARMS_DIR / "pybullet_xarm6.urdf"),
    "z1": "z1",
    "kinova": "kinova",
}
#: Rows at or above this fraction of k_g are held to the relative goal (1 %).
LOADED = 1e-3
GOAL = 0.01

_cache: dict[str, tuple] = {}


def _certified(arm: str):
    """The arm and its certified bounds (computed once per session)."""
    if arm not in _cache:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", PdgWarning)  # panda's mimic fingers
            robot = load_robot(ARMS[arm])
        _cache[arm] = robot, compute_bounds(robot, certify=True)
    return _cache[arm]


@pytest.mark.parametrize("arm", sorted(ARMS))
def test_every_row_within_its_tolerance(arm):
    _, b = _certified(arm)
    assert b.certificate_complete, (arm, b.k_gi_open)
    assert np.all(b.k_gi_upper >= b.k_gi)
    loaded = b.k_gi >= LOADED * b.k_g
    gap = (b.k_gi_upper - b.k_gi) / b.k_gi_upper
    assert np.all(gap[loaded] <= GOAL), (arm, dict(zip(np.array(b.joint_names)[loaded], gap[loaded])))
    slack = DEFAULT_TOLERANCE * DEFAULT_FLOOR * b.k_g
    assert np.all(b.k_gi_upper[~loaded] - b.k_gi[~loaded] <= slack * (1 + 1e-9)), arm
    assert np.all(b.k_gi_open == 0.0)


@pytest.mark.parametrize("arm", sorted(ARMS))
def test_method4_default_gains_pass_the_gate(arm):
    """kp = 1.2 k_gi (best found) with the bandwidth floor: the rule's stability conditions
    hold, and the gate shows stability by the certified bounds and passes a small step
    with a control period within the gains' limit."""
    robot, b = _certified(arm)
    gains = tune(robot, 4, bounds=b)
    stability = [c for c in gains.conditions if "eqs. 33-35" in c.name or "eq. 38" in c.name]
    assert stability and all(c.holds for c in stability), arm
    q0 = np.clip(np.zeros(robot.n), robot.sample_lower, robot.sample_upper)
    qd = np.clip(q0 + 0.05, robot.sample_lower, robot.sample_upper)
    period = min(1e-3, max_control_period(robot, gains, seed=b.seed) / 2)  # a controller fast enough for these gains
    report = check(robot, gains, bounds=b, qd=qd, q0=q0, control_period=period, dt=period / 4, duration=0.1)
    assert report.stability_shown_by == "eqs. 33-35 + 38 (certified k_gi)", (arm, report.checks)
    assert report.passed, (arm, [(c.name, c.holds, c.detail) for c in report.checks if not c.holds])


def test_a_certificate_stopped_by_its_budget_says_how_much_is_open():
    robot, full = _certified("kuka_iiwa")
    few = compute_bounds(robot, certify=CertifyOptions(max_cells=300))
    assert not few.certificate_complete
    assert few.certify_cells <= 300 + 256  # a batch of norms may finish after the budget's last
    assert np.all(few.k_gi_upper >= full.k_gi * (1 - 1e-12))  # still a proof
    allowed = few.k_gi / (1 - DEFAULT_TOLERANCE)
    opened = few.k_gi_open > 0
    assert opened.any()
    np.testing.assert_allclose(few.k_gi_open[opened], (few.k_gi_upper - allowed)[opened], rtol=1e-9)
    d = few.to_dict()
    assert d["certificate_complete"] is False and len(d["k_gi_open"]) == robot.n
    assert d["certify_options"] == {"tolerance": DEFAULT_TOLERANCE, "floor": DEFAULT_FLOOR, "max_cells": 300}


def test_a_looser_tolerance_is_kept():
    robot, _ = _certified("xarm6")
    loose = compute_bounds(robot, certify=CertifyOptions(tolerance=0.05))
    assert loose.certificate_complete
    gap = (loose.k_gi_upper - loose.k_gi) / loose.k_gi_upper
    assert np.all(gap[loose.k_gi >= LOADED * loose.k_g] <= 0.05)


@pytest.mark.parametrize(
    "options, parameter",
    [
        (dict(tolerance=0.0), "certify.tolerance"),
        (dict(tolerance=0.7), "certify.tolerance"),
        (dict(tolerance=float("nan")), "certify.tolerance"),
        (dict(floor=-1e-3), "certify.floor"),
        (dict(max_cells=0), "certify.max_cells"),
        (dict(max_cells=1.5), "certify.max_cells"),
    ],
)
def test_bad_options_name_their_parameter(options, parameter):
    with pytest.raises(InputError) as info:
        CertifyOptions(**options)
    assert info.value.parameter == parameter


def test_certify_refuses_what_is_not_an_option(planar2):
    with pytest.raises(InputError, match="CertifyOptions"):
        compute_bounds(planar2, certify="yes")


def test_the_joint_limit_counts_tuned_coordinates(tmp_path):
    """A 13-joint tree whose followers leave at most 12 tuned coordinates is certified
    (it was refused as a 13-joint model)."""
    for seed in range(40):
        text = random_coupled_chain_urdf(seed, 13)
        path = tmp_path / f"coupled{seed}.urdf"
        path.write_text(text)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", PdgWarning)
            robot = load_robot(str(path))
        if robot.n <= MAX_CERTIFIED_JOINTS < robot.nv:
            break
    else:
        pytest.fail("no chain with followers in 40 seeds")
    b = compute_bounds(robot, samples=256, quantities={"k_g"}, certify=CertifyOptions(max_cells=2000))
    assert b.k_gi_upper is not None and np.all(b.k_gi_upper >= b.k_gi)
