"""What the trainer runs on: the device, whether it has bfloat16 units, and how many CPU threads torch takes."""
from __future__ import annotations

import functools
import os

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
