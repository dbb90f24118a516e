"""Local optimisation of screened candidates with NLopt SLSQP on the paper's decision vector
(tau_s, tau_i = 0, tau_f, lambda_r0, lambda_v0, lambda_m0 = -1).

Modes: `feasible` drives r(tau_s) = r_f, v(tau_s) = v_f to the feasibility tolerance (inf-norm); `optimal`
then maximises m_f subject to the same constraints with SLSQP. The terminal point is fixed to the one the screening
found (as the paper does) unless `free_tau_f`, which moves it along the target set with tau_f.

The feasible phase (the problem's `search.feasible_solver`) is SLSQP with a zero objective (the paper's), or
Levenberg-Marquardt (LM): damped Gauss-Newton steps on the residuals in variables scaled by the Jacobian's column
norms (More's scaling, Nielsen's damping rule), the Jacobian carried by Broyden's rank-one updates along every
step, accepted or not, and recomputed only where LM_SECANT_RETRIES + 1 steps in a row from an updated one fail. So
most LM steps cost one propagation without the Jacobian (GTO: 0.25 against 2.7 ms for the variational one; with
the rejected steps' updates the model's GTO samples converge in 1.4-1.6x less CPU time), where SLSQP asks for the
Jacobian at every point it evaluates. Where no LM step reduces the residual, SLSQP goes on from LM's best point.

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
from dataclasses import dataclass

import nlopt
import numpy as np

from . import cr3bp
from .problem import FEASIBLE_SOLVERS, SOLVER_GRADIENTS
from .propagator import OptimalFlow
from .scenario import Scenario
from .variational import SensitivityFlow

STATUSES = ("converged", "infeasible", "time_limit", "eval_limit", "nan", "roundoff", "failed", "stalled")
FD_STEP = 1e-7
STALL_FACTOR = 0.9           # the least violation must fall below this share of its value W evaluations earlier
LM_DAMPING_MAX = 1e16        # a Levenberg-Marquardt damping this large: no step reduces the residual (_Stuck)
LM_SECANT_RETRIES = 2        # rejected LM steps from an updated Jacobian before the exact one (GTO: 3 and 5 lose
                             # more solves to the stall rule; README "Rejected steps update the Jacobian too")


class _Reached(Exception):
    """Raised from inside NLopt's callbacks to end the feasible phase at the first feasible point."""


class _Stalled(Exception):
    """Raised from inside NLopt's callbacks to end a feasible phase that stopped making progress."""


class _Limit(Exception):
    """The Levenberg-Marquardt phase ran out of evaluations or time; the message is the status."""


class _Stuck(Exception):
    """No Levenberg-Marquardt step reduces the residual, even with the exact Jacobian: SLSQP takes over."""


def secant_update(J: np.ndarray, free: np.ndarray, step: np.ndarray, dc: np.ndarray) -> np.ndarray:
    """J with Broyden's rank-one update in the columns `free`, so that J[:, free] @ step = dc (the change of the
    residuals along the step); a step that under- or overflows leaves J as it is."""
    norm2 = float(step @ step)
    if not 0 < norm2 < math.inf:
        return J
    J = J.copy()
    J[:, free] += np.outer(dc - J[:, free] @ step, step) / norm2
    return J


@dataclass
class SolveResult:
    status: str
    lam0: np.ndarray          # (7,)
    tau_s: float
    tau_f: float
    terminal: np.ndarray      # (6,) terminal point used
    violation: float          # inf-norm of r(tau_s) - r_f, v(tau_s) - v_f
    m_f: float                # normalised by m0
    iterations: int           # SLSQP: objective calls; Levenberg-Marquardt: accepted steps
    evaluations: int          # propagations at distinct decision vectors, with or without the Jacobian
    time_s: float
    optimal: bool = False     # optimal mode: the m_f maximisation ended with NLopt's success (KKT) verdict


