"""The closed loop's rounds on table arrays (Ray-free): which rows a round added (the next batch index per level and
sampler when it began: its marks), what it gained (yield per level and sampler, novelty, hypervolume, the energy
distance to held-out ACT solutions) and whether the loop should stop."""
from __future__ import annotations

import numpy as np

from core.metrics import costate_space, hypervolume, novel_mask
from core.records import BAT, SAMPLERS, SOL
from trainer.synthetic import energy_distance


def mark_key(alpha: float, sampler_code: float) -> str:
    """The key of a (level, sampler) in batch marks."""
    return f"{alpha:.9g}/{SAMPLERS[int(sampler_code)]}"


def batch_marks(batches: np.ndarray) -> dict:
    """Next batch index per (level, sampler) of a batches table: where a round's batches begin."""
    marks: dict = {}
    for b in batches:
        key = mark_key(b[BAT["alpha"]], b[BAT["sampler"]])
        marks[key] = max(marks.get(key, 0), int(b[BAT["batch"]]) + 1)
    return marks


def in_window(table: np.ndarray, col: dict, since: dict, until: dict | None = None) -> np.ndarray:
    """Which rows of a solutions or batches table (column indices `col`) have a batch index in [since, until) of
    their (level, sampler)'s marks (a missing mark: 0; no `until`: no end)."""
    keys = [mark_key(a, s) for a, s in zip(table[:, col["alpha"]], table[:, col["sampler"]])]
    lo = np.array([since.get(k, 0) for k in keys], dtype=float)
    hi = np.array([until.get(k, 0) for k in keys], dtype=float) if until is not None else np.inf
    return (table[:, col["batch"]] >= lo) & (table[:, col["batch"]] < hi)


def samples_per_level(batches: np.ndarray, sampler: str) -> dict:
    """Samples drawn per level (key f"{alpha:.9g}") by one sampler."""
    code = SAMPLERS.index(sampler)
    out: dict = {}
    for b in batches[batches[:, BAT["sampler"]] == code]:
        key = f"{b[BAT['alpha']]:.9g}"
        out[key] = out.get(key, 0) + int(b[BAT["samples"]])
    return out


def dm_yield_pct(record: dict, levels: list[str]) -> float:
    """A round record's model solutions per model sample over the given levels, in percent."""
    dm = [record["levels"][a]["dm"] for a in levels]
    return 100 * sum(v["solutions"] for v in dm) / max(1, sum(v["samples"] for v in dm))


def round_metrics(rows: np.ndarray, batches: np.ndarray, marks: dict, levels: list[float], reference: np.ndarray,
                  distinct_fraction: float, hypervolume_reference, diversity_alpha: float) -> dict:
    """What the round that began at `marks` added to the training tables (rows, batches): yield per level and
    sampler, solutions, novelty against everything earlier, Pareto hypervolume per level, the energy distance of
    its solutions at diversity_alpha to the held-out ACT solutions `reference`."""
    new_b, new_r = in_window(batches, BAT, marks), in_window(rows, SOL, marks)
    free, ranges = costate_space(rows)
    novel = novel_mask(rows[new_r][:, free], rows[~new_r][:, free], ranges, distinct_fraction)
    per = {}
    for a in levels:
        lv = {}
        for s in ("dm", "act"):
            code = SAMPLERS.index(s)
            bm = new_b & np.isclose(batches[:, BAT["alpha"]], a) & (batches[:, BAT["sampler"]] == code)
            rm = new_r & np.isclose(rows[:, SOL["alpha"]], a) & (rows[:, SOL["sampler"]] == code)
            samples = int(batches[bm, BAT["samples"]].sum())
            if samples:
                lv[s] = {"samples": samples, "solutions": int(rm.sum()),
                         "yield_pct": 100 * float(rm.sum()) / samples}
        at = np.isclose(rows[:, SOL["alpha"]], a)
        lv["hypervolume"] = hypervolume(rows[at, SOL["tau_s"]], rows[at, SOL["dv_mps"]],
                                        hypervolume_reference) if at.any() else 0.0
        lv["solutions_total"] = int(at.sum())
        per[f"{a:g}"] = lv
    at = new_r & np.isclose(rows[:, SOL["alpha"]], diversity_alpha)
    energy = (energy_distance(rows[at][:, free] / ranges, reference[:, free] / ranges, np.random.default_rng(0))
              if at.sum() >= 2 and len(reference) >= 2 else None)
    return {"levels": per, "added": int(new_r.sum()), "training_set": len(rows),
            "novel_share": float(novel.mean()) if len(novel) else 0.0,
            "dm_yield_pct": dm_yield_pct({"levels": per}, [a for a, v in per.items() if "dm" in v]),
            "energy_distance": energy, "marks": marks}


def stop_reason(r: int, now: dict, before: dict | None, min_novel_share: float, min_yield_ratio: float) -> str | None:
    """Why the loop stops after round r (its record `now`, round r-1's `before`), or None."""
    if now["novel_share"] < min_novel_share:
        return f"round {r}: novel share {now['novel_share']:.2f} < {min_novel_share}"
    # over the levels both rounds sampled: a round at other levels (a new level alone, say, once the rest
    # reached the target) has another yield for that reason alone
    common = [a for a, lv in now["levels"].items()
              if "dm" in lv and "dm" in (before or {}).get("levels", {}).get(a, {})]
    if common:
        y_now, y_before = (dm_yield_pct(rec, common) for rec in (now, before))
        if y_now < min_yield_ratio * y_before:
            return (f"round {r}: model yield {y_now:.2f} % < {min_yield_ratio} x round {r - 1}'s "
                    f"{y_before:.2f} % at alpha {', '.join(common)}")
    return None
