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
from dataclasses import dataclass

import nlopt
import numpy as np

from core.problem import FEASIBLE_SOLVERS, SOLVER_GRADIENTS

from . import cr3bp
from .batch_flow import BatchFlow
from .propagator import OptimalFlow
from .scenario import Scenario
from .variational import SensitivityFlow

STATUSES = ("converged", "infeasible", "time_limit", "eval_limit", "nan", "roundoff", "failed", "stalled")
FD_STEP = 1e-7
STALL_FACTOR = 0.9           # the least violation must fall below this share of its value W evaluations earlier
LM_DAMPING_START = 1e-3      # a run's first LM damping is this times |c(x0)|_2^2 (the scaled Jacobian's columns have
                             # norms <= 1): near a solution small, as Gauss-Newton, far from one large (the damping
                             # lambda ~ |F|^2 of Yamashita & Fukushima); a constant 1e-3 crawled from the model's GTO
                             # candidates (0.8: 927 against 1,158 of 1,333 converge), 1e-7 lost continuation's far starts
LM_DAMPING_SHRINK = 0.1      # the least factor an accepted step multiplies the damping by (Nielsen's rule has 1/3,
                             # which from the same first damping converges continuation's starts at 0.8 134 against
                             # 143 of 300, the model's 1,157 against 1,158; experiments/lm_damping.py)
LM_DAMPING_MAX = 1e16        # a Levenberg-Marquardt damping this large: no step reduces the residual (_Stuck)
LM_SECANT_RETRIES = 2        # rejected LM steps from an updated Jacobian before the exact one (GTO: 3 and 5 lose
                             # more solves to the stall rule; docs/notes.md "Rejected steps update the
                             # Jacobian too")


class _Reached(Exception):
    """Raised from inside NLopt's callbacks to end the feasible phase at the first feasible point."""


class _Stalled(Exception):
    """Raised from inside NLopt's callbacks to end a feasible phase that stopped making progress."""


def secant_updates(J: np.ndarray, free: np.ndarray, step: np.ndarray, dc: np.ndarray) -> np.ndarray:
    """Each J[a] (m, n) of a stack with Broyden's rank-one update in the columns `free`, so that
    J[a][:, free] @ step[a] = dc[a] (the change of the residuals along the step); one whose step under- or
    overflows is left as it is."""
    norm2 = np.sum(step * step, axis=1)
    ok = (norm2 > 0) & (norm2 < math.inf)
    weight = step * np.where(ok, 1 / np.where(ok, norm2, 1.0), 0.0)[:, None]
    J = J.copy()
    Jf = J[:, :, free]
    J[:, :, free] = Jf + (dc - (Jf @ step[:, :, None])[:, :, 0])[:, :, None] * weight[:, None, :]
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
    time_s: float             # the solve's own time: where solves step in lockstep, its share of each batch
    optimal: bool = False     # optimal mode: the m_f maximisation ended with NLopt's success (KKT) verdict


