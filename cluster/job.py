"""Job entrypoint for `ray job submit --working-dir . -- python -m cluster.job --config F [--store URL]`:
connects to the cluster the job runs on and runs (or resumes) the data-generation pipeline."""
from __future__ import annotations

import argparse
import json
import os
import signal
import sys
from contextlib import contextmanager

import ray

from cluster.pipeline import run_pipeline
from cluster.run_config import RunError, load_run_config
from core.config import ConfigError
from core.problem import load_problem
from store.backend import store_env
from store.errors import StoreError
from store.lease import Held
from store.zarr_store import SolutionStore


def prepare(config: str, store: str | None):
    """Validate config and store before any work starts (nothing is written here)."""
    cfg = load_run_config(config, store)
    problem = load_problem(cfg.problem)
    SolutionStore.check(cfg.store, problem.id, problem.version)
    if cfg.model is not None:
        check_model(cfg.model, cfg.problem, cfg.transfer, f"{cfg.source}: key 'model' = {cfg.model!r}")
    return cfg


def check_model(model: str, problem: str, transfer: bool | None, where: str) -> None:
    """ConfigError, starting with where, unless model is a checkpoint for problem (a name or YAML path) or, with
    transfer, one whose costates can be carried to it (workers.transfer); transfer None: whichever the
    checkpoint's problem asks for."""
    import trainer
    from workers.transfer import check_carry
    p = load_problem(problem)
    try:
        source = p.id if transfer is False else trainer.load(model, device="cpu").meta["problem"]
        if transfer or source != p.id:
            check_carry(load_problem(source), p)
        else:
            trainer.load(model, problem=p.id, features=list(p.features), device="cpu")
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None


@contextmanager
def store_session(store: str, address: str | None, workers: int, wait_s: float = 0.0,
                  ray_dashboard: bool = False):
    """What one run that writes `store` holds: the store's lease (waiting up to wait_s for another run to end)
    and a Ray session on the cluster at `address` (None: a local Ray with a CPU for every worker at least, and
    Ray's own dashboard on 127.0.0.1:8265 if ray_dashboard). On a cluster, the actors get the store's
    endpoint and credentials from the driver's environment (store.backend)."""
    with Held(store, wait_s=wait_s):
        if address:
            env = store_env(store)
            ray.init(address=address, runtime_env={"env_vars": env} if env else None)
        else:
            # "local": a Ray of its own, never one that another process started on this machine (a test suite's
            # Ray: ray.init() alone joins it and then refuses num_cpus)
            ray.init(address="local", num_cpus=max(workers, os.cpu_count() or 1), include_dashboard=ray_dashboard)
        stop_on_sigterm()
        try:
            yield
        finally:
            ray.shutdown()


def stop_on_sigterm() -> None:
    """SIGTERM (`ray job stop`, kill, a scheduler) stops a run as Ctrl-C does: KeyboardInterrupt, so the lease is
    released and Ray shut down; every committed batch stays and a rerun resumes. Call it after ray.init, which
    installs a handler of its own."""
    def stop(signum, frame):
        raise KeyboardInterrupt
    signal.signal(signal.SIGTERM, stop)


def lease_option(parser) -> None:
    """--wait-for-lease of every command that writes a store (store/lease.py)."""
    parser.add_argument("--wait-for-lease", type=float, default=0.0, metavar="SECONDS",
                        help="wait this long for another run on the store to finish (default: refuse at once)")


def entry_args(module: str, doc: str, what: str) -> argparse.ArgumentParser:
    """The parser of a `python -m cluster.<module>` job entry: --config, --store (overrides the config's `what`
    store URL), --address (default: the job's cluster), --wait-for-lease."""
    ap = argparse.ArgumentParser(prog=f"python -m cluster.{module}", description=doc)
    ap.add_argument("--config", required=True)
    ap.add_argument("--store", default=None, help=f"override the config's {what}store URL")
    ap.add_argument("--address", default="auto", help="Ray address (default: the job's cluster)")
    lease_option(ap)
    return ap


def run_entry(prog: str, run) -> int:
    """A job entry's exit: run() printed as JSON (0); bad input one line (2); a run that cannot go on one line
    (1); interrupted (130)."""
    try:
        print(json.dumps(run()))
    except (ConfigError, StoreError, ValueError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except RunError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"{prog}: interrupted (committed batches are kept; rerun to resume)", file=sys.stderr)
        return 130
    return 0


def main(argv=None) -> int:
    args = entry_args("job", __doc__, "").parse_args(argv)

    def run():
        cfg = prepare(args.config, args.store)
        with store_session(cfg.store, args.address, cfg.workers, args.wait_for_lease):
            return run_pipeline(cfg)
    return run_entry("lowthrust job", run)


if __name__ == "__main__":
    sys.exit(main())
