# GTO -> L1 halo at unseen thrust on a laptop (2 cores): training store from configs/runs/gto_laptop_train.yaml
# (upper path, feasible mode), test levels 0.8 (halfway across the wide 0.6 -> 1.0 gap) and 0.5.
problem: gto_halo
training_run: configs/runs/gto_laptop_train.yaml
model: out/models/gto_laptop.pt
trainer: small
test_alphas: [0.8, 0.5]
samples: 1500                        # initializations per method and level (the DM's are nearly all solved)
methods: [us, act, reuse, jitter, continuation, dm]
dm_guidance: [-1, 0, 1]              # at delta 0.1 w 0 converges in 5 LM evaluations at 0.5 (w 1: 21) and w 1
                                     # leads at 0.8; w 3 lost at both (docs/evaluation_gto_lm6_k, _w0). -1 (the
                                     # unconditional model) for the front: at 0.8 w 0 fills the long family and
                                     # -1 reaches the short one, the best hypervolume of every method (5,175
                                     # against JITTER's 5,136; w 0 5,068) at half w 0's rate
                                     # (docs/evaluation_gto_guidance)
dm_interpolation: [none]             # the network at alpha: linear lost at both levels in every LM evaluation
                                     # (docs/evaluation_gto_lm6_retuned: 0.8 579 vs 926, 0.5 1,247 vs 2,416 /min)
dm_projection_steps: [0, 10]         # and per Tweedie projection count K: at delta 0.1 without them the model's
                                     # samples at 0.5 converge in fewer steps (14 against 21), with them more at 0.8
                                     # (docs/evaluation_gto_lm6_k: 0.5 1,862 vs 1,603 /min, 0.8 686 vs 756)
dm_steps: 10                         # DDIM steps: with the lockstep solves 10 beat 20 at both levels (the campaign's
                                     # round-2 model, a /tmp script, two turns: 0.5 w0 K10 1.25-1.43x distinct per
                                     # CPU-minute, 0.8 w1 K0 1.09-1.16x, w0 K10 1.12-1.13x, as many distinct or more)
jitter_bandwidths: [3.0e-3, 1.0e-2, 3.0e-2]
jitter_holdout: 0.4
jitter_selection_samples: 400
continuation_starts: 300             # neighbouring solutions solved at the test level (the DM-free continuation in
                                     # thrust); with the Levenberg-Marquardt solve 300 cost 0.22 core-min per level
distinct_fraction: 1.0e-3
amortize_levels: 10
front:                               # every method's Pareto front (dv against tau_s) made alike at each level:
  polish:                            # its first `layers` Pareto layers, at most `max_candidates` solutions, solved in
    layers: 2                        # optimal mode at their own tau_s (tau_f free), each re-checked with DOP853
    max_candidates: 8                # (12 at 5 s: 7.8 min on the demo's 9 methods x 2 levels, most solves at
                                     # the limit, 2026-12-24)
    time_limit_s: 4.0                # per solve
  coverage_eps: [0.1, 0.5]           # a reference front point is covered within [tau_s TU, dv m/s]
hypervolume_reference: [12, 1500]
path: upper
mode: feasible
solver_stall: {us: 30, act: 45, reuse: 30, jitter: 30, continuation: 30, dm: 10}
                                     # retuned on the carried store (docs/campaign_gto_laptop_9, 2026-12-21;
                                     # benchmarks/solver_stall.py at 0.8: docs/solver_stall_carried_gto_0.8.jsonl and
                                     # _base.jsonl): DM 0.05 / 10 (1,928 against 0.1 / 30's 1,272 /min), US 0.1 / 30
                                     # (371 against 0.075's 331), JITTER 0.075 / 30 as before (W 10: 596 against
                                     # 1,130); the evaluation with them (docs/evaluation_gto_carried_retuned): 0.8 DM
                                     # 39.6x ACT, 14.9x US, 3.29x JITTER; 0.5 330x ACT, 3.19x CONTINUATION.
                                     # Before, on older stores:
                                     # stall budgets [evaluations] of the feasible phase and screening tolerances
                                     # delta [NU] (below; absent: the problem's, W off and the paper's 0.05): each
                                     # method's best pair for distinct solutions per core-minute, one per method for
                                     # both levels (the geometric mean over 0.8 and 0.5), with the problem's
                                     # Levenberg-Marquardt feasible phase (secant retries), from every start traced
                                     # on the LM campaign's store and round-2 model (docs/campaign_gto_laptop_6;
                                     # benchmarks/solver_stall.py --deltas 0.05 0.075 0.1 0.15 --budgets 0 20 30 45
                                     # --guidance 1 (0.5: 0) --projection-steps 10 --bandwidth 0.01
                                     # --feasible-solvers levenberg_marquardt; docs/solver_stall_secant_gto_0.8.jsonl,
                                     # _0.5.jsonl): DM 0.1 / 30 (0.8 1,072, 0.5 4,325 /min), JITTER 0.075 / 30 (834,
                                     # 1,133: at 0.8 605 distinct against 0.05's 74), REUSE 0.05 / 30 (900, 1,621;
                                     # 0.1 / 30 gives 1,023 at 0.8, 887 at 0.5). US 0.075 / 30 and ACT 0.075 / 45
                                     # (replayed at solver_tol 1e-7, docs/solver_stall_usact_gto_0.8.jsonl, _0.5:
                                     # 557 / 139 and 197 / 63 /min; 0.075 / 20 and / 30 before, 5 % less).
                                     # CONTINUATION is not screened: its W as REUSE's
solver_gradient: variational         # every method's solves: the variational Jacobian at a loose integrator
solver_tol: 1.0e-7                   # tolerance (finite differences need 1e-13; the feasibility tolerance is
                                     # 1e-3 NU). On the campaign's store, every
                                     # method in one run at 1e-7 against 1e-10 (docs/evaluation_gto_lm6_tol7
                                     # against _pairs): the same solutions, all DOP853-verified, the solves'
                                     # core-minutes 1.2-1.5x fewer (JITTER 0.67 -> 0.49, DM 1.08 -> 0.92 at 0.8);
                                     # 1e-6 lost 2 of 17 ACT solves (docs/notes.md)
screen_delta: {us: 0.1, act: 0.075, jitter: 0.075, dm: 0.05}
batch_size: 250
workers: 2
max_inflight: 4
rounds: 3                            # the methods take turns, a third of each one's batches per turn (DM, US,
                                     # ACT, JITTER: 2 of 6, one per worker): on this shared VM a core-minute
                                     # drifts up to 1.35x between runs, and a method run whole carries its slot's
                                     # drift into every ratio
store: out/evaluations/gto_laptop.zarr
report: out/evaluations/gto_laptop
seed: 0
