# configs/evaluations/gto_laptop.yaml on the GTO laptop campaign's training store and round-2 model
# (`lowthrust campaign --config configs/campaigns/gto_laptop.yaml` from nothing, 2026-12-20), every method's
# feasible phase Levenberg-Marquardt instead of SLSQP; all else as shipped (the campaign's own evaluation, SLSQP,
# in the same store: out/campaigns/gto_laptop/evaluation).
problem: gto_halo
training_store: out/campaigns/gto_laptop.zarr/training
model: out/campaigns/gto_laptop.zarr/models/round_2.pt
trainer: small
test_alphas: [0.8, 0.5]
samples: 1500                        # initializations per method and level (the DM's are nearly all solved)
methods: [us, act, reuse, jitter, continuation, dm]
dm_guidance: [1, 3]                  # w = 0 fell below both at 0.8 and matched w = 1 at 0.5 (2,000 each)
dm_interpolation: [none, linear]     # and per alpha_interpolation (held out on the campaign's
                                     # round-2 model, screening pass at 0.8: w 1 6.7 % none, 0.7 % linear)
dm_steps: 20
jitter_bandwidths: [3.0e-3, 1.0e-2, 3.0e-2]
jitter_holdout: 0.4
jitter_selection_samples: 400
continuation_starts: 30
distinct_fraction: 1.0e-3
amortize_levels: 10
hypervolume_reference: [12, 1500]
path: upper
mode: feasible
solver_stall: {us: 30, act: 30, reuse: 20, jitter: 20, continuation: 20}
                                     # SLSQP stall budgets [evaluations] and screening tolerances delta [NU] (below;
                                     # absent: the problem's, W off and the paper's 0.05): each method's best pair
                                     # for distinct solutions per core-minute, one per method for both levels (the
                                     # geometric mean over 0.8 and 0.5), from every start traced on the GTO
                                     # campaign's store and round-2 model (benchmarks/solver_stall.py --deltas 0.05
                                     # 0.075 0.1 --budgets 0 20 30; docs/screen_delta_gto.jsonl). At 0.075 the
                                     # model's samples at the unseen 0.8 pass and converge (1,215 of 1,500) but onto
                                     # 302 distinct solutions: they crowd (README "Distinct solutions, not converged
                                     # ones"). CONTINUATION is not screened: its W as REUSE's, which at delta 0.1
                                     # passes 749 of its 750 starts
solver_gradient: variational         # every method's solves: the variational Jacobian at a looser integrator
solver_tol: 1.0e-10                  # tolerance (finite differences need 1e-13). On the GTO campaign's store, every
                                     # method in one run each way: the same solutions (DM 1,136 / 68 distinct at
                                     # 0.5 / 0.8, REUSE 194, JITTER 234, US 5 / 30), 1.3-1.4x fewer core-minutes
                                     # (DM 4.67 -> 3.34 at 0.5; README "Evaluation at unseen thrust levels")
screen_delta: {us: 0.075, act: 0.075, reuse: 0.1}
feasible_solver: levenberg_marquardt  # every method's feasible phase
batch_size: 250
workers: 2
max_inflight: 4
store: out/evaluations/gto_lm.zarr
report: out/evaluations/gto_lm
seed: 0
