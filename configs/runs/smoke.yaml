# A tiny Europa run: two thrust levels, two workers, a few solutions each (<= 3 minutes on 2 cores).
problem: europa_dro
alphas: [0.95, 1.0]              # training thrust levels
sampler: act
workers: 2
solutions_per_level: 3           # stop a level once this many solutions are committed ...
sample_budget_per_level: 40000   # ... or this many samples were drawn
batch_size: 400
max_inflight: 4                  # batches in flight at once (backpressure)
store: out/runs/smoke.zarr       # a local directory or any fsspec URL (s3://, gs://, ...)
seed: 0
