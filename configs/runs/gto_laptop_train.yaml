# The laptop GTO evaluation's training store (configs/evaluations/gto_laptop.yaml): ACT on the upper path
# (screen at delta = 0.05, SLSQP in feasible mode to 1e-3) at four levels, the 0.6 -> 1.0 gap twice as wide.
# ACT finds ~0.04 % at alpha 0.1 on this problem (300,000 samples for 120 solutions: hours on 2 cores), so the
# laptop store starts at 0.2 and keeps 60 per level.
problem: gto_halo
alphas: [0.2, 0.4, 0.6, 1.0]
sampler: act
workers: 2
solutions_per_level: 60
sample_budget_per_level: 100000
batch_size: 500
max_inflight: 4
store: out/runs/gto_laptop.zarr
seed: 0
mode: feasible
