# Titan's first solutions from the Europa model (`make demo`'s last model), its costates carried to Titan through
# the ACT controls (transfer: true; docs/problems.md "A model from another system"): no pilot search, no ACT.
problem: titan_dro
alphas: [0.6, 0.8, 1.0]
sampler: dm
model: out/campaigns/europa_laptop.zarr/models/round_2.pt
transfer: true
workers: 2
solutions_per_level: 100
sample_budget_per_level: 20000
batch_size: 500
max_inflight: 4
store: out/runs/titan_from_europa.zarr
seed: 0
