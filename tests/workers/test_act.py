"""ACT round trip: propagating lambda0 recovers S0, S_dot0, phi0, phi_dot0, beta0, beta_dot0."""
import numpy as np
import pytest

from workers.act import act_costates, thrust_angles
from workers.propagator import OptimalFlow
from workers.ranges import act_controls, problem_ranges


def _round_trip(scenario, alpha, controls):
    p = scenario.problem
    lam = act_costates(controls, scenario.x0, p.tmax(alpha), p.c, p.mu)
    flow = OptimalFlow(p, tol=1e-15)
    h = 1e-4
    for ctrl, l in zip(controls, lam):
        arc = flow.propagate(scenario.initial_full_state(l), 2 * h, p.tmax(alpha))
        phi, beta, S = thrust_angles(arc([0.0, h, 2 * h]), p.mu, p.tmax(alpha), p.c)
        phi = np.unwrap(phi)

        def d0(f):          # second-order one-sided difference at t = 0
            return (-3 * f[0] + 4 * f[1] - f[2]) / (2 * h)

        got = np.array([phi[0], d0(phi), beta[0], d0(beta), S[0], d0(S)])
        want = ctrl.copy()
        want[0] = np.mod(want[0], 2 * np.pi)
        np.testing.assert_allclose(got, want, atol=2e-6, rtol=1e-5)


def test_act_round_trip_europa(europa, rng):
    ranges = problem_ranges(europa)
    ranges.act_low[0, 4] = 0.01         # S0 away from 0 so the finite differences stay on one thrust arc
    _round_trip(europa, 1.0, act_controls(ranges, 1.0, 8, rng))


def test_act_round_trip_gto_3d(gto, rng):
    ctrl = act_controls(problem_ranges(gto), 0.5, 8, rng)      # S0: the table's S0 - lambda_m0 m0 / c shifted
    assert np.all(ctrl[:, 4] < 0.4 - 1.0 / gto.problem.c + 1e-12)
    ctrl = ctrl[np.abs(ctrl[:, 4]) > 0.01]
    _round_trip(gto, 0.5, ctrl)


def test_europa_act_reproduces_the_papers_linear_costate_relation(europa, rng):
    """lambda_r0,1 = (1.3692 +- 0.0225) lambda_v0,2 for the Europa ACT box (the paper's derivation)."""
    p = europa.problem
    lam = act_costates(act_controls(problem_ranges(europa), 1.0, 2000, rng), europa.x0, p.tmax(1.0), p.c, p.mu)
    slope = lam[:, 0] / lam[:, 4]
    assert slope.min() > 1.3692 - 0.0225 - 0.01 and slope.max() < 1.3692 + 0.0225 + 0.01
    assert np.all(lam[:, 6] == -1.0)
    assert np.allclose(lam[:, [2, 5]], 0.0)                       # planar
    assert pytest.approx(np.median(slope), abs=0.01) == 1.3692
