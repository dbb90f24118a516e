"""The Ray service end to end on a real local Ray and a real Zarr directory: targets, exact-once commits
through worker and writer crashes, resume, readers during writes, bad input, and the faults of a store on a
full or read-only disk, a removed node and an object store (a local S3-compatible server)."""
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import ray

from cluster.pipeline import _actors, run_pipeline
from cluster.run_config import load_run_config
from core.problem import load_problem
from core.records import BAT, SOLUTION_COLUMNS
from store.export import export_csv
from store.zarr_store import SolutionStore
from tests.cli import lowthrust
from tests.cluster.fault_table import Fault
from tests.net import wait_for_port

SMOKE = "configs/runs/smoke.yaml"
SMOKE_TEXT = Path(SMOKE).read_text()
# the smoke config as _cfg makes it, for the CLI runs (2 solutions per level, batches of 300)
SMALL_TEXT = SMOKE_TEXT.replace("solutions_per_level: 3", "solutions_per_level: 2").replace("batch_size: 400",
                                                                                           "batch_size: 300")
KEY_COLUMNS = [SOLUTION_COLUMNS.index(c) for c in SOLUTION_COLUMNS if c not in ("solve_s", "run")]


def _cfg(tmp_path, name, **over):
    cfg = load_run_config(SMOKE, str(tmp_path / f"{name}.zarr"))
    return replace(cfg, **{"solutions_per_level": 2, "batch_size": 300, **over})


def _solution_set(url):
    rows = SolutionStore.open(url).solutions()
    return sorted(map(tuple, np.round(rows[:, KEY_COLUMNS], 12)))


@pytest.fixture(scope="module")
def reference_run(ray_local, tmp_path_factory):
    """An uninterrupted run of the small config: the set every interrupted run must reproduce."""
    tmp = tmp_path_factory.mktemp("ref")
    cfg = _cfg(tmp, "reference")
    summary = run_pipeline(cfg, progress=None)
    return cfg, summary, _solution_set(cfg.store)


def test_run_reaches_targets_and_counts_match(reference_run, tmp_path):
    cfg, summary, solutions = reference_run
    assert all(lv["solutions"] >= cfg.solutions_per_level for lv in summary["levels"])
    store = SolutionStore.open(cfg.store)
    batches = store.batches()
    assert store.committed().solutions == len(solutions) == int(batches[:, BAT["feasible"]].sum())
    keys = [(r[BAT["alpha"]], r[BAT["batch"]]) for r in batches]
    assert len(keys) == len(set(keys))                                   # no duplicated batch ids
    for alpha in cfg.alphas:                                             # each level: batches 0..K-1
        idx = sorted(r[BAT["batch"]] for r in batches if r[BAT["alpha"]] == alpha)
        assert idx == list(range(len(idx)))
    csv = tmp_path / "all.csv"
    assert export_csv(cfg.store, str(csv))["rows"] == len(solutions)
    res = subprocess.run([sys.executable, "-m", "cluster.cli", "verify", "--problem", "europa_dro", "--csv",
                          str(csv)], capture_output=True, text=True, timeout=300, check=False)
    assert res.returncode == 0, res.stderr
    assert f'"meet_tolerance": {len(solutions)}' in res.stdout


def _committed_batches(url) -> int:
    try:
        return SolutionStore.open(url).committed().batches
    except Exception:                                                    # noqa: BLE001 - not created yet
        return 0


def _generate_cmd(tmp_path, url: str, address: str, extra: str = "") -> list[str]:
    """`lowthrust generate` of the small config (plus `extra` YAML) on url, joining the Ray at address."""
    small = tmp_path / "small.yaml"
    small.write_text(SMALL_TEXT + extra)
    return [sys.executable, "-m", "cluster.cli", "generate", "--config", str(small), "--store", url, "--address",
            address]


def _start(cmd: list[str]) -> subprocess.Popen:
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_commits(url: str, n: int, deadline: float) -> None:
    while time.time() < deadline and _committed_batches(url) < n:
        time.sleep(0.05)


def _kill_after_first_commit(url, get_pid, done, fault):
    while not done.is_set():
        if _committed_batches(url) >= 1:
            fault.struck()
            os.kill(get_pid(), signal.SIGKILL)
            fault.recovering()
            while not done.is_set() and _committed_batches(url) <= fault.row["at_fault"]["batches"]:
                time.sleep(0.05)
            fault.recovered()                                            # the next commit after the kill
            return
        time.sleep(0.05)


