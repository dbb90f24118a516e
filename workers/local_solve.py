"""Local optimisation of screened candidates with NLopt SLSQP on the paper's decision vector
(tau_s, tau_i = 0, tau_f, lambda_r0, lambda_v0, lambda_m0 = -1).

Modes: `feasible` drives r(tau_s) = r_f, v(tau_s) = v_f to the feasibility tolerance (inf-norm); `optimal`
then maximises m_f subject to the same constraints with SLSQP. The terminal point is fixed to the one the screening
found (as the paper does) unless `free_tau_f`, which moves it along the target set with tau_f.

The feasible phase (the problem's `search.feasible_solver`) is SLSQP with a zero objective (the paper's), or
Levenberg-Marquardt (LM): damped Gauss-Newton steps on the residuals in variables scaled by the Jacobian's column
norms (More's scaling; the damping starts at LM_DAMPING_START |c|^2, then Nielsen's rule), the Jacobian carried
by Broyden's rank-one updates along every step, accepted or not, and recomputed only where LM_SECANT_RETRIES + 1
steps in a row from an updated one fail. So most LM steps cost one propagation without the Jacobian (GTO: 0.25
against 2.7 ms for the variational one; with the rejected steps' updates the model's GTO samples converge in
1.4-1.6x less CPU time), where SLSQP asks for the Jacobian at every point it evaluates. Where no LM step reduces
the residual, SLSQP goes on from LM's best point.
The LM phases of a batch of starts (`solve_many`) step in lockstep: each live start takes one step, then all their
trial points are propagated together, `search.solver_lanes` at a time on heyoka's SIMD batch integrator (and the
exact Jacobians likewise), so the integrations use the CPU's vector width and numpy's overheads are paid once per
step of the batch, not per start.

A stall budget W (`stall`, evaluations with or without the Jacobian; 0: off) ends a feasible phase whose least
violation has not fallen by STALL_FACTOR within its last W evaluations: a good warm start converges in a few dozen
evaluations, a hopeless one would use the whole evaluation cap (GTO, DM starts at alpha 0.8, SLSQP: 61 of 203
solves ran to the 300-evaluation cap and took 65 % of the solve time).

Gradients (the problem's `search.solver_gradient`, or a run's `solver_gradient`): `variational`, the state
transition matrix of the variational equations with the saltation jump at every switch (workers/variational.py),
in one integration; or `finite_differences`, central differences of the exact-switch propagator (2 propagations
per free costate). d/d tau_s is the state rate at tau_s either way. A solver failure never raises: the result
carries a status.
"""
from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from core.problem import FEASIBLE_SOLVERS, SOLVER_GRADIENTS

from .levenberg_marquardt import LM_SECANT_RETRIES, levenberg_marquardt
from .scenario import Scenario
from .shooting import ShootingMap
from .slsqp import slsqp
from .solve_run import SolveResult, SolveRun


