# The closed loop on GTO -> L1 halo on a laptop (upper path: screening at delta 0.05, then the feasible-mode solve):
# ACT seeds four levels, two rounds of the model's solved samples there and at 0.3, then the evaluation at 0.8 and
# 0.5. Each screened model sample costs a solve (0.3-3.6 core-s), so the rounds are small.
problem: gto_halo
store: out/campaigns/gto_laptop.zarr
report: out/campaigns/gto_laptop
seed:
  sampler: act
  alphas: [0.2, 0.4, 0.6, 1.0]
  solutions_per_level: 40
  sample_budget_per_level: 100000
trainer: small
rounds: 2
round:
  new_alphas: [0.3]
  samples_per_level: 300
  act_share: 0.25
  carry_starts: 150                  # new solutions per level solved at each adjacent level: both families everywhere
  thin_fraction: 1.0e-2              # collapse guard (see europa_laptop.yaml)
  dm_steps: 20
  dm_guidance: 1                     # the rounds' w (the evaluation sweeps its own)
  dm_interpolation: none             # the network at the level itself (small's linear mix lost on GTO)
  solver_gradient: variational       # the model's samples' solves, as in the evaluation ...
  solver_tol: 1.0e-7                 # ... at a loose integrator tolerance
  solver_stall_evaluations: 20       # a model sample's solve ends once it stalls this many evaluations
stop:
  solutions_per_level: 300
  min_novel_share: 0.2
  min_yield_ratio: 0.5
heldout:
  samples: 300
diversity:
  alpha: 0.4
  reference_solutions: 20
  distinct_fraction: 1.0e-3
  hypervolume_reference: [12, 1500]
evaluation: configs/evaluations/gto_laptop.yaml
path: upper
mode: feasible
workers: 2
batch_size: 250
max_inflight: 4
rng_seed: 0
