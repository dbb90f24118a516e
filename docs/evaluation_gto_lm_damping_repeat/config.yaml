amortize_levels: 10
batch_size: 250
continuation_starts: 300
distinct_fraction: 0.001
dm_guidance:
- 0
- 1
dm_interpolation:
- none
dm_projection_steps:
- 0
- 10
dm_steps: 10
hypervolume_reference:
- 12
- 1500
jitter_bandwidths:
- 0.003
- 0.01
- 0.03
jitter_holdout: 0.4
jitter_selection_samples: 400
max_inflight: 4
methods:
- us
- act
- reuse
- jitter
- continuation
- dm
mode: feasible
model: S/gto2/models/round_2.pt
path: upper
problem: gto_halo
report: S/eval_gto2_repeat
rounds: 3
samples: 1500
screen_delta:
  act: 0.075
  dm: 0.05
  jitter: 0.075
  us: 0.1
seed: 0
solver_gradient: variational
solver_stall:
  act: 45
  continuation: 30
  dm: 10
  jitter: 30
  reuse: 30
  us: 30
solver_tol: 1.0e-07
store: S/eval_gto2_repeat.zarr
test_alphas:
- 0.8
- 0.5
trainer: small
training_store: S/gto2/training
workers: 2
