"""Dynamics invariants and Jacobians."""
import itertools

import numpy as np
import pytest

from workers import cr3bp
from workers.propagator import CoastFlow, OptimalFlow
from workers.samplers import act_samples


def test_gravity_gradient_matches_finite_differences(rng):
    mu = 0.01215058560962404
    for _ in range(5):
        r = rng.uniform(-1.2, 1.2, 3)
        v = rng.uniform(-1, 1, 3)
        h = 1e-6
        fd = np.column_stack([(cr3bp.gravity(r + h * e, v, mu) - cr3bp.gravity(r - h * e, v, mu)) / (2 * h)
                              for e in np.eye(3)])
        np.testing.assert_allclose(cr3bp.gravity_gradient(r, mu), fd, rtol=1e-6, atol=1e-7)
        fdv = np.column_stack([(cr3bp.gravity(r, v + h * e, mu) - cr3bp.gravity(r, v - h * e, mu)) / (2 * h)
                               for e in np.eye(3)])
        np.testing.assert_allclose(cr3bp.H_CORIOLIS, fdv, atol=1e-8)


def test_costate_equations_are_minus_dH_dx(rng):
    """The costate rates of optimal_rhs equal -dH/dx by finite differences of the Hamiltonian."""
    mu, tmax, c = 0.0121505856, 0.3, 9.57
    y = np.r_[0.3, -0.2, 0.05, 0.8, 0.6, -0.1, 0.9, rng.normal(size=6), -1.0]
    rhs = cr3bp.optimal_rhs(y, mu, tmax, c)
    h = 1e-6
    for i in range(7):
        e = np.zeros(14)
        e[i] = h
        dH = (cr3bp.hamiltonian(y + e, mu, tmax, c, 1.0) - cr3bp.hamiltonian(y - e, mu, tmax, c, 1.0)) / (2 * h)
        assert rhs[7 + i] == pytest.approx(-dH, rel=1e-6, abs=1e-8)


def test_state_rate_agrees_with_full_rhs(rng):
    y = np.r_[1.05, 0.01, 0.0, 0.01, -0.12, 0.0, 0.95, rng.normal(size=6), -1.0]
    np.testing.assert_allclose(cr3bp.state_rate(y, 2.5e-5, 7e-4, 5.256),
                               cr3bp.optimal_rhs(y, 2.5e-5, 7e-4, 5.256)[0:6], rtol=1e-14)


def test_jacobi_constant_on_coast_flow(europa):
    mu = europa.problem.mu
    c_out = CoastFlow(mu).dense(europa.x0, 30.0)
    C = cr3bp.jacobi(np.asarray(c_out(np.linspace(0, 30, 200))), mu)
    assert np.ptp(C) < 1e-12


def test_jacobi_constant_on_coast_arcs_and_hamiltonian_along_optimal_arc(europa, rng):
    """Along an optimal arc with switches: C is constant on every coast arc, H is constant throughout."""
    p = europa.problem
    lam = act_samples(europa, 1.0, 20, rng)
    flow = OptimalFlow(p)
    checked = 0
    for l in lam:
        arc = flow.propagate(europa.initial_full_state(l), 40.0, p.tmax(1.0))
        if arc.status != "done" or len(arc.switch_times) < 4:
            continue
        checked += 1
        t = np.linspace(0, arc.t_end, 3000)
        y = arc(t)
        H = cr3bp.hamiltonian(y, p.mu, p.tmax(1.0), p.c)
        assert np.ptp(H) < 1e-9 * max(1.0, np.abs(H).max())
        sw = np.r_[0.0, arc.switch_times, arc.t_end]
        sigma = arc.sigma0
        for a, b in itertools.pairwise(sw):
            if sigma == 0.0 and b - a > 0.05:
                seg = arc(np.linspace(a + 1e-9, b - 1e-9, 50))
                assert np.ptp(cr3bp.jacobi(seg, p.mu)) < 1e-10
            sigma = 1.0 - sigma
    assert checked >= 5


@pytest.mark.parametrize("center", [0, 1])
def test_inertial_frame_round_trip_and_the_secondary_circles_the_primary(rng, center):
    mu = 0.01215058560962404
    t = rng.uniform(-10, 10, 50)
    x = rng.normal(size=(50, 6))
    back = cr3bp.inertial_to_rotating(t, cr3bp.rotating_to_inertial(t, x, mu, center), mu, center)
    np.testing.assert_allclose(back, x, atol=1e-13)
    # the secondary at rest in the rotating frame: about the primary it moves on the unit circle at unit rate
    moon = cr3bp.rotating_to_inertial(t, np.tile([1 - mu, 0, 0, 0, 0, 0], (50, 1)), mu, 0)
    np.testing.assert_allclose(moon, np.column_stack([np.cos(t), np.sin(t), 0 * t, -np.sin(t), np.cos(t), 0 * t]),
                               atol=1e-14)
    # a coast arc in the inertial frame: the inertial velocity is the derivative of the inertial position
    flow = CoastFlow(mu)
    x0 = np.array([0.85, 0.0, 0.02, 0.0, -0.15, 0.0])
    s = np.linspace(0.0, 1.0, 2001)
    xi = cr3bp.rotating_to_inertial(s, flow.dense(x0, 1.0)(s), mu, center)
    np.testing.assert_allclose(np.gradient(xi[:, 0:3], s, axis=0)[5:-5], xi[5:-5, 3:6], atol=1e-5)
