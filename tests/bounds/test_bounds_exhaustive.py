"""k_g of real arms from the default compute_bounds against a global search.

The global search is independent of compute_bounds' sampling + L-BFGS-B: SciPy's
differential evolution (a population-based global optimiser) over the whole joint box,
run per row i of dG/dq on max_j |dG_ij(q)|, then polished. compute_bounds with default
settings must be within 0.1 % of it; it should never be above it by more
than rounding, since both are lower estimates of the same supremum.
"""

import numpy as np
import pytest
from scipy.optimize import differential_evolution

from pdg_pin import compute_bounds, load_robot

#: The acceptance: default settings within 0.1 % of an exhaustive search.
TOLERANCE = 1e-3


def global_k_gi(robot, i, seed=0):
    dyn = robot.dynamics()
    box = list(zip(dyn.lower, dyn.upper))
    result = differential_evolution(
        lambda x: -np.abs(dyn.gravity_jacobian(x)[i]).max(),
        box,
        seed=seed,
        popsize=20,
        maxiter=400,
        tol=1e-10,
        polish=True,
    )
    return robot.n * -result.fun


@pytest.mark.slow
@pytest.mark.parametrize("name,lock", [("ur5", []), ("panda", ["panda_finger_joint1", "panda_finger_joint2"])])
def test_default_k_g_matches_global_search(name, lock):
    robot = load_robot(name, lock=lock)
    bounds = compute_bounds(robot)
    i = int(np.argmax(bounds.k_gi))
    reference = global_k_gi(robot, i)
    assert bounds.k_g == pytest.approx(reference, rel=TOLERANCE)
    assert bounds.k_g <= reference * (1 + TOLERANCE)
