import pytest
import ray


@pytest.fixture(scope="session")
def ray_local():
    """One local Ray for the whole session (no dashboard): 2 CPUs for two SearchWorkers."""
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()