@pytest.mark.parametrize("victim", ["worker", "writer"])
def test_kill_minus_9_loses_and_duplicates_nothing(reference_run, tmp_path, victim):
    cfg0, _, expected = reference_run
    cfg = replace(cfg0, store=str(tmp_path / f"{victim}.zarr"))
    problem = load_problem(cfg.problem)
    writer, workers = _actors(cfg, problem)
    target = workers[0] if victim == "worker" else writer
    done = threading.Event()
    fault = Fault(f"kill -9 of {'a SearchWorker' if victim == 'worker' else 'the StoreWriter'}", cfg.store)
    killer = threading.Thread(target=_kill_after_first_commit,
                              args=(cfg.store, lambda: ray.get(target.pid.remote()), done, fault))
    before = ray.get(target.pid.remote())
    killer.start()
    try:
        run_pipeline(cfg, progress=None, actors=(writer, workers))
    finally:
        done.set()
        killer.join()
    assert ray.get(target.pid.remote()) != before                       # it was killed and replaced
    assert _solution_set(cfg.store) == expected
    store = SolutionStore.open(cfg.store)
    assert store.committed().solutions == int(store.batches()[:, BAT["feasible"]].sum())
    fault.stopped("nothing: the actor is restarted, its batch retried, the run completes")
    fault.done()


def test_a_second_run_is_refused_then_stop_and_rerun_resumes_without_duplicates(reference_run, tmp_path,
                                                                                ray_address):
    _, _, expected = reference_run
    url = str(tmp_path / "resume.zarr")
    cmd = _generate_cmd(tmp_path, url, ray_address)
    small = tmp_path / "small.yaml"
    proc = _start(cmd)
    deadline = time.time() + 120
    _wait_for_commits(url, 1, deadline)
    # a second run on the same store while the first writes it: refused, naming the first, nothing written
    concurrent = Fault("a second `generate` on the store while the first writes", url)
    concurrent.struck()
    # the first held still meanwhile (its lease stays: its process lives), so that it cannot finish before the
    # second has started (it did once under load: rc 0 instead of 2)
    proc.send_signal(signal.SIGSTOP)
    try:
        second = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
    finally:
        proc.send_signal(signal.SIGCONT)
    assert second.returncode == 2 and len(second.stderr.strip().splitlines()) == 1, second.stderr
    assert f"written by another run: lowthrust generate --config {small}" in second.stderr
    assert f"pid {proc.pid}" in second.stderr
    concurrent.stopped(second.stderr)
    concurrent.done()
    _wait_for_commits(url, 2, deadline)
    fault = Fault("kill -9 of the driver, then a rerun", url)
    fault.struck()
    proc.send_signal(signal.SIGKILL)      # stop the job hard: its lease is taken over at once (its pid is gone)
    proc.wait(timeout=60)
    fault.stopped("the process is gone (exit -9); the rerun takes its lease over at once")
    first = SolutionStore.open(url).committed().batches
    fault.recovering()
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600, check=False)
    assert res.returncode == 0, res.stderr
    store = SolutionStore.open(url)
    batches = store.batches()
    keys = [(r[BAT["alpha"]], r[BAT["batch"]]) for r in batches]
    assert len(keys) == len(set(keys)) and len(keys) >= first
    assert _solution_set(url) == expected
    fault.done()


def test_reader_never_sees_uncommitted_rows(ray_local, tmp_path):
    cfg = _cfg(tmp_path, "reader", solutions_per_level=4, batch_size=200)
    seen, stop = [], threading.Event()

    def poll():
        while not stop.is_set():
            try:
                store = SolutionStore.open(cfg.store)
            except Exception:                                            # noqa: BLE001 - not created yet
                time.sleep(0.02)
                continue
            c = store.committed()
            rows, batches = store.solutions(), store.batches()
            seen.append((c.solutions, len(rows), bool(np.isnan(rows).any()), c.batches, len(batches),
                         bool(np.isnan(batches).any())))
            time.sleep(0.01)

    reader = threading.Thread(target=poll)
    reader.start()
    try:
        run_pipeline(cfg, progress=None)
    finally:
        stop.set()
        reader.join()
    assert len(seen) > 10
    for n_sol, rows, nan_rows, n_b, brows, nan_b in seen:
        assert rows == n_sol and brows == n_b and not nan_rows and not nan_b


def _generate(*args):
    return subprocess.run([sys.executable, "-m", "cluster.cli", "generate", *args], capture_output=True, text=True,
                          timeout=300, check=False)


