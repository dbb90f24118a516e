"""An SLSQP phase of the local solve (NLopt LD_SLSQP): feasible (a zero objective under the terminal constraints,
the paper's, ended at the first point inside them or by the stall rule) or optimal (maximise m_f under them)."""
from __future__ import annotations

import time

import nlopt
import numpy as np

from .shooting import ShootingMap
from .solve_run import SolveRun


class _Reached(Exception):
    """Raised from inside NLopt's callbacks to end the feasible phase at the first feasible point."""


class _Stalled(Exception):
    """Raised from inside NLopt's callbacks to end a feasible phase that stopped making progress."""


def slsqp(shoot: ShootingMap, run: SolveRun, phase: str, x_start: np.ndarray, seconds: float, tmax: float,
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
                value = shoot.residuals(x, run.lam0, run.terminal, tmax, free_tau_f)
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
        opt.add_equality_mconstraint(constraints, np.full(len(shoot.con_idx), run.tolerance * 0.5))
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
