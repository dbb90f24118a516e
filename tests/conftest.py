import os

import numpy as np
import pytest

from workers.scenario import scenario_for

# Ray starts its worker processes at niceness +15 (`worker_niceness`), below every plain process. `make test` runs
# two pytest processes on 2 cores, each with its own Ray: whenever one of them computes in its own process (a fit, a
# re-screening, a CLI driver), the other's actors got ~3 % of a core and its test waited (the TrainerActor CLI test
# beside two busy processes: 287 s against 15 s alone). At niceness 0 every process of the suite shares the cores
# fairly (15 s beside them). Set before any Ray starts, so the session's Rays and those of the CLI runs inherit it.
os.environ.setdefault("RAY_worker_niceness", "0")


@pytest.fixture(scope="session")
def europa():
    return scenario_for("europa_dro")


@pytest.fixture(scope="session")
def gto():
    return scenario_for("gto_halo")


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
