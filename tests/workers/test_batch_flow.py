"""The SIMD-lane flow against the scalar flow it replaces in the coarse pass: the same grid states, stops and
statuses per sample, whatever the lane each sample lands in and however many samples a batch holds."""
import dataclasses

import numpy as np
import pytest

from workers.batch_flow import BatchFlow
from workers.propagator import DONE, DRY_MASS, IMPACT_PRIMARY, IMPACT_SECONDARY, OptimalFlow
from workers.samplers import draw


def _compare(scenario, y0s, alpha, lanes, atol):
    p = scenario.problem
    times = np.append(np.arange(0.0, p.tau_s_max(alpha), p.grid_dt), p.tau_s_max(alpha))
    scalar = OptimalFlow(p)
    out = BatchFlow(p, lanes).grids(y0s, times, p.tmax(alpha))
    assert len(out) == len(y0s)
    for y0, (states, t_stop, status) in zip(y0s, out):
        ref, ref_stop, ref_status, _ = scalar.grid(y0, times, p.tmax(alpha))
        assert status == ref_status
        assert t_stop == pytest.approx(ref_stop, abs=1e-9)
        assert states.shape == ref.shape
        np.testing.assert_allclose(states[:, 0:7], ref[:, 0:7], atol=atol)
    return [o[2] for o in out]


def test_gto_lanes_match_scalar_with_impacts(gto):
    """GTO samples stop at the Earth a third of the time: those lanes are parked and refilled."""
    y0s = np.array([gto.initial_full_state(l) for l in draw("act", gto, 0.5, 61, np.random.default_rng(1))])
    statuses = _compare(gto, y0s, 0.5, 8, atol=1e-6)
    assert IMPACT_PRIMARY in statuses and DONE in statuses


def test_europa_lanes_match_scalar_any_batch_size(europa):
    y0s = np.array([europa.initial_full_state(l)
                    for l in draw("act", europa, 1.0, 27, np.random.default_rng(2))])
    for lanes in (4, 8):
        statuses = _compare(europa, y0s, 1.0, lanes, atol=1e-6)
    assert IMPACT_SECONDARY in statuses or DONE in statuses
    _compare(europa, y0s[:3], 1.0, 8, atol=1e-6)               # fewer samples than lanes


def test_dry_mass_stop_in_a_lane(europa):
    """With a dry mass just below m0 a thrusting lane stops there within a few TU; the others run on."""
    p = dataclasses.replace(europa.problem, dry_mass=0.9995)
    lam = draw("act", europa, 1.0, 5, np.random.default_rng(4))
    y0s = np.array([europa.initial_full_state(l) for l in lam])
    y0s[2, 13] = -1e-6                                         # lambda_m ~ 0: S > 0, the engine stays on
    times = np.arange(0.0, 20.0, 0.1)
    out = BatchFlow(p, 8).grids(y0s, times, p.tmax(1.0))
    for y0, (states, t_stop, status) in zip(y0s, out):
        ref = OptimalFlow(p).grid(y0, times, p.tmax(1.0))
        assert status == ref[2] and t_stop == pytest.approx(ref[1], abs=1e-9)
        np.testing.assert_allclose(states, ref[0], atol=1e-9)
    assert out[2][2] == DRY_MASS and out[2][1] < 10.0


def test_degenerate_start_is_refused(europa):
    y0 = europa.initial_full_state(draw("act", europa, 1.0, 1, np.random.default_rng(0))[0])
    y0[10:13] = 0.0
    with pytest.raises(ValueError, match="lambda_v = 0"):
        BatchFlow(europa.problem, 8).grids(y0[None], np.arange(0.0, 10.0, 0.1), europa.problem.tmax(1.0))


def test_states_at_each_lanes_own_end_time_with_stops(gto):
    """The lockstep solves' propagation: every row to its own end time, the lanes' state at an impact the one the
    scalar flow stops at, a degenerate start NaN, whatever the number of rows."""
    p = dataclasses.replace(gto.problem, fast_math=False)
    lam = draw("act", gto, 0.5, 11, np.random.default_rng(1))
    y0s = np.array([gto.initial_full_state(l) for l in lam])
    y0s[4, 10:13] = 0.0                                        # lambda_v = 0: no thrust direction
    ts = np.random.default_rng(2).uniform(2.0, 12.0, len(y0s))
    scalar = OptimalFlow(p, 1e-10)
    out = BatchFlow(p, 4, 1e-10).states_at(y0s, ts, p.tmax(0.5))
    stopped = 0
    for k, (y0, t) in enumerate(zip(y0s, ts)):
        if k == 4:
            assert np.all(np.isnan(out[k]))
            continue
        ref = scalar.state_at(y0, 0.0, t, p.tmax(0.5))
        stopped += scalar._events["stop"] != DONE
        np.testing.assert_allclose(out[k], ref, rtol=1e-8, atol=1e-8)
    assert stopped >= 1                                        # some lanes stop at the Earth before their end time
