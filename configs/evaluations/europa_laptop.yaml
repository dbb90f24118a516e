# Europa DRO -> DRO at unseen thrust on a laptop (2 cores): the training store (ACT, lower path, levels 0.6 / 0.7
# / 0.8 / 1.0, the 0.8 -> 1.0 gap twice as wide as the others) is generated or resumed first, the model trained
# on it if its checkpoint is missing, then every method screens its initializations at the test levels: 0.9
# (halfway across the wide gap) and 0.75.
problem: europa_dro
training_run: configs/runs/europa_laptop_train.yaml
model: out/models/europa_laptop.pt
trainer: small                       # trainer config used when the model does not exist yet
test_alphas: [0.9, 0.75]
samples: 20000                       # initializations per method and test level (5,000 left ACT with 5-7 solutions:
                                     # its 95 % interval spanned 5x)
methods: [us, act, reuse, jitter, continuation, dm]
dm_guidance: [0, 1]                  # one DM row per guidance strength w (0.5 and 3 fell between / below:
                                     # docs/evaluation_europa_laptop, 10,000 each)
dm_interpolation: [linear]           # alpha_interpolation: linear between the two training levels around
                                     # the unseen alpha (the model's default, trainer config `small`). The
                                     # network at alpha itself (none) lost at both levels in every run, each
                                     # of its four rows to its linear twin (the 2026-12-21 demo,
                                     # docs/campaign_europa_laptop_9: 0.75 w 0 643 / 579 against 727 / 708
                                     # distinct per core-minute, 0.9 w 1 646 / 492 against 2,346 / 1,630):
                                     # its rows cost ~3 min of `make demo`
dm_projection_steps: [0, 2]          # and per Tweedie projection count K after the DDIM steps. The balanced
                                     # model's projections crowd its samples onto modes: on the demo's round-2
                                     # model at 0.75, w 0, 8,000 samples (/tmp script, docs/notes.md "Fewer
                                     # steps, fewer projections") DDIM 20 + K 20 gave 4,441 feasible, 2,006
                                     # distinct; 10 + K 10 4,362 / 2,284; 10 + K 2 4,062 / 3,051; 10 + K 0
                                     # 3,342 / 3,148, at a quarter
                                     # of the sampling. In the evaluation on that store and model, 10 + K 2
                                     # against 20 + K 20 (two runs): 0.75 3,409 against 2,633 distinct, 2.93x
                                     # against 1.52x JITTER per core-minute; 0.9 4.85x against 2.89x
dm_steps: 10                         # DDIM steps (null: the model config's)
dm_separation: 0                     # > 0 (a list sweeps): a sample within this fraction of the model's span of
                                     # an earlier one of the level is dropped before screening. At 1e-3 (20 + K 20):
                                     # 1,666 against 2,633 distinct, 4,041 against 4,177 per core-minute at 0.75
jitter_bandwidths: [3.0e-4, 1.0e-3, 3.0e-3, 1.0e-2]   # Gaussian sd as a fraction of each costate's range
jitter_holdout: 0.7                  # training level held out to choose the bandwidth (from 0.6 and 0.8)
jitter_selection_samples: 4000
continuation_starts: 20             # neighbouring solutions solved at the test level (SLSQP, feasible mode;
                                     # ~10 core-s each on this horizon)
distinct_fraction: 1.0e-3            # duplicates merged / novelty at this fraction of the costate ranges
amortize_levels: 10                  # new levels the training data and training are shared over
front:                               # every method's Pareto front (dv against tau_s) made alike at each level:
  polish:                            # its first `layers` Pareto layers, at most `max_candidates` solutions, solved in
    layers: 2                        # optimal mode at their own tau_s (tau_f free), each re-checked with DOP853
    max_candidates: 8                # (12 at 5 s: 7.8 min on the demo's 9 methods x 2 levels, most solves at
                                     # the limit, 2026-12-24)
    time_limit_s: 4.0                # per solve
  coverage_eps: [0.5, 0.5]           # a reference front point is covered within [tau_s TU, dv m/s]
hypervolume_reference: [150, 450]    # (tau_s [TU], dv [m/s]) reference point of the Pareto hypervolume
path: lower                          # the paper's lower path: screening at the feasibility tolerance
batch_size: 1000
workers: 2
max_inflight: 4
rounds: 2                            # the methods take turns, half of each one's batches per turn (10 of 20; the
                                     # demo's 4 of 8): on this shared VM a core-minute drifts up to 1.35x between
                                     # runs, and within a run a method run whole carries its slot's drift into
                                     # every ratio
store: out/evaluations/europa_laptop.zarr
report: out/evaluations/europa_laptop
seed: 0
