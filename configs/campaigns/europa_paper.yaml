# The paper's Europa scale on a cluster, with the loop on: ACT seeds the paper's ten levels with 3,000 solutions
# each (a ninth of the paper's 27,000), then rounds of the model's samples fill every level to 27,000; the
# evaluation of configs/evaluations/europa_paper.yaml (test 0.15 / 0.55 / 0.95, 300,000 initializations) with
# the last model. Store and model URLs must be reachable from every node (s3://, gs://).
problem: europa_dro
store: out/campaigns/europa_paper.zarr
report: out/campaigns/europa_paper
seed:
  sampler: act
  alphas: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
  solutions_per_level: 3000
  sample_budget_per_level: 10000000
trainer: paper
rounds: 6
round:
  new_alphas: []
  samples_per_level: 200000
  act_share: 0.1
  carry_starts: 0                    # no carries between levels (0: off)
  thin_fraction: 1.0e-2              # collapse guard (see europa_laptop.yaml)
  overlap_guard: false               # (see europa_laptop.yaml)
stop:
  solutions_per_level: 27000
  min_novel_share: 0.2
  min_yield_ratio: 0.5
heldout:
  samples: 50000
diversity:
  alpha: 0.5
  reference_solutions: 1000
  distinct_fraction: 1.0e-3
  hypervolume_reference: [500, 450]
evaluation: configs/evaluations/europa_paper.yaml
workers: 64
batch_size: 2000
max_inflight: 128
rng_seed: 0
