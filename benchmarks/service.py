"""Service throughput: solutions and samples per second of the Ray pipeline with 1 and 2 workers, and the same
batches in a bare loop without Ray (the overhead). Actors are warmed (compiled) before timing. One JSON line.

    .venv/bin/python benchmarks/service.py --batches 16 --batch-size 500

Also the StoreWriter's CPU per commit (from /proc: the writer runs on this node), in the runs and alone (`--commits`
batches of no and of one solution row, committed one after another, its idle CPU subtracted): with two workers on
two cores, what the writer takes the workers lack.
"""
from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from dataclasses import replace

import numpy as np
import ray

from cluster.pipeline import _actors, run_pipeline
from cluster.run_config import load_run_config
from store.writer import StoreWriter
from store.zarr_store import BATCH_COLUMNS, SOLUTION_COLUMNS
from workers.actor import BatchSpec, batch_seed, run_batch
from workers.problem import load_problem
from workers.scenario import scenario_for
from workers.search import Searcher


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process of this node."""
    fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def commit_cost(url: str, problem, commits: int) -> dict:
    """CPU and wall ms per StoreWriter commit of a batch with no and with one solution row."""
    writer = ray.remote(num_cpus=0)(StoreWriter).remote(url, problem.id, problem.version, {}, "commit_cost")
    pid = ray.get(writer.pid.remote())
    c0, t0 = cpu_s(pid), time.perf_counter()
    time.sleep(5.0)
    idle = (cpu_s(pid) - c0) / (time.perf_counter() - t0)           # Ray's own threads in the actor
    out = {"writer_idle_cpu_share": round(idle, 4)}
    col = {n: i for i, n in enumerate(BATCH_COLUMNS)}
    for k in (0, 1):
        c0, t0 = cpu_s(pid), time.perf_counter()
        for i in range(commits):
            rows = np.zeros((k, len(SOLUTION_COLUMNS)))
            rows[:, SOLUTION_COLUMNS.index("alpha")], rows[:, SOLUTION_COLUMNS.index("batch")] = 1.0, k * commits + i
            batch = np.zeros(len(BATCH_COLUMNS))
            batch[[col["alpha"], col["batch"], col["samples"], col["feasible"]]] = (1.0, k * commits + i, 500, k)
            ray.get(writer.commit.remote(rows, batch))
        wall = time.perf_counter() - t0
        out[f"commit_{k}_rows_cpu_ms"] = round((cpu_s(pid) - c0 - idle * wall) / commits * 1e3, 1)
        out[f"commit_{k}_rows_wall_ms"] = round(wall / commits * 1e3, 1)
    ray.kill(writer)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--config", default="configs/runs/smoke.yaml")
    ap.add_argument("--batches", type=int, default=16)
    ap.add_argument("--batch-size", type=int, default=500)
    ap.add_argument("--commits", type=int, default=60, help="commits of each kind timed alone (0: none)")
    args = ap.parse_args()
    tmp = tempfile.mkdtemp()
    base = load_run_config(args.config)
    base = replace(base, alphas=base.alphas[-1:], solutions_per_level=10**9, batch_size=args.batch_size,
                   sample_budget_per_level=args.batches * args.batch_size)
    problem = load_problem(base.problem)
    alpha = base.alphas[0]

    searcher = Searcher(scenario_for(base.problem))
    specs = [BatchSpec(base.problem, alpha, base.sampler, i, args.batch_size,
                       batch_seed(base.seed, alpha, base.sampler, i), 0, problem.path,
                       problem.feasibility_tolerance, None) for i in range(args.batches)]
    run_batch(searcher, replace(specs[0], size=20))                      # warm up
    t0 = time.perf_counter()
    bare_solutions = sum(len(run_batch(searcher, s)[0]) for s in specs)
    bare = time.perf_counter() - t0

    out = {"problem": base.problem, "alpha": alpha, "batches": args.batches, "batch_size": args.batch_size,
           "bare_wall_s": round(bare, 2), "bare_samples_per_s": round(args.batches * args.batch_size / bare, 1)}
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        for workers in (1, 2):
            cfg = replace(base, workers=workers, max_inflight=2 * workers, store=f"{tmp}/w{workers}.zarr")
            actors = _actors(cfg, problem)
            *_, writer_pid = ray.get([w.pid.remote() for w in actors[1]] + [actors[0].pid.remote()])  # ready
            t0, c0 = time.perf_counter(), cpu_s(writer_pid)
            summary = run_pipeline(cfg, progress=None, actors=actors)
            wall = time.perf_counter() - t0
            out[f"ray{workers}_writer_cpu_ms_per_commit"] = round((cpu_s(writer_pid) - c0) / args.batches * 1e3, 1)
            sol = summary["levels"][0]["solutions"]
            assert sol == bare_solutions, (sol, bare_solutions)
            out[f"ray{workers}_wall_s"] = round(wall, 2)
            out[f"ray{workers}_samples_per_s"] = round(args.batches * args.batch_size / wall, 1)
            out[f"ray{workers}_solutions_per_s"] = round(sol / wall, 3)
            for a in actors[1] + [actors[0]]:
                ray.kill(a)
        if args.commits:
            out.update(commit_cost(f"{tmp}/commits.zarr", problem, args.commits))
    finally:
        ray.shutdown()
    out["solutions"] = bare_solutions
    out["ray_overhead_1_worker"] = round(out["ray1_wall_s"] / bare - 1, 3)
    out["scaling_1_to_2"] = round(out["ray1_wall_s"] / out["ray2_wall_s"], 2)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
