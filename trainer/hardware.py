"""What the trainer runs on: the device, whether it has bfloat16 units, and how many CPU threads torch takes."""
from __future__ import annotations

import functools
import os
import statistics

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
    beside other work"). Every `every` epochs it runs `probe` epochs on each candidate (the CPUs given, half of
    them, one) and keeps the fastest by median epoch time; fewer threads must be `margin` faster to be kept, so
    that a quiet machine keeps the CPUs given and a fit stays reproducible there (the thread count changes the
    weights at float rounding, ~1e-8). every = 0, or one CPU: the CPUs given throughout."""

    def __init__(self, most: int, every: int, probe: int = 3, margin: float = 0.1):
        self.candidates = sorted({most, max(1, most // 2), 1}, reverse=True) if every and most > 1 else [most]
        self.every, self.probe, self.margin = every, probe, margin
        self.chosen = most
        self._times: dict[int, list[float]] = {}

    def _window(self, epoch: int) -> int | None:
        """The candidate index that epoch probes, or None outside a probe window."""
        if len(self.candidates) == 1:
            return None
        k = (epoch % self.every) // self.probe
        return k if k < len(self.candidates) else None

    def threads(self, epoch: int) -> int:
        """The thread count for this epoch (call before it; torch.set_num_threads is the caller's)."""
        k = self._window(epoch)
        if k == 0 and (epoch % self.every) == 0:
            self._times = {}
        return self.candidates[k] if k is not None else self.chosen

    def timed(self, epoch: int, seconds: float) -> None:
        """That epoch took `seconds`; at a window's end the fastest candidate is chosen."""
        k = self._window(epoch)
        if k is None:
            return
        self._times.setdefault(self.candidates[k], []).append(seconds)
        if k == len(self.candidates) - 1 and (epoch % self.every) % self.probe == self.probe - 1:
            medians = {t: statistics.median(v) for t, v in self._times.items()}
            self.chosen = max(medians)                       # the most threads probed ...
            for t in sorted(medians, reverse=True):          # ... unless fewer are clearly faster
                if medians[t] < (1 - self.margin) * medians[self.chosen]:
                    self.chosen = t
