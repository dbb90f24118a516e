# `lowthrust front` for gto_halo: the Pareto fronts of dv against shooting time tau_s and against the time of
# flight tau_s + tau_f (the final coast along the manifold is part of the flight) at one thrust level, from
# the store's solutions there and the model's samples (cluster/front.py).
problem: gto_halo
budget_core_min: 1.5             # default --budget: CPU of the model's sampling and screening [core-minutes]
chunk_samples: 2000              # model samples drawn, then screened, per round until the budget is spent
dm_steps: null                   # DDIM steps (null: the model's config)
dm_guidance: null                # classifier-free guidance w (null: the model's config)
polish:
  mode: auto                     # auto: optimal mode where the problem's solver_mode is optimal; off: none
  layers: 3                      # Pareto layers of the candidates that are polished (1: the front alone)
  max_candidates: 24             # at most this many, spread over the layers' tau_s range
  time_limit_s: 8.0              # per polishing solve
walk:                            # the front walk: off (lower path only)
  share: 0.0
  bandwidth: 1.0e-3              # step sd as a fraction of each costate's 1-99 % span over the store
  layers: 3                      # steps start from the first Pareto layers of the candidates so far ...
  iterations: 4                  # ... recomputed this many times over the walk's share
coverage_eps: [0.1, 0.5]         # a point covers a reference one within [tau_s TU, dv m/s] (tau_s ~2-12 TU here)
hypervolume_reference: [12, 1500]    # (tau_s [TU], dv [m/s]); against the time of flight: [12 + max tau_f, 1500]
oem:
  epoch: "2035-01-01T00:00:00"   # TDB epoch of tau = 0 (the CR3BP has none of its own)
  step_tu: 0.01                  # ephemeris spacing [TU] (switch times are added)
  center: primary                # primary | secondary: the body the inertial frame is centred on
workers: 2
seed: 0
