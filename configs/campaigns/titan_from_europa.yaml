# Titan's closed loop seeded by the Europa model (`make demo`'s last) instead of ACT: its costates carried to Titan
# through the ACT controls, screened at 5e-4 and solved, seed four levels; then as titan_laptop.yaml (train, two
# rounds with the ACT guard from the pilot's ranges, the evaluation at the unseen 0.9 and 0.75).
problem: titan_dro
store: out/campaigns/titan_from_europa.zarr
report: out/campaigns/titan_from_europa
seed:
  sampler: dm
  model: out/campaigns/europa_laptop.zarr/models/round_2.pt
  screen_delta: 5.0e-4               # the carried samples land near Titan's feasible set: screened loosely, solved
  alphas: [0.6, 0.7, 0.8, 1.0]
  solutions_per_level: 100
  sample_budget_per_level: 20000
trainer: small
rounds: 2
round:
  new_alphas: [0.65]                 # a level no seed data covers: the model fills it
  samples_per_level: 1000            # model samples per level and round
  act_share: 1.0                     # as many ACT samples beside the model's (the collapse guard's yardstick)
  carry_starts: 8                    # solutions carried to each adjacent training level after the seed and each round
  carry_from: front                  # ... from each level's first Pareto layers (dv against tau_s): the cheap edge
  thin_fraction: 1.0e-2              # collapse guard: model rows train only 1 % of the ranges from earlier ones
  overlap_guard: false               # true: model rows also feasible at a neighbouring level stay out of training
  front_gap_mps: null                # front guard (m/s): model rows train only within this dv of their front
  dm_steps: 20
  solver_gradient: variational       # the seed's solves of the carried samples (feasible mode)
  feasible_solver: levenberg_marquardt
  solver_tol: 1.0e-10
  dm_guidance: 0
  retrain_steps: null                # null: retrain from scratch; N: from the last model's weights, N steps
stop:
  solutions_per_level: 700           # a level with this many solutions gets no more samples
  min_novel_share: 0.2               # stop after a round whose solutions are mostly near-copies of earlier ones
  min_yield_ratio: 0.5               # or whose model yield halved against the round before
heldout:
  samples: 2000                      # model samples at each test level after every training
diversity:
  alpha: 0.7                         # energy distance of each round's solutions here ...
  reference_solutions: 30            # ... to this many ACT solutions kept out of training
  distinct_fraction: 1.0e-3
  hypervolume_reference: [150, 400]
evaluation: configs/evaluations/titan_laptop.yaml   # on the campaign's training store and last model
evaluation_samples: 8000             # initializations per method and test level (overrides the evaluation's)
workers: 2
batch_size: 1000
max_inflight: 4
rng_seed: 0
