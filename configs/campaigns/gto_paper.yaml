# The paper's GTO scale on a cluster, with the loop on: ACT seeds the eleven levels 0 ... 1 with 2,000 solved
# solutions each (upper path, feasible mode), rounds of the model's samples fill them to 27,000; the evaluation of
# configs/evaluations/gto_paper.yaml (test 0.05 / 0.45 / 0.95, 100,000 initializations) with the last model.
problem: gto_halo
store: out/campaigns/gto_paper.zarr
report: out/campaigns/gto_paper
seed:
  sampler: act
  alphas: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
  solutions_per_level: 2000
  sample_budget_per_level: 10000000
trainer: paper
rounds: 6
round:
  new_alphas: []
  samples_per_level: 20000
  act_share: 0.1
  carry_starts: 0                    # no carries between levels (0: off)
  thin_fraction: 1.0e-2              # collapse guard (see europa_laptop.yaml)
  dm_guidance: 1
  dm_interpolation: none             # as configs/campaigns/gto_laptop.yaml
  solver_gradient: variational       # the model's samples' solves, as in the evaluation ...
  solver_tol: 1.0e-7                 # ... at a loose integrator tolerance
stop:
  solutions_per_level: 27000
  min_novel_share: 0.2
  min_yield_ratio: 0.5
heldout:
  samples: 20000
diversity:
  alpha: 0.5
  reference_solutions: 500
  distinct_fraction: 1.0e-3
  hypervolume_reference: [12, 1500]
evaluation: configs/evaluations/gto_paper.yaml
path: upper
mode: feasible
workers: 64
batch_size: 1000
max_inflight: 128
rng_seed: 0
