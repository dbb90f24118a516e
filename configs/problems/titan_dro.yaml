# Titan DRO -> lower DRO transfer, Saturn-Titan CR3BP: the Europa problem's counterpart in Hill's units (both
# DROs at the Europa orbits' distances in Hill radii, the thrust at each alpha the same acceleration in Hill
# units as Europa's, the same spacecraft otherwise). Sampling ranges are found by the pilot search (act: auto).
# Constants and orbits with their sources: docs/problems.md. Natural units (NU).
id: titan_dro
version: 1
description: Planar low-thrust transfer between two distant retrograde orbits at Titan

system:
  name: Saturn-Titan
  primary: Saturn
  secondary: Titan
  primary_mass_kg: 5.6834e+26       # mu = M_Ti / (M_S + M_Ti) = 2.3663e-4
  secondary_mass_kg: 1.3452e+23
  distance_unit_km: 1221870.0       # Titan's semi-major axis
  time_unit_s: 219269.96            # sqrt(a^3 / (G (M_S + M_Ti))): Titan's period 15.9458 d over 2 pi
  mass_unit_kg: 5.68475e+26
  primary_radius_km: 60268.0        # Saturn, equatorial
  secondary_radius_km: 2574.73

spacecraft:
  m0_kg: 25000.0
  fuel_kg: 15000.0
  dry_kg: 10000.0
  isp_s: 7365.0
  g0_mps2: 9.80665

thrust:
  # alpha = T_max / 0.94833 N, alpha in [0.1, 1]: Europa's 4.984 N times the ratio of the two Hill acceleration
  # units (n^2 a (mu/3)^(1/3): 0.190276), so that an alpha is the same regime at both moons
  alpha_range: [0.1, 1.0]
  t_at_alpha0_n: 0.0
  t_per_alpha_n: 0.94833
  tmax_range_n: [0.094833, 0.94833]

planar: true

initial:
  # 3.70 Hill radii from Titan (Europa's initial DRO: 3.70 of Europa's); corrected (x fixed, Newton on vy)
  kind: periodic_orbit
  family: dro
  table_state: [1.1582, 0.0, 0.0, 0.0, -0.3106, 0.0]
  table_period: 6.039

target:
  # 1.50 Hill radii from Titan (Europa's target DRO: 1.50); tau_f = 0 at this +x-axis crossing
  kind: periodic_orbit
  family: dro
  table_state: [1.0643, 0.0, 0.0, 0.0, -0.1521, 0.0]
  table_period: 4.085
  samples: 2000

search:
  delta: 1.0e-4
  feasibility_tolerance: 1.0e-4
  solver_time_limit_s: 30.0
  solver_mode: optimal
  solver_gradient: finite_differences
  feasible_solver: slsqp
  solver_tol: 1.0e-13
  solver_max_evaluations: 300
  solver_stall_evaluations: 0
  solver_lanes: 4
  solver_shared_jacobians: 4
  path: lower                       # screening at delta = feasibility tolerance gives solutions
  horizon:
    rule: dv_cap                    # tau_s,max(alpha) = dv_cap / (T_max / m0)
    dv_cap_mps: 700.0
  grid_dt: 0.08

act: auto                           # found by the pilot search (configs/pilot.yaml; `lowthrust ranges`)
uniform: auto                       # the image of the ACT ranges over the alpha range, padded by 10 %

model:
  features: [tau_s, tau_f, lr1, lr2, lv1, lv2]

propagation:
  tol: 1.0e-10
  fast_math: true
  lanes: auto