def _listing(path):
    return sorted((p, os.path.getmtime(os.path.join(r, p))) for r, _, fs in os.walk(path) for p in fs)


@pytest.mark.parametrize("text,message", [
    ("problem: europa_dro\nalphas: [1.0\n", "malformed YAML"),
    ("problem: mars\nalphas: [1.0]\n", "known problems"),
    (SMOKE_TEXT.replace("alphas: [0.95, 1.0]", "alphas: [0.95, 2.0]"), "alphas[1]"),
    (SMOKE_TEXT.replace("workers: 2", "workers: 0"), "key 'workers' = 0"),
    (SMOKE_TEXT + "level_budgets: [10, 20]\n", "unknown key(s): level_budgets"),     # the campaign's, not YAML
])
def test_bad_run_config_fails_before_work(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    res = lowthrust("generate", "--config", str(path), "--store", str(tmp_path / "s.zarr"))
    assert res.returncode == 2 and message in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "s.zarr").exists()


def test_store_of_another_problem_or_unreachable_is_refused_untouched(reference_run, tmp_path):
    cfg, _, _ = reference_run
    gto = tmp_path / "gto.yaml"
    gto.write_text("problem: gto_halo\nalphas: [0.5]\nsampler: act\nworkers: 1\nsolutions_per_level: 1\n"
                   "sample_budget_per_level: 100\nbatch_size: 50\nmax_inflight: 1\nstore: x\nseed: 0\n")
    before = _listing(cfg.store)
    res = _generate("--config", str(gto), "--store", cfg.store)
    assert res.returncode == 2 and "made for problem europa_dro" in res.stderr
    assert _listing(cfg.store) == before
    res = _generate("--config", SMOKE, "--store", "s3://lowthrust-no-such-bucket/run.zarr")
    assert res.returncode == 2 and "unreachable" in res.stderr


def test_corrupt_chunk_is_checked_repaired_and_redone_by_a_rerun(reference_run, tmp_path):
    """A truncated solutions chunk in a finished store: readers and `lowthrust check` name it in one line
    (exit 1), `--repair` moves the commit back to the batches before its first row, and rerunning the same
    config ends with the uninterrupted run's solution set."""
    import shutil
    cfg0, _, expected = reference_run
    cfg = replace(cfg0, store=str(tmp_path / "corrupt.zarr"))
    shutil.copytree(cfg0.store, cfg.store)
    chunk = Path(cfg.store) / "solutions" / "lr1" / "c" / "0"
    fault = Fault("a truncated chunk (solutions/lr1/c/0) in a finished store", cfg.store)
    fault.struck()
    chunk.write_bytes(chunk.read_bytes()[:20])
    check = lowthrust("check", cfg.store)
    assert check.returncode == 1, check.stderr
    assert check.stderr.strip().splitlines() == [check.stderr.strip()]
    assert "damaged: ./solutions/lr1: chunk c/0" in check.stderr and "unreadable" in check.stderr
    with pytest.raises(Exception, match="damaged: solutions/lr1: chunk c/0"):
        export_csv(cfg.store, str(tmp_path / "x.csv"))
    fault.recovering()
    repair = lowthrust("check", cfg.store, "--repair")
    assert repair.returncode == 0, repair.stderr
    fault.stopped(check.stderr)                                          # at_stop: what the repair kept
    kept = SolutionStore.open(cfg.store).batches()
    assert SolutionStore.open(cfg.store).committed().solutions == 0 and np.all(kept[:, BAT["feasible"]] == 0)
    run_pipeline(cfg, progress=None)
    assert _solution_set(cfg.store) == expected
    assert lowthrust("check", cfg.store).returncode == 0
    fault.done()


def test_a_worker_that_cannot_be_created_fails_the_run_at_once(ray_local, tmp_path):
    from cluster.pipeline import search_workers, store_writer
    from cluster.run_config import RunError
    cfg = _cfg(tmp_path, "ctor")
    writer = store_writer(cfg, load_problem(cfg.problem))
    t0 = time.perf_counter()
    with pytest.raises(RunError, match=r"SearchWorker 0 is gone .*unknown problem 'no_such_problem'") as err:
        run_pipeline(cfg, progress=None, actors=(writer, search_workers("no_such_problem", 1)))
    assert time.perf_counter() - t0 < 60 and "\n" not in str(err.value)
    assert SolutionStore.open(cfg.store).committed().batches == 0


class _KillsItsProcess:
    """Costates whose unpickling ends the process that receives them: a batch that kills its worker."""
    def __reduce__(self):
        return (os._exit, (3,))


