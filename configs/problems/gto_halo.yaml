# GTO -> Earth-Moon L1 halo through its interior stable manifold (paper: "Problem parameters for GTO Halo
# transfer" and "Global search parameters for the GTO halo transfer"). Natural units (NU).
id: gto_halo
version: 1
description: Three-dimensional transfer from the end of a fixed GTO spiral to an L1 halo's stable manifold

system:
  name: Earth-Moon
  primary: Earth
  secondary: Moon
  mu: 0.01215058560962404           # design.md (the paper gives the mass unit only)
  distance_unit_km: 384400.0
  time_unit_s: 375201.92
  mass_unit_kg: 6.046e+24
  primary_radius_km: 6378.137
  secondary_radius_km: 1737.4

spacecraft:
  m0_kg: 1000.0
  fuel_kg: 700.0
  dry_kg: 300.0
  isp_s: 1000.0
  g0_mps2: 9.80665

thrust:
  # alpha = (T_max - 0.5 N) / (1.0 N - 0.5 N), alpha in [0, 1]
  alpha_range: [0.0, 1.0]
  t_at_alpha0_n: 0.5
  t_per_alpha_n: 0.5
  tmax_range_n: [0.5, 1.0]

planar: false

initial:
  # End of the fixed tangential spiral from the GTO (its 2,082 m/s are not in the reported dv).
  table_state: [0.0763, -0.2786, -0.0445, 0.9971, 0.7897, -0.2632]
  table_energy: -2.5517             # E = v^2/2 - Omega (paper's "specific energy")
  correct_to_periodic_orbit: false

target:
  kind: stable_manifold
  table_state: [0.8380, 0.0579, 0.0110, 0.0427, 0.0464, -0.0507]  # seed point on the halo
  table_energy: -1.5842
  tau_f_range: [5.0, 11.0]          # final coast along the manifold [TU]
  # Manifold settings the paper leaves open (design.md): the base point is the halo point closest to the
  # seed; the stable eigenvector is scaled to unit position norm with x-component < 0 (interior branch).
  epsilon: 1.0e-6                   # perturbation along the stable eigenvector [DU]
  branch: interior
  samples: 2000                     # spacing bound 7.7e-3 (in the margin) against delta = 0.05: the same feasible
                                    # set as 20,000 points, and each k-d tree query visits a tenth as many

search:
  delta: 0.05
  feasibility_tolerance: 1.0e-3
  solver_time_limit_s: 30.0
  solver_mode: optimal
  solver_gradient: finite_differences   # or variational (STM with saltation): exact, but 100 GTO candidates
                                    # (alpha 0.5) converge 53 vs 40: the map is nonsmooth at ~1e-7 (grazing
                                    # switches) and the h = 1e-7 secant guides SLSQP better
  feasible_solver: levenberg_marquardt  # the feasible phase: levenberg_marquardt (damped Gauss-Newton, its Jacobian
                                    # Broyden-updated along every step, rejected ones too: most steps cost a
                                    # propagation without it) or slsqp (the paper's; LM hands over to it where no
                                    # step reduces the residual). With the rejected steps' updates the model's
                                    # samples at 0.8 solve 1.6x faster again (docs/notes.md). Before them, screened
                                    # DM samples at 0.8: 29 against 28 of 30 converge, 2.0x per core-minute; ACT
                                    # candidates at 0.5: 18 against 13, 2.1x; every method of the GTO evaluation
                                    # gains 1.3-14x distinct solutions per core-minute (docs/notes.md)
  solver_tol: 1.0e-13               # the solve's integrator tolerance: finite differences need a smooth, exact map
  solver_max_evaluations: 300       # per SLSQP phase; 20 GTO candidates (alpha 0.5, uncapped at 2,000): 17 solved
                                    # in 7,353 evaluations, 13 of them within 200 each (2,545 if capped there)
  solver_stall_evaluations: 0       # end a feasible phase whose least violation fell < 10 % in this many
                                    # evaluations (0: off; runs and evaluations may set their own)
  solver_lanes: 4                   # the Levenberg-Marquardt solves of a batch step in lockstep, their propagations
                                    # on heyoka's batch integrator, this many per call (GTO alpha 0.8, AVX-512
                                    # EPYC: the variational one 1.7x faster per propagation at 4 lanes, 1.15x at 8,
                                    # the plain one 2.0x / 2.2x); 1: one at a time, scalar
  solver_shared_jacobians: 4        # one exact initial Jacobian per this many of a batch's solves, the others
                                    # starting from the nearest one's (GTO, the model's samples: 2.7-4.1 % off their
                                    # own in the median); 1: each its own
  path: upper                       # screen at delta, then the NLP solver drives to the tolerance
  horizon:
    rule: fixed
    tau_s_max: 12.0                 # TU (design.md)
  grid_dt: 0.02
  excluded_spiral_dv_mps: 2082.0

act:
  phi: [-0.1, 1.25]
  phi_dot: [-15.0, 0.0]
  beta: [0.4, 1.3]
  beta_dot: [-6.0, -1.0]
  S_shifted: [0.08, 0.4]            # S0 - lambda_m0 m0 / c (= |lambda_v0|), lambda_m0 m0 / c = -0.10447
  S_dot: [-0.5, 0.9]

uniform:
  # Box for uniform costate sampling (US baseline): the image of the ACT box over the alpha range, padded by
  # 10% (the paper derives it from neighbouring levels' training data; a later issue does that from the store).
  lambda_r: [[-3.932, 2.803], [-2.018, 3.646], [-3.223, 1.374]]
  lambda_v: [[-0.385, 0.099], [-0.387, 0.027], [-0.416, 0.021]]

model:
  # Diffusion-model features, columns of the solution table (lambda_r0 and lambda_v0 (the paper)).
  features: [lr1, lr2, lr3, lv1, lv2, lv3]

propagation:
  tol: 1.0e-10                      # heyoka Taylor tolerance (fast propagator)
  fast_math: true                   # LLVM fast-math in the compiled flow: ~1.5x faster, checked against DOP853
  lanes: auto                       # screening on heyoka's batch integrator, one sample per SIMD lane: auto
                                    # = heyoka.recommended_simd_size() (AVX-512 8, AVX2 4; Europa alpha 1 on
                                    # AVX2 4 lanes 1.35 ms per sample, 8 1.48, scalar 2.12); 1: scalar
