problem: europa_dro
training_store: /tmp/demo17/out/campaigns/europa_laptop.zarr/training
model: /tmp/demo17/out/campaigns/europa_laptop.zarr/models/round_2.pt
trainer: small
test_alphas: [0.9, 0.75]
samples: 8000
methods: [act, reuse, jitter, dm]
dm_guidance: [0]
dm_interpolation: [linear]
dm_projection_steps: [0, 2]
dm_separation: 0
dm_steps: 10
jitter_bandwidths: [3.0e-4, 1.0e-3, 3.0e-3, 1.0e-2]
jitter_holdout: 0.7
jitter_selection_samples: 4000
continuation_starts: 20
distinct_fraction: 1.0e-3
amortize_levels: 10
hypervolume_reference: [150, 450]
path: lower
batch_size: 1000
workers: 2
max_inflight: 4
rounds: 2
store: /tmp/s18/ev2/eval.zarr
report: /tmp/s18/ev2/eval
seed: 0
