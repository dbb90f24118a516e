"""NLopt SLSQP refinement (feasible phase SLSQP or Levenberg-Marquardt): recovery of known solutions, optimal vs
feasible mode, gradients, bad input."""
import numpy as np
import pytest

from workers.local_solve import LocalSolver
from workers.samplers import draw
from workers.screening import Screener
from workers.solve_run import SOLVE_STATUSES


@pytest.fixture(scope="module")
def europa_solution(europa):
    """A feasible Europa solution at alpha = 1 (sample 2027 of seed 0, see test_screening)."""
    lam = draw("act", europa, 1.0, 3000, np.random.default_rng(0))[2027]
    r = Screener(europa).screen(lam[None], 1.0)
    assert r["feasible"][0]
    return lam, r


@pytest.fixture(scope="module")
def solver(europa):
    return LocalSolver(europa)


@pytest.fixture(scope="module", params=["slsqp", "levenberg_marquardt"])
def any_solver(request, europa):
    """The problem's solver with each feasible phase."""
    return LocalSolver(europa, feasible_solver=request.param)


def _perturbed(lam, scale, seed):
    out = lam.copy()
    out[[0, 1, 3, 4]] *= 1 + scale * np.random.default_rng(seed).normal(size=4)
    return out


def test_feasible_mode_recovers_a_perturbed_solution(europa, europa_solution, any_solver):
    solver = any_solver
    lam, r = europa_solution
    start = _perturbed(lam, 3e-4, 1)
    viol0 = np.max(np.abs(solver.map.state(r["tau_s"][0], start, europa.problem.tmax(1.0))[0:6] - r["terminal"][0]))
    assert viol0 > 1e-4                                         # the start is not feasible
    res = solver.solve(start, r["tau_s"][0], r["tau_f"][0], r["terminal"][0], 1.0, mode="feasible")
    assert res.status == "converged" and res.violation <= 1e-4
    assert res.lam0[6] == -1.0 and res.lam0[2] == 0.0 and res.lam0[5] == 0.0
    assert res.time_s < 10


def test_optimal_mode_mass_at_least_the_feasible_one(europa_solution, any_solver):
    solver = any_solver
    lam, r = europa_solution
    start = _perturbed(lam, 3e-4, 2)
    args = (start, r["tau_s"][0], r["tau_f"][0], r["terminal"][0], 1.0)
    feas = solver.solve(*args, mode="feasible")
    opt = solver.solve(*args, mode="optimal", time_limit=10.0, max_eval=150)
    assert feas.status == "converged"
    assert opt.violation <= 1e-4
    assert opt.m_f >= feas.m_f - 1e-9


@pytest.mark.parametrize("gradient", ["finite_differences", "variational"])
def test_jacobian_matches_central_differences(europa, europa_solution, gradient):
    # compact: the variational equations compiled in ~1 s instead of ~45 s (a cold cache); the same Jacobian
    solver = LocalSolver(europa, compact=True, gradient=gradient)
    lam, r = europa_solution
    tmax = europa.problem.tmax(1.0)
    x = np.r_[r["tau_s"][0], r["tau_f"][0], lam[solver.map.lam_idx]]
    for free in (False, True):
        _, _, J, gm = solver.map.residuals(x, lam, r["terminal"][0], tmax, free)
        for i in range(len(x)):
            h = 1e-6 * max(1.0, abs(x[i]))
            xp, xm = x.copy(), x.copy()
            xp[i] += h
            xm[i] -= h
            cp, mp, _, _ = solver.map.residuals(xp, lam, r["terminal"][0], tmax, free)
            cm, mm, _, _ = solver.map.residuals(xm, lam, r["terminal"][0], tmax, free)
            if i == 1 and not free:
                continue                                       # tau_f does not move a fixed terminal point
            np.testing.assert_allclose(J[:, i], (cp - cm) / (2 * h), rtol=2e-4, atol=1e-6)
            assert gm[i] == pytest.approx((mp - mm) / (2 * h), rel=2e-4, abs=1e-8)


