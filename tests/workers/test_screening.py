"""Preliminary screening: the refinement LP, agreement with a slow exact run, re-checks of every feasible
sample by the reference propagator, and the feasible fractions of docs/problems.md."""
import numpy as np
import pytest
from scipy.optimize import linprog

from core.problem import load_problem
from workers import reference
from workers.minimax import minimax_step
from workers.propagator import CoastFlow
from workers.samplers import draw
from workers.scenario import build_scenario
from workers.screening import Screener


def test_minimax_step_matches_linprog(rng):
    for i in range(60):
        c, A = rng.normal(size=6), rng.normal(size=(6, 2))
        box = rng.uniform(0.1, 3.0, 2)
        if i % 2:       # a co-orbiting valley: the trajectory's and the target's rates nearly opposite
            A[:, 1] = -A[:, 0] * (1 + 1e-4 * rng.normal())
        p = minimax_step(c, A, box)
        # LP in (p1, p2, t): min t s.t. +-(c + A p) <= t, |p| <= box
        A_ub = np.vstack([np.c_[A, -np.ones(6)], np.c_[-A, -np.ones(6)]])
        res = linprog([0, 0, 1], A_ub=A_ub, b_ub=np.r_[-c, c],
                      bounds=[(-box[0], box[0]), (-box[1], box[1]), (None, None)])
        assert np.max(np.abs(c + A @ p)) == pytest.approx(res.fun, rel=1e-9, abs=1e-12)


@pytest.fixture(scope="module")
def europa_run(europa):
    """3000 ACT samples at alpha = 1 screened by the fast screener."""
    lam = draw("act", europa, 1.0, 3000, np.random.default_rng(0))
    return lam, Screener(europa).screen(lam, 1.0)


@pytest.fixture(scope="module")
def exact_near(europa_run):
    """The exact run (10x finer grid, 200k-point target set, tol 1e-12, every candidate refined) on all samples
    the fast run saw within 6 delta (127 of 3000; its feasible ones are all within 1.2 delta); the benchmark's
    --exact-check (benchmarks/screening.py) runs the exact mode on every one of 10,000."""
    lam, fast = europa_run
    p = load_problem("europa_dro")
    near = np.flatnonzero(fast["coarse_min"] < 6 * p.delta)
    return near, Screener(build_scenario(p, samples=200_000), tol=1e-12, grid_dt=p.grid_dt / 10,
                          exact=True, lanes=1).screen(lam[near], 1.0)


def test_fast_screening_agrees_with_slow_exact_run(europa_run, exact_near):
    lam, fast = europa_run
    near, exact = exact_near
    assert fast["feasible"].sum() >= 2
    assert set(near[exact["feasible"]]) == set(np.flatnonzero(fast["feasible"]))
    both = exact["feasible"]
    np.testing.assert_allclose(fast["delta_min"][near][both], exact["delta_min"][both], atol=2e-6)
    np.testing.assert_allclose(fast["tau_s"][near][both], exact["tau_s"][both], atol=1e-2)


def test_candidate_bounds_are_below_the_exact_minimum_and_tighter_than_the_2_norm(europa, europa_run, exact_near):
    """Each candidate's bound (the larger of |r|_2 / sqrt(6) and a weighted 2-norm's minimum on the interpolant)
    never exceeds the exact run's delta_c,min, and the weighted norm raises it well above |r|_2 / sqrt(6), so
    fewer hopeless candidates are refined."""
    lam, _ = europa_run
    near, exact = exact_near
    p = europa.problem
    s = Screener(europa)
    times, tmax = s.grid(p.tau_s_max(1.0)), p.tmax(1.0)
    arcs = s.propagate(lam[near], tmax, times)

    def lowest_bound(screener):
        c = screener.candidates(arcs, times, tmax, p.delta)
        low = np.full(len(near), np.inf)
        np.minimum.at(low, c.sample, c.bound)
        return low

    weighted, uniform = lowest_bound(s), lowest_bound(Screener(europa, weighted_bound=False))
    seen = np.isfinite(weighted) & np.isfinite(exact["delta_min"])
    assert seen.sum() >= 20
    assert np.all(weighted[seen] <= exact["delta_min"][seen] + 1e-7)
    assert np.all(weighted[seen] >= uniform[seen] - 1e-15)
    close = seen & (uniform < p.delta)              # where the bound decides whether to refine
    assert close.sum() >= 5 and np.median(weighted[close] / uniform[close]) > 1.3


@pytest.mark.parametrize("alpha, seed, n, k, tau_s", [(0.15, 0, 2000, 1437, 269.25), (0.75, 5, 3000, 1702, 56.627)])
def test_co_orbiting_run_with_several_minima_is_found(europa, alpha, seed, n, k, tau_s):
    """ACT sample 1437 (seed 0) at alpha = 0.15 runs alongside the target DRO for ~40 TU: its candidate run has
    several local minima of the distance, and only the deepest (6.0e-5 at tau_s 269.25) is below delta.
    Sample 1702 (seed 5) at 0.75: its match (6.0e-5) lies 0.005 TU from a grid point whose interpolated match,
    by undamped Gauss-Newton, bounced between its interval's ends and stopped at 7e-4."""
    lam = draw("act", europa, alpha, n, np.random.default_rng(seed))[k:k + 1]
    fast = Screener(europa).screen(lam, alpha)
    p = europa.problem
    exact = Screener(build_scenario(p, samples=200_000), tol=1e-12, grid_dt=p.grid_dt / 10, exact=True,
                     lanes=1).screen(lam, alpha)
    assert fast["feasible"][0] and exact["feasible"][0]
    assert fast["delta_min"][0] == pytest.approx(exact["delta_min"][0], abs=2e-6)
    assert fast["tau_s"][0] == pytest.approx(tau_s, abs=0.05)


