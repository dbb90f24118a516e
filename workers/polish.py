"""Polishing front candidates: each solution row (the solution CSV's columns) solved again in optimal mode at its
own shooting time tau_s (the fixed-time problem; tau_f free along the target), so that a point of the Pareto
front of dv against tau_s is the locally most massive transfer at its flight time. Optimal mode keeps the best
feasible point it meets, so a polished row is never worse than its start; one that fails keeps its start."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.config import Section
from core.records import HDR, HEADER, record_rows

from .search import Searcher, SolveSettings


@dataclass(frozen=True)
class PolishSettings:
    layers: int              # Pareto layers of a method's solutions that are polished (1: its front alone)
    max_candidates: int      # at most this many per method and level, spread over the layers' tau_s range
    time_limit_s: float      # per solve


def load_polish(section: Section) -> PolishSettings:
    """A `polish` section (a front's, an evaluation's): layers, max_candidates, time_limit_s."""
    return PolishSettings(section.integer("layers", 1, 1000), section.integer("max_candidates", 1, 10**5),
                          section.number("time_limit_s", 0.0, 3600.0, lo_open=True))


def polish_settings(tolerance: float, time_limit_s: float) -> SolveSettings:
    return SolveSettings("optimal", tolerance, time_limit_s, free_tau_f=True, fixed_tau_s=True)


def polish_rows(searcher: Searcher, rows: np.ndarray, alpha: float, time_limit_s: float) -> tuple[np.ndarray,
                                                                                                  np.ndarray]:
    """(rows, polished mask): each row (HEADER columns) replaced by its optimal-mode solve where that converged
    at a dv no higher than the row's; polished: the solve reached a local optimum (NLopt's verdict, re-checked
    feasible by the solver)."""
    rows = np.atleast_2d(np.asarray(rows, dtype=float))
    if not len(rows):
        return rows.copy(), np.zeros(0, dtype=bool)
    problem = searcher.scenario.problem
    starts = np.column_stack([rows[:, HDR["lr1"]:HDR["lm"] + 1], rows[:, HDR["tau_s"]], rows[:, HDR["tau_f"]],
                              rows[:, HDR["rf1"]:HDR["vf3"] + 1]])
    rec = searcher.continue_from(starts, alpha, polish_settings(problem.feasibility_tolerance, time_limit_s))
    polished = record_rows(rec, problem.m0_kg)
    better = (rec["status"] == "converged") & (polished[:, HDR["dv_mps"]] <= rows[:, HDR["dv_mps"]])
    out = rows[:, :len(HEADER)].copy()
    out[better] = polished[better]
    return out, better & rec["optimal"]
