"""The pilot search behind act: auto, and the sampling ranges it gives: the prior's coordinates, the box of the
feasible samples, the levels combined and interpolated, uniform: auto against the hand-written US boxes, and a
real search at one Europa level whose box screens feasible far more often than the written one."""
from dataclasses import replace

import numpy as np
import pytest

from core.config import ConfigError
from workers.act import act_costates
from workers.pilot import PHI, LevelRange, Prior, feasible_box, level_range
from workers.ranges import SamplingRanges, act_controls, combine_levels, find_ranges, problem_ranges, uniform_image
from workers.screening import Screener


def test_prior_coordinates_round_trip_and_spread_the_rates_over_decades(europa, gto, rng):
    for sc in (europa, gto):
        prior = Prior(sc, sc.problem.pilot)
        z = rng.random((500, 6))
        z[:, ~prior.free] = 0.0
        x = prior.controls(z)
        np.testing.assert_allclose(prior.z_of(x), z, atol=1e-12)
    prior = Prior(europa, europa.problem.pilot)
    phi_dot = np.abs(prior.controls(rng.random((20000, 6)))[:, 1])
    omega_floor = prior.floor[0]
    # asinh scaling: about as many samples in each decade above the floor
    per_decade = [np.mean((phi_dot > omega_floor * 10**k) & (phi_dot < omega_floor * 10**(k + 1))) for k in range(3)]
    assert max(per_decade) < 1.3 * min(per_decade)
    assert europa.problem.planar and np.all(prior.controls(rng.random((10, 6)))[:, 2:4] == 0.0)


def test_feasible_box_takes_the_central_share_and_unwraps_phi(rng):
    x = np.zeros((1000, 6))
    x[:, PHI] = np.mod(np.pi + 0.05 * rng.standard_normal(1000), 2 * np.pi) - np.pi   # around +-pi, wrapped
    x[:, 4] = rng.random(1000)
    x[:5, 4] = 50.0                                                                    # strays
    lo, hi = feasible_box(x, 0.1, 0.0)
    assert hi[PHI] - lo[PHI] < 0.2                       # one interval across the wrap, not [-pi, pi]
    assert hi[4] < 1.0                                   # the strays are outside the central 80 %
    lo2, hi2 = feasible_box(x, 0.1, 0.25)
    np.testing.assert_allclose(hi2 - lo2, 1.5 * (hi - lo))


def _level(alpha, lo, hi, feasible=10):
    return LevelRange(alpha, np.array(lo, float), np.array(hi, float), feasible, 100, 1.0, 2)


def test_levels_combine_with_phi_following_the_previous_knot_and_interpolate(europa):
    a = _level(0.1, [3.1, 0, 0, 0, 0.1, 0], [3.2, 0.01, 0, 0, 0.2, 0.001])
    b = _level(1.0, [3.1 - 2 * np.pi, 0, 0, 0, 0.3, 0], [3.2 - 2 * np.pi, 0.03, 0, 0, 0.4, 0.003])
    r = combine_levels(europa, [b, a, _level(0.55, [np.nan] * 6, [np.nan] * 6, feasible=0)])
    assert r.alphas == (0.1, 1.0) and r.source == "pilot"
    np.testing.assert_allclose(r.act_low[:, PHI], [3.1, 3.1])             # b's phi moved by 2 pi
    lo, hi = r.act_box(0.55)
    np.testing.assert_allclose([lo[4], hi[4], hi[1]], [0.2, 0.3, 0.02])
    np.testing.assert_allclose(r.act_box(2.0)[0], r.act_low[1])           # the end knot beyond the range
    back = SamplingRanges.from_dict(r.to_dict())
    np.testing.assert_array_equal(back.act_low, r.act_low)
    assert back.pilot == r.pilot and back.pilot_samples == 300
    with pytest.raises(ConfigError, match=r"thrust.alpha_range.*found no trajectory reaching the target"):
        combine_levels(europa, [_level(0.1, [np.nan] * 6, [np.nan] * 6, feasible=0)])


