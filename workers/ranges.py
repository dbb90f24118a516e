"""Sampling ranges: the ACT box (one per thrust level of a few knots, interpolated in alpha) and the uniform
costate box (US), as a problem YAML writes them or as the pilot search finds them (`act: auto`,
`uniform: auto`). They travel with the batch specs and are written into a store's attributes."""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from core.config import ConfigError
from core.pilot_settings import PilotSettings
from core.problem import Problem

from .act import ACT_NAMES, PHI, S, act_costates
from .pilot import LevelRange
from .scenario import Scenario


@dataclass(frozen=True)
class SamplingRanges:
    alphas: tuple[float, ...]        # the knots of the ACT box (the pilot's: the levels where it found solutions)
    act_low: np.ndarray              # (knots, 6) in ACT_NAMES order
    act_high: np.ndarray
    uniform: np.ndarray              # (6, 2) bounds of lambda_r0, lambda_v0
    source: str                      # problem (written in its YAML) | pilot (found)
    s_offset: float = 0.0            # added to the sampled S column: a box written as S0 - lambda_m0 m0 / c
    pilot: tuple[dict, ...] = field(default=())   # per level searched: alpha, feasible, samples, cpu_s

    def act_box(self, alpha: float) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) of the ACT controls at alpha: a knot's own box at its level, between knots their boxes
        interpolated linearly (a fallback: the pilot searches the levels a run draws at), the end knots' beyond
        them."""
        if len(self.alphas) == 1:
            return self.act_low[0], self.act_high[0]
        interp = [(np.interp(alpha, self.alphas, lo), np.interp(alpha, self.alphas, hi))
                  for lo, hi in zip(self.act_low.T, self.act_high.T)]
        return np.array([a for a, _ in interp]), np.array([b for _, b in interp])

    @property
    def pilot_samples(self) -> int:
        return int(sum(lv["samples"] for lv in self.pilot))

    @property
    def pilot_cpu_s(self) -> float:
        return float(sum(lv["cpu_s"] for lv in self.pilot))

    def to_dict(self) -> dict:
        return {"alphas": list(self.alphas), "act_low": self.act_low.tolist(), "act_high": self.act_high.tolist(),
                "uniform": self.uniform.tolist(), "source": self.source, "s_offset": self.s_offset,
                "pilot": [dict(lv) for lv in self.pilot], "act_names": list(ACT_NAMES)}

    @staticmethod
    def from_dict(d: dict) -> "SamplingRanges":
        return SamplingRanges(tuple(d["alphas"]), np.array(d["act_low"], dtype=float),
                              np.array(d["act_high"], dtype=float), np.array(d["uniform"], dtype=float),
                              d["source"], float(d["s_offset"]), tuple(d["pilot"]))

    def table(self) -> str:
        """The ACT box at each knot, one line per control (S as S0)."""
        head = "control   " + "".join(f"alpha {a:<22g}" for a in self.alphas)
        lines = [head]
        for i, name in enumerate(ACT_NAMES):
            off = self.s_offset if i == S else 0.0
            cells = "".join(f"[{lo + off:9.4g}, {hi + off:9.4g}]  " for lo, hi in zip(self.act_low[:, i],
                                                                                    self.act_high[:, i]))
            lines.append(f"{name:<10}{cells}")
        return "\n".join(lines)


def act_controls(ranges: SamplingRanges, alpha: float, n: int, rng: np.random.Generator) -> np.ndarray:
    """n ACT controls (n, 6) uniform in the box at alpha, S as S0."""
    lo, hi = ranges.act_box(alpha)
    controls = lo + (hi - lo) * rng.random((n, len(ACT_NAMES)))
    if ranges.s_offset:
        controls[:, S] += ranges.s_offset
    return controls


def uniform_image(scenario: Scenario, ranges: SamplingRanges, settings: PilotSettings) -> np.ndarray:
    """`uniform: auto`: the image of the ACT box, padded (as the hand-written boxes): a written box's over the
    alpha range, the pilot's over the levels it searched (each box at its own level)."""
    p = scenario.problem
    rng = np.random.default_rng(0)
    alphas = ranges.alphas if ranges.source == "pilot" else np.linspace(*p.alpha_range, settings.uniform_alphas)
    lam = np.concatenate([act_costates(act_controls(ranges, a, settings.uniform_samples, rng), scenario.x0,
                                       p.tmax(a), p.c, p.mu)[:, :6] for a in alphas])
    lo, hi = lam.min(axis=0), lam.max(axis=0)
    pad = settings.uniform_pad * (hi - lo)
    return np.stack([lo - pad, hi + pad], axis=1)


def problem_ranges(scenario: Scenario) -> SamplingRanges:
    """The ranges a problem YAML writes; `uniform: auto` beside a written ACT box is its image."""
    p = scenario.problem
    if p.act_box is None:
        raise ConfigError(f"{p.source}: key 'act' is auto: the ranges come from the pilot search "
                          f"(`lowthrust ranges`, or a run's store)")
    lo = np.array([[p.act_box[k][0] for k in ACT_NAMES]])
    hi = np.array([[p.act_box[k][1] for k in ACT_NAMES]])
    # a box written as S0 - lambda_m0 m0 / c (m0 = 1, lambda_m0 = -1) is shifted after sampling, as always
    ranges = SamplingRanges((float(np.mean(p.alpha_range)),), lo, hi, np.zeros((6, 2)), "problem",
                            -1.0 / p.c if p.act_s_shifted else 0.0)
    return replace(ranges, uniform=p.uniform_box if p.uniform_box is not None
                   else uniform_image(scenario, ranges, p.pilot))