def test_variational_solve_at_a_loose_integrator_tolerance_recovers_the_solution(europa, europa_solution):
    """A variational solve at a looser integrator tolerance than the problem's 1e-13 (1e-10): the same perturbed
    start converges, and the solution re-checks with the DOP853 reference within the feasibility tolerance."""
    from workers.reference import terminal_violations
    lam, r = europa_solution
    solver = LocalSolver(europa, tol=1e-10, compact=True, gradient="variational")
    assert solver.map.flow.ta.tol == 1e-10 and solver.map.sensitivity.ta.tol == 1e-10
    res = solver.solve(_perturbed(lam, 3e-4, 1), r["tau_s"][0], r["tau_f"][0], r["terminal"][0], 1.0,
                       mode="feasible")
    assert res.status == "converged" and res.violation <= 1e-4
    assert terminal_violations(europa, 1.0, res.lam0, res.tau_s, res.terminal)[0] <= 1e-4
    with pytest.raises(ValueError, match="gradient 'adjoint': allowed values: variational, finite_differences"):
        LocalSolver(europa, gradient="adjoint")


@pytest.mark.parametrize("field,value,status", [("lam", np.nan, "nan"), ("lam", np.inf, "nan"),
                                                 ("tau_s", 0.0, "failed"), ("tau_s", -1.0, "failed")])
def test_bad_starts_get_a_failed_status_not_an_exception(europa_solution, any_solver, field, value, status):
    solver = any_solver
    lam, r = europa_solution
    lam = lam.copy()
    tau_s = r["tau_s"][0]
    if field == "lam":
        lam[0] = value
    else:
        tau_s = value
    res = solver.solve(lam, tau_s, r["tau_f"][0], r["terminal"][0], 1.0)
    assert res.status == status and res.status in SOLVE_STATUSES
    assert res.status != "converged"


def test_an_nlopt_failure_in_the_slsqp_hand_over_is_a_status_not_an_exception(gto):
    """A GTO model sample at 0.8 (a round-1 model of the GTO laptop campaign, screened at delta 0.1) whose LM phase
    gets stuck and whose SLSQP phase then ends in NLopt's generic failure (nlopt.runtime_error, not a RuntimeError):
    the solve reports it as failed instead of raising out of the worker's batch."""
    x = np.array([0.36694198555879565, 0.2689482721696037, -1.0236503347662005, -0.0637858765127341,
                  -0.09731975566006346, -0.26140503999376086, -1.0, 3.395637914294764, 10.61293757809842,
                  -0.3232607544977304, -0.13460048830806692, -0.005461857398340059, 0.4782218318062674,
                  -1.6001461424138883, -0.1054126885330355])
    solver = LocalSolver(gto, tol=1e-7, gradient="variational", feasible_solver="levenberg_marquardt")
    res = solver.solve(x[:7], x[7], x[8], x[9:], 0.8, mode="feasible", stall=0)
    assert res.status in SOLVE_STATUSES and res.status != "converged"


def test_hopeless_start_is_not_reported_converged(europa, any_solver):
    solver = any_solver
    lam = draw("act", europa, 1.0, 1, np.random.default_rng(99))[0]
    res = solver.solve(lam, 30.0, 1.0, europa.target.at(1.0)[0], 1.0, time_limit=3.0, max_eval=60)
    assert res.status in SOLVE_STATUSES
    assert res.status != "converged" or res.violation <= 1e-4


def test_gto_candidate_converges_and_perturbed_solution_is_recovered(gto):
    """Screened at delta = 0.05 (sample 1077 of seed 0 at alpha 0.5), SLSQP drives it to 1e-3; a perturbed copy
    of the solution is driven back."""
    lam = draw("act", gto, 0.5, 2000, np.random.default_rng(0))[1077]
    r = Screener(gto).screen(lam[None], 0.5)
    assert r["feasible"][0] and r["delta_min"][0] > 1e-3
    solver = LocalSolver(gto)
    res = solver.solve(lam, r["tau_s"][0], r["tau_f"][0], r["terminal"][0], 0.5)
    assert res.status == "converged" and res.violation <= 1e-3
    assert 800 < gto.problem.dv_mps(res.m_f) < 1200
    start = res.lam0.copy()
    start[:6] *= 1 + 1e-3 * np.random.default_rng(3).normal(size=6)
    again = solver.solve(start, res.tau_s, res.tau_f, res.terminal, 0.5)
    assert again.status == "converged" and again.violation <= 1e-3