class LocalSolver:
    """SLSQP or Levenberg-Marquardt over (tau_s, [tau_f], lambda_r0, lambda_v0); one per process (nlopt objects
    are not picklable, so each SLSQP optimiser is built where it runs). `solve_many` steps the Levenberg-Marquardt
    phases of many starts in lockstep, their propagations `lanes` at a time on heyoka's batch integrators."""

    def __init__(self, scenario: Scenario, tol: float | None = None, compact: bool = False,
                 gradient: str | None = None, feasible_solver: str | None = None, secant_retries: int | None = None,
                 lanes: int | None = None, shared_jacobians: int | None = None):
        """tol: the integrator tolerance of the solve (default: the problem's search.solver_tol); compact: the
        variational integrator in heyoka's compact mode (see SensitivityFlow); gradient: variational or
        finite_differences (default: the problem's search.solver_gradient); feasible_solver: slsqp or
        levenberg_marquardt (default: the problem's search.feasible_solver); secant_retries: rejected LM steps in a
        row from an updated Jacobian before the exact one (default LM_SECANT_RETRIES; 0: the exact one at once);
        lanes: the lockstep solves' SIMD lanes (default: the problem's search.solver_lanes; 1: scalar);
        shared_jacobians: in solve_many, one exact initial Jacobian per this many starts, the others starting from
        the nearest one's (default: the problem's search.solver_shared_jacobians; 1: each its own, every start's
        result then independent of the batch)."""
        self.scenario = scenario
        self.problem = scenario.problem
        self.secant_retries = LM_SECANT_RETRIES if secant_retries is None else int(secant_retries)
        tol = self.problem.solver_tol if tol is None else tol
        gradient = self.problem.solver_gradient if gradient is None else gradient
        if gradient not in SOLVER_GRADIENTS:
            raise ValueError(f"gradient {gradient!r}: allowed values: {', '.join(SOLVER_GRADIENTS)}")
        self.feasible_solver = self.problem.feasible_solver if feasible_solver is None else feasible_solver
        if self.feasible_solver not in FEASIBLE_SOLVERS:
            raise ValueError(f"feasible_solver {self.feasible_solver!r}: allowed values: {', '.join(FEASIBLE_SOLVERS)}")
        self.lanes = self.problem.solver_lanes if lanes is None else int(lanes)
        self.shared_jacobians = (self.problem.solver_shared_jacobians if shared_jacobians is None
                                 else int(shared_jacobians))
        exact = dataclasses.replace(self.problem, fast_math=False)
        self.map = ShootingMap(scenario, exact, tol, gradient, compact, self.lanes)

    def solve(self, lam0, tau_s: float, tau_f: float, terminal, alpha: float, mode: str = "feasible",
              tolerance: float | None = None, time_limit: float | None = None,
              free_tau_f: bool = False, max_eval: int | None = None, stall: int | None = None,
              fixed_tau_s: bool = False) -> SolveResult:
        """One start (lambda_0 (7,), tau_s, tau_f, terminal point (6,)): solve_many of one."""
        return self.solve_many([(lam0, tau_s, tau_f, terminal)], alpha, mode, tolerance, time_limit, free_tau_f,
                               max_eval, stall, fixed_tau_s)[0]

    def solve_many(self, starts, alpha: float, mode: str = "feasible", tolerance: float | None = None,
                   time_limit: float | None = None, free_tau_f: bool = False, max_eval: int | None = None,
                   stall: int | None = None, fixed_tau_s: bool = False) -> list[SolveResult]:
        """One solve from each start (lambda_0, tau_s, tau_f, terminal); the Levenberg-Marquardt feasible phases
        step in lockstep. With shared_jacobians = 1 each start's result is what it would be alone, up to the batch
        integrator's rounding; otherwise most starts begin from a neighbour's Jacobian. A start's time limit and
        time_s are its share of the batches' time. fixed_tau_s: every start keeps its shooting time (the
        fixed-time problem: optimal mode then gives the most mass at that flight time, a point of the front)."""
        p = self.problem
        tolerance = p.feasibility_tolerance if tolerance is None else tolerance
        time_limit = p.solver_time_limit_s if time_limit is None else time_limit
        max_eval = p.solver_max_evaluations if max_eval is None else max_eval
        stall = p.solver_stall_evaluations if stall is None else stall
        if mode not in ("feasible", "optimal"):
            raise ValueError(f"mode = {mode!r}: allowed values: feasible, optimal")
        p.check_alpha(alpha)
        tmax = p.tmax(alpha)
        lo_f, hi_f = self.scenario.target.tau_f_range
        results: list = [None] * len(starts)
        runs: dict[int, SolveRun] = {}
        for i, (lam0, tau_s, tau_f, terminal) in enumerate(starts):
            lam0, terminal = np.asarray(lam0, dtype=float), np.asarray(terminal, dtype=float)
            x0 = np.r_[tau_s, tau_f, lam0[self.map.lam_idx]]
            bad = self._bad_start(x0, lam0, terminal)
            if bad:
                results[i] = SolveResult(bad, lam0, tau_s, tau_f, terminal, math.inf, math.nan, 0, 0, 0.0)
                continue
            # tau_s is bounded by the flight-time cap tau_s,max (the paper's upper bound on the time of flight);
            # the costates get a wide box around the start only to keep SLSQP's line search finite.
            wide = 10 * (1 + np.abs(x0[2:]))
            lower = np.r_[tau_s if fixed_tau_s else 1e-3, lo_f if free_tau_f else tau_f, x0[2:] - wide]
            upper = np.r_[tau_s if fixed_tau_s else max(p.tau_s_max(alpha), tau_s), hi_f if free_tau_f else tau_f,
                          x0[2:] + wide]
            runs[i] = SolveRun(lam0, terminal, np.clip(x0, lower, upper), lower, upper, tolerance, stall, max_eval,
                           time_limit)
        for run in runs.values():
            run.stop_at = 0.5 * tolerance
        if self.feasible_solver == "levenberg_marquardt":
            levenberg_marquardt(self.map, list(runs.values()), tmax, free_tau_f, fixed_tau_s, self.secant_retries,
                                self.shared_jacobians)
        for run in runs.values():
            if self.feasible_solver == "slsqp":
                run.status = slsqp(self.map, run, "feasible", run.x0, time_limit, tmax, free_tau_f)
            elif run.status == "stuck":
                # Where no step reduces |c|_2 (a valley of the least-squares merit, or a kink of the bang-bang
                # map): SLSQP's L1 merit goes on from the best point with the time that is left, under the same
                # stall rule (ACT starts, GTO 0.5: 18 of 30 converge, 15 without)
                run.status = slsqp(self.map, run, "feasible", run.best_x, time_limit - run.seconds, tmax, free_tau_f)
        # Optimal mode first finds a feasible point, then maximises m_f from it with the time that is left: the
        # best point is kept, so optimal mode is never worse than feasible mode from the same start.
        for i, run in runs.items():
            optimal = False
            if mode == "optimal" and run.best_key[0] == 0 and run.status != "nan":
                run.stop_at = -1.0
                left = time_limit - run.seconds
                optimal = left > 0 and slsqp(self.map, run, "optimal", run.best_x, left, tmax, free_tau_f) == "converged"
            results[i] = self._result(run, optimal, tmax, free_tau_f)
        return results

    def _result(self, run: SolveRun, optimal: bool, tmax: float, free_tau_f: bool) -> SolveResult:
        """The result at the run's best point, re-propagated: NLopt's verdict is not trusted."""
        t0 = time.perf_counter()
        status = run.status
        tau_s_f, tau_f_f, lam_f = self.map.unpack(run.best_x, run.lam0)
        try:
            y = self.map.state(tau_s_f, lam_f, tmax)
            term = self.map.terminal_at(tau_f_f, run.terminal, free_tau_f)
            violation, m_f = float(np.max(np.abs(y[0:6] - term))), float(y[6])
        except ValueError:
            violation, m_f, term = math.inf, math.nan, run.terminal
        if not math.isfinite(violation):
            status = "nan"
        elif violation <= run.tolerance:
            status = "converged"        # RoundoffLimited also ends good solves
        elif status == "converged":
            status = "infeasible"
        run.seconds += time.perf_counter() - t0
        return SolveResult(status, lam_f, tau_s_f, tau_f_f, np.asarray(term), violation, m_f, run.iters,
                           run.evals, run.seconds, optimal)

    def _bad_start(self, x0, lam0, terminal) -> str | None:
        if not (np.all(np.isfinite(x0)) and np.all(np.isfinite(lam0)) and np.all(np.isfinite(terminal))):
            return "nan"
        if x0[0] <= 0:
            return "failed"
        return None
