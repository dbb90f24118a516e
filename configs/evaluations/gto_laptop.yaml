# GTO -> L1 halo at unseen thrust on a laptop (2 cores): every method at 0.8 (halfway across the wide 0.6-1.0 gap)
# and 0.5, on the training store of gto_laptop_train (upper path, feasible mode).
problem: gto_halo
training_run: configs/runs/gto_laptop_train.yaml
model: out/models/gto_laptop.pt
trainer: small
test_alphas: [0.8, 0.5]
samples: 1500                        # initializations per method and level (the DM's are nearly all solved)
methods: [us, act, reuse, jitter, continuation, dm]
dm_guidance: [-1, 0, 1]              # -1: the unconditional model, which reaches the short transfers at 0.8
dm_interpolation: [none]             # the network at alpha (linear lost at both levels here)
dm_projection_steps: [0, 10]         # Tweedie projections K after the DDIM steps
dm_steps: 10                         # DDIM steps
jitter_bandwidths: [3.0e-3, 1.0e-2, 3.0e-2]
jitter_holdout: 0.4
jitter_selection_samples: 400
continuation_starts: 300             # neighbouring solutions solved at the test level
distinct_fraction: 1.0e-3
amortize_levels: 10
front:                               # every method's Pareto front (dv against tau_s) polished alike per level
  polish:
    layers: 2                        # first Pareto layers solved in optimal mode at their own tau_s
    max_candidates: 8                # at most this many solves per method and level
    time_limit_s: 4.0                # per solve
  coverage_eps: [0.1, 0.5]           # a reference front point is covered within [tau_s TU, dv m/s]
hypervolume_reference: [12, 1500]
path: upper
mode: feasible
solver_stall_evaluations: {us: 30, act: 45, reuse: 30, jitter: 30, continuation: 30, dm: 10}   # feasible-phase stall budgets
solver_gradient: variational         # the variational Jacobian, accurate at a loose integrator tolerance
solver_tol: 1.0e-7                   # the solves' integrator tolerance (feasibility tolerance 1e-3 NU)
screen_delta: {us: 0.1, act: 0.075, jitter: 0.075, dm: 0.05}   # screening tolerance delta [NU] per method
batch_size: 250
workers: 2
max_inflight: 4
rounds: 3                            # methods take turns (a third of their batches each): drift hits all alike
store: out/evaluations/gto_laptop.zarr
report: out/evaluations/gto_laptop
seed: 0