PILOT_SEED = 0              # the pilot's seeds: a problem's ranges are the same on every run and machine


def pilot_tasks(problem: Problem, alphas=None) -> list[tuple[float, int]]:
    """(alpha, seed) of each level the pilot searches: the given levels, or `levels` evenly over the alpha
    range, ends included. A level's seed depends on its alpha alone."""
    if alphas is None:
        alphas = np.linspace(*problem.alpha_range, problem.pilot.levels)
    return [(float(a), int(np.random.SeedSequence([PILOT_SEED, round(a * 1e9)]).generate_state(1)[0] // 2))
            for a in alphas]


def missing_levels(ranges: SamplingRanges | None, alphas) -> list[float]:
    """The levels among alphas the pilot has not searched yet."""
    have = () if ranges is None else [lv["alpha"] for lv in ranges.pilot]
    return [float(a) for a in alphas if not any(abs(a - h) < 1e-9 for h in have)]


def find_ranges(scenario: Scenario, run_levels, alphas=None, known: SamplingRanges | None = None) -> SamplingRanges:
    """The pilot at each level (default: the pilot's `levels`), then once more at each level that found fewer
    than `min_feasible`, starting from the other levels' ranges (interpolated; beyond them the nearest), the
    better of its two searches kept (more feasible samples); merged with the ranges known before (the levels a
    store's earlier runs searched). A second search from elsewhere helps where the prior's search settled in a
    poor basin (Europa at 0.15 found one feasible sample in 10,240 near the direct full-thrust arc). run_levels(
    tasks) runs (alpha, seed, start box or None) tasks, in parallel where it can, and returns their LevelRanges."""
    tasks = pilot_tasks(scenario.problem, alphas)
    levels = run_levels([(a, seed, None) for a, seed in tasks])
    weak = [k for k, lv in enumerate(levels) if lv.feasible < scenario.problem.pilot.min_feasible]
    starts = {}
    for k in weak:
        others = [lv for j, lv in enumerate(levels) if j != k and lv.found]
        if others or known is not None:
            starts[k] = combine_levels(scenario, others, known).act_box(levels[k].alpha)
    if starts:
        again = run_levels([(levels[k].alpha, tasks[k][1] + 1, start) for k, start in starts.items()])
        for k, lv in zip(starts, again):
            first = levels[k]
            best = lv if lv.feasible > first.feasible else first
            levels[k] = LevelRange(best.alpha, best.low, best.high, best.feasible, first.samples + lv.samples,
                                   first.cpu_s + lv.cpu_s, first.generations + lv.generations, best.controls)
    return combine_levels(scenario, levels, known)


def combine_levels(scenario: Scenario, levels: list[LevelRange], known: SamplingRanges | None = None) -> SamplingRanges:
    """The ranges of the levels the pilot searched (with those known before): a knot at each level where it
    found solutions (phi unwrapped to follow the previous knot, so that interpolation does not cross the
    circle). No level found: the thrust range never reaches the target, a config error naming it."""
    p = scenario.problem
    boxes = {} if known is None else {a: (lo, hi) for a, lo, hi in zip(known.alphas, known.act_low, known.act_high)}
    report = {} if known is None else {lv["alpha"]: lv for lv in known.pilot}
    for lv in levels:
        report[lv.alpha] = {"alpha": lv.alpha, "feasible": lv.feasible, "samples": lv.samples,
                            "cpu_s": round(lv.cpu_s, 3), "generations": lv.generations}
        if lv.found:
            boxes[lv.alpha] = (lv.low, lv.high)
    if not boxes:
        spent = sum(lv.samples for lv in levels)
        raise ConfigError(f"{p.source}: key 'thrust.alpha_range' = {list(p.alpha_range)}: the pilot search found "
                          f"no trajectory reaching the target at alpha {', '.join(f'{lv.alpha:g}' for lv in levels)} "
                          f"({spent} samples, horizon {p.tau_s_max(p.alpha_range[1]):.3g} TU at the top)")
    alphas = sorted(boxes)
    lo = np.array([boxes[a][0] for a in alphas], dtype=float)
    hi = np.array([boxes[a][1] for a in alphas], dtype=float)
    for k in range(1, len(alphas)):
        shift = 2 * np.pi * np.round(((lo[k - 1, PHI] + hi[k - 1, PHI]) - (lo[k, PHI] + hi[k, PHI])) / (4 * np.pi))
        lo[k, PHI] += shift
        hi[k, PHI] += shift
    pilot = tuple(report[a] for a in sorted(report))
    ranges = SamplingRanges(tuple(alphas), lo, hi, np.zeros((6, 2)), "pilot", 0.0, pilot)
    return replace(ranges, uniform=p.uniform_box if p.uniform_box is not None
                   else uniform_image(scenario, ranges, p.pilot))