def test_a_run_resumed_with_a_larger_budget_draws_exactly_the_rest(ray_local, tmp_path):
    """A campaign's next round resumes its levels with a larger sample budget: the short last batch of the first
    run must not throw the next batches' sizes off (sized from batch indices they came out negative: every
    later batch failed, and the level never reached its budget)."""
    cfg = _cfg(tmp_path, "budget", alphas=(1.0,), solutions_per_level=10**6, sample_budget_per_level=300,
               batch_size=250)
    run_pipeline(cfg, progress=None)
    summary = run_pipeline(replace(cfg, sample_budget_per_level=600), progress=None)
    store = SolutionStore.open(cfg.store)
    batches = store.batches()
    assert batches[np.argsort(batches[:, BAT["batch"]]), BAT["samples"]].astype(int).tolist() == [250, 50, 250, 50]
    assert summary["levels"][0]["samples"] == 600 and not store.group.attrs.get("failed_batches")


@pytest.mark.parametrize("poison", ["raises", "kills"])
def test_a_batch_that_keeps_failing_is_recorded_failed_and_the_run_goes_on(ray_local, tmp_path, poison):
    """Batch 1 at alpha 1.0 raises in the worker (costates of the wrong shape) or kills its worker on arrival,
    every try: after batch_tries it is committed as failed (no rows, its samples counted, the cause stored) and
    every other batch is the uninterrupted run's. Its worker's deaths also fail the batch running or queued
    with it (on the code before lone reruns, 1 run in 4 recorded 1.0 batches 0 and 2 failed too)."""
    from workers.samplers import draw
    from workers.scenario import scenario_for
    cfg = _cfg(tmp_path, poison, solutions_per_level=1000, sample_budget_per_level=900, batch_tries=2)
    sc = scenario_for(cfg.problem)

    def source(alpha, index, size, seed):
        if alpha == 1.0 and index == 1:
            return (np.zeros((size, 3)) if poison == "raises" else _KillsItsProcess()), None
        return draw("act", sc, alpha, size, np.random.default_rng(seed)), None

    fault = Fault(f"a batch that {poison} its worker's call on every try", cfg.store)
    summary = run_pipeline(cfg, progress=None, source=source)
    store = SolutionStore.open(cfg.store)
    batches = store.batches()
    assert len(batches) == 6 and summary["levels"][1]["samples"] == 900
    failed = store.group.attrs["failed_batches"]
    assert list(failed) == ["1.0:0:1"]
    assert ("raised 2 times: ValueError" if poison == "raises" else "killed its worker in 2 tries") in failed["1.0:0:1"]
    bad = batches[(batches[:, BAT["alpha"]] == 1.0) & (batches[:, BAT["batch"]] == 1)][0]
    assert bad[BAT["feasible"]] == 0 and bad[BAT["samples"]] == 300
    assert lowthrust("check", cfg.store).returncode == 0
    fault.stopped(f"failed_batches: {failed['1.0:0:1']}; the run completes")
    fault.done()


@pytest.fixture
def small_disk(tmp_path):
    """A 2 MiB tmpfs (root only: mount); skipped where mounting is not allowed."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mnt)], capture_output=True,
                      check=False).returncode:
        pytest.skip("cannot mount a tmpfs here (needs root)")
    yield mnt
    subprocess.run(["umount", "-l", str(mnt)], check=False)


def _remount_read_only(mnt: Path, patience_s: float = 30.0) -> None:
    """Remount mnt read-only; the kernel refuses (EBUSY, mount's exit 32) while a file is open for writing, as
    one is for the moment the writer writes a chunk, so try again until it takes."""
    deadline = time.time() + patience_s
    while True:
        res = subprocess.run(["mount", "-o", "remount,ro", str(mnt)], capture_output=True, text=True, check=False)
        if res.returncode == 0:
            return
        assert res.returncode == 32 and time.time() < deadline, res.stderr
        time.sleep(0.05)


def _fill(path: Path) -> None:
    with open(path, "wb") as fh:
        try:
            while True:
                fh.write(b"\0" * 65536)
                fh.flush()
        except OSError:
            pass


@pytest.mark.parametrize("fault", ["read_only", "disk_full"])
def test_store_read_only_or_full_mid_run_stops_with_one_line_and_loses_nothing(reference_run, tmp_path, small_disk,
                                                                               fault, ray_address):
    """The store's file system turns read-only (remount) or fills up after the first commit: the run stops
    with one line naming the cause (exit 1), the committed rows are intact (`lowthrust check` clean), and once
    the disk is writable again the rerun ends with the uninterrupted run's solution set."""
    _, _, expected = reference_run
    url = str(small_disk / "store.zarr")
    cmd = _generate_cmd(tmp_path, url, ray_address)
    proc = _start(cmd)
    _wait_for_commits(url, 1, time.time() + 120)
    row = Fault("the store's file system remounted read-only mid-run" if fault == "read_only" else
                "the store's disk full mid-run (2 MiB tmpfs)", url)
    row.struck()
    if fault == "read_only":
        _remount_read_only(small_disk)
    else:
        _fill(small_disk / "filler")
    _, err = proc.communicate(timeout=300)
    committed = _committed_batches(url)
    assert proc.returncode == 1, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("lowthrust: error: ") and "Traceback" not in err, err
    assert ("Read-only file system" if fault == "read_only" else "No space left on device") in last, last
    check = lowthrust("check", url)
    assert check.returncode == 0, check.stderr
    row.stopped(last)
    if fault == "read_only":
        subprocess.run(["mount", "-o", "remount,rw", str(small_disk)], check=True)
    else:
        (small_disk / "filler").unlink()
    assert SolutionStore.open(url).committed().batches == committed >= 1
    row.recovering()
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=False)
    assert res.returncode == 0, res.stderr
    assert _solution_set(url) == expected
    row.done()


