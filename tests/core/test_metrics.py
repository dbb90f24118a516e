"""Solution-set metrics against values worked out by hand."""
import numpy as np
import pytest
from scipy.stats import binom, poisson

from core.metrics import (binomial_interval, distinct_mask, front_candidates, front_coverage, front_gap,
                          hypervolume, knee_index, novel_mask, pareto_layers, pareto_mask,
                          rate_ratio_interval)


def test_distinct_merges_within_the_fraction_of_each_range_inf_norm():
    ranges = np.array([1.0, 100.0])
    x = np.array([[0.0, 0.0], [0.0005, 0.05], [0.0, 0.2], [0.5, 0.0], [0.5004, 0.0]])
    # rows 1 (within 0.001 x ranges of row 0 in both) and 4 (of row 3) merge; row 2 differs by 0.2 > 0.1 in
    # the second feature
    assert distinct_mask(x, ranges, 1e-3).tolist() == [True, False, True, True, False]
    assert distinct_mask(np.zeros((0, 2)), ranges, 1e-3).tolist() == []


def test_novel_is_farther_than_the_fraction_from_every_reference_row():
    ranges = np.array([2.0, 2.0])
    ref = np.array([[0.0, 0.0]])
    x = np.array([[0.0019, 0.0], [0.0021, 0.0], [0.0, -0.003]])
    assert novel_mask(x, ref, ranges, 1e-3).tolist() == [False, True, True]


@pytest.mark.parametrize("k,n", [(0, 2000), (1, 2000), (5, 10000), (40, 2000), (1937, 2000), (60, 60)])
def test_binomial_interval_is_the_exact_clopper_pearson_interval(k, n):
    lo, hi = binomial_interval(k, n)
    assert 0.0 <= lo <= k / n <= hi <= 1.0
    # at the ends the tail probabilities are 2.5 % each
    if k < n:
        assert binom.cdf(k, n, hi) == pytest.approx(0.025, abs=1e-9)
    if k:
        assert binom.sf(k - 1, n, lo) == pytest.approx(0.025, abs=1e-9)
    else:
        assert lo == 0.0


def test_rate_ratio_interval_covers_the_true_ratio_of_two_poisson_rates():
    """Counts at rates r1, r2 over costs t1, t2 (a DM row against ACT's ~14 solutions): the exact conditional
    interval of (k1 / t1) / (k2 / t2) holds the true r1 / r2 in at least 95 % of draws, and not in nearly all
    (it is conservative, not vacuous); swapping the rows inverts it."""
    rng = np.random.default_rng(0)
    r1, t1, r2, t2 = 40.0, 0.5, 60.0, 0.25                  # expected counts 20 and 15; true ratio 2/3
    k1, k2 = rng.poisson(r1 * t1, 4000), rng.poisson(r2 * t2, 4000)
    bounds = np.array([rate_ratio_interval(a, t1, b, t2) for a, b in zip(k1, k2)])
    covered = np.mean((bounds[:, 0] <= r1 / r2) & (r1 / r2 <= bounds[:, 1]))
    assert 0.95 <= covered < 0.99, covered
    lo, hi = rate_ratio_interval(605, 0.95, 14, 0.22)        # the demo's DM K40 row over ACT at 0.75
    assert lo < (605 / 0.95) / (14 / 0.22) < hi
    assert rate_ratio_interval(14, 0.22, 605, 0.95) == pytest.approx((1 / hi, 1 / lo))
    assert rate_ratio_interval(5, 1.0, 0, 1.0)[1] == np.inf


def test_binomial_interval_of_rare_successes_is_the_poisson_one():
    """k successes in many trials: the Garwood interval of a Poisson count k, divided by n."""
    k, n = 7, 100_000
    lo, hi = binomial_interval(k, n)
    assert poisson.cdf(k, hi * n) == pytest.approx(0.025, abs=1e-4)
    assert poisson.sf(k - 1, lo * n) == pytest.approx(0.025, abs=1e-4)


def test_pareto_front_and_hypervolume_of_a_staircase():
    tof = np.array([1.0, 2.0, 3.0, 2.5, 4.0])
    dv = np.array([5.0, 3.0, 2.0, 4.0, 2.5])
    assert pareto_mask(tof, dv).tolist() == [True, True, True, False, False]
    # reference (5, 6): strips [1,2) x (6-5) + [2,3) x (6-3) + [3,5) x (6-2) = 1 + 3 + 8
    assert hypervolume(tof, dv, (5.0, 6.0)) == pytest.approx(12.0)
    assert hypervolume(tof, dv, (0.5, 6.0)) == 0.0
    # a point beyond the reference adds nothing
    assert hypervolume(np.r_[tof, 9.0], np.r_[dv, 0.1], (5.0, 6.0)) == pytest.approx(12.0)


