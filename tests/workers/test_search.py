"""One search batch: the upper path refines what passed screening; the lower path keeps it."""
import numpy as np
import pytest

from workers.reference import terminal_violations
from workers.samplers import draw
from workers.search import Searcher, SolveSettings, search_stats


@pytest.fixture(scope="module")
def gto_batch(gto):
    """Known GTO candidates at alpha 0.5 (samples 482 and 1077 of seed 0) among two that fail screening."""
    lam = draw("act", gto, 0.5, 2000, np.random.default_rng(0))[[482, 5, 1077, 6]]
    solve = SolveSettings(mode="feasible", tolerance=1e-3, time_limit=30.0)
    searcher = Searcher(gto)
    screened, records = searcher.run(lam, 0.5, 0.05, solve)
    return lam, screened, records


def test_upper_path_solves_every_candidate(gto_batch):
    _, screened, records = gto_batch
    assert list(records["sample"]) == list(np.flatnonzero(screened["feasible"])) == [0, 2]
    assert set(records["status"]) <= {"converged", "infeasible", "roundoff", "time_limit", "eval_limit", "nan"}
    assert (records["status"] == "converged").sum() >= 1
    ok = records["status"] == "converged"
    assert np.all(records["violation"][ok] <= 1e-3)
    assert np.all(records["screen_violation"] < 0.05)
    stats = search_stats(4, records, solved=True)
    assert stats["local_over_global"] == 0.5 and stats["feasibility_ratio"] == ok.sum() / 4
    assert stats["converged_over_local"] == ok.sum() / 2


def test_converged_solutions_recheck_with_reference(gto, gto_batch):
    _, _, records = gto_batch
    ok = records["status"] == "converged"
    v = terminal_violations(gto, 0.5, records["lam0"][ok], records["tau_s"][ok], records["terminal"][ok])
    assert len(v) and np.all(v <= 1e-3)


def test_lower_path_keeps_screened_samples(europa):
    lam = draw("act", europa, 1.0, 3000, np.random.default_rng(0))[[2027, 0, 2308]]
    _, records = Searcher(europa).run(lam, 1.0, 1e-4, None)
    assert list(records["sample"]) == [0, 2]
    assert list(records["status"]) == ["screened", "screened"]
    stats = search_stats(3, records, solved=False)
    assert stats["converged"] == 2 and stats["solve_s_median"] is None
    assert 300 < stats["dv_mean"] < 400


def test_europa_upper_path_with_a_looser_delta(europa):
    """Screened at delta = 2e-3, the solver drives candidates to the 1e-4 tolerance."""
    lam = draw("act", europa, 1.0, 150, np.random.default_rng(1))[[6, 7, 20, 23, 24, 25]]
    solve = SolveSettings(mode="feasible", tolerance=1e-4, time_limit=20.0)
    screened, records = Searcher(europa).run(lam, 1.0, 2e-3, solve)
    assert len(records["status"]) >= 1
    ok = records["status"] == "converged"
    assert ok.sum() >= 1 and np.all(records["violation"][ok] <= 1e-4)
    assert screened["feasible"].sum() == len(records["status"])


def test_non_finite_costates_are_nan_samples_and_the_batch_goes_on(gto_batch, gto):
    """A model or sampler that emits NaN/inf costates: those samples get status nan, the others are screened and
    solved exactly as without them, and the batch row counts every sample."""
    from workers.actor import BatchSpec, run_batch
    lam, screened, records = gto_batch
    bad = np.vstack([lam[:2], np.full((1, 7), np.nan), lam[2:], [[np.inf] * 7]])
    solve = SolveSettings(mode="feasible", tolerance=1e-3, time_limit=30.0)
    s2, r2 = Searcher(gto).run(bad, 0.5, 0.05, solve)
    assert list(s2["status"][[2, 5]]) == ["nan", "nan"] and not s2["feasible"][[2, 5]].any()
    assert np.array_equal(s2["feasible"][[0, 1, 3, 4]], screened["feasible"])
    assert list(r2["sample"]) == [0, 3] and list(r2["status"]) == list(records["status"])
    spec = BatchSpec("gto_halo", 0.5, "dm", 0, len(bad), 0, 0, "upper", 0.05, solve)
    rows, batch = run_batch(Searcher(gto), spec, 0, bad)
    assert batch[5] == 6 and len(rows) == int((records["status"] == "converged").sum())
