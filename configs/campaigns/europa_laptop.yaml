# The closed loop on a laptop (2 cores, local Ray, local Zarr): ACT seeds four Europa DRO -> DRO levels, the
# `small` model trains on them, two rounds of the model's own samples at the seed levels and one new level (0.65)
# add training data, each followed by a retrain and a held-out check at the unseen test levels, then the
# evaluation of configs/evaluations/europa_laptop.yaml (test 0.9 and 0.75) with the last model. `make demo`.
problem: europa_dro
store: out/campaigns/europa_laptop.zarr
report: out/campaigns/europa_laptop
seed:
  sampler: act
  alphas: [0.6, 0.7, 0.8, 1.0]
  solutions_per_level: 60
  sample_budget_per_level: 400000
trainer: small
rounds: 2
round:
  new_alphas: [0.65]                 # a level no seed data covers: the model fills it
  samples_per_level: 1000            # model samples per level and round (at training levels the model's
                                     # yield is tens of percent)
  act_share: 1.0                     # as many ACT samples beside the model's (at 0.1 % they add little)
  carry_starts: 0                    # no carries between levels (0: off). 8 per pair with carry_from: front gave
                                     # the model the best front at 0.9 and 0.75 but cut the loop's yield 2-4x and
                                     # the counts lead at 0.9 (docs/notes.md "The model's cheap edge")
  thin_fraction: 1.0e-2              # collapse guard: the model's solutions train only where they are farther
                                     # than 1 % of the ranges from those kept before them (ACT first); trained
                                     # on all of them the model lost the unseen levels (0.9: 2.0 -> 0.45 %),
                                     # thinned 4.35 % (docs/campaign_europa_laptop)
  overlap_guard: false               # true: the model's (thinned) rows that also screen feasible at a
                                     # neighbouring training level stay out of training. On a fixed training
                                     # set it helped (benchmarks/overlap_guard.py: 0.75 4.20 -> 6.93 %, 0.9
                                     # 11.27 -> 12.87 %); in the loop (one demo run each) the round-2 model fell
                                     # to 8.30 / 2.40 % against 10.80 / 4.05 % (docs/notes.md)
  front_gap_mps: null                # front guard (m/s): the model's rows enter training only within this dv of
                                     # their level's Pareto front (null: off; docs/notes.md "The front")
  dm_steps: 20
  dm_guidance: 0
  retrain_steps: null                # retrains from scratch; N: from the last model's weights, N steps (1,500 /
                                     # 3,000 on this config's round 2: 2.8-5.7x cheaper, 0.9 down and 0.75 up,
                                     # docs/notes.md "The closed loop: runs and findings")
stop:
  solutions_per_level: 700           # a level with this many solutions (all samplers) gets no more samples,
                                     # and the model's solutions at a level stop there
  min_novel_share: 0.2               # stop after a round whose solutions are mostly near-copies of earlier ones
  min_yield_ratio: 0.5               # or whose model yield halved against the round before
heldout:
  samples: 2000                      # model samples at each test level after every training
diversity:
  alpha: 0.7                         # energy distance of each round's solutions here ...
  reference_solutions: 30            # ... to this many ACT solutions kept out of training
  distinct_fraction: 1.0e-3
  hypervolume_reference: [150, 450]
evaluation: configs/evaluations/europa_laptop.yaml   # its store, model and training data: the campaign's
evaluation_samples: 8000             # initializations per method and test level here (the evaluation config's
                                     # 20,000 took 27 of the demo's ~65 min on a 2-core laptop)
workers: 2
batch_size: 1000
max_inflight: 4
rng_seed: 0