def test_a_worker_node_removed_stops_the_run_in_one_line_and_the_rerun_completes(reference_run, tmp_path):
    """A two-node cluster (a second raylet on this machine), one worker per node; the second node is killed
    after the first commit. Its worker cannot be restarted (the head has no free CPU): the run stops within
    `unreachable_s` with one line naming the worker, instead of waiting forever; a rerun on the head alone
    resumes and ends with the uninterrupted run's solution set."""
    from ray.cluster_utils import Cluster
    _, _, expected = reference_run
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
    try:
        second = cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        url = str(tmp_path / "nodes.zarr")
        cmd = _generate_cmd(tmp_path, url, cluster.address, "unreachable_s: 15\n")
        config = tmp_path / "small.yaml"
        proc = _start(cmd)
        _wait_for_commits(url, 1, time.time() + 120)
        fault = Fault("a worker node removed (second raylet killed), then a rerun on the head", url)
        fault.struck()
        cluster.remove_node(second, allow_graceful=False)
        t0 = time.time()
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 1, err
        last = err.strip().splitlines()[-1]
        assert re.match(r"lowthrust: error: SearchWorker \d has answered no health check for \d+ s", last), last
        assert time.time() - t0 < 120
        assert lowthrust("check", url).returncode == 0
        fault.stopped(f"{last} (after {time.time() - t0:.0f} s)")
        config.write_text(config.read_text().replace("workers: 2", "workers: 1"))
        fault.recovering()
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=False)
        assert res.returncode == 0, res.stderr
        assert _solution_set(url) == expected
        fault.done()
    finally:
        cluster.shutdown()



