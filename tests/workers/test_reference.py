"""The DOP853 reference: its equations against the matrix form, its integrator against scipy's DOP853, and a batch
of trajectories integrated in lockstep against each trajectory alone."""
import numpy as np
from scipy.integrate import solve_ivp

from workers import cr3bp, reference
from workers.samplers import act_samples


def test_componentwise_rhs_equals_the_matrix_form(rng):
    """optimal_rhs (written out component by component) against the textbook form with G = dg/dr and H."""
    for mu in (2.5286353572e-05, 0.01215058560962404):
        y = rng.normal(size=(50, 14))
        y[:, 6] = 0.3 + np.abs(y[:, 6])
        for sigma in (0.0, 1.0):
            lv, m, T = y[:, 10:13], y[:, 6], sigma * 0.1
            nlv = np.linalg.norm(lv, axis=1)
            want = np.concatenate([
                y[:, 3:6], cr3bp.gravity(y[:, 0:3], y[:, 3:6], mu) - (T / m / nlv)[:, None] * lv,
                np.full((50, 1), -T / 5.0),
                -np.einsum("nji,nj->ni", cr3bp.gravity_gradient(y[:, 0:3], mu), lv),
                -y[:, 7:10] - lv @ cr3bp.H_CORIOLIS, (-nlv * T / m**2)[:, None]], axis=1)
            np.testing.assert_allclose(cr3bp.optimal_rhs(y, mu, 0.1, 5.0, sigma), want, rtol=1e-13, atol=1e-13)


def test_one_throttle_arc_equals_scipy_dop853(gto):
    """With no switch (|lambda_v| = 10: full thrust throughout) the lockstep integrator is scipy's DOP853, step
    for step: at scipy's own step times the states agree to rounding (a different step sequence would leave the
    dense output's ~1e-12 error there), and over the arc's ~640 steps only that rounding grows."""
    p = gto.problem
    y0 = gto.initial_full_state(np.r_[0.0, 0.0, 0.0, -10.0, 0.0, 0.0, -1.0])
    theirs = solve_ivp(lambda _t, y: cr3bp.optimal_rhs(y, p.mu, p.tmax(1.0), p.c, 1.0), (0.0, 3.0), y0,
                       method="DOP853", rtol=1e-12, atol=1e-13)
    steps = theirs.t[1:]
    ours, switches = reference.propagate(y0, 3.0, p.mu, p.tmax(1.0), p.c, t_eval=steps)
    assert len(switches) == 0
    # each component's error against its largest value on the arc: rounding, 1e-16 over the first steps, grown to
    # 5e-13 at t = 3 (numpy 2.4.6) as the costates grow ~400x; the dense output between other steps is ~1e-12
    error = np.abs(ours - theirs.y.T[1:]) / np.abs(theirs.y.T[1:]).max(axis=0)
    assert error[:10].max() < 1e-15 and error.max() < 5e-12, (error[:10].max(), error.max())


def test_a_batch_equals_each_trajectory_alone(europa, rng):
    """Lockstep integration leaves each trajectory's step sequence its own: different horizons, thrust levels and
    switch counts in one batch give what each gives alone."""
    p = europa.problem
    lam = np.concatenate([act_samples(europa, a, 3, rng) for a in (1.0, 0.5)])
    y0 = np.array([europa.initial_full_state(l) for l in lam])
    t_end = np.array([20.0, 35.0, 8.0, 27.0, 14.0, 40.0])
    tmax = np.array([p.tmax(1.0)] * 3 + [p.tmax(0.5)] * 3)
    batch, switches = reference.propagate_many(y0, t_end, p.mu, tmax, p.c)
    assert sum(len(s) for s in switches) >= 3
    for k in range(len(y0)):
        alone, sw = reference.propagate(y0[k], t_end[k], p.mu, tmax[k], p.c)
        np.testing.assert_allclose(batch[k], alone, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(switches[k], sw, atol=1e-12)
