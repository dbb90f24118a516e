"""Dashboard at scale: a store of 1,000,000 solutions in 10,000 batches (solution-like values, two workers, ten
levels), `lowthrust dashboard` on it in its own process; one JSON line with /api/status cold (the first request
reads the batches table) and warm, the page (HTML, plotly.js and every panel's API call, as the browser makes
them) cold and warm, headless chromium's whole page load when it is installed, and the server's peak memory.

    .venv/bin/python benchmarks/dashboard.py [--solutions 1000000] [--batches 10000]
"""
from __future__ import annotations

import argparse
import json
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import numpy as np

from core.records import BAT, BATCH_COLUMNS, SOL, SOLUTION_COLUMNS
from store.zarr_store import SolutionStore

PAGE = ["/", "/static/plotly.min.js", "/api/meta", "/api/levels", "/api/workers", "/api/training",
        "/api/evaluation", "/api/campaign", "/api/scatter?table=(root)", "/api/costates?table=(root)"]


def make_store(url: str, solutions: int, batches: int, seed: int = 0) -> None:
    """Solution-like rows written as one block (the committed counts set once, as after a long run)."""
    rng = np.random.default_rng(seed)
    store = SolutionStore.create_or_open(url, "europa_dro", 1, {"benchmark": True})
    per = solutions // batches
    alphas = np.round(np.linspace(0.1, 1.0, 10), 9)
    b = np.zeros((batches, len(BATCH_COLUMNS)))
    b[:, BAT["alpha"]] = alphas[np.arange(batches) % len(alphas)]
    b[:, BAT["batch"]] = np.arange(batches) // len(alphas)
    b[:, BAT["samples"]] = 100 * per
    b[:, BAT["passed"]] = b[:, BAT["feasible"]] = per
    b[:, BAT["cpu_s"]] = b[:, BAT["wall_s"]] = rng.uniform(20, 40, batches)
    b[:, BAT["worker"]] = np.arange(batches) % 2
    rows = np.zeros((per * batches, len(SOLUTION_COLUMNS)))
    rows[:, SOL["alpha"]] = np.repeat(b[:, BAT["alpha"]], per)
    rows[:, SOL["batch"]] = np.repeat(b[:, BAT["batch"]], per)
    for name in ("lr1", "lr2", "lv1", "lv2"):
        rows[:, SOL[name]] = rng.normal(0, 0.2, len(rows))
    rows[:, SOL["lm"]] = -1.0
    rows[:, SOL["tau_s"]] = rng.uniform(30, 70, len(rows)) / rows[:, SOL["alpha"]]
    rows[:, SOL["dv_mps"]] = 330 + 50 * rng.random(len(rows))
    store.table("solutions").append(rows)
    store.table("batches").append(b)
    store.group.attrs["committed"] = {"solutions": len(rows), "batches": batches}


def _timed(port: int, paths: list[str]) -> float:
    t0 = time.perf_counter()
    for p in paths:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}{p}", timeout=120) as r:
            r.read()
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--solutions", type=int, default=1_000_000)
    ap.add_argument("--batches", type=int, default=10_000)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        url = str(Path(tmp) / "big.zarr")
        t0 = time.perf_counter()
        make_store(url, args.solutions, args.batches)
        build_s = time.perf_counter() - t0
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        server = subprocess.Popen([sys.executable, "-m", "cluster.cli", "dashboard", url, "--port", str(port)],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            while True:                           # listening (the store not read yet: the first call reads it)
                try:
                    socket.create_connection(("127.0.0.1", port), timeout=1).close()
                    break
                except OSError:
                    time.sleep(0.2)
            out = {"solutions": args.solutions, "batches": args.batches, "store_build_s": round(build_s, 1),
                   "status_cold_s": round(_timed(port, ["/api/status"]), 3)}
            time.sleep(2.1)                        # past the refresh period: a warm call re-reads counts only
            out["status_warm_s"] = round(min(_timed(port, ["/api/status"]) for _ in range(5)), 4)
            out["page_cold_s"] = round(_timed(port, PAGE), 3)
            time.sleep(2.1)
            out["page_warm_s"] = round(_timed(port, PAGE), 3)
            if shutil.which("chromium"):
                t0 = time.perf_counter()
                subprocess.run(["chromium", "--headless", "--no-sandbox", "--disable-gpu", "--dump-dom",
                                f"--user-data-dir={tmp}/profile", "--virtual-time-budget=5000",
                                f"http://127.0.0.1:{port}/"], capture_output=True, timeout=300)
                out["chromium_page_load_s"] = round(time.perf_counter() - t0, 2)
            status = Path(f"/proc/{server.pid}/status").read_text()
            out["server_peak_rss_mib"] = round(int(status.split("VmHWM:")[1].split()[0]) / 1024, 1)
        finally:
            server.terminate()
            server.wait(timeout=30)
    out.update({"goal_status_s": 1.0, "goal_page_s": 3.0, "goal_rss_mib": 1024})
    print(json.dumps(out))


if __name__ == "__main__":
    main()
