# Titan DRO -> DRO at unseen thrust on a laptop (2 cores): every method at 0.9 (halfway across the wide 0.8-1.0
# gap) and 0.75, on the training store of titan_laptop_train; ACT draws from the pilot's ranges (act: auto).
problem: titan_dro
training_run: configs/runs/titan_laptop_train.yaml
model: out/models/titan_laptop.pt
trainer: small                       # trainer config used when the model does not exist yet
test_alphas: [0.9, 0.75]
samples: 20000                       # initializations per method and test level
methods: [us, act, reuse, jitter, continuation, dm]
dm_guidance: [0, 1]                  # one DM row per classifier-free guidance w
dm_interpolation: [linear]           # alpha_interpolation: mix the two training levels around the unseen alpha
dm_projection_steps: [0, 2]          # Tweedie projections K after the DDIM steps (more crowd samples onto modes)
dm_steps: 10                         # DDIM steps (null: the model config's)
dm_separation: 0                     # > 0: drop a sample within this fraction of the span of an earlier one
jitter_bandwidths: [3.0e-4, 1.0e-3, 3.0e-3, 1.0e-2]   # Gaussian sd as a fraction of each costate's range
jitter_holdout: 0.7                  # training level held out to choose the bandwidth (from 0.6 and 0.8)
jitter_selection_samples: 4000
continuation_starts: 20              # neighbouring solutions solved at the test level (~10 core-s each)
distinct_fraction: 1.0e-3            # duplicates merged / novelty at this fraction of the costate ranges
amortize_levels: 10                  # new levels the training data and training are shared over
front:                               # every method's Pareto front (dv against tau_s) polished alike per level
  polish:
    layers: 2                        # first Pareto layers solved in optimal mode at their own tau_s
    max_candidates: 8                # at most this many solves per method and level
    time_limit_s: 4.0                # per solve
  coverage_eps: [0.5, 0.5]           # a reference front point is covered within [tau_s TU, dv m/s]
hypervolume_reference: [150, 400]    # (tau_s [TU], dv [m/s]) reference point of the Pareto hypervolume
path: lower                          # the paper's lower path: screening at the feasibility tolerance
batch_size: 1000
workers: 2
max_inflight: 4
rounds: 2                            # methods take turns (half their batches each), so machine drift hits all alike
store: out/evaluations/titan_laptop.zarr
report: out/evaluations/titan_laptop
seed: 0
