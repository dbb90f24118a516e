"""What the trainer runs on: its CPU threads, fixed or re-chosen by ThreadTuner as the load changes."""

import numpy as np
import pytest
import torch

import trainer
from core.config import ConfigError
from tests.trainer.tiny import TINY
from trainer.hardware import ThreadTuner, cpu_threads


def run(tuner: ThreadTuner, epochs: range, seconds) -> list[int]:
    """Drive the tuner over epochs, each taking seconds(threads); the thread count of every epoch."""
    used = []
    for e in epochs:
        n = tuner.threads(e)
        used.append(n)
        tuner.timed(e, seconds(n))
    return used


def test_the_tuner_keeps_the_cpus_given_on_a_quiet_machine_and_drops_to_fewer_beside_busy_work():
    tuner = ThreadTuner(2, every=20, probe=3)
    assert tuner.candidates == [2, 1]
    quiet = run(tuner, range(40), lambda n: {2: 0.033, 1: 0.036}[n])
    assert quiet[:6] == [2, 2, 2, 1, 1, 1] and set(quiet[6:20]) == {2} and tuner.chosen == 2
    # one thread 5 % faster: within the margin, so the CPUs given stay (and a quiet fit stays reproducible)
    run(tuner, range(40, 60), lambda n: {2: 0.040, 1: 0.038}[n])
    assert tuner.chosen == 2
    busy = run(tuner, range(60, 80), lambda n: {2: 0.061, 1: 0.040}[n])
    assert tuner.chosen == 1 and set(busy[6:]) == {1}
    run(tuner, range(80, 100), lambda n: {2: 0.033, 1: 0.036}[n])            # the busy work left
    assert tuner.chosen == 2


def test_the_tuner_probes_half_the_cpus_on_a_larger_node_and_never_with_one_cpu_or_every_zero():
    tuner = ThreadTuner(8, every=50)
    assert tuner.candidates == [8, 4, 1]
    run(tuner, range(50), lambda n: {8: 0.1, 4: 0.06, 1: 0.2}[n])
    assert tuner.chosen == 4
    for fixed in (ThreadTuner(1, every=50), ThreadTuner(8, every=0)):
        assert set(run(fixed, range(120), lambda n: 1.0)) == {fixed.candidates[0]}


def test_cpu_threads_is_the_request_else_ray_s_num_cpus_else_the_affinity(monkeypatch):
    assert cpu_threads(3) == 3
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    assert cpu_threads() == 1
    monkeypatch.delenv("OMP_NUM_THREADS")
    assert cpu_threads() == len(__import__("os").sched_getaffinity(0))


def test_a_fit_records_its_threads_and_a_fixed_count_is_kept():
    rng = np.random.default_rng(0)
    feats, alphas = rng.normal(size=(300, 6)), np.repeat([0.2, 1.0], 150)
    model = trainer.fit(feats, alphas, {**TINY, "epochs": 12, "threads": 1}, progress=None)
    assert model.meta["threads"] == 1 and torch.get_num_threads() == 1
    model = trainer.fit(feats, alphas, {**TINY, "epochs": 12, "thread_probe_every": 10}, progress=None)
    assert model.meta["threads"] in {cpu_threads(), max(1, cpu_threads() // 2), 1}


@pytest.mark.parametrize("value", [5, -1, 1.5])
def test_a_probe_interval_below_ten_epochs_is_refused(value):
    with pytest.raises(ConfigError, match="thread_probe_every"):
        trainer.load_config({"thread_probe_every": value})
