"""Screening over all local cores with a process pool (no Ray): the `lowthrust screen` job.

Costates are drawn in the parent from one seeded generator, so the result does not depend on the number of
workers; each worker process builds its scenario and compiled flow once."""
from __future__ import annotations

import multiprocessing as mp
import sys
import time
from dataclasses import dataclass

import numpy as np

from workers.samplers import draw
from workers.scenario import scenario_for
from workers.screening import Screener

CHUNK = 100
_screener: Screener | None = None


def _init(problem: str) -> None:
    global _screener
    _screener = Screener(scenario_for(problem))


def _screen_chunk(args):
    lam, alpha, delta = args
    t0 = time.process_time()
    res = _screener.screen(lam, alpha, delta)
    return res, time.process_time() - t0


@dataclass
class ScreenRun:
    result: dict            # concatenated screening result (see Screener.screen)
    wall_s: float
    cpu_s: float
    workers: int


def _concat(parts: list[dict]) -> dict:
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def screen_samples(problem: str, alpha: float, sampler: str, samples: int, seed: int, delta: float | None,
                   workers: int, progress=sys.stderr) -> ScreenRun:
    scenario = scenario_for(problem)
    delta = scenario.problem.delta if delta is None else delta
    lam = draw(sampler, scenario, alpha, samples, np.random.default_rng(seed))
    chunks = [(lam[i:i + CHUNK], alpha, delta) for i in range(0, samples, CHUNK)]
    t0 = time.perf_counter()
    parts, cpu, done, passed = [None] * len(chunks), 0.0, 0, 0
    last = 0.0
    ctx = mp.get_context("spawn")          # LLVM-compiled integrators are built after start, never forked
    with ctx.Pool(workers, initializer=_init, initargs=(problem,)) as pool:
        for i, (res, cpu_s) in enumerate(pool.imap(_screen_chunk, chunks)):
            parts[i], cpu = res, cpu + cpu_s
            done += len(res["feasible"])
            passed += int(res["feasible"].sum())
            now = time.perf_counter() - t0
            if progress is not None and (now - last > 2.0 or done == samples):
                last = now
                rate = done / now
                print(f"screened {done}/{samples} ({100 * done / samples:.0f}%), passed {passed}, "
                      f"{rate:.0f} samples/s, eta {(samples - done) / rate:.0f} s", file=progress, flush=True)
    return ScreenRun(_concat(parts), time.perf_counter() - t0, cpu, workers)
