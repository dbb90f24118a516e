# Europa DRO -> lower DRO transfer, Jupiter-Europa CR3BP (paper: "Problem parameters for Europa DRO transfer"
# and "Global search parameters for the Europa DRO transfer"). Natural units (NU) unless a key says otherwise.
id: europa_dro
version: 1
description: Planar low-thrust transfer between two distant retrograde orbits at Europa

system:
  name: Jupiter-Europa
  primary: Jupiter
  secondary: Europa
  primary_mass_kg: 1.89813e+27      # mu source masses (design.md): mu = M_Eu / (M_J + M_Eu)
  secondary_mass_kg: 4.7998e+22
  distance_unit_km: 670900.0        # paper table
  time_unit_s: 48822.76
  mass_unit_kg: 1.898e+27
  # Impact radii (the paper gives none): a trajectory passing inside is infeasible.
  primary_radius_km: 71492.0
  secondary_radius_km: 1560.8

spacecraft:
  m0_kg: 25000.0
  fuel_kg: 15000.0
  dry_kg: 10000.0
  isp_s: 7365.0
  g0_mps2: 9.80665

thrust:
  # alpha = T_max / 4.984 N, alpha in [0.1, 1]  =>  T_max = t_at_alpha0 + t_per_alpha * alpha
  alpha_range: [0.1, 1.0]
  t_at_alpha0_n: 0.0
  t_per_alpha_n: 4.984
  tmax_range_n: [0.4984, 4.984]     # paper table; checked against the map above

planar: true                         # ACT uses beta = beta_dot = 0; features are the planar costates

initial:
  # Start at the initial DRO's +x-axis crossing (farther from Jupiter). The 4-digit table state is corrected
  # to a periodic orbit (x fixed, Newton on vy) before use.
  table_state: [1.0752, 0.0, 0.0, 0.0, -0.1499, 0.0]
  correct_to_periodic_orbit: true

target:
  kind: periodic_orbit
  table_state: [1.0306, 0.0, 0.0, 0.0, -0.0727, 0.0]   # tau_f = 0: insertion at this +x-axis crossing
  table_period: 4.1055                                 # from 4-digit data; the corrected period is used
  # Target-set sampling density: points on the orbit in the k-d tree. The screening refines tau_f on the
  # continuous arc, so the tree only seeds it; its spacing bound (~1e-4 here) is added to the search margin
  # (design.md: 500 points without refinement miss 15%).
  samples: 2000

search:
  delta: 1.0e-4                     # global search tolerance [NU]
  feasibility_tolerance: 1.0e-4     # [NU]
  solver_time_limit_s: 30.0         # paper: SNOPT runtime limit; used for the NLopt solver
  solver_mode: optimal
  solver_gradient: finite_differences   # or variational (STM with saltation): exact, but 100 GTO candidates
                                    # (alpha 0.5) converge 53 vs 40: the map is nonsmooth at ~1e-7 (grazing
                                    # switches) and the h = 1e-7 secant guides SLSQP better
  feasible_solver: slsqp            # the feasible phase: slsqp (the paper's) or levenberg_marquardt (see
                                    # gto_halo.yaml; not measured here: the lower path solves only CONTINUATION's)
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
  path: lower                       # lower: screening at delta = feasibility tolerance gives solutions
  horizon:
    # tau_s,max(alpha) = dv_cap / (T_max / m0); the paper gives none (design.md default).
    rule: dv_cap
    dv_cap_mps: 700.0
  grid_dt: 0.08                     # coarse trajectory grid for the nearest-neighbour scan [TU]

act:
  phi: [3.129592653589793, 3.151592653589793]   # [pi - 0.012, pi + 0.01] rad
  phi_dot: [-0.02, 0.025]                       # rad/TU
  beta: [0.0, 0.0]
  beta_dot: [0.0, 0.0]
  S: [0.0, 0.2]                                 # S0 [NU]
  S_dot: [-0.0022, 0.004]

uniform:
  # Box for uniform costate sampling (US baseline): the image of the ACT box over the alpha range, padded by
  # 10% (the paper derives it from neighbouring levels' training data; a later issue does that from the store).
  lambda_r: [[-0.571, -0.228], [-0.010, 0.011], [0.0, 0.0]]
  lambda_v: [[-0.005, 0.005], [-0.410, -0.170], [0.0, 0.0]]

model:
  # Diffusion-model features, columns of the solution table (planar: tau_s, tau_f and the in-plane costates (the paper)).
  features: [tau_s, tau_f, lr1, lr2, lv1, lv2]

propagation:
  tol: 1.0e-10                      # heyoka Taylor tolerance (fast propagator; vs DOP853 <= 1e-7 over 72-131 TU)
  fast_math: true                   # LLVM fast-math in the compiled flow: ~1.5x faster, checked against DOP853
  lanes: auto                       # screening on heyoka's batch integrator, one sample per SIMD lane: auto
                                    # = heyoka.recommended_simd_size() (AVX-512 8, AVX2 4; Europa alpha 1 on
                                    # AVX2 4 lanes 1.35 ms per sample, 8 1.48, scalar 2.12); 1: scalar
