"""The fast heyoka flow against the independent DOP853 reference, and its stop events."""
import dataclasses

import numpy as np
import pytest

from workers import reference
from workers.propagator import DRY_MASS, IMPACT_SECONDARY, OUT_OF_PLANE, OptimalFlow
from workers.samplers import act_samples


def _cross_check(scenario, alpha, n, horizon, rng):
    p = scenario.problem
    flow = OptimalFlow(p)
    y0 = np.array([scenario.initial_full_state(l) for l in act_samples(scenario, alpha, n, rng)])
    arcs = [flow.propagate(y, horizon, p.tmax(alpha)) for y in y0]
    done = [k for k, arc in enumerate(arcs) if arc.status == "done"]   # impacting arcs end at the surface at
    t = np.array([np.linspace(0.0, arcs[k].t_end, 9) for k in done])   # ~9 DU/TU: never solutions
    refs, ref_switches = reference.propagate_many(y0[done], t[:, -1], p.mu, p.tmax(alpha), p.c, t_eval=t)
    checked = 0
    for k, ref, switches, tk in zip(done, refs, ref_switches, t):
        arc = arcs[k]
        assert np.max(np.abs(arc(tk)[:, 0:6] - ref[:, 0:6])) <= 1e-7
        assert len(switches) == len(arc.switch_times)
        if len(switches):
            assert np.max(np.abs(switches - arc.switch_times)) < 1e-7
        checked += len(switches) > 0
    return checked


@pytest.mark.parametrize("alpha", [0.15, 0.55, 1.0])
def test_fast_propagator_matches_dop853_europa(europa, rng, alpha):
    # Full horizons at alpha = 1 and 0.55 (72 and 131 TU); at 0.15 the first 120 of 479 TU: beyond that the
    # flow is so sensitive that DOP853 at rtol 1e-12 and 1e-13 disagree with each other by more than 1e-7.
    horizon = min(europa.problem.tau_s_max(alpha), 120.0)
    assert _cross_check(europa, alpha, 8, horizon, rng) >= 1


def test_fast_propagator_matches_dop853_gto(gto, rng):
    assert _cross_check(gto, 0.5, 12, 12.0, rng) >= 1


def test_impacts_stop_at_the_surface(europa, rng):
    p = europa.problem
    flow = OptimalFlow(p)
    hits = 0
    for l in act_samples(europa, 1.0, 60, rng):
        arc = flow.propagate(europa.initial_full_state(l), p.tau_s_max(1.0), p.tmax(1.0))
        if arc.status == IMPACT_SECONDARY:
            hits += 1
            end = arc(arc.t_end)[0]
            assert np.linalg.norm(end[0:3] - [1 - p.mu, 0, 0]) == pytest.approx(p.radii[1], rel=1e-9)
    assert hits >= 1


def test_dry_mass_stops_the_propagation(gto):
    p = gto.problem
    lam = np.r_[0.0, 0.0, 0.0, -10.0, 0.0, 0.0, -1.0]          # |lambda_v| = 10: thrust never switches off
    arc = OptimalFlow(p).propagate(gto.initial_full_state(lam), 40.0, p.tmax(1.0))
    assert arc.status in (DRY_MASS, "impact_primary", "impact_secondary")
    if arc.status == DRY_MASS:
        assert arc(arc.t_end)[0][6] == pytest.approx(p.dry_mass, abs=1e-12)
        assert arc.t_end == pytest.approx((1 - p.dry_mass) * p.c / p.tmax(1.0), rel=1e-9)


def test_bad_initial_vector_is_refused(europa):
    flow = OptimalFlow(europa.problem)
    y0 = europa.initial_full_state([np.nan, 0, 0, 0, -0.3, 0, -1])
    with pytest.raises(ValueError, match="finite"):
        flow.propagate(y0, 1.0, 1e-3)


# A converged GTO solution (alpha = 1) whose S dips below zero for 2.1e-4 TU right after the start: a scan of
# S at step ends, or too coarse a scan of the dense output, misses or mislocates that pair of switches.
SHORT_DIP = ([0.6443762337056405, -0.28435302282298813, -0.590589707667892, 0.058151743647161816,
              -0.0564418423050421, -0.16704863374270726, -1.0], 3.2121828441317684)


def test_short_switch_pair_found_by_both_propagators(gto):
    p = gto.problem
    lam, tau_s = SHORT_DIP
    y0 = gto.initial_full_state(lam)
    arc = OptimalFlow(p).propagate(y0, tau_s, p.tmax(1.0))
    assert arc.switch_times[1] - arc.switch_times[0] < 3e-4
    for scan in (16, 64):
        ref, switches = reference.propagate(y0, tau_s, p.mu, p.tmax(1.0), p.c, scan=scan)
        np.testing.assert_allclose(switches, arc.switch_times, atol=1e-8)
        assert np.max(np.abs(ref[0, 0:6] - arc(tau_s)[0, 0:6])) < 1e-7


def test_compiled_rates_equal_the_numpy_ones(rng):
    """propagator.state_rate / coast_rate (heyoka cfuncs) against cr3bp.state_rate / coast_rhs, on one state and
    on a batch, with the engine on and off (S > 0 and S <= 0)."""
    from workers import cr3bp
    from workers.propagator import coast_rate, state_rate
    mu, c, tmax = 2.5e-5, 5.256, 7e-4
    y = rng.normal(size=(4, 25, 14))
    y[..., 0] += 0.3
    y[..., 6] = 0.5 + rng.random((4, 25))
    on = cr3bp.switching_function(y, c) > 0
    assert on.any() and (~on).any()
    np.testing.assert_allclose(state_rate(mu, c)(y, tmax), cr3bp.state_rate(y, mu, tmax, c), rtol=1e-13,
                               atol=1e-15)
    np.testing.assert_allclose(state_rate(mu, c)(y[1, 3], tmax), cr3bp.state_rate(y[1, 3], mu, tmax, c),
                               rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(coast_rate(mu)(y[..., 0:6]), cr3bp.coast_rhs(y[..., 0:6], mu), rtol=1e-13,
                               atol=1e-15)


def test_the_planar_flow_is_the_full_flow_in_the_plane(europa, rng):
    # Europa's flow leaves the out-of-plane terms out; the full 14-D flow from the same planar starts (switches
    # and impacts included) must give the same states, and a start out of the plane is refused.
    p = europa.problem
    planar, full = OptimalFlow(p), OptimalFlow(dataclasses.replace(p, planar=False))
    assert len(planar.ta.decomposition) < 0.8 * len(full.ta.decomposition)
    t = np.linspace(0.0, 20.0, 11)
    switched = 0
    for lam in act_samples(europa, 1.0, 6, rng):
        y0 = europa.initial_full_state(lam)
        a, b = planar.propagate(y0, 20.0, p.tmax(1.0)), full.propagate(y0, 20.0, p.tmax(1.0))
        assert a.status == b.status and a.t_end == pytest.approx(b.t_end, abs=1e-9)
        assert len(a.switch_times) == len(b.switch_times)
        ts = t[t <= a.t_end]
        assert np.max(np.abs(a(ts) - b(ts))) < 1e-9
        assert np.all(a(ts)[:, list(OUT_OF_PLANE)] == 0.0)
        switched += len(a.switch_times) > 0
    assert switched >= 1
    y0 = europa.initial_full_state(act_samples(europa, 1.0, 1, rng)[0])
    y0[2] = 1e-6
    with pytest.raises(ValueError, match="planar"):
        planar.propagate(y0, 1.0, p.tmax(1.0))
