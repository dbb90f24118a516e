"""The TrainerActor's CPU request against one CPU: Ray sets an actor's OMP_NUM_THREADS (torch's thread count) to
the CPUs it asks for, so a TrainerActor created with num_cpus=1 trains on one thread whatever the node has.
Fits `--steps` optimiser steps of the `small` config on a store, in an actor of 1 CPU and in one of
trainer.actors.trainer_cpus() CPUs, alternately `--repeats` times; one JSON line per fit.

    .venv/bin/python benchmarks/trainer_threads.py --store out/campaigns/europa_laptop.zarr/training --steps 1000
"""
from __future__ import annotations

import argparse
import json
import tempfile

import ray

from trainer.actors import TrainerActor, trainer_cpus


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--store", required=True)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--thin", type=float, default=0.01, help="the campaign's thinning of the model's rows")
    args = ap.parse_args()
    ray.init(include_dashboard=False, log_to_driver=False)
    with tempfile.TemporaryDirectory() as tmp:
        for cpus in [1, trainer_cpus()] * args.repeats:
            actor = ray.remote(num_cpus=cpus)(TrainerActor).remote(args.store, {"min_steps": args.steps, "epochs": 1},
                                                                   f"{tmp}/m.pt")
            s = ray.get(actor.train.remote(("act", "us", "dm"), None, False, args.thin))
            ray.kill(actor)
            print(json.dumps({"num_cpus": cpus, "torch_threads": s["threads"], "train_s": s["train_s"],
                              "epochs": s["epochs"], "training_rows": s["samples"]}), flush=True)


if __name__ == "__main__":
    main()
