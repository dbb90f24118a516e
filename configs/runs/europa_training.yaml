# The paper's Europa training set: ten levels alpha = 0.1 ... 1.0, 27,000 solutions each (a cluster job).
problem: europa_dro
alphas: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
sampler: act
workers: 64
solutions_per_level: 27000
sample_budget_per_level: 60000000
batch_size: 2000
max_inflight: 128
store: out/runs/europa_training.zarr
seed: 0
