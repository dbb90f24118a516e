# Europa DRO -> lower DRO transfer, Jupiter-Europa CR3BP (paper: "Problem parameters for Europa DRO transfer"
# and "Global search parameters for the Europa DRO transfer"). Natural units (NU) unless a key says otherwise.
id: europa_dro
version: 1
description: Planar low-thrust transfer between two distant retrograde orbits at Europa

system:
  name: Jupiter-Europa
  primary: Jupiter
  secondary: Europa
  primary_mass_kg: 1.89813e+27      # mu = M_Eu / (M_J + M_Eu) (sources: docs/problems.md)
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
  # The +x-axis crossing farther from Jupiter; the 4-digit state is corrected (x fixed, Newton on vy).
  kind: periodic_orbit
  family: dro
  table_state: [1.0752, 0.0, 0.0, 0.0, -0.1499, 0.0]

target:
  kind: periodic_orbit
  family: dro
  table_state: [1.0306, 0.0, 0.0, 0.0, -0.0727, 0.0]   # tau_f = 0: insertion at this +x-axis crossing
  table_period: 4.1055                                 # from 4-digit data; the corrected period is used
  samples: 2000                     # orbit points in the k-d tree (seeds tau_f, refined on the continuous arc)

search:
  delta: 1.0e-4                     # global search tolerance [NU]
  feasibility_tolerance: 1.0e-4     # [NU]
  solver_time_limit_s: 30.0         # paper: SNOPT runtime limit; used for the NLopt solver
  solver_mode: optimal
  solver_gradient: finite_differences   # or variational (the STM with saltation; docs/numerics.md)
  feasible_solver: slsqp            # the feasible phase: slsqp (the paper's) or levenberg_marquardt
  solver_tol: 1.0e-13               # the solve's integrator tolerance: finite differences need a smooth, exact map
  solver_max_evaluations: 300       # per SLSQP phase
  solver_stall_evaluations: 0       # end a feasible phase stalled this many evaluations (0: off)
  solver_lanes: 4                   # lockstep LM solves per batch-integrator call (1: one at a time, scalar)
  solver_shared_jacobians: 4        # one exact initial Jacobian per this many solves (1: each its own)
  path: lower                       # lower: screening at delta = feasibility tolerance gives solutions
  horizon:
    rule: dv_cap                    # tau_s,max(alpha) = dv_cap / (T_max / m0); the paper gives none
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
  # Uniform costate sampling box (US): the image of the ACT box over the alpha range, padded by 10 %.
  lambda_r: [[-0.571, -0.228], [-0.010, 0.011], [0.0, 0.0]]
  lambda_v: [[-0.005, 0.005], [-0.410, -0.170], [0.0, 0.0]]

model:
  # Diffusion-model features, columns of the solution table (the paper's: tau_s, tau_f, in-plane costates).
  features: [tau_s, tau_f, lr1, lr2, lv1, lv2]

propagation:
  tol: 1.0e-10                      # heyoka Taylor tolerance (fast propagator; vs DOP853 <= 1e-7 over 72-131 TU)
  fast_math: true                   # LLVM fast-math in the compiled flow: ~1.5x faster, checked against DOP853
  lanes: auto                       # screening samples per SIMD batch (auto: heyoka's recommended size; 1: scalar)
