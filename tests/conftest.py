import pytest

from pdg_pin import compute_bounds, load_robot


@pytest.fixture(scope="session")
def planar2():
    return load_robot("planar2")


@pytest.fixture(scope="session")
def planar6():
    return load_robot("planar6")


@pytest.fixture(scope="session")
def ur5():
    return load_robot("ur5")


@pytest.fixture(scope="session")
def b2(planar2):
    """planar2's bounds with default settings (shared: computed once per run)."""
    return compute_bounds(planar2)


@pytest.fixture(scope="session")
def b6(planar6):
    """planar6's bounds with default settings (shared: computed once per run)."""
    return compute_bounds(planar6)
