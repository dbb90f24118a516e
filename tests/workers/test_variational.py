"""The variational-equation Jacobian with saltation at the switches against central finite differences of the
exact-switch propagator: on switch-rich Europa arcs, on GTO arcs (six free costates) and on the arc whose
coast between two switches is shortest (S dipping just below zero: the saltation terms at their largest)."""
import dataclasses

import numpy as np

from workers.propagator import OptimalFlow
from workers.samplers import draw
from workers.variational import SensitivityFlow

TOL = 1e-15            # both integrations: the finite differences' error is then the h^2 truncation
# heyoka's compact mode: the same equations and saltation compiled in ~1 s instead of 80-130 s at this tolerance
# (a cold disk cache); the solver's own (default) integrator is checked in tests/workers/test_local_solve.py


def _flows(scenario):
    p = dataclasses.replace(scenario.problem, fast_math=False)
    free = [0, 1, 3, 4] if p.planar else [0, 1, 2, 3, 4, 5]
    return p, free, OptimalFlow(p, TOL), SensitivityFlow(p, free, TOL, compact=True)


def _central(flow, scenario, lam, free, t, tmax, h):
    cols = []
    for i in free:
        lp, lm = lam.copy(), lam.copy()
        lp[i] += h
        lm[i] -= h
        yp = flow.state_at(scenario.initial_full_state(lp), 0.0, t, tmax)
        ym = flow.state_at(scenario.initial_full_state(lm), 0.0, t, tmax)
        cols.append((yp - ym) / (2 * h))
    return np.array(cols).T


def _arcs(scenario, alpha, n, seed):
    """ACT samples with their switch times over the screening window."""
    p, _, flow, _ = _flows(scenario)
    lam = draw("act", scenario, alpha, n, np.random.default_rng(seed))
    t = p.tau_s_max(alpha)
    out = []
    for k in range(n):
        arc = flow.propagate(scenario.initial_full_state(lam[k]), t, p.tmax(alpha))
        if arc.status == "done":
            out.append((lam[k], arc.switch_times))
    return out, t


def _check(scenario, alpha, lam, t, rel):
    p, free, flow, sens = _flows(scenario)
    y, phi = sens.state_and_jacobian(scenario.initial_full_state(lam), t, p.tmax(alpha))
    np.testing.assert_allclose(y, flow.state_at(scenario.initial_full_state(lam), 0.0, t, p.tmax(alpha)),
                               rtol=1e-9, atol=1e-10)
    scale = np.abs(phi[:7]).max()
    errs = [np.abs(_central(flow, scenario, lam, free, t, p.tmax(alpha), h)[:7] - phi[:7]).max() / scale
            for h in (1e-6, 1e-7)]
    # the better of two steps: h^2 truncation at the larger, the integration's noise / h at the smaller
    assert min(errs) < rel, errs
    return errs


def test_europa_jacobian_through_many_switches(europa):
    arcs, t = _arcs(europa, 1.0, 40, 1)
    lam, switches = max(arcs, key=lambda a: len(a[1]))
    assert len(switches) >= 6
    _check(europa, 1.0, lam, t, 1e-5)


def test_gto_jacobian_six_free_costates(gto):
    arcs, _ = _arcs(gto, 0.5, 10, 2)
    lam, switches = max(arcs, key=lambda a: len(a[1]))
    assert len(switches) >= 2
    _check(gto, 0.5, lam, 4.0, 1e-6)


def test_jacobian_across_the_shortest_coast(europa):
    """S dips below zero for the shortest time among 60 arcs: its two switches nearly merge, dS/dt at them is
    small and the saltation jumps are large; the Jacobian still matches while both switches persist."""
    arcs, t = _arcs(europa, 1.0, 60, 3)
    gaps = [(np.diff(s).min(), lam, s) for lam, s in arcs if len(s) >= 2]
    gap, lam, switches = min(gaps, key=lambda g: g[0])
    assert gap < 0.1
    _check(europa, 1.0, lam, t, 1e-5)


def test_no_switch_no_saltation(gto):
    """A thrust-only arc (no switch before t): the mass is tmax t / c away from m0 whatever the costates, so
    its row of the Jacobian is exactly zero."""
    p, free, flow, sens = _flows(gto)
    arcs, _ = _arcs(gto, 0.5, 10, 4)
    lam, switches = next(a for a in arcs if len(a[1]) == 0 or a[1][0] > 0.5)
    y, phi = sens.state_and_jacobian(gto.initial_full_state(lam), 0.5, p.tmax(0.5))
    assert np.all(phi[6] == 0.0)


def test_batch_lanes_match_the_scalar_jacobian(gto):
    """The lockstep solves' Jacobians (SIMD lanes, saltation per lane) against the scalar integrator's, row by row,
    with fewer rows than lanes in the last call and a lane that stops at the Earth."""
    p, free, _, _ = _flows(gto)
    scalar = SensitivityFlow(p, free, 1e-10, compact=True)
    batch = SensitivityFlow(p, free, 1e-10, compact=True, lanes=4)
    lam = draw("act", gto, 0.5, 7, np.random.default_rng(3))
    y0s = np.array([gto.initial_full_state(l) for l in lam])
    ts = np.random.default_rng(4).uniform(2.0, 12.0, len(y0s))
    ys, phis = batch.states_and_jacobians(y0s, ts, p.tmax(0.5))
    for y0, t, y, phi in zip(y0s, ts, ys, phis):
        ref_y, ref_phi = scalar.state_and_jacobian(y0, t, p.tmax(0.5))
        np.testing.assert_allclose(y, ref_y, rtol=1e-8, atol=1e-8)
        np.testing.assert_allclose(phi, ref_phi, rtol=1e-6, atol=1e-6 * np.abs(ref_phi).max())