class _Run:
    """One start's solve: its box, the best point seen (least violation until one meets the tolerance, then the
    largest m_f among those), its counts, the feasible phase's stop and stall rule, and the seconds charged."""

    def __init__(self, lam0, terminal, x0, lower, upper, tolerance: float, stall: int, max_eval: int,
                 time_limit: float):
        self.lam0, self.terminal, self.x0, self.lower, self.upper = lam0, terminal, x0, lower, upper
        self.tolerance, self.stall, self.max_eval, self.time_limit = tolerance, stall, max_eval, time_limit
        self.best_x, self.best_key = x0, (1, math.inf)
        # The feasible phase ends at the first point inside the constraints' own tolerance (half the feasibility
        # tolerance: a margin for the reference re-check); SLSQP would go on polishing a zero objective.
        self.stop_at = -1.0
        self.least: list[float] = []    # least violation after each evaluation of the feasible phase (stall rule)
        self.evals = self.iters = 0
        self.seconds = 0.0
        self.status = ""

    def note(self, x, c, m_f) -> str | None:
        """Book one propagation at x: the best point; 'reached' or 'stalled' where the feasible phase ends."""
        self.evals += 1
        viol = float(np.max(np.abs(c)))
        rank = (0, -m_f) if viol <= self.tolerance else (1, viol)
        if rank < self.best_key:
            self.best_x, self.best_key = x.copy(), rank
        if viol <= self.stop_at:
            return "reached"
        if self.stop_at > 0 and self.stall:
            least = self.least
            least.append(min(viol, least[-1]) if least else viol)
            if len(least) > self.stall and least[-1] > STALL_FACTOR * least[-1 - self.stall]:
                return "stalled"
        return None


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
        self.flow = OptimalFlow(exact, tol)
        self._exact, self._tol = exact, tol
        self._batch: BatchFlow | None = None        # the lanes' integrator, compiled on first lockstep use
        # Planar problems keep the out-of-plane costates, position and velocity at zero.
        self.lam_idx = np.array([0, 1, 3, 4] if self.problem.planar else [0, 1, 2, 3, 4, 5])
        self.con_idx = np.array([0, 1, 3, 4] if self.problem.planar else [0, 1, 2, 3, 4, 5])
        # At a looser tolerance the variational Jacobian is cheaper and as accurate: from the model's screened GTO
        # samples the same solves at 1e-10 take 1.8x less time than finite differences at 1e-13; the hard
        # (many-iteration) solves from ACT candidates converge somewhat less often (13 vs 16 of 30 at 1e-10;
        # benchmarks/local_solve.py).
        self.sensitivity = (SensitivityFlow(exact, self.lam_idx, tol, compact, self.lanes)
                            if gradient == "variational" else None)

    # -- the map decision vector -> constraint residuals, with its Jacobian -------------------------------------
    def _unpack(self, x, lam_base):
        lam = lam_base.copy()
        lam[self.lam_idx] = x[2:]
        return float(x[0]), float(x[1]), lam

    def _state(self, tau_s, lam, tmax):
        return self.flow.state_at(self.scenario.initial_full_state(lam), 0.0, tau_s, tmax)

    def _terminal(self, tau_f, terminal, free_tau_f):
        return self.scenario.target.at(tau_f)[0] if free_tau_f else terminal

    def _residual(self, x, y, terminal, free_tau_f):
        """(constraint residuals, m_f) at decision vector x from its state y (14,) at tau_s."""
        return (y[0:6] - self._terminal(float(x[1]), terminal, free_tau_f))[self.con_idx], y[6]

    def values(self, x, lam_base, terminal, tmax, free_tau_f):
        """(constraint residuals, m_f) at decision vector x: one propagation, no Jacobian."""
        tau_s, _, lam = self._unpack(x, lam_base)
        return self._residual(x, self._state(tau_s, lam, tmax), terminal, free_tau_f)

    def residuals(self, x, lam_base, terminal, tmax, free_tau_f):
        """(constraint residuals, m_f, their Jacobians) at decision vector x."""
        tau_s, _, lam = self._unpack(x, lam_base)
        if self.sensitivity is not None:
            y, phi = self.sensitivity.state_and_jacobian(self.scenario.initial_full_state(lam), tau_s, tmax)
        else:
            y, phi = self._state(tau_s, lam, tmax), self._finite_differences(x, lam_base, tau_s, tmax)
        return self._assemble(x, y, phi, terminal, tmax, free_tau_f)

    def _assemble(self, x, y, phi, terminal, tmax, free_tau_f):
        """(c, m_f, J, grad m_f) at x from the state y at tau_s and its derivatives phi (14, free costates)."""
        J = np.zeros((len(self.con_idx), len(x)))
        gm = np.zeros(len(x))
        J[:, 2:], gm[2:] = phi[0:6][self.con_idx], phi[6]
        c, m_f = self._residual(x, y, terminal, free_tau_f)
        rate = cr3bp.optimal_rhs(y, self.problem.mu, tmax, self.problem.c)
        J[:, 0], gm[0] = rate[0:6][self.con_idx], rate[6]
        if free_tau_f:
            J[:, 1] = -self.scenario.target.rate(float(x[1]))[self.con_idx]
        return c, m_f, J, gm

    @staticmethod
    def _perturbed(x):
        """The central differences' decision vectors around x (2 per free costate, + then -) and their steps."""
        xs, hs = [], []
        for i in range(2, len(x)):
            h = FD_STEP * max(1.0, abs(x[i]))
            for sign in (1, -1):
                xp = x.copy()
                xp[i] += sign * h
                xs.append(xp)
            hs.append(h)
        return xs, np.array(hs)

    @staticmethod
    def _central(ys: np.ndarray, hs: np.ndarray) -> np.ndarray:
        """dy/dlambda (14, free costates) from the states ys at _perturbed's decision vectors and their steps."""
        return ((ys[0::2] - ys[1::2]) / (2 * hs[:, None])).T

    def _finite_differences(self, x, lam_base, tau_s, tmax) -> np.ndarray:
        """Central differences of y(tau_s) (14, free costates) in the costates."""
        xs, hs = self._perturbed(x)
        return self._central(np.array([self._state(tau_s, self._unpack(xp, lam_base)[2], tmax) for xp in xs]), hs)

    # -- many decision vectors at once (the lockstep solves) ------------------------------------------------------
    def _states_many(self, xs, runs, tmax) -> np.ndarray:
        """y(tau_s) (k, 14) at decision vectors xs of `runs` (NaN where a propagation fails), in lanes."""
        if self._batch is None:
            self._batch = BatchFlow(self._exact, self.lanes, self._tol)
        return self._in_lanes(xs, runs, lambda y0s, ts: (self._batch.states_at(y0s, ts, tmax),))[0]

    def _in_lanes(self, xs, runs, propagate) -> tuple:
        """propagate(y0s, ts) over the starts and tau_s of decision vectors xs of `runs`, the rows sorted by tau_s
        so that a call's lanes end close together; its outputs in the order of xs (NaN starts where a start is
        degenerate)."""
        y0s = np.full((len(xs), 14), np.nan)
        for q, (x, run) in enumerate(zip(xs, runs)):
            try:
                y0s[q] = self.scenario.initial_full_state(self._unpack(x, run.lam0)[2])
            except ValueError:
                pass
        order = np.argsort(xs[:, 0], kind="stable")
        back = np.argsort(order)
        return tuple(out[back] for out in propagate(y0s[order], xs[order, 0]))

    def _values_many(self, xs, runs, tmax, free_tau_f):
        """values() at each row of xs (k, n): residuals (k, m), m_f (k,), and which are finite; each run is
        charged its share of the time."""
        t0 = time.perf_counter()
        k = len(xs)
        c, m_f = np.full((k, len(self.con_idx)), np.nan), np.full(k, np.nan)
        if k == 1 or self.lanes == 1:
            for q, (x, run) in enumerate(zip(xs, runs)):
                try:
                    c[q], m_f[q] = self.values(x, run.lam0, run.terminal, tmax, free_tau_f)
                except (ValueError, RuntimeError):
                    pass
        else:
            ys = self._states_many(xs, runs, tmax)
            for q, (x, y, run) in enumerate(zip(xs, ys, runs)):
                c[q], m_f[q] = self._residual(x, y, run.terminal, free_tau_f)
        _charge(runs, time.perf_counter() - t0)
        return c, m_f, np.all(np.isfinite(c), axis=1)

    def _residuals_many(self, xs, runs, tmax, free_tau_f) -> list:
        """residuals() at each row of xs: (c, m_f, J, grad m_f), or None where not finite; each run is charged its
        share of the time."""
        t0 = time.perf_counter()
        k = len(xs)
        if k == 1 or self.lanes == 1:
            out = []
            for x, run in zip(xs, runs):
                try:
                    out.append(self.residuals(x, run.lam0, run.terminal, tmax, free_tau_f))
                except (ValueError, RuntimeError):
                    out.append(None)
        else:
            if self.sensitivity is not None:
                ys, phis = self._in_lanes(xs, runs, lambda y0s, ts: self.sensitivity.states_and_jacobians(y0s, ts,
                                                                                                             tmax))
            else:
                perturbed = [self._perturbed(x) for x in xs]
                ps = len(perturbed[0][0])
                all_x = np.vstack([xs] + [np.array(p[0]) for p in perturbed])
                all_runs = list(runs) + [run for run in runs for _ in range(ps)]
                all_y = self._states_many(all_x, all_runs, tmax)
                ys = all_y[:k]
                side = all_y[k:].reshape(k, ps, 14)
                phis = np.array([self._central(s, p[1]) for s, p in zip(side, perturbed)])
            out = []
            for x, y, phi, run in zip(xs, ys, phis, runs):
                out.append(self._assemble(x, y, phi, run.terminal, tmax, free_tau_f)
                           if np.all(np.isfinite(y)) and np.all(np.isfinite(phi)) else None)
        out = [v if v is not None and np.all(np.isfinite(v[2])) and np.all(np.isfinite(v[0])) else None for v in out]
        _charge(runs, time.perf_counter() - t0)
        return out

    # -- solve ----------------------------------------------------------------------------------------------------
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
        runs: dict[int, _Run] = {}
        for i, (lam0, tau_s, tau_f, terminal) in enumerate(starts):
            lam0, terminal = np.asarray(lam0, dtype=float), np.asarray(terminal, dtype=float)
            x0 = np.r_[tau_s, tau_f, lam0[self.lam_idx]]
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
            runs[i] = _Run(lam0, terminal, np.clip(x0, lower, upper), lower, upper, tolerance, stall, max_eval,
                           time_limit)
        for run in runs.values():
            run.stop_at = 0.5 * tolerance
        if self.feasible_solver == "levenberg_marquardt":
            self._levenberg_marquardt(list(runs.values()), tmax, free_tau_f, fixed_tau_s)
        for run in runs.values():
            if self.feasible_solver == "slsqp":
                run.status = self._slsqp(run, "feasible", run.x0, time_limit, tmax, free_tau_f)
            elif run.status == "stuck":
                # Where no step reduces |c|_2 (a valley of the least-squares merit, or a kink of the bang-bang
                # map): SLSQP's L1 merit goes on from the best point with the time that is left, under the same
                # stall rule (ACT starts, GTO 0.5: 18 of 30 converge, 15 without)
                run.status = self._slsqp(run, "feasible", run.best_x, time_limit - run.seconds, tmax, free_tau_f)
        # Optimal mode first finds a feasible point, then maximises m_f from it with the time that is left: the
        # best point is kept, so optimal mode is never worse than feasible mode from the same start.
        for i, run in runs.items():
            optimal = False
            if mode == "optimal" and run.best_key[0] == 0 and run.status != "nan":
                run.stop_at = -1.0
                left = time_limit - run.seconds
                optimal = left > 0 and self._slsqp(run, "optimal", run.best_x, left, tmax, free_tau_f) == "converged"
            results[i] = self._result(run, optimal, tmax, free_tau_f)
        return results

    def _result(self, run: _Run, optimal: bool, tmax: float, free_tau_f: bool) -> SolveResult:
        """The result at the run's best point, re-propagated: NLopt's verdict is not trusted."""
        t0 = time.perf_counter()
        status = run.status
        tau_s_f, tau_f_f, lam_f = self._unpack(run.best_x, run.lam0)
        try:
            y = self._state(tau_s_f, lam_f, tmax)
            term = self._terminal(tau_f_f, run.terminal, free_tau_f)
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

    def _levenberg_marquardt(self, runs: list[_Run], tmax: float, free_tau_f: bool,
                             fixed_tau_s: bool = False) -> None:
        """Damped Gauss-Newton on c(x) for every run in lockstep (one step of each live run, then one batched
        propagation of all their trial points); sets each run's status: converged (the stop), stalled,
        eval_limit, time_limit, nan (at a Jacobian), failed, or stuck (no step reduces the residual even with the
        exact Jacobian: SLSQP takes over)."""
        if not runs:
            return
        n, m = len(runs[0].x0), len(self.con_idx)
        free = np.array(([] if fixed_tau_s else [0]) + ([1] if free_tau_f else []) + list(range(2, n)))
        A = len(runs)
        X = np.array([r.x0 for r in runs])
        lower, upper = np.array([r.lower for r in runs]), np.array([r.upper for r in runs])
        C, J = np.zeros((A, m)), np.zeros((A, m, n))
        need = np.ones(A, dtype=bool)               # the exact Jacobian at X before the next step
        exact = np.zeros(A, dtype=bool)
        misled = np.zeros(A, dtype=int)             # rejected steps in a row from an updated Jacobian
        damping, growth = np.zeros(A), np.full(A, 2.0)   # damping: 0 until each run's first step sets it
        scale = np.zeros((A, len(free)))
        live = np.ones(A, dtype=bool)
        eye = np.eye(m)

        def end(i: int, status: str) -> None:
            runs[i].status = status
            live[i] = False

        def booked(i: int, x, c, m_f) -> bool:
            """note() at x; True where the run goes on."""
            signal = runs[i].note(x, c, m_f)
            if signal:
                end(i, "converged" if signal == "reached" else "stalled")
            return not signal

        def exact_at(ask) -> np.ndarray:
            """The exact Jacobians at X[ask]; the mask of those that are finite."""
            got = np.zeros(len(ask), dtype=bool)
            for q, (i, value) in enumerate(zip(ask, self._residuals_many(X[ask], [runs[i] for i in ask], tmax,
                                                                         free_tau_f))):
                if value is None:
                    runs[i].evals += 1
                    end(i, "nan")
                    continue
                J[i], got[q] = value[2], True
                if booked(i, X[i], value[0], value[1]):
                    C[i], exact[i], need[i] = value[0], True, False
            return got

        if self.shared_jacobians > 1 and A > 1:
            # One exact Jacobian per `shared_jacobians` starts (anchors); the others start from their nearest
            # anchor's (in the decision variables scaled by their spread over the batch; the model's samples at GTO
            # 0.5 / 0.8: 2.7 / 4.1 % from their own in the median at one in 4), flagged as an update, so that a
            # step it misleads brings the exact one as after any Broyden update; their residuals from one plain
            # propagation (0.1 against 1.0 ms per lane).
            first = np.arange(0, A, self.shared_jacobians)
            anchors = first[exact_at(first)]
            others = np.setdiff1d(np.arange(A), first)
            if len(anchors) and len(others):
                spread = X[:, free].std(axis=0)
                z = X[:, free] / np.where(spread > 0, spread, 1.0)
                nearest = anchors[np.argmin(((z[others, None, :] - z[None, anchors, :]) ** 2).sum(axis=2), axis=1)]
                c0, m0, ok = self._values_many(X[others], [runs[i] for i in others], tmax, free_tau_f)
                for q, i in enumerate(others):
                    if not ok[q]:
                        runs[i].evals += 1
                        end(i, "nan")
                    elif booked(i, X[i], c0[q], m0[q]):
                        C[i], J[i], need[i] = c0[q], J[nearest[q]], False

        while live.any():
            ask = np.flatnonzero(live & need)
            if len(ask):
                exact_at(ask)
            for i in np.flatnonzero(live):
                if runs[i].evals >= runs[i].max_eval:
                    end(i, "eval_limit")
                elif runs[i].seconds > runs[i].time_limit:
                    end(i, "time_limit")
            a = np.flatnonzero(live)
            if not len(a):
                break
            t0 = time.perf_counter()
            first = a[damping[a] == 0]
            damping[first] = np.maximum(LM_DAMPING_START * np.sum(C[first] ** 2, axis=1), 1e-15)
            Xa, Ca, Jf = X[a], C[a], J[a][:, :, free]
            scale[a] = np.maximum(scale[a], np.sqrt(np.sum(Jf * Jf, axis=1)))   # More: the largest column norms
            safe = np.where(scale[a] > 0, scale[a], 1.0)
            Js = Jf / safe[:, None, :]
            M = Js @ Js.transpose(0, 2, 1) + damping[a, None, None] * eye
            try:
                u = np.linalg.solve(M, Ca[:, :, None])[:, :, 0]
            except np.linalg.LinAlgError:
                u = np.full((len(a), m), np.nan)
            d = np.zeros((len(a), n))
            d[:, free] = -(u[:, None, :] @ Js)[:, 0, :] / safe
            trial = np.minimum(np.maximum(Xa + d, lower[a]), upper[a])
            step = (trial - Xa)[:, free]
            c2 = np.sum(Ca * Ca, axis=1)
            predicted = c2 - np.sum((Ca + (Jf @ step[:, :, None])[:, :, 0]) ** 2, axis=1)
            bad = ~np.all(np.isfinite(trial), axis=1)
            for i in a[bad]:
                end(i, "failed")
            _charge([runs[i] for i in a], time.perf_counter() - t0)
            a, trial, step, predicted, c2 = a[~bad], trial[~bad], step[~bad], predicted[~bad], c2[~bad]
            if not len(a):
                continue
            c_trial, m_trial, measured = self._values_many(trial, [runs[i] for i in a], tmax, free_tau_f)
            t0 = time.perf_counter()
            for q, i in enumerate(a):
                if measured[q]:
                    booked(i, trial[q], c_trial[q], m_trial[q])
                else:
                    runs[i].evals += 1
            go = live[a]
            reduced = c2 - np.sum(np.where(measured[:, None], c_trial, 0.0) ** 2, axis=1)
            gain = np.where(measured & (predicted > 0), reduced / np.where(predicted > 0, predicted, 1.0), -1.0)
            accept = go & (gain > 1e-4)             # accepted: Broyden's rank-one update stands in for the Jacobian
            # A rejected step still measures the map along it: J takes that secant's update and the step is redone
            # from x at the same damping (Powell's hybrid method updates on every step too)
            retry = go & ~accept & ~exact[a] & (misled[a] < self.secant_retries) & measured
            refresh = go & ~accept & ~exact[a] & ~retry     # the updated Jacobian misled the step: the exact one
            grow = go & ~accept & exact[a]
            upd = accept | retry
            if upd.any():
                J[a[upd]] = secant_updates(J[a[upd]], free, step[upd], c_trial[upd] - C[a[upd]])
            ia, g = a[accept], gain[accept]
            X[ia], C[ia], exact[ia], misled[ia] = trial[accept], c_trial[accept], False, 0
            damping[ia] *= np.maximum(LM_DAMPING_SHRINK, 1 - (2 * g - 1) ** 3)
            growth[ia] = 2.0
            for i in ia:
                runs[i].iters += 1
            misled[a[retry]] += 1
            need[a[refresh]] = True
            ig = a[grow]
            damping[ig] *= growth[ig]
            growth[ig] *= 2
            for i in ig[damping[ig] > LM_DAMPING_MAX]:
                end(i, "stuck")
            _charge([runs[i] for i in a], time.perf_counter() - t0)

    def _slsqp(self, run: _Run, phase: str, x_start: np.ndarray, seconds: float, tmax: float,
               free_tau_f: bool) -> str:
        """One SLSQP phase of one run (feasible: a zero objective under the constraints, ended by the run's stop
        or stall rule; optimal: maximise m_f), from x_start with `seconds`; returns the phase's status."""
        started = time.perf_counter()
        cache: dict = {}

        def evaluate(x):
            """(c, m_f, J, grad m_f) at x, finite or ForcedStop; cached for NLopt's paired callbacks."""
            key = x.tobytes()
            if key not in cache:
                cache.clear()
                try:
                    value = self.residuals(x, run.lam0, run.terminal, tmax, free_tau_f)
                except (ValueError, RuntimeError):
                    value = None
                if value is None or not (np.all(np.isfinite(value[2])) and np.all(np.isfinite(value[0]))):
                    run.evals += 1
                    raise nlopt.ForcedStop("NaN in propagation")
                cache[key] = value
                signal = run.note(x, value[0], value[1])
                if signal == "reached":
                    raise _Reached
                if signal == "stalled":
                    raise _Stalled
            return cache[key]

        def objective(x, grad):
            run.iters += 1
            _, m_f, _, gm = evaluate(x)
            if phase == "optimal":
                if grad.size:
                    grad[:] = -gm
                return -m_f
            if grad.size:
                grad[:] = 0.0
            return 0.0

        def constraints(result, x, grad):
            c, _, J, _ = evaluate(x)
            result[:] = c
            if grad.size:
                grad[:] = J

        try:
            opt = nlopt.opt(nlopt.LD_SLSQP, len(run.x0))
            opt.set_lower_bounds(run.lower)
            opt.set_upper_bounds(run.upper)
            opt.set_min_objective(objective)
            opt.add_equality_mconstraint(constraints, np.full(len(self.con_idx), run.tolerance * 0.5))
            opt.set_maxtime(max(seconds, 1e-3))
            opt.set_maxeval(run.max_eval)
            opt.set_xtol_rel(1e-12)
            if phase == "optimal":
                opt.set_ftol_rel(1e-10)
            opt.optimize(np.clip(x_start, run.lower, run.upper))
            code = opt.last_optimize_result()
            status = {nlopt.MAXTIME_REACHED: "time_limit", nlopt.MAXEVAL_REACHED: "eval_limit"}.get(code, "converged")
        except _Reached:
            status = "converged"
        except _Stalled:
            status = "stalled"
        except nlopt.RoundoffLimited:
            status = "roundoff"
        except nlopt.ForcedStop:
            status = "nan"
        except (RuntimeError, ValueError, nlopt.exception):     # NLopt's own failures derive from none of the first two
            status = "failed"
        run.seconds += time.perf_counter() - started
        return status

    def _bad_start(self, x0, lam0, terminal) -> str | None:
        if not (np.all(np.isfinite(x0)) and np.all(np.isfinite(lam0)) and np.all(np.isfinite(terminal))):
            return "nan"
        if x0[0] <= 0:
            return "failed"
        return None


def _charge(runs, seconds: float) -> None:
    """Share `seconds` of lockstep work equally among the runs it served."""
    for run in runs:
        run.seconds += seconds / len(runs)
