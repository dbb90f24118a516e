"""The closed loop on Ray: a TrainerActor fits the model on a store, a SamplerActor feeds its costates to the
SearchWorkers as sampler dm, and the batches land in the store recorded as dm."""
from dataclasses import replace

import numpy as np
import pytest
import ray
import yaml

from cluster.pipeline import run_pipeline
from cluster.run_config import load_run_config
from core.config import ConfigError
from core.records import BAT, LAMBDA0, SAMPLERS, SOLUTION_COLUMNS
from store.zarr_store import SolutionStore
from tests.cluster.synthetic_store import TINY, make_store
from trainer.actors import TrainerActor
from workers.scenario import scenario_for
from workers.transfer import carry_costates


def test_trainer_and_sampler_actors_close_the_loop(ray_local, tmp_path):
    make_store(tmp_path / "train.zarr")
    cfg_path = tmp_path / "tiny.yaml"
    cfg_path.write_text(yaml.safe_dump(TINY))
    model = str(tmp_path / "m.pt")
    actor = ray.remote(num_cpus=1)(TrainerActor).remote(str(tmp_path / "train.zarr"), str(cfg_path), model)
    summary = ray.get(actor.train.remote())
    assert summary["epochs"] == 2 and summary["samples"] == 400
    lines = ray.get(actor.progress.remote())
    assert len(lines) == 2 and lines[-1].startswith("epoch 2/2")
    ray.kill(actor)
    run = tmp_path / "dm.yaml"
    run.write_text(yaml.safe_dump({"problem": "europa_dro", "alphas": [0.75], "sampler": "dm", "workers": 1,
                                   "solutions_per_level": 1000, "sample_budget_per_level": 100, "batch_size": 50,
                                   "max_inflight": 2, "store": str(tmp_path / "dm.zarr"), "seed": 0,
                                   "model": model, "dm_steps": 5}))
    cfg = load_run_config(str(run))
    out = run_pipeline(cfg, progress=None)
    assert out["levels"][0]["samples"] == 100 and out["levels"][0]["batches"] == 2
    store = SolutionStore.open(cfg.store)
    batches = store.batches()
    assert np.all(batches[:, BAT["sampler"]] == SAMPLERS.index("dm"))
    assert np.all(store.solutions()[:, SOLUTION_COLUMNS.index("sampler")] == SAMPLERS.index("dm"))
    # the same config again resumes: nothing is redone
    again = run_pipeline(replace(cfg), progress=None)
    assert again["levels"][0]["batches"] == 2 and len(SolutionStore.open(cfg.store).batches()) == 2


def test_one_sampler_serves_each_model_it_is_asked_for(tmp_path):
    """Each call names its checkpoint: the actor switches models between calls (a campaign's rounds), and the
    same spec and seed give the same costates as a sampler that only ever loaded that model."""
    import trainer
    from core.problem import load_problem
    from trainer.actors import ModelSpec, SamplerActor
    from trainer.data import costates_from_features
    rng = np.random.default_rng(0)
    features = ["tau_s", "tau_f", "lr1", "lr2", "lv1", "lv2"]              # the Europa problem's model features
    paths = []
    for k, shift in enumerate((0.0, 0.5)):
        x = rng.normal(size=(60, 6)) * 0.01 + np.array([50, 2, -0.4 + shift, 0, 0, -0.3])
        m = trainer.fit(x, np.repeat([0.5, 1.0], 30), {**TINY, "epochs": 1}, problem="europa_dro",
                        feature_names=features, progress=None)
        paths.append(str(m.save(tmp_path / f"m{k}.pt")))
    a, b = (ModelSpec(p, 5) for p in paths)
    shared = SamplerActor()
    first, second, first_again = (shared.costates(s, 0.75, 20, 7) for s in (a, b, a))
    assert not np.allclose(first, second)
    np.testing.assert_array_equal(first, first_again)
    np.testing.assert_array_equal(second, SamplerActor().costates(b, 0.75, 20, 7))
    lam, cost = shared.costates_timed(b, 0.75, 20, 7)
    np.testing.assert_array_equal(lam, second)
    assert cost >= 0
    # with a separation, samples too close to one of the batch or of the level's batches of lower index the
    # actor drew are dropped
    apart = ModelSpec(paths[0], 5, separation=1e-2)
    model0 = trainer.load(paths[0])
    x0, x1 = (model0.sample(0.75, 20, steps=5, seed=seed) for seed in (7, 8))
    first_batch = shared.costates(apart, 0.75, 20, 7, index=0)
    europa = load_problem("europa_dro")
    np.testing.assert_array_equal(first_batch, costates_from_features(europa, x0[model0.apart(x0, 1e-2)]))
    after_first, again = (shared.costates(apart, 0.75, 20, 8, index=1) for _ in range(2))
    np.testing.assert_array_equal(after_first, again)           # a retried batch: the same samples
    kept0 = x0[model0.apart(x0, 1e-2)]
    np.testing.assert_array_equal(after_first, costates_from_features(europa, x1[model0.apart(x1, 1e-2, kept0)]))
    alone = SamplerActor().costates(apart, 0.75, 20, 8, index=1)   # an actor that drew no batch 0
    np.testing.assert_array_equal(alone, costates_from_features(europa, x1[model0.apart(x1, 1e-2)]))
    assert len(after_first) < len(alone) <= 20
    # the spec's alpha_interpolation overrides the checkpoint's: 0.75 lies between its levels 0.5 and 1.0
    none, linear = (shared.costates(ModelSpec(paths[1], 5, None, ip), 0.75, 20, 7) for ip in ("none", "linear"))
    assert not np.allclose(none, linear)
    model = trainer.load(paths[1])
    for ip, lam in (("none", none), ("linear", linear)):
        x = model.sample(0.75, 20, steps=5, seed=7, interpolation=ip)
        np.testing.assert_array_equal(lam, costates_from_features(load_problem("europa_dro"), x))
    # and its projection count the checkpoint's (K = 0: the DDIM samples as they are)
    assert model.config.projection_steps > 0
    bare = shared.costates(ModelSpec(paths[1], 5, None, None, 0), 0.75, 20, 7)
    x = model.sample(0.75, 20, steps=5, seed=7, projection=(0, 0))
    np.testing.assert_array_equal(bare, costates_from_features(load_problem("europa_dro"), x))
    assert not np.allclose(bare, second)


