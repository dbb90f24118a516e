import numpy as np
import pytest

from workers.scenario import scenario_for


@pytest.fixture(scope="session")
def europa():
    return scenario_for("europa_dro")


@pytest.fixture(scope="session")
def gto():
    return scenario_for("gto_halo")


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