def test_method_metrics_count_core_seconds_and_merge_duplicates():
    """Two batches of 500 samples, CPU 30 + 30 s (wall 45 s each, as on shared cores) plus 60 s of sampling:
    2 core-minutes; three solutions, two of them duplicates, one a copy of a training solution."""
    from analysis.evaluation import method_metrics
    from core.metrics import costate_space
    from core.records import BAT, BATCH_COLUMNS, LAM, SOL, SOLUTION_COLUMNS

    rng = np.random.default_rng(0)
    training = np.zeros((50, len(SOLUTION_COLUMNS)))
    training[:, LAM[:4]] = rng.uniform(-1, 1, (50, 4))
    rows = np.zeros((3, len(SOLUTION_COLUMNS)))
    rows[0, LAM[:4]] = [0.5, 0.5, 0.5, 0.5]
    rows[1, LAM[:4]] = [0.5, 0.5, 0.5, 0.5 + 1e-6]
    rows[2, LAM[:4]] = training[7, LAM[:4]]
    rows[:, SOL["tau_s"]], rows[:, SOL["dv_mps"]] = [10, 12, 11], [300, 310, 320]
    batches = np.zeros((2, len(BATCH_COLUMNS)))
    batches[:, BAT["samples"]], batches[:, BAT["passed"]] = 500, [2, 1]
    batches[:, BAT["wall_s"]], batches[:, BAT["cpu_s"]] = 45.0, 30.0
    m = method_metrics(rows, batches, 60.0, training, costate_space(training), 1e-3, (20.0, 400.0))
    assert m["runtime_min"] == pytest.approx(1.0) and m["sampling_min"] == pytest.approx(1.0)
    assert m["solutions_per_min"] == pytest.approx(1.5)
    assert (m["distinct"], m["novel_distinct"]) == (2, 1)
    assert m["distinct_per_min"] == pytest.approx(1.0) and m["novel_per_min"] == pytest.approx(0.5)
    assert m["feasibility_pct"] == pytest.approx(0.3) and m["local_over_global_pct"] == pytest.approx(0.3)
    assert m["converged_over_local_pct"] is None               # lower path: no solver attempts
    assert m["dv_mean_mps"] == pytest.approx(310) and m["dv_best_mps"] == 300


def test_front_coverage_counts_reference_points_matched_or_dominated_within_eps():
    ref_t, ref_v = np.array([1.0, 2.0, 3.0]), np.array([10.0, 8.0, 7.0])
    # (1.2, 9.9) covers (1, 10) within 0.5 TU; (2.0, 8.4) misses (2, 8) by 0.4 > 0.3 m/s; (3.0, 6.0) dominates (3, 7)
    t, v = np.array([1.2, 2.0, 3.0]), np.array([9.9, 8.4, 6.0])
    assert front_coverage(t, v, ref_t, ref_v, (0.5, 0.3)) == pytest.approx(2 / 3)
    assert front_coverage(t, v, ref_t, ref_v, (0.5, 0.5)) == pytest.approx(1.0)
    # a point later than tof + eps never counts, however cheap
    assert front_coverage(np.array([5.0]), np.array([0.0]), ref_t, ref_v, (0.5, 0.5)) == 0.0
    assert front_coverage(ref_t, ref_v, ref_t, ref_v, (0.0, 0.0)) == 1.0
    assert front_coverage(np.zeros(0), np.zeros(0), ref_t, ref_v, (0.5, 0.5)) == 0.0
    assert np.isnan(front_coverage(t, v, np.zeros(0), np.zeros(0), (0.5, 0.5)))


def test_knee_is_the_point_farthest_below_the_line_between_the_front_ends():
    tof = np.array([1.0, 2.0, 3.0, 10.0])
    dv = np.array([100.0, 20.0, 15.0, 10.0])                 # the bend at tof 2
    assert knee_index(tof, dv) == 1
    assert knee_index(tof[::-1], dv[::-1]) == 2              # order of the points does not matter
    assert knee_index(np.array([1.0, 2.0]), np.array([5.0, 3.0])) == 1


def test_pareto_layers_and_the_candidates_worth_polishing():
    tof = np.array([1.0, 2.0, 3.0, 1.5, 2.5, 3.5, 4.0])
    dv = np.array([3.0, 2.0, 1.0, 3.5, 2.5, 1.5, 5.0])
    assert pareto_layers(tof, dv, 2).tolist() == [0, 0, 0, 1, 1, 1, -1]
    assert pareto_layers(tof, dv, 3).tolist() == [0, 0, 0, 1, 1, 1, 2]
    # the front first, each layer cheapest first
    assert front_candidates(tof, dv, 2, 10).tolist() == [2, 1, 0, 5, 4, 3]
    assert front_candidates(tof, dv, 2, 4).tolist() == [2, 1, 0, 5]
    # a front longer than the budget: thinned over its tof order, both ends kept
    t = np.arange(10.0)
    sel = front_candidates(t, 10 - t, 1, 4)
    assert sorted(sel.tolist()) == [0, 3, 6, 9]


def test_front_gap_is_the_dv_above_the_cheapest_front_point_no_slower():
    front_t, front_v = np.array([1.0, 2.0, 4.0]), np.array([10.0, 8.0, 5.0])
    t, v = np.array([1.0, 1.5, 3.0, 5.0, 0.5, 4.0]), np.array([10.0, 12.0, 9.0, 4.0, 1.0, 5.0])
    gap = front_gap(t, v, front_t, front_v)
    np.testing.assert_allclose(gap[:4], [0.0, 2.0, 1.0, -1.0])
    assert gap[4] == np.inf and gap[5] == 0.0                # faster than the whole front; on it
