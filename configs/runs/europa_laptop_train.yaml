# The laptop Europa evaluation's training store (configs/evaluations/europa_laptop.yaml): ACT on the lower path
# at four levels with one gap twice as wide as the others (0.8 -> 1.0), 200 solutions each.
problem: europa_dro
alphas: [0.6, 0.7, 0.8, 1.0]
sampler: act
workers: 2
solutions_per_level: 200
sample_budget_per_level: 600000
batch_size: 2000
max_inflight: 4
store: out/runs/europa_laptop.zarr
seed: 0
