"""One writer per store: the lease refuses a second run with a message naming the first, is taken over when its
holder is gone or its heartbeat is stale, lets exactly one of many racing processes in, renews itself, and
works on an fsspec URL."""
import json
import multiprocessing
import os
import signal
import socket
import subprocess
import sys
import threading
import time

import fsspec
import pytest

from store.lease import NAME, Held, LeaseError, acquire, heartbeat, read_lease, release


def _record(pid, host, heartbeat_s, token="someone"):
    return {"url": "x", "token": token, "command": "lowthrust generate --config other.yaml", "host": host,
            "pid": pid, "acquired": heartbeat_s, "heartbeat": heartbeat_s}


def test_a_second_run_is_refused_with_the_holder_named_then_gets_it_after_release(tmp_path):
    url = str(tmp_path / "s.zarr")
    lease = acquire(url, "lowthrust generate --config a.yaml")
    assert read_lease(url)["token"] == lease.token
    with pytest.raises(LeaseError, match=r"written by another run: lowthrust generate --config a.yaml "
                                         rf"\(host {socket.gethostname()}, pid {os.getpid()}"):
        acquire(url, "lowthrust generate --config b.yaml")
    release(lease)
    assert read_lease(url) is None
    release(acquire(url))
    # a lease left by a process that is gone (a run killed with -9) is taken over at once, as on a local path
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    fs, path = fsspec.core.url_to_fs(f"{url}/{NAME}")
    fs.pipe_file(path, json.dumps(_record(dead.pid, socket.gethostname(), time.time())).encode())
    assert acquire(url, wait_s=5).pid == os.getpid()


def test_a_lease_whose_process_is_gone_is_taken_over_at_once(tmp_path):
    url = str(tmp_path / "s.zarr")
    os.makedirs(url)
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (tmp_path / "s.zarr" / NAME).write_text(json.dumps(_record(dead.pid, socket.gethostname(), time.time())))
    assert acquire(url).pid == os.getpid()


def test_a_stale_heartbeat_from_another_host_is_taken_over_a_fresh_one_is_not(tmp_path):
    url = str(tmp_path / "s.zarr")
    os.makedirs(url)
    (tmp_path / "s.zarr" / NAME).write_text(json.dumps(_record(1, "node-7", time.time() - 10)))
    with pytest.raises(LeaseError, match="host node-7"):
        acquire(url, stale_after_s=60)
    (tmp_path / "s.zarr" / NAME).write_text(json.dumps(_record(1, "node-7", time.time() - 61)))
    assert acquire(url, stale_after_s=60).host == socket.gethostname()


def _race(url, q):
    try:
        lease = acquire(url, stale_after_s=60)
        q.put(lease.token)
        time.sleep(2)                       # hold it while the others try
    except LeaseError:
        q.put(None)


@pytest.mark.parametrize("stale", [False, True])
def test_of_many_racing_processes_exactly_one_gets_the_store(tmp_path, stale):
    url = str(tmp_path / "s.zarr")
    if stale:                               # all race to take over the same stale lease
        os.makedirs(url)
        (tmp_path / "s.zarr" / NAME).write_text(json.dumps(_record(1, "node-7", time.time() - 600)))
    ctx = multiprocessing.get_context("spawn")
    q = ctx.Queue()
    procs = [ctx.Process(target=_race, args=(url, q)) for _ in range(4)]
    for p in procs:
        p.start()
    got = [q.get(timeout=60) for _ in procs]
    for p in procs:
        p.join()
    winners = [t for t in got if t is not None]
    assert len(winners) == 1, got


def test_held_renews_and_releases_and_sees_a_stolen_lease(tmp_path):
    url = str(tmp_path / "s.zarr")
    with Held(url, renew_s=0.1) as held:
        first = read_lease(url)["heartbeat"]
        time.sleep(0.5)
        assert read_lease(url)["heartbeat"] > first
        held.check()
    assert read_lease(url) is None
    with pytest.raises(LeaseError, match="lost its lease"):
        with Held(url, renew_s=0.1, interrupt=False) as held:
            (tmp_path / "s.zarr" / NAME).write_text(json.dumps(_record(1, "node-7", time.time())))
            time.sleep(0.5)
            held.check()
    (tmp_path / "s.zarr" / NAME).unlink()
    # the main thread is stopped at once, also in a run started in the background (SIGINT ignored)
    sigint = signal.signal(signal.SIGINT, signal.SIG_IGN)
    t0 = time.time()
    try:
        with pytest.raises(LeaseError, match="lost its lease"):
            with Held(url, renew_s=0.1):
                (tmp_path / "s.zarr" / NAME).write_text(json.dumps(_record(1, "node-8", time.time())))
                time.sleep(30)
    finally:
        signal.signal(signal.SIGINT, sigint)
    assert time.time() - t0 < 10
    assert read_lease(url)["host"] == "node-8"           # the thief's lease is left alone


def test_waiting_for_the_lease(tmp_path):
    url = str(tmp_path / "s.zarr")
    lease = acquire(url)
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(1.5)"])
    reaper = threading.Thread(target=holder.wait)          # a zombie would still look alive
    reaper.start()
    # hand the lease to a short-lived process: the waiter gets the store once it is gone
    rec = {**read_lease(url), "pid": holder.pid}
    (tmp_path / "s.zarr" / NAME).write_text(json.dumps(rec))
    t0 = time.time()
    got = acquire(url, wait_s=30, poll_s=0.2)
    assert got.token != lease.token and 1.0 < time.time() - t0 < 10
    reaper.join()


def test_an_fsspec_store_has_the_same_lease():
    url = "memory://lease-test/s.zarr"
    lease = acquire(url)
    with pytest.raises(LeaseError, match="written by another run"):
        acquire(url)
    lease = heartbeat(lease)
    release(lease)
    assert read_lease(url) is None
