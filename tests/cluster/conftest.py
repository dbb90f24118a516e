import pytest
import ray


@pytest.fixture(scope="session")
def ray_local():
    """One local Ray for the whole session (no dashboard): 2 CPUs for two SearchWorkers. `make test` runs two
    pytest-xdist processes, each a session of its own with its own Ray."""
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


@pytest.fixture(scope="session")
def ray_address(ray_local):
    """The session Ray's address, for `lowthrust ... --address` in a subprocess: the driver joins it (a killed
    driver's actors go with its job) instead of starting and stopping a Ray of its own (~5 s each)."""
    return ray.get_runtime_context().gcs_address
