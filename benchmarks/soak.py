"""Soak: `lowthrust generate` for a fixed time with small batches; every minute the RSS of the driver, the
writer and each worker and the batches committed; at the end the run is stopped with SIGTERM (as `ray job stop` or kill does),
`lowthrust check` must find the store clean, and every level's committed batch indices must be 0..k-1 (none lost,
none twice). One JSON object.

    .venv/bin/python benchmarks/soak.py --minutes 30 --batch-size 200 --store /tmp/soak.zarr
"""
from __future__ import annotations

import argparse
import json
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from core.records import BAT
from store.zarr_store import SolutionStore

ROLES = {"StoreWriter": "writer", "SearchWorker": "worker"}


def rss_mib(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return round(int(line.split()[1]) / 1024, 1)
    except OSError:
        return None
    return None


def processes(driver: int) -> dict[str, int]:
    """The driver's and the Ray actor processes' pids (titles ray::StoreWriter / ray::SearchWorker; Linux /proc)."""
    out = {"driver": driver}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        for title, role in ROLES.items():
            if cmd.startswith(f"ray::{title}"):
                out[f"{role}_{d.name}"] = int(d.name)
    return out


def committed_batches(url: str) -> int:
    try:
        return SolutionStore.open(url).committed().batches
    except Exception:                                   # noqa: BLE001 - not created yet
        return 0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--batch-size", type=int, default=200)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--store", default=None, help="default: a temporary directory, removed afterwards")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="soak"))
    url = args.store or str(tmp / "soak.zarr")
    config = tmp / "soak.yaml"
    config.write_text(f"problem: europa_dro\nalphas: [0.95, 1.0]\nsampler: act\nworkers: {args.workers}\n"
                      f"solutions_per_level: 100000000\nsample_budget_per_level: 1000000000\n"
                      f"batch_size: {args.batch_size}\nmax_inflight: {2 * args.workers}\nstore: {url}\nseed: 0\n")
    log = open(tmp / "generate.log", "w")
    proc = subprocess.Popen([sys.executable, "-m", "cluster.cli", "generate", "--config", str(config)],
                            stdout=log, stderr=subprocess.STDOUT)
    t0 = time.time()
    samples, last = [], None
    while time.time() - t0 < 60 * args.minutes and proc.poll() is None:
        time.sleep(5 if last is None else 60)
        now = time.time() - t0
        rss = {name: v for name, pid in processes(proc.pid).items() if (v := rss_mib(pid)) is not None}
        n = committed_batches(url)
        samples.append({"minute": round(now / 60, 2), "batches": n, "rss_mib": rss})
        last = n
        print(json.dumps(samples[-1]), file=sys.stderr, flush=True)
    proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(timeout=120)
    except subprocess.TimeoutExpired:
        proc.kill()
    check = subprocess.run([sys.executable, "-m", "cluster.cli", "check", url], capture_output=True, text=True,
                           check=False)
    store = SolutionStore.open(url)
    batches = store.batches()
    gaps = {}
    for alpha in np.unique(batches[:, BAT["alpha"]]):
        idx = np.sort(batches[batches[:, BAT["alpha"]] == alpha, BAT["batch"]]).astype(int)
        gaps[f"{alpha:g}"] = {"batches": len(idx), "contiguous_from_0": bool(np.array_equal(idx, np.arange(len(idx))))}
    per_min = np.diff([s["batches"] for s in samples[1:]]) if len(samples) > 2 else np.array([])
    roles = sorted({k.split("_")[0] for s in samples for k in s["rss_mib"]})
    growth = {}
    for role in roles:
        # every process of the role, first sample after the first minute vs the last (warm-up excluded)
        series = [sum(v for k, v in s["rss_mib"].items() if k.split("_")[0] == role) for s in samples[1:]]
        if len(series) >= 2:
            growth[role] = {"first_mib": series[0], "last_mib": series[-1], "max_mib": max(series),
                            "growth_mib": round(series[-1] - series[0], 1)}
    out = {"minutes": round((time.time() - t0) / 60, 1), "batch_size": args.batch_size, "workers": args.workers,
           "batches": int(len(batches)), "solutions": store.committed().solutions,
           "batches_per_minute": {"median": float(np.median(per_min)) if len(per_min) else None,
                                  "min": float(per_min.min()) if len(per_min) else None,
                                  "max": float(per_min.max()) if len(per_min) else None},
           "rss": growth, "levels": gaps, "check_exit": check.returncode, "check": check.stderr.strip(),
           "driver_exit": proc.returncode, "samples": samples}
    print(json.dumps(out))
    log.close()
    if args.store is None:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
