# Titan's first solutions from the Europa model (`make demo`'s last model), its costates carried to Titan through
# the ACT controls (transfer: true; docs/problems.md "A model from another system"): no pilot search, no ACT. The
# carried samples land near Titan's feasible set, seldom in it: screened at 5e-4 and solved in feasible mode.
problem: titan_dro
alphas: [0.6, 0.8, 1.0]
sampler: dm
model: out/campaigns/europa_laptop.zarr/models/round_2.pt
transfer: true
path: upper
mode: feasible
screen_delta: 5.0e-4
solver_gradient: variational
feasible_solver: levenberg_marquardt
solver_tol: 1.0e-10
workers: 2
solutions_per_level: 100
sample_budget_per_level: 20000
batch_size: 500
max_inflight: 4
store: out/runs/titan_from_europa.zarr
seed: 0
