# The laptop GTO evaluation's training store (configs/evaluations/gto_laptop.yaml): ACT on the upper path
# (screen at delta = 0.05, SLSQP in feasible mode to 1e-3) at four levels, the 0.5 -> 0.9 gap twice as wide.
problem: gto_halo
alphas: [0.1, 0.3, 0.5, 0.9]
sampler: act
workers: 2
solutions_per_level: 120
sample_budget_per_level: 200000
batch_size: 500
max_inflight: 4
store: out/runs/gto_laptop.zarr
seed: 0
mode: feasible
