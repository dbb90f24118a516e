# The paper's GTO evaluation (Table "solver warm-start performance"), for a cluster: eleven training levels
# 0 ... 1 (ACT, upper path, configs/runs/gto_training.yaml), test levels 0.05 / 0.45 / 0.95, 100,000
# initializations per method; CONTINUATION solves from stored neighbours.
problem: gto_halo
training_run: configs/runs/gto_training.yaml
model: out/models/gto_paper.pt
trainer: paper
test_alphas: [0.05, 0.45, 0.95]
samples: 100000
methods: [us, act, reuse, jitter, continuation, dm]
dm_guidance: [0, 0.5, 1, 3]
dm_interpolation: [none, linear]     # and per alpha_interpolation
dm_steps: null
jitter_bandwidths: [1.0e-3, 3.0e-3, 1.0e-2, 3.0e-2]
jitter_holdout: 0.5
jitter_selection_samples: 20000
continuation_starts: 5000
distinct_fraction: 1.0e-3
amortize_levels: 10
front:                               # every method's Pareto front (dv against tau_s) polished alike per level
  polish:
    layers: 2                        # first Pareto layers solved in optimal mode at their own tau_s
    max_candidates: 16               # at most this many solves per method and level
    time_limit_s: 6.0                # per solve
  coverage_eps: [0.1, 0.5]           # a reference front point is covered within [tau_s TU, dv m/s]
hypervolume_reference: [12, 1500]
path: upper
solver_gradient: variational         # as gto_laptop (compiled once per node, ~1-2 min)
solver_tol: 1.0e-7                   # as gto_laptop
batch_size: 1000
workers: 64
max_inflight: 128
rounds: 1                            # one turn: dedicated nodes, no drift to share out
store: out/evaluations/gto_paper.zarr
report: out/evaluations/gto_paper
seed: 0