def test_stall_budget_ends_a_hopeless_solve_and_leaves_a_good_one_unchanged(europa_solution, solver):
    """A start far off the solution (3 % in every costate) runs to the evaluation cap; with a stall budget of 20
    it ends as `stalled` after a few dozen evaluations. A near start converges exactly as without the budget."""
    lam, r = europa_solution
    args = (r["tau_s"][0], r["tau_f"][0], r["terminal"][0], 1.0)
    far = _perturbed(lam, 3e-2, 1)
    full = solver.solve(far, *args, mode="feasible", stall=0)
    cut = solver.solve(far, *args, mode="feasible", stall=20)
    assert full.status == "eval_limit" and full.evaluations > 200
    assert cut.status == "stalled" and cut.status in SOLVE_STATUSES and 20 < cut.evaluations < 60
    # Evaluations, not wall time: the cost the budget saves, without the noise of a shared CPU.
    assert cut.violation > 1e-4 and cut.evaluations < full.evaluations / 3
    near = _perturbed(lam, 3e-4, 2)
    a = solver.solve(near, *args, mode="optimal", stall=0, time_limit=10.0, max_eval=150)
    b = solver.solve(near, *args, mode="optimal", stall=20, time_limit=10.0, max_eval=150)
    assert a.status == b.status == "converged"
    assert (a.evaluations, a.m_f) == (b.evaluations, b.m_f)
    np.testing.assert_array_equal(a.lam0, b.lam0)


def test_levenberg_marquardt_feasible_phase_on_gto_candidates(gto):
    """From the same screened GTO candidate (alpha 0.5, delta 0.05) both feasible phases converge to 1e-3, the
    DOP853 reference re-checks both solutions, and Levenberg-Marquardt computes the Jacobian at fewer points than
    it propagates (Broyden's updates between them), SLSQP at every one. A hopeless start (20 % off in every costate
    of the solution) ends stalled, not converged, within the stall budget's reach."""
    from workers.reference import terminal_violations
    lam = draw("act", gto, 0.5, 2000, np.random.default_rng(0))[1077]
    r = Screener(gto).screen(lam[None], 0.5)
    args = (r["tau_s"][0], r["tau_f"][0], r["terminal"][0], 0.5)
    out = {}
    for name in ("slsqp", "levenberg_marquardt"):
        solver = LocalSolver(gto, tol=1e-10, compact=True, gradient="variational", feasible_solver=name)
        calls = {"residuals": 0, "values": 0}
        for call in calls:
            def counted(*a, _call=getattr(solver.map, call), _name=call):
                calls[_name] += 1
                return _call(*a)
            setattr(solver.map, call, counted)
        out[name] = res = solver.solve(lam, *args, mode="feasible")
        if name == "slsqp":
            assert calls["values"] == 0 and calls["residuals"] == res.evaluations
        else:
            assert 0 < calls["residuals"] < calls["values"] and calls["residuals"] + calls["values"] == res.evaluations
        assert res.status == "converged" and res.violation <= 1e-3
        assert terminal_violations(gto, 0.5, res.lam0, res.tau_s, res.terminal)[0] <= 1e-3
        assert res.lam0[6] == -1.0 and res.tau_f == r["tau_f"][0]
    lm = out["levenberg_marquardt"]
    far = lm.lam0.copy()
    far[:6] *= 1 + 2e-1 * np.random.default_rng(5).normal(size=6)
    cut = solver.solve(far, lm.tau_s, lm.tau_f, lm.terminal, 0.5, mode="feasible", stall=20, max_eval=300)
    assert cut.status in ("stalled", "roundoff") and cut.violation > 1e-3 and cut.evaluations < 300


def test_the_gto_evaluations_loose_solve_tolerance_gives_verified_solutions(gto):
    """The shipped GTO evaluation's solves (configs/evaluations/gto_laptop.yaml: variational Levenberg-Marquardt at
    its integrator tolerance, 1e-7 now): from the screened ACT candidate under ACT's stall budget, and from its
    solution perturbed by 1e-3 (a warm start, as the model's) under the DM's, both converge and re-check with the
    DOP853 reference within the feasibility tolerance."""
    from cluster.evaluation_config import load_evaluation_config
    from workers.reference import terminal_violations
    cfg = load_evaluation_config("configs/evaluations/gto_laptop.yaml")
    assert cfg.solver["dm"].solver_gradient == "variational"
    lam = draw("act", gto, 0.5, 2000, np.random.default_rng(0))[1077]
    r = Screener(gto).screen(lam[None], 0.5)
    solver = LocalSolver(gto, tol=cfg.solver["dm"].solver_tol, compact=True, gradient="variational",
                         feasible_solver="levenberg_marquardt")
    res = solver.solve(lam, r["tau_s"][0], r["tau_f"][0], r["terminal"][0], 0.5, stall=cfg.solver["act"].solver_stall_evaluations)
    start = res.lam0.copy()
    start[:6] *= 1 + 1e-3 * np.random.default_rng(3).normal(size=6)
    again = solver.solve(start, res.tau_s, res.tau_f, res.terminal, 0.5, stall=cfg.solver["dm"].solver_stall_evaluations)
    for s in (res, again):
        assert s.status == "converged" and s.violation <= 1e-3
        assert terminal_violations(gto, 0.5, s.lam0, s.tau_s, s.terminal)[0] <= 1e-3


