"""The Levenberg-Marquardt feasible phase of the local solve: damped Gauss-Newton steps on the terminal residuals in
variables scaled by the Jacobian's column norms (More's scaling; the damping starts at LM_DAMPING_START |c|^2, then
Nielsen's rule), the Jacobian carried by Broyden's rank-one updates along every step, accepted or not, and
recomputed only where LM_SECANT_RETRIES + 1 steps in a row from an updated one fail. The runs of a batch step in
lockstep: one step of each live run, then all their trial points propagated together."""
from __future__ import annotations

import math
import time

import numpy as np

from .shooting import ShootingMap
from .solve_run import SolveRun, charge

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


def levenberg_marquardt(shoot: ShootingMap, runs: list[SolveRun], tmax: float, free_tau_f: bool,
                        fixed_tau_s: bool = False, secant_retries: int = LM_SECANT_RETRIES,
                        shared_jacobians: int = 1) -> None:
    """Damped Gauss-Newton on c(x) for every run in lockstep (one step of each live run, then one batched
    propagation of all their trial points); sets each run's status: converged (the stop), stalled,
    eval_limit, time_limit, nan (at a Jacobian), failed, or stuck (no step reduces the residual even with the
    exact Jacobian: SLSQP takes over). secant_retries: rejected steps in a row from an updated Jacobian before the
    exact one; shared_jacobians: one exact initial Jacobian per this many runs, the others from the nearest one's."""
    if not runs:
        return
    n, m = len(runs[0].x0), len(shoot.con_idx)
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
        for q, (i, value) in enumerate(zip(ask, shoot.residuals_many(X[ask], [runs[i] for i in ask], tmax,
                                                                     free_tau_f))):
            if value is None:
                runs[i].evals += 1
                end(i, "nan")
                continue
            J[i], got[q] = value[2], True
            if booked(i, X[i], value[0], value[1]):
                C[i], exact[i], need[i] = value[0], True, False
        return got

    if shared_jacobians > 1 and A > 1:
        # One exact Jacobian per `shared_jacobians` starts (anchors); the others start from their nearest
        # anchor's (in the decision variables scaled by their spread over the batch; the model's samples at GTO
        # 0.5 / 0.8: 2.7 / 4.1 % from their own in the median at one in 4), flagged as an update, so that a
        # step it misleads brings the exact one as after any Broyden update; their residuals from one plain
        # propagation (0.1 against 1.0 ms per lane).
        first = np.arange(0, A, shared_jacobians)
        anchors = first[exact_at(first)]
        others = np.setdiff1d(np.arange(A), first)
        if len(anchors) and len(others):
            spread = X[:, free].std(axis=0)
            z = X[:, free] / np.where(spread > 0, spread, 1.0)
            nearest = anchors[np.argmin(((z[others, None, :] - z[None, anchors, :]) ** 2).sum(axis=2), axis=1)]
            c0, m0, ok = shoot.values_many(X[others], [runs[i] for i in others], tmax, free_tau_f)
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
        charge([runs[i] for i in a], time.perf_counter() - t0)
        a, trial, step, predicted, c2 = a[~bad], trial[~bad], step[~bad], predicted[~bad], c2[~bad]
        if not len(a):
            continue
        c_trial, m_trial, measured = shoot.values_many(trial, [runs[i] for i in a], tmax, free_tau_f)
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
        retry = go & ~accept & ~exact[a] & (misled[a] < secant_retries) & measured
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
        charge([runs[i] for i in a], time.perf_counter() - t0)
