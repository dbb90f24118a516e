"""A local process pool whose workers each hold one Searcher (scenario, compiled flows, solver), built once.
Processes are spawned, never forked: LLVM-compiled integrators must be created after start."""
from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Iterable, Iterator

from workers.scenario import scenario_for
from workers.search import Searcher

_searcher: Searcher | None = None


def _init(problem: str) -> None:
    global _searcher
    _searcher = Searcher(scenario_for(problem))


def _call(args):
    fn, item = args
    return fn(_searcher, item)


def process_map(problem: str, fn: Callable, items: Iterable, workers: int) -> Iterator:
    """fn(searcher, item) for every item, in order, on `workers` processes (fn must be a module-level function)."""
    ctx = mp.get_context("spawn")
    with ctx.Pool(workers, initializer=_init, initargs=(problem,)) as pool:
        yield from pool.imap(_call, [(fn, item) for item in items])
