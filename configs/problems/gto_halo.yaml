# GTO -> Earth-Moon L1 halo through its interior stable manifold (paper: "Problem parameters for GTO Halo
# transfer" and "Global search parameters for the GTO halo transfer"). Natural units (NU).
id: gto_halo
version: 1
description: Three-dimensional transfer from the end of a fixed GTO spiral to an L1 halo's stable manifold

system:
  name: Earth-Moon
  primary: Earth
  secondary: Moon
  mu: 0.01215058560962404           # the paper gives the mass unit only (source: docs/problems.md)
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
  table_energy: -2.5517             # E = v^2/2 - Omega (paper's "specific energy"); not a periodic orbit:
  kind: state                       # the state is taken as it is

target:
  kind: stable_manifold
  family: halo
  table_state: [0.8380, 0.0579, 0.0110, 0.0427, 0.0464, -0.0507]  # seed point on the halo
  table_energy: -1.5842
  tau_f_range: [5.0, 11.0]          # final coast along the manifold [TU]
  # Base point: the halo point closest to the seed; stable eigenvector at unit position norm, x < 0 (interior).
  epsilon: 1.0e-6                   # perturbation along the stable eigenvector [DU]
  branch: interior
  samples: 2000                     # manifold points in the k-d tree (spacing bound 7.7e-3, in the margin)

search:
  delta: 0.05
  feasibility_tolerance: 1.0e-3
  solver_time_limit_s: 30.0
  solver_mode: optimal
  solver_gradient: finite_differences   # or variational (the STM with saltation; docs/numerics.md)
  feasible_solver: levenberg_marquardt  # the feasible phase: levenberg_marquardt (Broyden-updated) or slsqp
  solver_tol: 1.0e-13               # the solve's integrator tolerance: finite differences need a smooth, exact map
  solver_max_evaluations: 300       # per SLSQP phase
  solver_stall_evaluations: 0       # end a feasible phase stalled this many evaluations (0: off)
  solver_lanes: 4                   # lockstep LM solves per batch-integrator call (1: one at a time, scalar)
  solver_shared_jacobians: 4        # one exact initial Jacobian per this many solves (1: each its own)
  path: upper                       # screen at delta, then the NLP solver drives to the tolerance
  horizon:
    rule: fixed
    tau_s_max: 12.0                 # TU (the paper gives none: docs/problems.md)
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
  # Uniform costate sampling box (US): the image of the ACT box over the alpha range, padded by 10 %.
  lambda_r: [[-3.932, 2.803], [-2.018, 3.646], [-3.223, 1.374]]
  lambda_v: [[-0.385, 0.099], [-0.387, 0.027], [-0.416, 0.021]]

model:
  # Diffusion-model features, columns of the solution table (the paper's: lambda_r0, lambda_v0).
  features: [lr1, lr2, lr3, lv1, lv2, lv3]

propagation:
  tol: 1.0e-10                      # heyoka Taylor tolerance (fast propagator)
  fast_math: true                   # LLVM fast-math in the compiled flow: ~1.5x faster, checked against DOP853
  lanes: auto                       # screening samples per SIMD batch (auto: heyoka's recommended size; 1: scalar)
