"""One start's local solve as the solvers share it: its box, the best point seen, its counts, the feasible phase's
stop and stall rules, and the seconds charged to it; and the result a solve returns."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from core.records import STATUSES

SOLVE_STATUSES = STATUSES[1:]   # a solve's outcomes: every record status but "screened"
STALL_FACTOR = 0.9           # the least violation must fall below this share of its value W evaluations earlier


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


class SolveRun:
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


def charge(runs, seconds: float) -> None:
    """Share `seconds` of lockstep work equally among the runs it served."""
    for run in runs:
        run.seconds += seconds / len(runs)