def test_unknown_feasible_solver_is_refused(europa):
    with pytest.raises(ValueError, match="feasible_solver 'newton': allowed values: levenberg_marquardt, slsqp"):
        LocalSolver(europa, feasible_solver="newton")


def test_free_tau_f_continues_a_solution_to_a_nearby_thrust(europa, europa_solution, any_solver):
    """The solution at alpha = 1 as the start at 0.98 with the terminal point free along the orbit: both feasible
    phases converge there, on the orbit at the returned tau_f."""
    lam, r = europa_solution
    res = any_solver.solve(lam, r["tau_s"][0], r["tau_f"][0], r["terminal"][0], 0.98, mode="feasible",
                           free_tau_f=True)
    assert res.status == "converged" and res.violation <= 1e-4
    np.testing.assert_allclose(res.terminal, europa.target.at(res.tau_f)[0])
    assert not np.allclose(res.lam0, lam)


def test_secant_update_meets_the_secant_in_the_free_columns_only():
    from workers.levenberg_marquardt import secant_updates
    rng = np.random.default_rng(0)
    J, step, dc = rng.normal(size=(2, 6, 8)), rng.normal(size=(2, 7)), rng.normal(size=(2, 6))
    step[1] = 0.0                                               # a step that underflows: that J is kept
    free = np.array([0, 2, 3, 4, 5, 6, 7])
    out = secant_updates(J, free, step, dc)
    np.testing.assert_allclose(out[0][:, free] @ step[0], dc[0], rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(out[0][:, 1], J[0][:, 1])
    ortho = rng.normal(size=7)
    ortho -= (ortho @ step[0]) / (step[0] @ step[0]) * step[0]  # Broyden's update is least change: J is kept off the step
    np.testing.assert_allclose(out[0][:, free] @ ortho, J[0][:, free] @ ortho, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(out[1], J[1])


def _count_jacobian_rows(solver) -> dict:
    """Count the decision vectors the solver's lockstep steps take exact Jacobians at, from now on."""
    rows = {"n": 0}
    inner = solver.map.residuals_many

    def counted(xs, *args):
        rows["n"] += len(xs)
        return inner(xs, *args)
    solver.map.residuals_many = counted
    return rows


@pytest.mark.parametrize("gradient", ["finite_differences", "variational"])
def test_lockstep_solves_equal_the_solves_one_at_a_time(gto, gradient):
    """solve_many (the Levenberg-Marquardt phases in lockstep, propagations on 4 SIMD lanes) against solve() from
    each start alone (screened candidates, and a solution perturbed by 1e-3): the same statuses and evaluations,
    the same solutions up to the lanes' rounding, every
    converged one DOP853-verified; a NaN start is refused without holding up the others; each start's time_s is
    its share of the lockstep batches. With one exact initial Jacobian per 4 starts (the others from the nearest
    one's) as many converge, all verified, for fewer exact Jacobians in all."""
    from workers.reference import terminal_violations
    lam = draw("act", gto, 0.5, 2000, np.random.default_rng(0))
    r = Screener(gto).screen(lam, 0.5)
    idx = np.flatnonzero(r["feasible"])[:5]
    starts = [(r["lam0"][i], r["tau_s"][i], r["tau_f"][i], r["terminal"][i]) for i in idx]
    solver = LocalSolver(gto, tol=1e-10, compact=True, gradient=gradient, feasible_solver="levenberg_marquardt",
                         lanes=4, shared_jacobians=1)
    one = Screener(gto).screen(lam[1077][None], 0.5)          # the candidate of the test above
    known = solver.solve(lam[1077], one["tau_s"][0], one["tau_f"][0], one["terminal"][0], 0.5)
    assert known.status == "converged"
    for seed in range(4):                                      # its solution perturbed by 1e-3: starts that converge
        near = known.lam0.copy()
        near[:6] *= 1 + 1e-3 * np.random.default_rng(seed).normal(size=6)
        starts.append((near, known.tau_s, known.tau_f, known.terminal))
    starts.insert(3, (np.full(7, np.nan), *starts[0][1:]))
    alone = [solver.solve(*s, 0.5, stall=30) for s in starts]
    many = solver.solve_many(starts, 0.5, stall=30)
    assert [a.status for a in alone] == [b.status for b in many]
    assert many[3].status == "nan" and many[3].evaluations == 0
    assert sum(b.status == "converged" for b in many) >= 3
    for a, b in zip(alone, many):
        assert a.evaluations == b.evaluations
        if a.status == "converged":        # finite differences (h = 1e-7) amplify the lanes' rounding ~1e7-fold,
            # and near-Gauss-Newton steps from a small residual carry it on: both end inside the tolerance, a few
            # 1e-4 apart along the feasible set
            loose = gradient == "finite_differences"
            np.testing.assert_allclose(b.lam0, a.lam0, rtol=1e-3 if loose else 1e-4, atol=1e-4 if loose else 1e-6)
    good = [b for b in many if b.status == "converged"]
    assert all(v <= 1e-3 for v in terminal_violations(gto, 0.5, [b.lam0 for b in good], [b.tau_s for b in good],
                                                       [b.terminal for b in good]))
    assert 0 < sum(b.time_s for b in many)
    if gradient == "variational":                              # the same starts, one exact Jacobian per 4 at first
        shared = LocalSolver(gto, tol=1e-10, compact=True, gradient=gradient, feasible_solver="levenberg_marquardt",
                             lanes=4, shared_jacobians=4)
        rows = _count_jacobian_rows(shared)
        first = shared.solve_many(starts, 0.5, stall=30)
        assert first[3].status == "nan"
        good = [b for b in first if b.status == "converged"]
        assert len(good) >= sum(b.status == "converged" for b in many) - 1
        assert all(v <= 1e-3 for v in terminal_violations(gto, 0.5, [b.lam0 for b in good], [b.tau_s for b in good],
                                                           [b.terminal for b in good]))
        solo = _count_jacobian_rows(solver)
        solver.solve_many(starts, 0.5, stall=30)
        assert rows["n"] < solo["n"]                           # fewer exact Jacobians in all


def test_fixed_tau_s_optimal_mode_keeps_the_shooting_time_and_adds_mass(europa, europa_solution, solver):
    """The front's polish: the fixed-time problem at the start's tau_s (tau_f free along the target orbit)."""
    lam, r = europa_solution
    tau_s = r["tau_s"][0]
    start = solver.solve(lam, tau_s, r["tau_f"][0], r["terminal"][0], 1.0, mode="feasible")
    res = solver.solve(lam, tau_s, r["tau_f"][0], r["terminal"][0], 1.0, mode="optimal", free_tau_f=True,
                       fixed_tau_s=True, time_limit=20.0)
    assert res.status == "converged" and res.violation <= 1e-4
    assert res.tau_s == tau_s
    assert res.m_f >= start.m_f - 1e-12


def test_polishing_a_gto_solution_keeps_tau_s_and_never_loses_mass(gto):
    """workers.polish on the GTO solution above (the problem's Levenberg-Marquardt feasible phase, then optimal
    mode at fixed tau_s with tau_f free along the manifold): still feasible, the same tau_s, dv no higher."""
    from core.records import record_rows
    from workers.polish import polish_rows
    from workers.search import Searcher, SolveSettings

    lam = draw("act", gto, 0.5, 2000, np.random.default_rng(0))[1077]
    searcher = Searcher(gto)
    screened, rec = searcher.run(lam[None], 0.5, gto.problem.delta,
                                 SolveSettings("feasible", gto.problem.feasibility_tolerance, 30.0))
    assert rec["status"][0] == "converged"
    row = record_rows(rec, gto.problem.m0_kg)
    out, optimal = polish_rows(searcher, row, 0.5, 10.0)
    assert out[0, 8] == row[0, 8]                                       # tau_s
    assert out[0, 18] <= row[0, 18] + 1e-9                              # dv
    from workers.actor import reference_violations
    assert reference_violations(gto, out)[0] <= gto.problem.feasibility_tolerance
    assert optimal.dtype == bool and optimal.shape == (1,)