def _titan_run(tmp_path, **keys) -> str:
    """A Titan run config naming a (tiny, one-epoch) Europa model, with keys over the defaults (None: left out)."""
    import trainer
    model = tmp_path / "europa.pt"
    if not model.exists():
        x = np.random.default_rng(0).normal(size=(40, 6)) * 0.01 + np.array([50, 2, -0.4, 0, 0, -0.3])
        trainer.fit(x, np.repeat([0.5, 1.0], 20), {**TINY, "epochs": 1}, problem="europa_dro",
                    feature_names=["tau_s", "tau_f", "lr1", "lr2", "lv1", "lv2"], progress=None).save(model)
    run = {"problem": "titan_dro", "alphas": [0.8], "sampler": "dm", "workers": 1, "solutions_per_level": 10,
           "sample_budget_per_level": 100, "batch_size": 50, "max_inflight": 1, "store": str(tmp_path / "t.zarr"),
           "seed": 0, "model": str(model), **keys}
    path = tmp_path / "run.yaml"
    path.write_text(yaml.safe_dump({k: v for k, v in run.items() if v is not None}))
    return str(path)


def test_a_run_takes_another_problems_model_only_with_transfer(tmp_path):
    """A Titan run naming a Europa model: refused without `transfer: true` (the message names the key), refused
    with it for a sampler other than dm or a problem of other dimension, taken for Titan."""
    from cluster.job import prepare
    with pytest.raises(ConfigError, match="problem 'europa_dro', not 'titan_dro'.*`transfer: true`"):
        prepare(_titan_run(tmp_path), None)
    with pytest.raises(ConfigError, match="key 'transfer' = true: applies to sampler 'dm' only, not 'act'"):
        prepare(_titan_run(tmp_path, transfer=True, sampler="act"), None)
    with pytest.raises(ConfigError, match="key 'model' = .*: a model of europa_dro \\(planar\\) cannot be "
                                          "carried to gto_halo"):
        prepare(_titan_run(tmp_path, transfer=True, problem="gto_halo", alphas=[0.5]), None)
    cfg = prepare(_titan_run(tmp_path, transfer=True), None)
    assert cfg.transfer and cfg.run_id != prepare(_titan_run(tmp_path, model=None, sampler="act"), None).run_id


def test_a_transfer_run_screens_the_carried_costates_on_ray(ray_local, tmp_path):
    """The Titan run with the Europa model on Ray: its batches go through the workers, which carry the model's
    costates (a worker's batch of given costates with carry_from is the batch of the carried ones)."""
    from workers.actor import BatchSpec, run_batch
    from workers.search import Searcher
    cfg = load_run_config(_titan_run(tmp_path, transfer=True))
    out = run_pipeline(cfg, progress=None)
    assert out["levels"][0]["samples"] == 100 and out["levels"][0]["batches"] == 2
    batches = SolutionStore.open(cfg.store).batches()
    assert SolutionStore.open(cfg.store).problem_id == "titan_dro"
    assert np.all(batches[:, BAT["sampler"]] == SAMPLERS.index("dm")) and batches[:, BAT["samples"]].sum() == 100
    europa, titan = scenario_for("europa_dro"), scenario_for("titan_dro")
    lam = np.array([[1.1, -0.4, 0, 0.3, -0.5, 0, -1.0]]) * np.linspace(0.5, 1.5, 8)[:, None]
    lam[:, 6] = -1.0
    searcher = Searcher(titan)
    spec = BatchSpec("titan_dro", 0.8, "dm", 0, 8, 0, 0, "lower", 10.0, None, carry_from="europa_dro")
    rows, _ = run_batch(searcher, spec, lam0=lam)
    direct, _ = run_batch(searcher, replace(spec, carry_from=None), lam0=carry_costates(lam, europa, titan, 0.8))
    assert len(rows) == 8                                       # delta 10: every sample passes
    np.testing.assert_array_equal(rows[:, LAMBDA0], direct[:, LAMBDA0])
    assert not np.allclose(rows[:, LAMBDA0], lam, rtol=0.1)
