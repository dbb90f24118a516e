# The closed loop on the GTO -> L1 halo problem (upper path: screen at delta = 0.05, the local solve (feasible mode)
# to 1e-3), on a laptop: ACT seeds four levels, the model adds two rounds of its own solved samples at them and at
# 0.3, then the evaluation of configs/evaluations/gto_laptop.yaml (test 0.8 and 0.5). Every model sample that passes
# the screening costs a solve (0.3-3.6 core-s), so the rounds are small.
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
  carry_starts: 150                  # after the seed and each round, up to 150 of each level's new solutions solved
                                     # at each adjacent training level (continuation in thrust): ACT finds the
                                     # short-transfer family (tau_f ~6 TU) at 1.0 only and the long one (~11 TU)
                                     # at 0.2-0.6 only, though both exist at 0.6 and 1.0
  thin_fraction: 1.0e-2              # collapse guard (see europa_laptop.yaml)
  dm_steps: 20
  dm_guidance: 1                     # the rounds' (training levels, delta 0.05); the evaluation sweeps its own
                                     # w and K at its own delta (configs/evaluations/gto_laptop.yaml)
  dm_interpolation: none             # the network at the level itself, not small's linear mix: on GTO the mix
                                     # lost the evaluation (0.5: 323 vs 532 /min; 0.8: 11-40 vs 167) and, in the
                                     # rounds and checks, the loop (docs/notes.md, GTO)
  solver_gradient: variational       # the model's samples' solves (as in configs/evaluations/gto_laptop.yaml:
  solver_tol: 1.0e-7                 # the same solutions: 1.4x fewer core-minutes than finite
                                     # differences at 1e-10, 1.2-1.5x fewer again at 1e-7)
  solver_stall_evaluations: 20       # a model sample's solve ends once it stalls 20 evaluations (at 0.8 on
                                     # the first GTO store 68 -> 158 converged per core-minute)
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
