# The diffusion model trained on europa_lab_train.yaml's store, sampling at the unseen levels 0.85 and 0.95
# (`lowthrust train --store out/runs/europa_lab.zarr --config small --out out/models/europa_lab.pt`).
problem: europa_dro
alphas: [0.85, 0.95]
sampler: dm
model: out/models/europa_lab.pt
workers: 2
solutions_per_level: 1000000     # budget-bound, as the ACT baseline
sample_budget_per_level: 40000
batch_size: 2000
max_inflight: 4
store: out/runs/europa_lab_eval.zarr
seed: 1
dm_steps: 20                     # DDIM steps (2.5x cheaper than 50; as many solutions in the lab run)
