# ACT at the unseen levels 0.85 and 0.95: the baseline for europa_lab_dm.yaml (same budget, same store).
problem: europa_dro
alphas: [0.85, 0.95]
sampler: act
workers: 2
solutions_per_level: 1000000     # budget-bound: every level draws its whole sample budget
sample_budget_per_level: 40000
batch_size: 2000
max_inflight: 4
store: out/runs/europa_lab_eval.zarr
seed: 1
