# The laptop Titan evaluation's training store (configs/evaluations/titan_laptop.yaml): ACT from the pilot's
# ranges (act: auto) on the lower path at four levels with the 0.8 -> 1.0 gap twice as wide, 100 solutions each.
problem: titan_dro
alphas: [0.6, 0.7, 0.8, 1.0]
sampler: act
workers: 2
solutions_per_level: 100
sample_budget_per_level: 200000
batch_size: 1000
max_inflight: 4
store: out/runs/titan_laptop.zarr
seed: 0
