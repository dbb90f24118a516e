"""The trainer beside other work: the `small` model's epoch time on a demo-sized training set (240 rows: one
optimiser step per epoch, as the campaign's first training), on a quiet machine and with one competing busy
process, for each thread setting. Each fit runs in a fresh process, so that the OpenMP runtime reads its
environment anew. One JSON line per setting, then the ratios.

    .venv/bin/python benchmarks/trainer_contention.py [--epochs 300] [--repeats 2]

Settings: `default` is the trainer as shipped (trainer/__init__.py: OpenMP threads waiting passively;
trainer.hardware.ThreadTuner: the CPUs this process may use, fewer where they are faster, probed every
`thread_probe_every` epochs); `no_probe` the CPUs given throughout; `openmp_default` that with OpenMP's own wait
policy (spin a while, then sleep: torch when nothing sets OMP_WAIT_POLICY); `spin` threads that spin while they
wait; `one_thread` one thread, waiting passively.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

NO_PROBE = {"LOWTHRUST_BENCH_CONFIG": json.dumps({"thread_probe_every": 0})}
SETTINGS = {"default": {}, "no_probe": NO_PROBE, "openmp_default": {**NO_PROBE, "OMP_WAIT_POLICY": ""},
            "spin": {**NO_PROBE, "OMP_WAIT_POLICY": "ACTIVE"}, "one_thread": {"OMP_NUM_THREADS": "1"}}


def child(epochs: int) -> None:
    import numpy as np

    import trainer
    from trainer.synthetic import sample
    rng = np.random.default_rng(0)
    alphas = np.repeat([0.6, 0.7, 0.8, 1.0], 60)
    features = np.concatenate([sample(a, 60, rng) for a in (0.6, 0.7, 0.8, 1.0)])
    overrides = json.loads(os.environ.get("LOWTHRUST_BENCH_CONFIG", "{}"))
    model = trainer.fit(features, alphas, {"epochs": epochs, "min_steps": 0, "checkpoint_every": 10**6, **overrides},
                        progress=open(os.devnull, "w"))
    epoch_s = model.history["epoch_s"][5:]                       # the first epochs warm the caches up
    print(json.dumps({"epoch_s_median": statistics.median(epoch_s), "threads": model.meta["threads"],
                      "wait_policy": os.environ.get("OMP_WAIT_POLICY")}))


def run(env: dict, epochs: int, busy: bool) -> dict:
    hog = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if busy else None
    try:
        time.sleep(0.5 if busy else 0)
        out = subprocess.run([sys.executable, __file__, "--child", "--epochs", str(epochs)], capture_output=True,
                             text=True, env={**os.environ, **env}, check=True).stdout
    finally:
        if hog:
            hog.kill()
            hog.wait()
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--epochs", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        return child(args.epochs)
    result = {}
    for _ in range(args.repeats):              # alternate, so a slow spell of the machine falls on every setting
        for name, env in SETTINGS.items():
            for busy in (False, True):
                r = run(env, args.epochs, busy)
                result.setdefault((name, busy), []).append(r["epoch_s_median"])
                print(json.dumps({"setting": name, "busy_competitor": busy, **r}), flush=True)
    summary = {name: {"quiet_epoch_s": min(result[(name, False)]), "busy_epoch_s": min(result[(name, True)]),
                      "busy_over_quiet": min(result[(name, True)]) / min(result[(name, False)])}
               for name in SETTINGS}
    print(json.dumps({"summary": summary, "cpus": len(os.sched_getaffinity(0))}))


if __name__ == "__main__":
    main()