class LocalSolver:
    """SLSQP over (tau_s, [tau_f], lambda_r0, lambda_v0); one per process (nlopt objects are not picklable,
    so the optimiser is built inside `solve`)."""

    def __init__(self, scenario: Scenario, tol: float | None = None, compact: bool = False,
                 gradient: str | None = None, feasible_solver: str | None = None, secant_retries: int | None = None):
        """tol: the integrator tolerance of the solve (default: the problem's search.solver_tol); compact: the
        variational integrator in heyoka's compact mode (see SensitivityFlow); gradient: variational or
        finite_differences (default: the problem's search.solver_gradient); feasible_solver: slsqp or
        levenberg_marquardt (default: the problem's search.feasible_solver); secant_retries: rejected LM steps in a
        row from an updated Jacobian before the exact one (default LM_SECANT_RETRIES; 0: the exact one at once)."""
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
        exact = dataclasses.replace(self.problem, fast_math=False)
        self.flow = OptimalFlow(exact, tol)
        # Planar problems keep the out-of-plane costates, position and velocity at zero.
        self.lam_idx = np.array([0, 1, 3, 4] if self.problem.planar else [0, 1, 2, 3, 4, 5])
        self.con_idx = np.array([0, 1, 3, 4] if self.problem.planar else [0, 1, 2, 3, 4, 5])
        # At a looser tolerance the variational Jacobian is cheaper and as accurate: from the model's screened GTO
        # samples the same solves at 1e-10 take 1.8x less time than finite differences at 1e-13; the hard
        # (many-iteration) solves from ACT candidates converge somewhat less often (13 vs 16 of 30 at 1e-10;
        # benchmarks/local_solve.py).
        self.sensitivity = SensitivityFlow(exact, self.lam_idx, tol, compact) if gradient == "variational" else None

    # -- the map decision vector -> constraint residuals, with its Jacobian -------------------------------------
    def _unpack(self, x, lam_base):
        lam = lam_base.copy()
        lam[self.lam_idx] = x[2:]
        return float(x[0]), float(x[1]), lam

    def _state(self, tau_s, lam, tmax):
        return self.flow.state_at(self.scenario.initial_full_state(lam), 0.0, tau_s, tmax)

    def _terminal(self, tau_f, terminal, free_tau_f):
        return self.scenario.target.at(tau_f)[0] if free_tau_f else terminal

    def values(self, x, lam_base, terminal, tmax, free_tau_f):
        """(constraint residuals, m_f) at decision vector x: one propagation, no Jacobian."""
        tau_s, tau_f, lam = self._unpack(x, lam_base)
        y = self._state(tau_s, lam, tmax)
        return (y[0:6] - self._terminal(tau_f, terminal, free_tau_f))[self.con_idx], y[6]

    def residuals(self, x, lam_base, terminal, tmax, free_tau_f):
        """(constraint residuals, m_f, their Jacobians) at decision vector x."""
        tau_s, tau_f, lam = self._unpack(x, lam_base)
        J = np.zeros((len(self.con_idx), len(x)))
        gm = np.zeros(len(x))
        if self.sensitivity is not None:
            y, phi = self.sensitivity.state_and_jacobian(self.scenario.initial_full_state(lam), tau_s, tmax)
            J[:, 2:], gm[2:] = phi[0:6][self.con_idx], phi[6]
        else:
            y = self._state(tau_s, lam, tmax)
            self._finite_differences(x, lam_base, tau_s, tmax, J, gm)
        c = (y[0:6] - self._terminal(tau_f, terminal, free_tau_f))[self.con_idx]
        rate = cr3bp.optimal_rhs(y, self.problem.mu, tmax, self.problem.c)
        J[:, 0], gm[0] = rate[0:6][self.con_idx], rate[6]
        if free_tau_f:
            J[:, 1] = -self.scenario.target.rate(tau_f)[self.con_idx]
        return c, y[6], J, gm

    def _finite_differences(self, x, lam_base, tau_s, tmax, J, gm) -> None:
        """Central differences of (r, v, m)(tau_s) in the costates, into J[:, 2:] and gm[2:]."""
        for i in range(2, len(x)):
            h = FD_STEP * max(1.0, abs(x[i]))
            xp, xm = x.copy(), x.copy()
            xp[i] += h
            xm[i] -= h
            yp = self._state(tau_s, self._unpack(xp, lam_base)[2], tmax)
            ym = self._state(tau_s, self._unpack(xm, lam_base)[2], tmax)
            J[:, i] = (yp[0:6] - ym[0:6])[self.con_idx] / (2 * h)
            gm[i] = (yp[6] - ym[6]) / (2 * h)

    # -- solve ----------------------------------------------------------------------------------------------------
    def solve(self, lam0, tau_s: float, tau_f: float, terminal, alpha: float, mode: str = "feasible",
              tolerance: float | None = None, time_limit: float | None = None,
              free_tau_f: bool = False, max_eval: int | None = None, stall: int | None = None) -> SolveResult:
        p = self.problem
        tolerance = p.feasibility_tolerance if tolerance is None else tolerance
        time_limit = p.solver_time_limit_s if time_limit is None else time_limit
        max_eval = p.solver_max_evaluations if max_eval is None else max_eval
        stall = p.solver_stall_evaluations if stall is None else stall
        lam0 = np.asarray(lam0, dtype=float)
        terminal = np.asarray(terminal, dtype=float)
        t0 = time.perf_counter()
        x0 = np.r_[tau_s, tau_f, lam0[self.lam_idx]]
        bad = self._bad_start(x0, lam0, terminal, alpha, mode)
        if bad:
            return SolveResult(bad, lam0, tau_s, tau_f, terminal, math.inf, math.nan, 0, 0, 0.0)
        tmax = p.tmax(alpha)
        lo_f, hi_f = self.scenario.target.tau_f_range
        # tau_s is bounded by the flight-time cap tau_s,max (the paper's upper bound on the time of flight);
        # the costates get a wide box around the start only to keep SLSQP's line search finite.
        wide = 10 * (1 + np.abs(x0[2:]))
        lower = np.r_[1e-3, lo_f if free_tau_f else tau_f, x0[2:] - wide]
        upper = np.r_[max(p.tau_s_max(alpha), tau_s), hi_f if free_tau_f else tau_f, x0[2:] + wide]
        cache: dict = {}
        counts = {"eval": 0, "iter": 0}
        # The best point seen: least violation until one meets the tolerance, then the largest m_f among those.
        best = {"x": x0, "key": (1, math.inf)}
        # The feasible phase ends at the first point inside the constraints' own tolerance (half the feasibility
        # tolerance: a margin for the reference re-check); SLSQP would go on polishing a zero objective.
        stop = {"at": -1.0}
        least: list[float] = []      # least violation after each evaluation of the feasible phase (stall rule)

        def note(x, c, m_f) -> None:
            """Book one propagation at x: the best point, the feasible phase's stop and its stall rule."""
            counts["eval"] += 1
            viol = float(np.max(np.abs(c)))
            rank = (0, -m_f) if viol <= tolerance else (1, viol)
            if rank < best["key"]:
                best.update(x=x.copy(), key=rank)
            if viol <= stop["at"]:
                raise _Reached
            if stop["at"] > 0 and stall:
                least.append(min(viol, least[-1]) if least else viol)
                if len(least) > stall and least[-1] > STALL_FACTOR * least[-1 - stall]:
                    raise _Stalled

        def evaluate(x):
            """(c, m_f, J, grad m_f) at x, finite or ForcedStop; cached for NLopt's paired callbacks."""
            key = x.tobytes()
            if key not in cache:
                cache.clear()
                try:
                    value = self.residuals(x, lam0, terminal, tmax, free_tau_f)
                except (ValueError, RuntimeError):
                    value = None
                if value is None or not (np.all(np.isfinite(value[2])) and np.all(np.isfinite(value[0]))):
                    counts["eval"] += 1
                    raise nlopt.ForcedStop("NaN in propagation")
                cache[key] = value
                note(x, value[0], value[1])
            return cache[key]

        def constraints(result, x, grad):
            c, _, J, _ = evaluate(x)
            result[:] = c
            if grad.size:
                grad[:] = J

        def levenberg_marquardt(x, seconds: float) -> None:
            """Damped Gauss-Newton on c(x); it ends only by an exception: note()'s _Reached or _Stalled, _Limit,
            ForcedStop (NaN at a Jacobian), _Stuck."""
            free = np.array([0] + ([1] if free_tau_f else []) + list(range(2, len(x))))
            deadline = time.perf_counter() + seconds
            c, _, J, _ = evaluate(x)
            exact = True
            scale = np.zeros(len(free))
            damping, growth = 1e-3, 2.0                # the scaled Jacobian's columns have norms <= 1
            misled = 0                                 # rejected steps in a row from an updated Jacobian
            while True:
                if counts["eval"] >= max_eval:
                    raise _Limit("eval_limit")
                if time.perf_counter() > deadline:
                    raise _Limit("time_limit")
                Jf = J[:, free]
                scale = np.maximum(scale, np.linalg.norm(Jf, axis=0))   # More: the largest column norms so far
                safe = np.where(scale > 0, scale, 1.0)
                Js = Jf / safe
                d = np.zeros(len(x))
                d[free] = -Js.T @ np.linalg.solve(Js @ Js.T + damping * np.eye(len(c)), c) / safe
                trial = np.clip(x + d, lower, upper)
                step = (trial - x)[free]
                predicted = float(c @ c - np.sum((c + Jf @ step) ** 2))
                try:
                    c_trial, m_trial = self.values(trial, lam0, terminal, tmax, free_tau_f)
                except (ValueError, RuntimeError):
                    c_trial = None
                measured = c_trial is not None and bool(np.all(np.isfinite(c_trial)))
                if measured:
                    note(trial, c_trial, m_trial)
                    gain = float(c @ c - c_trial @ c_trial) / predicted if predicted > 0 else -1.0
                else:
                    counts["eval"] += 1
                    gain = -1.0
                if gain > 1e-4:             # accepted: Broyden's rank-one update stands in for the Jacobian
                    J = secant_update(J, free, step, c_trial - c)
                    x, c, exact, misled = trial, c_trial, False, 0
                    counts["iter"] += 1
                    damping *= max(1 / 3, 1 - (2 * gain - 1) ** 3)
                    growth = 2.0
                elif not exact and misled < self.secant_retries and measured:
                    # A rejected step still measures the map along it: J takes that secant's update and the step
                    # is redone from x at the same damping (Powell's hybrid method updates on every step too)
                    J = secant_update(J, free, step, c_trial - c)
                    misled += 1
                elif not exact:             # the updated Jacobian misled the step: the exact one at x, same damping
                    cache.clear()
                    c, _, J, _ = evaluate(x)
                    exact = True
                else:
                    damping *= growth
                    growth *= 2
                    if damping > LM_DAMPING_MAX:
                        raise _Stuck

        def slsqp(phase: str, x_start: np.ndarray, seconds: float) -> str:
            def objective(x, grad):
                counts["iter"] += 1
                _, m_f, _, gm = evaluate(x)
                if phase == "optimal":
                    if grad.size:
                        grad[:] = -gm
                    return -m_f
                if grad.size:
                    grad[:] = 0.0
                return 0.0

            opt = nlopt.opt(nlopt.LD_SLSQP, len(x0))
            opt.set_lower_bounds(lower)
            opt.set_upper_bounds(upper)
            opt.set_min_objective(objective)
            opt.add_equality_mconstraint(constraints, np.full(len(self.con_idx), tolerance * 0.5))
            opt.set_maxtime(max(seconds, 1e-3))
            opt.set_maxeval(max_eval)
            opt.set_xtol_rel(1e-12)
            if phase == "optimal":
                opt.set_ftol_rel(1e-10)
            opt.optimize(x_start)
            code = opt.last_optimize_result()
            return {nlopt.MAXTIME_REACHED: "time_limit", nlopt.MAXEVAL_REACHED: "eval_limit"}.get(code, "converged")

        def run_phase(phase: str, x_start: np.ndarray, seconds: float) -> str:
            stop["at"] = 0.5 * tolerance if phase == "feasible" else -1.0
            x_start = np.clip(x_start, lower, upper)
            started = time.perf_counter()
            try:
                if phase == "feasible" and self.feasible_solver == "levenberg_marquardt":
                    try:
                        levenberg_marquardt(x_start, seconds)       # ends by one of the exceptions below
                    except _Stuck:
                        # Where no step reduces |c|_2 (a valley of the least-squares merit, or a kink of the
                        # bang-bang map): SLSQP's L1 merit goes on from the best point with the time that is
                        # left, under the same stall rule (ACT starts, GTO 0.5: 18 of 30 converge, 15 without)
                        x_start, seconds = best["x"], seconds - (time.perf_counter() - started)
                return slsqp(phase, x_start, seconds)
            except _Reached:
                return "converged"
            except _Stalled:
                return "stalled"
            except _Limit as limit:
                return str(limit)
            except nlopt.RoundoffLimited:
                return "roundoff"
            except nlopt.ForcedStop:
                return "nan"
            except (RuntimeError, ValueError):
                return "failed"

        # Optimal mode first finds a feasible point, then maximises m_f from it with the time that is left: the
        # best point is kept, so optimal mode is never worse than feasible mode from the same start.
        status = run_phase("feasible", x0, time_limit)
        optimal = False
        if mode == "optimal" and best["key"][0] == 0 and status != "nan":
            left = time_limit - (time.perf_counter() - t0)
            optimal = left > 0 and run_phase("optimal", best["x"], left) == "converged"
        tau_s_f, tau_f_f, lam_f = self._unpack(best["x"], lam0)
        try:
            y = self._state(tau_s_f, lam_f, tmax)
            term = self.scenario.target.at(tau_f_f)[0] if free_tau_f else terminal
            violation, m_f = float(np.max(np.abs(y[0:6] - term))), float(y[6])
        except ValueError:
            violation, m_f, term = math.inf, math.nan, terminal
        if not math.isfinite(violation):
            status = "nan"
        elif violation <= tolerance:
            status = "converged"        # NLopt's verdict is not trusted: RoundoffLimited also ends good solves
        elif status == "converged":
            status = "infeasible"
        return SolveResult(status, lam_f, tau_s_f, tau_f_f, np.asarray(term), violation, m_f, counts["iter"],
                           counts["eval"], time.perf_counter() - t0, optimal)

    def _bad_start(self, x0, lam0, terminal, alpha, mode) -> str | None:
        if mode not in ("feasible", "optimal"):
            raise ValueError(f"mode = {mode!r}: allowed values: feasible, optimal")
        self.problem.check_alpha(alpha)
        if not (np.all(np.isfinite(x0)) and np.all(np.isfinite(lam0)) and np.all(np.isfinite(terminal))):
            return "nan"
        if x0[0] <= 0:
            return "failed"
        return None