def test_feasible_samples_recheck_with_reference(europa, europa_run):
    """Every feasible sample: the DOP853 reference from lambda0 reaches the stored terminal point within delta,
    and the terminal point coasts onto the reference state of the target orbit in tau_f."""
    lam, fast = europa_run
    p = europa.problem
    flow = CoastFlow(p.mu)
    ok = np.flatnonzero(fast["feasible"])
    refs, _ = reference.propagate_many([europa.initial_full_state(lam[k]) for k in ok], fast["tau_s"][ok], p.mu,
                                       p.tmax(1.0), p.c)
    for ref, k in zip(refs, ok):
        assert np.max(np.abs(ref[0, 0:6] - fast["terminal"][k])) < p.delta
        assert ref[0, 6] == pytest.approx(fast["m_f"][k], abs=1e-9)
        np.testing.assert_allclose(flow(fast["terminal"][k], fast["tau_f"][k]), europa.target.reference,
                                   atol=1e-9)
        assert 0 < fast["tau_s"][k] <= p.tau_s_max(1.0)
        assert 0 <= fast["tau_f"][k] < europa.target_orbit.period


@pytest.mark.slow
@pytest.mark.parametrize("alpha", [1.0, 0.55])
def test_europa_feasible_fraction_and_dv(alpha):
    """10,000 ACT samples, delta = 1e-4: about 0.1% feasible, mean dv 360-370 m/s (docs/problems.md), ~10% impacts."""
    from cluster.local_search import run_search
    r = run_search("europa_dro", alpha, "act", 10_000, 0, None, 2, progress=None).screened
    ratio = r["feasible"].mean()
    assert 0.0003 <= ratio <= 0.003
    assert 340 <= r["dv_mps"][r["feasible"]].mean() <= 390
    assert 0.05 <= r["impact"].mean() <= 0.2


def _assert_same_screening(batch, scalar):
    assert batch["feasible"].sum() >= 1
    np.testing.assert_array_equal(batch["feasible"], scalar["feasible"])
    np.testing.assert_array_equal(batch["status"], scalar["status"])
    ok = batch["feasible"]
    np.testing.assert_allclose(batch["delta_min"][ok], scalar["delta_min"][ok], atol=1e-7)
    np.testing.assert_allclose(batch["tau_s"][ok], scalar["tau_s"][ok], atol=1e-6)


def test_batch_screening_equals_scalar_screening(europa, europa_run, gto):
    """The SIMD-lane coarse pass (the default) finds the same feasible samples, distances and times as the
    scalar one, on both problems."""
    lam, fast = europa_run
    _assert_same_screening(fast, Screener(europa, lanes=1).screen(lam, 1.0))
    lam = draw("act", gto, 0.5, 1500, np.random.default_rng(3))
    _assert_same_screening(Screener(gto).screen(lam, 0.5), Screener(gto, lanes=1).screen(lam, 0.5))


def test_gto_screening_passes_and_impacts(gto):
    lam = draw("act", gto, 0.5, 600, np.random.default_rng(0))
    r = Screener(gto).screen(lam, 0.5)
    assert r["feasible"].sum() >= 1
    assert 0.25 <= r["impact"].mean() <= 0.5          # docs/problems.md: 30-43% hit the Earth
    ok = r["feasible"]
    assert np.all((r["tau_f"][ok] >= 5.0) & (r["tau_f"][ok] <= 11.0))
    assert np.all(r["delta_min"][ok] < 0.05)


@pytest.mark.parametrize("k", [2, 3])
def test_a_lone_grid_point_on_the_target_is_a_candidate(europa, k):
    """One grid point (even or odd index: the search visits every other point of a stretch near the target)
    lying on the target set, every other point far from it: one candidate run, its bound ~0."""
    scr = Screener(europa)
    times = scr.grid(2.0)
    states = np.zeros((len(times), 14))
    states[:, 0:3], states[:, 6], states[:, 10] = 5.0, 1.0, 1.0      # far away, engine state irrelevant
    states[k, 0:6] = europa.target.states[100]
    cand = scr.candidates([(states, times[-1], "done")], times, europa.problem.tmax(1.0), europa.problem.delta)
    assert cand.nruns == 1 and cand.sample[0] == 0
    assert cand.bound[0] < 1e-6 and cand.lo[0] <= times[k] <= cand.hi[0]


def test_first_match_keeps_the_feasible_set_and_stops_below_delta(gto):
    """The upper path's screening (first_match): the same samples pass as with the full refinement, each at a
    match below delta that is no closer than the least one."""
    lam = draw("act", gto, 0.5, 1500, np.random.default_rng(3))
    screener = Screener(gto)
    full = screener.screen(lam, 0.5, 0.1)
    first = screener.screen(lam, 0.5, 0.1, first_match=True)
    np.testing.assert_array_equal(first["feasible"], full["feasible"])
    ok = full["feasible"]
    assert ok.sum() >= 10
    assert np.all(first["delta_min"][ok] < 0.1) and np.all(first["delta_min"][ok] >= full["delta_min"][ok] - 1e-12)
    assert np.any(first["delta_min"][ok] > full["delta_min"][ok] + 1e-6)    # some refinements stopped early