@contextmanager
def _s3_server():
    """A local S3-compatible server (moto's, in its own process on 127.0.0.1) with a bucket `lowthrust`: its
    process and the environment a client needs to reach it (what a user of MinIO sets)."""
    s3fs = pytest.importorskip("s3fs")
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    server = subprocess.Popen([str(Path(sys.executable).with_name("moto_server")), "-H", "127.0.0.1", "-p",
                               str(port)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    env = {"AWS_ENDPOINT_URL": f"http://127.0.0.1:{port}", "AWS_ACCESS_KEY_ID": "lowthrust",
           "AWS_SECRET_ACCESS_KEY": "lowthrust", "AWS_DEFAULT_REGION": "us-east-1"}
    try:
        wait_for_port(port, 60, "the S3 server", server)
        s3fs.S3FileSystem(endpoint_url=env["AWS_ENDPOINT_URL"], key="lowthrust", secret="lowthrust",
                          skip_instance_cache=True).mkdir("lowthrust")
        yield server, env
    finally:
        server.kill()
        server.wait(timeout=30)


@pytest.fixture(scope="module")
def s3_server():
    with _s3_server() as (_, env):
        yield env


def _use_s3(env: dict, monkeypatch) -> None:
    """This process and the CLI runs it starts reach the S3 server at env; the session Ray's actors were started
    without these variables: a run that joins it must hand them over (store.backend)."""
    import s3fs
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    s3fs.S3FileSystem.clear_instance_cache()          # an instance made before these settings would keep its own


@pytest.fixture
def s3(s3_server, monkeypatch):
    _use_s3(s3_server, monkeypatch)
    yield
    import s3fs
    s3fs.S3FileSystem.clear_instance_cache()


def test_an_s3_store_refuses_a_second_run_and_resumes_after_kill_minus_9(reference_run, tmp_path, s3, ray_address):
    """The object-store backend: a second run is refused by the lease while the first writes; the first, killed
    with -9 after two commits, leaves its lease to the rerun (its process is gone), which ends with the
    uninterrupted local run's solution set, no batch twice; `lowthrust check` clean."""
    _, _, expected = reference_run
    url = f"s3://lowthrust/{tmp_path.name}/run.zarr"
    cmd = _generate_cmd(tmp_path, url, ray_address)
    res = _generate("--config", str(tmp_path / "small.yaml"), "--store", "s3://no-such-bucket/run.zarr")
    assert res.returncode == 2 and "cannot create it (bucket 'no-such-bucket' does not exist)" in res.stderr
    proc = _start(cmd)
    deadline = time.time() + 120
    _wait_for_commits(url, 1, deadline)
    second = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
    assert second.returncode == 2 and f"pid {proc.pid}" in second.stderr, second.stderr
    _wait_for_commits(url, 2, deadline)
    fault = Fault("s3:// store: kill -9 of the driver, then a rerun", url)
    fault.struck()
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    assert _committed_batches(url) >= 2
    fault.stopped("the process is gone (exit -9); the rerun takes its lease over at once")
    fault.recovering()
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600, check=False)
    assert res.returncode == 0, res.stderr
    keys = [(r[BAT["alpha"]], r[BAT["batch"]]) for r in SolutionStore.open(url).batches()]
    assert len(keys) == len(set(keys))
    assert _solution_set(url) == expected
    assert lowthrust("check", url).returncode == 0
    fault.done()


def test_an_s3_store_with_a_corrupt_object_is_named_repaired_and_redone(reference_run, tmp_path, s3, ray_address):
    """The uninterrupted run's store, uploaded (the S3 run itself is the test above), one object truncated."""
    import fsspec
    cfg, _, expected = reference_run
    url = f"s3://lowthrust/{tmp_path.name}/run.zarr"
    cmd = _generate_cmd(tmp_path, url, ray_address)
    fs = fsspec.filesystem("s3")
    fs.put(cfg.store, url[len("s3://"):], recursive=True)
    assert _solution_set(url) == expected and lowthrust("check", url).returncode == 0
    key = f"{url[len('s3://'):]}/solutions/lr1/c/0"
    fault = Fault("s3:// store: a truncated object (solutions/lr1/c/0)", url)
    fault.struck()
    fs.pipe_file(key, fs.cat_file(key)[:20])
    check = lowthrust("check", url)
    assert check.returncode == 1 and "damaged: ./solutions/lr1: chunk c/0" in check.stderr, check.stderr
    fault.recovering()
    assert lowthrust("check", url, "--repair").returncode == 0
    fault.stopped(check.stderr)
    assert subprocess.run(cmd, capture_output=True, timeout=600, check=False).returncode == 0
    assert _solution_set(url) == expected
    assert lowthrust("check", url).returncode == 0
    fault.done()


def test_the_object_store_going_away_mid_run_stops_in_one_line(tmp_path, monkeypatch, ray_address):
    """The S3 server stops after the first commit: the run ends soon (exit 1) with one line naming the writer,
    the batch it was committing and the endpoint it cannot reach; no hang, no traceback of the driver's."""
    url = "s3://lowthrust/gone.zarr"
    with _s3_server() as (server, env):
        _use_s3(env, monkeypatch)
        proc = _start(_generate_cmd(tmp_path, url, ray_address))
        _wait_for_commits(url, 1, time.time() + 120)
        fault = Fault("s3:// store: the S3 server stopped mid-run", url)
        fault.struck()
        server.kill()
        t0 = time.time()
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 1, err
    last = err.strip().splitlines()[-1]
    assert last.startswith(f"lowthrust: error: StoreWriter of store {url} (committing alpha "), last
    assert "every earlier batch is committed" in last and "Could not connect to the endpoint URL" in last, last
    assert not any(line.startswith("Traceback") for line in err.splitlines()), err
    assert time.time() - t0 < 120
    fault.row["seen"] = f"{last} (after {time.time() - t0:.0f} s)"
    fault.done(store_left=False)                                         # the server's state went with it
