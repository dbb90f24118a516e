"""What the trainer runs on: the device, whether it has bfloat16 units, and how many CPU threads torch takes."""
from __future__ import annotations

import functools
import os
import statistics
import time

import torch

from core.config import ConfigError


def native_bfloat16(device: torch.device) -> bool:
    """Whether bfloat16 matrix products run in hardware here: a CUDA device that supports them, or a CPU with
    AMX or AVX-512 BF16 units (Linux flags). Elsewhere autocast emulates them: 2.4x slower than float32 on an
    AVX-512 Xeon without them, against 2.8x faster with AMX."""
    if device.type == "cuda":
        return torch.cuda.is_bf16_supported()
    return _cpu_has_bf16_units()


@functools.cache
def _cpu_has_bf16_units() -> bool:
    try:
        with open("/proc/cpuinfo") as fh:
            flags = next((line for line in fh if line.startswith("flags")), "").split()
    except OSError:
        return False
    return "amx_bf16" in flags or "avx512_bf16" in flags


def pick_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError("device 'cuda' requested but no CUDA device is available")
    return torch.device(name)


def cpu_threads(requested: int = 0) -> int:
    """torch's intra-op threads: `requested`, or with 0 the CPUs this process was given: in a Ray actor its num_cpus
    (Ray exports it as OMP_NUM_THREADS), else the process's CPU affinity."""
    if requested:
        return requested
    given = os.environ.get("OMP_NUM_THREADS", "")
    return int(given) if given.isdigit() and int(given) > 0 else len(os.sched_getaffinity(0))


class ThreadTuner:
    """torch's thread count while training, re-chosen as the machine's load changes. The CPUs given are the most
    it uses; beside other busy work fewer can be faster: on 2 cores beside one busy process two threads wait on
    each other at every step (1.3-1.6x the quiet epoch), one thread does not (1.0-1.3x; docs/notes.md "The trainer
    beside other work"). Every `every` epochs, `retune` times `probe` runs of a training step's compute on each
    candidate (the CPUs given, half of them, one) and keeps the fastest; fewer threads must be `margin` faster to
    be kept. The step it times works on a scratch copy, and the thread count changes a fit's weights at float
    rounding (~1e-8), so on a machine where the CPUs given stay the faster a fit is the same, to the bit, as
    without the tuner. every = 0, or one CPU: the CPUs given throughout."""

    def __init__(self, most: int, every: int, probe: int = 5, margin: float = 0.2):
        self.candidates = sorted({most, max(1, most // 2), 1}, reverse=True) if every and most > 1 else [most]
        self.every, self.probe, self.margin = every, probe, margin
        self.chosen = most

    def due(self, epoch: int) -> bool:
        return len(self.candidates) > 1 and epoch % self.every == 0

    def retune(self, step) -> int:
        """Time step() `probe` times on each candidate, set and return the thread count kept."""
        medians = {}
        for t in self.candidates:
            torch.set_num_threads(t)
            times = []
            for _ in range(self.probe):
                t0 = time.perf_counter()
                step()
                times.append(time.perf_counter() - t0)
            medians[t] = statistics.median(times)
        self.chosen = self.candidates[0]
        for t in self.candidates[1:]:                 # fewer threads only where clearly faster
            if medians[t] < (1 - self.margin) * medians[self.chosen]:
                self.chosen = t
        torch.set_num_threads(self.chosen)
        return self.chosen
