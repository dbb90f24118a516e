"""What the trainer runs on: its CPU threads, fixed or re-chosen by ThreadTuner as the load changes."""

import time

import numpy as np
import pytest
import torch

import trainer
from core.config import ConfigError
from tests.trainer.tiny import TINY
from trainer.hardware import ThreadTuner, cpu_threads


def step_taking(seconds: dict):
    """A training step that takes seconds[threads] at torch's current thread count."""
    return lambda: time.sleep(seconds[torch.get_num_threads()])


def test_the_tuner_keeps_the_cpus_given_unless_fewer_are_clearly_faster():
    tuner = ThreadTuner(2, every=20, probe=3)
    assert tuner.candidates == [2, 1] and tuner.due(0) and tuner.due(40) and not tuner.due(7)
    assert tuner.retune(step_taking({2: 0.010, 1: 0.011})) == 2 and torch.get_num_threads() == 2
    # one thread 10 % faster: within the margin, so the CPUs given stay (and the fit stays what it was)
    assert tuner.retune(step_taking({2: 0.020, 1: 0.018})) == 2
    assert tuner.retune(step_taking({2: 0.030, 1: 0.015})) == 1 and torch.get_num_threads() == 1   # busy work
    assert tuner.retune(step_taking({2: 0.010, 1: 0.012})) == 2                                    # ... gone


def test_the_tuner_probes_half_the_cpus_on_a_larger_node_and_never_with_one_cpu_or_every_zero():
    tuner = ThreadTuner(8, every=50, probe=1)
    assert tuner.candidates == [8, 4, 1]
    assert tuner.retune(step_taking({8: 0.02, 4: 0.01, 1: 0.03})) == 4
    for fixed in (ThreadTuner(1, every=50), ThreadTuner(8, every=0)):
        assert fixed.candidates == [fixed.chosen] and not any(fixed.due(e) for e in range(120))


def test_cpu_threads_is_the_request_else_ray_s_num_cpus_else_the_affinity(monkeypatch):
    assert cpu_threads(3) == 3
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    assert cpu_threads() == 1
    monkeypatch.delenv("OMP_NUM_THREADS")
    assert cpu_threads() == len(__import__("os").sched_getaffinity(0))


def test_probing_changes_nothing_the_fit_computes(monkeypatch):
    """Where the CPUs given stay the faster (here: fewer threads are never kept), a fit that probes every 10
    epochs ends with the weights of one that never probes, to the bit: the probe's steps run on a scratch copy
    and draw from their own generator."""
    rng = np.random.default_rng(0)
    feats, alphas = rng.normal(size=(300, 6)), np.repeat([0.2, 1.0], 150)
    cfg = {**TINY, "epochs": 25, "threads": 0}
    plain = trainer.fit(feats, alphas, {**cfg, "thread_probe_every": 0}, progress=None)
    init = ThreadTuner.__init__
    monkeypatch.setattr(ThreadTuner, "__init__", lambda self, most, every: init(self, most, every, margin=1.0))
    probed = trainer.fit(feats, alphas, {**cfg, "thread_probe_every": 10}, progress=None)
    for a, b in zip(plain.net.parameters(), probed.net.parameters()):
        assert torch.equal(a, b)
    assert plain.history["val_loss"] == probed.history["val_loss"]


def test_a_fit_records_its_threads_and_a_fixed_count_is_kept():
    rng = np.random.default_rng(0)
    feats, alphas = rng.normal(size=(300, 6)), np.repeat([0.2, 1.0], 150)
    model = trainer.fit(feats, alphas, {**TINY, "epochs": 12, "threads": 1}, progress=None)
    assert model.meta["threads"] == 1 and torch.get_num_threads() == 1 and model.history["threads"] == [1] * 12
    model = trainer.fit(feats, alphas, {**TINY, "epochs": 12, "thread_probe_every": 10}, progress=None)
    assert model.meta["threads"] in {cpu_threads(), max(1, cpu_threads() // 2), 1}


@pytest.mark.parametrize("value", [5, -1, 1.5])
def test_a_probe_interval_below_ten_epochs_is_refused(value):
    with pytest.raises(ConfigError, match="thread_probe_every"):
        trainer.load_config({"thread_probe_every": value})
