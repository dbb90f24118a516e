# A laptop-sized Europa training set: three levels, ACT, 300 solutions each (~15 min on 2 cores). Train on it,
# then compare the model with ACT at thrust levels it never saw (europa_lab_act.yaml, europa_lab_dm.yaml).
problem: europa_dro
alphas: [0.8, 0.9, 1.0]
sampler: act
workers: 2
solutions_per_level: 300
sample_budget_per_level: 600000
batch_size: 2000
max_inflight: 4
store: out/runs/europa_lab.zarr
seed: 0
