"""Solution-set metrics against values worked out by hand."""
import numpy as np
import pytest
from scipy.stats import poisson

from analysis.metrics import distinct_mask, hypervolume, novel_mask, pareto_mask, poisson_interval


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


@pytest.mark.parametrize("k", [0, 1, 5, 40])
def test_poisson_interval_is_the_exact_garwood_interval(k):
    lo, hi = poisson_interval(k)
    assert lo <= k <= hi
    # at the ends the tail probabilities are 2.5 % each
    assert poisson.cdf(k, hi) == pytest.approx(0.025, abs=1e-9)
    if k:
        assert poisson.sf(k - 1, lo) == pytest.approx(0.025, abs=1e-9)
    else:
        assert lo == 0.0


def test_pareto_front_and_hypervolume_of_a_staircase():
    tof = np.array([1.0, 2.0, 3.0, 2.5, 4.0])
    dv = np.array([5.0, 3.0, 2.0, 4.0, 2.5])
    assert pareto_mask(tof, dv).tolist() == [True, True, True, False, False]
    # reference (5, 6): strips [1,2) x (6-5) + [2,3) x (6-3) + [3,5) x (6-2) = 1 + 3 + 8
    assert hypervolume(tof, dv, (5.0, 6.0)) == pytest.approx(12.0)
    assert hypervolume(tof, dv, (0.5, 6.0)) == 0.0
    # a point beyond the reference adds nothing
    assert hypervolume(np.r_[tof, 9.0], np.r_[dv, 0.1], (5.0, 6.0)) == pytest.approx(12.0)
