# The paper's Europa evaluation (Table "DM vs ACT"), for a cluster: ten training levels 0.1 ... 1.0 (ACT, lower
# path, configs/runs/europa_training.yaml), test levels 0.15 / 0.55 / 0.95, 300,000 initializations per method.
problem: europa_dro
training_run: configs/runs/europa_training.yaml
model: out/models/europa_paper.pt          # on a cluster: an s3:// or gs:// URL every node reaches
trainer: paper
test_alphas: [0.15, 0.55, 0.95]
samples: 300000
methods: [us, act, reuse, jitter, dm]
dm_guidance: [0, 0.5, 1, 3]
dm_interpolation: [none, linear]     # and per alpha_interpolation
dm_projection_steps: [20, 40]        # and per Tweedie projection count K after the DDIM steps
dm_steps: null
jitter_bandwidths: [3.0e-4, 1.0e-3, 3.0e-3, 1.0e-2]
jitter_holdout: 0.5
jitter_selection_samples: 50000
distinct_fraction: 1.0e-3
amortize_levels: 10
front:                               # every method's Pareto front (dv against tau_s) polished alike per level
  polish:
    layers: 2                        # first Pareto layers solved in optimal mode at their own tau_s
    max_candidates: 16               # at most this many solves per method and level
    time_limit_s: 6.0                # per solve
  coverage_eps: [0.5, 0.5]           # a reference front point is covered within [tau_s TU, dv m/s]
hypervolume_reference: [500, 450]
path: lower
batch_size: 2000
workers: 64
max_inflight: 128
rounds: 1                            # one turn: dedicated nodes, no drift to share out
store: out/evaluations/europa_paper.zarr
report: out/evaluations/europa_paper
seed: 0
