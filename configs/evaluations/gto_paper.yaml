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
front:                               # every method's Pareto front (dv against tau_s) made alike at each level:
  polish:                            # its first `layers` Pareto layers, at most `max_candidates` solutions, solved in
    layers: 2                        # optimal mode at their own tau_s (tau_f free), each re-checked with DOP853
    max_candidates: 16
    time_limit_s: 6.0                # per solve
  coverage_eps: [0.1, 0.5]           # a reference front point is covered within [tau_s TU, dv m/s]
hypervolume_reference: [12, 1500]
path: upper
solver_gradient: variational         # as configs/evaluations/gto_laptop.yaml (compiled once per node, ~1-2 min)
solver_tol: 1.0e-7                   # as configs/evaluations/gto_laptop.yaml
batch_size: 1000
workers: 64
max_inflight: 128
rounds: 1                            # one turn: dedicated nodes, and a share of 100-150 batches would be one wave
                                     # of the 64 workers or less, partly idle at its end
store: out/evaluations/gto_paper.zarr
report: out/evaluations/gto_paper
seed: 0
