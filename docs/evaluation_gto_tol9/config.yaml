# GTO -> L1 halo at unseen thrust, evaluated on the GTO laptop campaign's training store and round-2 model
# (configs/campaigns/gto_laptop.yaml; upper path, feasible mode), test levels 0.8 and 0.5, every method at its
# best measured screening tolerance and stall budget for distinct solutions per core-minute (chosen at 1e-10),
# every solve's integrator at 1e-9 (docs/solver_tol_gto_0.5.jsonl).
problem: gto_halo
training_store: out/campaigns/gto_laptop.zarr/training
model: out/campaigns/gto_laptop.zarr/models/round_2.pt
trainer: small
test_alphas: [0.8, 0.5]
samples: 1500                        # initializations per method and level (the DM's are nearly all solved)
methods: [us, act, reuse, jitter, continuation, dm]
dm_guidance: [1, 3]                  # w = 0 fell below both at 0.8 and matched w = 1 at 0.5 (2,000 each)
dm_interpolation: [none]               # and per alpha_interpolation (held out on the campaign's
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
                                     # SLSQP stall budgets [evaluations] and screening tolerances (below): each
screen_delta: {us: 0.075, act: 0.075, reuse: 0.1}   # method's best pair for distinct solutions per core-minute,
                                     # one per method for both levels (the geometric mean over 0.8 and 0.5), from
                                     # every start traced on this store and model (benchmarks/solver_stall.py
                                     # --deltas 0.05 0.075 0.1 --budgets 0 20 30; docs/screen_delta_gto.jsonl);
                                     # the DM and JITTER at the paper's 0.05, the DM's solves not stalled: at 0.075
                                     # the model's samples pass (1,229 of 1,500 converge at 0.8) but crowd onto
                                     # few solutions (302 distinct). CONTINUATION is not screened (its W as REUSE's,
                                     # which at delta 0.1 passes 749 of 750 starts: continuation in all but name)
solver_gradient: variational
solver_tol: 1.0e-9                   # every method's variational solve at 1e-9 (docs/evaluation_gto_best: 1e-10)
batch_size: 250
workers: 2
max_inflight: 4
store: out/evaluations/gto_tol9.zarr
report: out/evaluations/gto_tol9
seed: 0