def test_uniform_auto_is_the_act_box_image_the_written_us_boxes_were_made_by(europa, gto):
    """The US boxes in the problem YAMLs were made as the ACT box's image over the alpha range padded by 10 %:
    uniform: auto's rule gives them back (GTO's extremes from finitely many samples, within 1 % of the span)."""
    for sc in (europa, gto):
        got = uniform_image(sc, problem_ranges(sc), sc.problem.pilot)
        span = np.ptp(sc.problem.uniform_box, axis=1)
        assert np.all(np.abs(got - sc.problem.uniform_box) <= 0.011 * span[:, None] + 1e-3)


def test_written_ranges_sample_as_before(europa, gto, rng):
    """The written boxes (GTO's as S0 - lambda_m0 m0 / c) draw the costates the samplers always drew."""
    seed = np.random.default_rng(5)
    ctrl = act_controls(problem_ranges(gto), 0.5, 100, seed)
    again = np.random.default_rng(5).random((100, 6))
    box = gto.problem.act_box
    names = ("phi", "phi_dot", "beta", "beta_dot", "S", "S_dot")
    want = np.array([box[k][0] for k in names]) + np.array([box[k][1] - box[k][0] for k in names]) * again
    want[:, 4] -= 1.0 / gto.problem.c
    np.testing.assert_array_equal(ctrl, want)


def test_pilot_finds_europa_ranges_that_screen_feasible_more_often_than_the_written_ones(europa):
    """A short real pilot at alpha 1 (prior over whole decades of rates): its box lies by the written one in
    phi (thrust against the velocity) and phi_dot (near 0 against omega ~ 2 rad/TU), and ACT samples from it
    screen feasible at least 20x as often as from the written box (1 of 2,000 at this seed)."""
    p = europa.problem
    settings = replace(p.pilot, samples=256, generations=15, min_feasible=20)
    screener = Screener(europa)
    lv = level_range(screener, 1.0, settings, seed=0)
    assert lv.found and lv.feasible >= 20 and lv.samples <= 15 * 256
    phi = np.mod(0.5 * (lv.low[PHI] + lv.high[PHI]), 2 * np.pi)
    assert abs(phi - np.pi) < 0.05
    assert np.all(np.abs([lv.low[1], lv.high[1]]) < 0.05)
    found = combine_levels(europa, [lv])
    feasible = {}
    for name, r in (("written", problem_ranges(europa)), ("pilot", found)):
        lam = act_costates(act_controls(r, 1.0, 2000, np.random.default_rng(1)), europa.x0, p.tmax(1.0), p.c, p.mu)
        feasible[name] = int(screener.screen(lam, 1.0)["feasible"].sum())
    assert feasible["pilot"] >= 20 * max(feasible["written"], 1)


def test_a_level_that_found_too_few_is_searched_again_from_the_other_levels_ranges(europa):
    calls = []

    def run_levels(tasks):
        calls.append(tasks)
        out = []
        for alpha, seed, start in tasks:
            if start is None and alpha == 0.55:
                out.append(_level(alpha, [np.nan] * 6, [np.nan] * 6, feasible=0))
            else:
                lo = [3.1, 0, 0, 0, alpha / 10, 0] if start is None else start[0]
                hi = [3.2, 0.01, 0, 0, alpha / 5, 0.001] if start is None else start[1]
                out.append(_level(alpha, lo, hi, feasible=50))
        return out

    r = find_ranges(europa, run_levels)
    assert [len(c) for c in calls] == [3, 1]
    alpha, _, start = calls[1][0]
    assert alpha == 0.55 and start[0][4] == pytest.approx(0.055)       # interpolated between 0.01 and 0.1
    assert r.alphas == (0.1, 0.55, 1.0) and r.pilot[1]["samples"] == 200 and r.pilot[1]["feasible"] == 50
