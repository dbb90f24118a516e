"""A local process pool whose workers each hold one Searcher (scenario, compiled flows, solver), built once.
Processes are spawned, never forked: LLVM-compiled integrators must be created after start."""
from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager

from workers.scenario import scenario_for
from workers.search import Searcher

_searcher: Searcher | None = None


def _init(problem: str) -> None:
    global _searcher
    _searcher = Searcher(scenario_for(problem))


def _call(args):
    fn, item = args
    return fn(_searcher, item)


@contextmanager
def searcher_pool(problem: str, workers: int):
    """A pool of `workers` processes, each holding a Searcher of the problem, for several pool_map calls."""
    with mp.get_context("spawn").Pool(workers, initializer=_init, initargs=(problem,)) as pool:
        yield pool


def pool_map(pool, fn: Callable, items: Iterable) -> Iterator:
    """fn(searcher, item) for every item, in order, on the pool's processes (fn must be a module-level function)."""
    return pool.imap(_call, [(fn, item) for item in items])


def process_map(problem: str, fn: Callable, items: Iterable, workers: int) -> Iterator:
    """pool_map on a pool of its own."""
    with searcher_pool(problem, workers) as pool:
        yield from pool_map(pool, fn, items)
