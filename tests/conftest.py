import pytest

from pdg_pin import load_robot


@pytest.fixture(scope="session")
def planar2():
    return load_robot("planar2")


@pytest.fixture(scope="session")
def planar6():
    return load_robot("planar6")


@pytest.fixture(scope="session")
def ur5():
    return load_robot("ur5")
