"""Service throughput: solutions and samples per second of the Ray pipeline with 1 and 2 workers, and the same
batches in a bare loop without Ray (the overhead). Actors are warmed (compiled) before timing. One JSON line.
With `--repeats R` the bare loop, the 1-worker and the 2-worker runs take turns R times (this VM's speed drifts by
10-20 % within minutes, more than the writer's share): the figures are the medians, the scaling also per turn.

    .venv/bin/python benchmarks/service.py --batches 16 --batch-size 500
    .venv/bin/python benchmarks/service.py --batches 32 --batch-size 1000 --repeats 3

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
from core.problem import load_problem
from core.records import BAT, BATCH_COLUMNS, SOLUTION_COLUMNS
from store.writer import StoreWriter
from workers.actor import BatchSpec, batch_seed, run_batch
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
    for k in (0, 1):
        c0, t0 = cpu_s(pid), time.perf_counter()
        for i in range(commits):
            rows = np.zeros((k, len(SOLUTION_COLUMNS)))
            rows[:, SOLUTION_COLUMNS.index("alpha")], rows[:, SOLUTION_COLUMNS.index("batch")] = 1.0, k * commits + i
            batch = np.zeros(len(BATCH_COLUMNS))
            batch[[BAT["alpha"], BAT["batch"], BAT["samples"], BAT["feasible"]]] = (1.0, k * commits + i, 500, k)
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
    ap.add_argument("--repeats", type=int, default=1, help="turns of bare, 1-worker and 2-worker runs")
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
    samples = args.batches * args.batch_size
    walls: dict[str, list[float]] = {"bare": [], "ray1": [], "ray2": []}
    writer_cpu: dict[int, list[float]] = {1: [], 2: []}
    out = {"problem": base.problem, "alpha": alpha, "batches": args.batches, "batch_size": args.batch_size,
           "repeats": args.repeats}
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        for turn in range(args.repeats):
            t0 = time.perf_counter()
            bare_solutions = sum(len(run_batch(searcher, s)[0]) for s in specs)
            walls["bare"].append(time.perf_counter() - t0)
            for workers in (1, 2):
                cfg = replace(base, workers=workers, max_inflight=2 * workers, store=f"{tmp}/w{workers}_{turn}.zarr")
                actors = _actors(cfg, problem)
                *_, writer_pid = ray.get([w.pid.remote() for w in actors[1]] + [actors[0].pid.remote()])  # ready
                t0, c0 = time.perf_counter(), cpu_s(writer_pid)
                summary = run_pipeline(cfg, progress=None, actors=actors)
                walls[f"ray{workers}"].append(time.perf_counter() - t0)
                writer_cpu[workers].append((cpu_s(writer_pid) - c0) / args.batches * 1e3)
                sol = summary["levels"][0]["solutions"]
                assert sol == bare_solutions, (sol, bare_solutions)
                for a in actors[1] + [actors[0]]:
                    ray.kill(a)
        if args.commits:
            out.update(commit_cost(f"{tmp}/commits.zarr", problem, args.commits))
    finally:
        ray.shutdown()
    med = {k: float(np.median(v)) for k, v in walls.items()}
    out.update({"bare_wall_s": round(med["bare"], 2), "bare_samples_per_s": round(samples / med["bare"], 1)})
    for workers in (1, 2):
        out[f"ray{workers}_writer_cpu_ms_per_commit"] = round(float(np.median(writer_cpu[workers])), 1)
        out[f"ray{workers}_wall_s"] = round(med[f"ray{workers}"], 2)
        out[f"ray{workers}_samples_per_s"] = round(samples / med[f"ray{workers}"], 1)
        out[f"ray{workers}_solutions_per_s"] = round(bare_solutions / med[f"ray{workers}"], 3)
    out["solutions"] = bare_solutions
    out["ray_overhead_1_worker"] = round(med["ray1"] / med["bare"] - 1, 3)
    out["scaling_1_to_2"] = round(med["ray1"] / med["ray2"], 2)
    # against the bare loop: what two workers give over one core's work without Ray
    out["scaling_bare_to_2"] = round(med["bare"] / med["ray2"], 2)
    if args.repeats > 1:
        out["walls_s"] = {k: [round(w, 2) for w in v] for k, v in walls.items()}
        out["scaling_1_to_2_per_turn"] = [round(a / b, 2) for a, b in zip(walls["ray1"], walls["ray2"])]
    print(json.dumps(out))


if __name__ == "__main__":
    main()
