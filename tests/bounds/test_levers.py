"""The norm bounds of the certificate (pdg_pin.bounds.levers) against Pinocchio.

The norms |g_a| = |w x z_a|, |W| = |sum_b c_b u_b| and |z_a x W| (u_b the lever of b's
subtree, z x sum_k m_k (c_k - o) for a revolute joint, m z for a prismatic one) are
computed here from Pinocchio's placements and the bodies' centres of mass, independently of
pdg_pin.kernels.tree; at dense points of random cells they never exceed the cell bound,
and at a cell's centre they equal the value NormTasks reports.
"""

import warnings

import numpy as np
import pinocchio as pin
import pytest
from random_chains import random_chain

from pdg_pin import PdgWarning
from pdg_pin.bounds.certify import ROUNDING_MARGIN, closed_form_levers
from pdg_pin.bounds.levers import NormTasks
from pdg_pin.kernels.tree import TreeBatch

CHAINS = [(seed, 3 + seed % 4) for seed in range(8)]


def _norms(robot, tree, tasks, x):
    """Every task's norm at configuration x, from Pinocchio, shape (count,)."""
    model, data = robot.model, robot.model.createData()
    q = robot.configuration(x)
    pin.computeJointJacobians(model, data, q)
    n = tree.n
    # the bodies' masses and centres of mass (a serial chain: joint j carries bodies j..n-1)
    mass = np.array([model.inertias[k + 1].mass for k in range(n)])
    com = np.array([data.oMi[k + 1].act(model.inertias[k + 1].lever) for k in range(n)])
    w = tree.w
    z, u = np.zeros((n, 3)), np.zeros((n, 3))
    for j in range(n):
        placement = data.oMi[j + 1]
        column = pin.getJointJacobian(model, data, j + 1, pin.LOCAL)[:, j]
        if tree.revolute[j]:
            z[j] = placement.rotation @ column[3:]
            arm = mass[j:] @ (com[j:] - placement.translation)
            u[j] = np.cross(z[j], arm)
        else:
            z[j] = placement.rotation @ column[:3]
            u[j] = mass[j:].sum() * z[j]
    out = np.zeros(tasks.count)
    for a in range(n):
        out[a] = np.linalg.norm(np.cross(w, z[a])) if tree.revolute[a] else 0.0
    for k, (combo, axis) in enumerate(zip(tasks.combos, tasks.axes)):
        vector = combo @ u
        out[n + k] = np.linalg.norm(np.cross(z[axis], vector) if axis >= 0 else vector)
    return out


@pytest.mark.parametrize("seed,n", CHAINS)
def test_every_norm_bound_holds(tmp_path, seed, n):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        robot = random_chain(tmp_path, seed, n)
    tree = TreeBatch(robot.model)
    lo, hi = robot.sample_lower, robot.sample_upper
    rng = np.random.default_rng(seed)
    combos = np.vstack([np.eye(n), rng.normal(size=(3, n)) * (rng.random((3, n)) < 0.6)])
    axes = []
    for c in combos:  # an axis common to every joint of the lever, or none
        terms = np.flatnonzero(c)
        common = list(np.flatnonzero(np.logical_and.reduce(tree.ancestor[:, terms], axis=1))) if len(terms) else []
        axes.append(int(rng.choice([*common, -1])) if common else -1)
    combos, axes = np.vstack([combos, combos]), np.array(axes + [-1] * len(combos))  # each with and without
    tasks = NormTasks(tree, combos, closed_form_levers(tree, lo, hi), axes=axes)
    ids = np.arange(tasks.count)
    margin = ROUNDING_MARGIN * tasks.scale
    for size in (1.0, 0.3, 0.05, 1e-3):
        half = (hi - lo) / 2 * (size if size == 1.0 else rng.uniform(0.2, 1.0, n) * size)
        centre = lo + half + (hi - lo - 2 * half) * rng.random(n)
        frames = tree.frames(np.repeat(centre[None], len(ids), axis=0))
        value, bound, _ = tasks.evaluate(frames, np.repeat(half[None], len(ids), axis=0), ids)
        np.testing.assert_allclose(value, _norms(robot, tree, tasks, centre), rtol=1e-9, atol=1e-12)
        points = centre + half * rng.uniform(-1.0, 1.0, (150, n))
        points[:8] = centre + half * np.sign(rng.uniform(-1.0, 1.0, (8, n)))  # corners
        reached = np.max([_norms(robot, tree, tasks, x) for x in points], axis=0)
        assert np.all(reached <= bound + margin), (size, np.flatnonzero(reached > bound + margin))


def test_an_axis_must_turn_the_whole_lever(tmp_path):
    """|z_a x W| is invariant under a and its ancestors only when a is an ancestor of (or
    equal to) every joint of W: another axis is refused."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        robot = random_chain(tmp_path, 0, 3)
    tree = TreeBatch(robot.model)
    levers = closed_form_levers(tree, robot.sample_lower, robot.sample_upper)
    with pytest.raises(ValueError, match="not an ancestor"):
        NormTasks(tree, np.eye(3)[:1], levers, axes=np.array([2]))
