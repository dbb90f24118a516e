"""`ray start --head` on 127.0.0.1 and `ray job submit` of a tiny config, end to end (Ray 2.61 token auth:
`ray start` writes ~/.ray/auth_token and the job CLI sends it)."""
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from store.zarr_store import SolutionStore
from tests.net import wait_for_port

BIN = Path(sys.executable).parent
TINY = """problem: europa_dro
alphas: [1.0]
sampler: act
workers: 1
solutions_per_level: 1
sample_budget_per_level: 4000
batch_size: 400
max_inflight: 2
store: unused.zarr
seed: 0
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_ray_job_submit_end_to_end(tmp_path):
    gcs, dash, agent, agent_grpc, metrics = (_free_port() for _ in range(5))
    # The entrypoint runs `python` from PATH on the head node: this virtualenv.
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "PATH": f"{BIN}:{os.environ['PATH']}"}
    temp = tempfile.mkdtemp(prefix="rt", dir="/tmp")        # short: Ray's unix socket paths have a length limit
    head = subprocess.Popen([str(BIN / "ray"), "start", "--head", "--block", "--node-ip-address=127.0.0.1",
                             f"--port={gcs}", "--dashboard-host=127.0.0.1", f"--dashboard-port={dash}",
                             "--num-cpus=1", "--include-dashboard=true", f"--temp-dir={temp}",
                             # own agent/metrics ports: the session's local Ray already holds the defaults
                             f"--dashboard-agent-listen-port={agent}", f"--dashboard-agent-grpc-port={agent_grpc}",
                             f"--metrics-export-port={metrics}"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, start_new_session=True)
    config = Path("configs/runs") / f"_test_job_{os.getpid()}.yaml"
    store = tmp_path / "job.zarr"
    try:
        config.write_text(TINY)
        wait_for_port(dash, 120, "the dashboard", poll_s=1)
        submit = [str(BIN / "ray"), "job", "submit", "--address", f"http://127.0.0.1:{dash}", "--working-dir", ".",
                  "--", "python", "-m", "cluster.job", "--config", str(config), "--store", str(store)]
        for _ in range(12):          # the dashboard answers before its job agent has registered
            res = subprocess.run(submit, capture_output=True, text=True, timeout=600, env=env, check=False)
            if "No available agent" not in res.stdout + res.stderr:
                break
            time.sleep(5)
        assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
        assert "succeeded" in res.stdout + res.stderr
        s = SolutionStore.open(str(store))
        assert s.committed().solutions >= 1 and s.committed().batches >= 1
    finally:
        config.unlink(missing_ok=True)
        os.killpg(head.pid, signal.SIGTERM)
        try:
            head.wait(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(head.pid, signal.SIGKILL)
