"""What the progress dashboard shows, read from a store and never written to it: plain functions over a cached,
read-only view of the committed rows of every solution table in the store (a run store is one table; an
evaluation store has one per method; a campaign store has training, reference, held-out and evaluation tables).

Rates: solutions per core-minute come from the stored CPU seconds; solutions per wall minute over the last
minutes, worker last-seen times and ETAs come from what this view saw change while it was watching (the store
keeps no commit times), so on a finished store they are empty."""
from __future__ import annotations

import time
import warnings
from collections import deque
from dataclasses import dataclass, field

import numpy as np
import zarr

from core.metrics import pareto_mask
from core.records import BAT, BATCH_COLUMNS, SAMPLERS, SOL, SOLUTION_COLUMNS
from store.check import solution_groups
from store.errors import StoreError
from store.zarr_store import SolutionStore

RECENT_S = 300.0                      # the window of "solutions per minute over the last minutes"
POINTS_PER_LEVEL = 3000               # scatter points sent per level (the Pareto front is computed on all)
COSTATE_COLUMNS = [SOL[c] for c in ("lr1", "lr2", "lr3", "lv1", "lv2", "lv3", "lm")]
KEPT = [SOL["alpha"], SOL["sampler"], SOL["tau_s"], SOL["dv_mps"], *COSTATE_COLUMNS]
KEPT_NAMES = tuple(SOLUTION_COLUMNS[i] for i in KEPT)     # read by column: only their chunks


@dataclass
class Table:
    """One solution table as this view last read it: its committed batches rows, and its committed solution rows
    (only the KEPT columns) once a panel asked for them."""
    path: str
    committed: int = 0                            # committed solution rows
    batches: np.ndarray = field(default_factory=lambda: np.zeros((0, len(BATCH_COLUMNS))))
    config: dict = field(default_factory=dict)
    rows: np.ndarray = field(default_factory=lambda: np.zeros((0, len(KEPT))))


class StoreView:
    """Read-only, incrementally refreshed view of a store: a table's batches are re-read only when its committed
    counts change, and its solution rows only when a panel needs them, and then only the new ones."""

    def __init__(self, url: str):
        self.url = url.rstrip("/")
        self.tables: dict[str, Table] = {}
        self.attrs: dict = {}
        self.kind = "empty"
        self.history: deque = deque()            # (time, {(table, alpha, sampler): solutions})
        self.worker_seen: dict[tuple[str, int], tuple[int, float | None]] = {}   # (table, worker): (batches, t)
        self.refreshed = 0.0
        self.error: str | None = None

    def table_url(self, path: str) -> str:
        return f"{self.url}/{path}" if path else self.url

    def refresh(self) -> None:
        now = time.time()
        try:
            root = zarr.open_group(self.url, mode="r")
        except (FileNotFoundError, zarr.errors.GroupNotFoundError):
            self.error, self.refreshed = f"store {self.url}: not found (yet)", now
            return
        self.attrs = dict(root.attrs)
        with warnings.catch_warnings():          # folders of checkpoints are not Zarr nodes
            warnings.simplefilter("ignore", zarr.errors.ZarrUserWarning)
            paths = [path for path, _ in solution_groups(root)]
        self.kind = self.attrs.get("kind") or ("run" if "" in paths else "empty")
        self.error = None
        for path in paths:
            try:
                self._refresh_table(path)
            except StoreError as exc:
                self.error = str(exc)
        counts = {}
        for t in self.tables.values():
            for (a, s), n in _level_solutions(t.batches).items():
                counts[(t.path, a, s)] = n
            workers, per = np.unique(t.batches[:, BAT["worker"]].astype(int), return_counts=True)
            for w, n in zip(workers.tolist(), per.tolist()):
                if self.worker_seen.get((t.path, w), (-1, None))[0] != n:   # first sight: time unknown
                    self.worker_seen[(t.path, w)] = (n, now if self.history else None)
        self.history.append((now, counts))
        while len(self.history) > 2 and self.history[1][0] < now - RECENT_S:
            self.history.popleft()
        self.refreshed = now

    def _refresh_table(self, path: str) -> None:
        store = SolutionStore.open(self.table_url(path))
        c = store.committed()
        t = self.tables.setdefault(path, Table(path))
        if c.batches != len(t.batches):
            t.batches = store.batches()
            t.config = _run_config(store)
        t.committed = c.solutions

    def solutions(self, path: str) -> np.ndarray:
        """The KEPT columns of a table's committed solution rows (committed rows never change: only new ones
        are read)."""
        t = self.tables[path]
        if t.committed > len(t.rows):
            new = SolutionStore.open(self.table_url(path)).columns("solutions", KEPT_NAMES, start=len(t.rows))
            t.rows = np.concatenate([t.rows, new[:t.committed - len(t.rows)]])
        return t.rows

    def recent_rate(self, key) -> float | None:
        """Solutions per wall minute over the last RECENT_S seconds this view watched (None: not watched)."""
        if len(self.history) < 2:
            return None
        (t0, c0), (t1, c1) = self.history[0], self.history[-1]
        return 60 * (c1.get(key, 0) - c0.get(key, 0)) / (t1 - t0) if t1 > t0 else None


def _level_solutions(batches: np.ndarray) -> dict:
    """Solutions committed per (alpha, sampler): every batch's feasible count is its committed solution rows."""
    out: dict = {}
    for a, s, k in zip(np.round(batches[:, BAT["alpha"]], 9).tolist(), batches[:, BAT["sampler"]].astype(int).tolist(),
                       batches[:, BAT["feasible"]].astype(int).tolist()):
        out[(a, SAMPLERS[s])] = out.get((a, SAMPLERS[s]), 0) + k
    return out


def _run_config(store: SolutionStore) -> dict:
    """The run configs the store recorded, newest last: the per-level target and budget of each sampler."""
    runs = sorted(store.group.attrs.get("runs", {}).values(), key=lambda r: r["index"])
    return {r["config"]["run_config"]["sampler"]: r["config"]["run_config"] for r in runs
            if "run_config" in r["config"]}


# -- panels ------------------------------------------------------------------------------------------------
def levels(view: StoreView) -> list[dict]:
    """Per table, alpha and sampler: samples, screening passes, solver attempts, converged, feasible, yield,
    solutions per core-minute and per wall minute lately, progress toward the run's target and its ETA."""
    out = []
    for t in view.tables.values():
        b = t.batches
        if not len(b):
            continue
        keys = np.unique(np.c_[np.round(b[:, BAT["alpha"]], 9), b[:, BAT["sampler"]]], axis=0)
        counts = _level_solutions(b)
        for a, s in keys:
            sel = b[np.isclose(b[:, BAT["alpha"]], a) & (b[:, BAT["sampler"]] == s)]
            sampler = SAMPLERS[int(s)]
            n = counts.get((float(a), sampler), 0)
            samples, core_min = int(sel[:, BAT["samples"]].sum()), float(sel[:, BAT["cpu_s"]].sum() / 60)
            cfg = t.config.get(sampler, {})
            target, budget = cfg.get("solutions_per_level"), cfg.get("sample_budget_per_level")
            if cfg.get("level_budgets"):                  # per level (a campaign's ACT guard)
                near = np.isclose(cfg.get("alphas", []), a)
                budget = cfg["level_budgets"][int(np.argmax(near))] if near.any() else budget
            recent = view.recent_rate((t.path, float(a), sampler))
            progress = None
            if target:
                progress = min(1.0, max(n / target, samples / budget if budget else 0.0))
            eta = (60 * (target - n) / recent if target and recent and n < target and progress < 1 else None)
            out.append({"table": t.path or "(root)", "alpha": float(a), "sampler": sampler, "batches": len(sel),
                        "samples": samples, "passed": int(sel[:, BAT["passed"]].sum()),
                        "attempts": int(sel[:, BAT["attempts"]].sum()),
                        "converged": int(sel[:, BAT["converged"]].sum()),
                        "feasible": int(sel[:, BAT["feasible"]].sum()), "solutions": n,
                        "yield_pct": 100 * n / samples if samples else None, "core_min": core_min,
                        "per_core_min": n / core_min if core_min else None, "per_min_recent": recent,
                        "target": target, "sample_budget": budget, "progress": progress, "eta_s": eta})
    return out


def workers(view: StoreView, now: float | None = None) -> list[dict]:
    """Per table and worker: batches, CPU and wall seconds, when this view last saw it commit; stalled: nothing
    new for more than three of its median batch times while the view watched."""
    now = now or time.time()
    out = []
    for t in view.tables.values():
        b = t.batches
        for w in np.unique(b[:, BAT["worker"]].astype(int)).tolist():
            sel = b[b[:, BAT["worker"]] == w]
            n, seen = view.worker_seen.get((t.path, w), (len(sel), None))
            median = float(np.median(sel[:, BAT["wall_s"]]))
            watched = view.history[0][0] if view.history else now
            stalled = bool(seen is not None and seen > watched and now - seen > max(3 * median, 30.0)
                           and _running(view))
            out.append({"table": t.path or "(root)", "worker": w, "batches": int(len(sel)),
                        "cpu_s": float(sel[:, BAT["cpu_s"]].sum()), "wall_s": float(sel[:, BAT["wall_s"]].sum()),
                        "median_batch_s": median, "last_seen_s_ago": None if seen is None else now - seen,
                        "stalled": stalled})
    return out


def _running(view: StoreView) -> bool:
    """Did any table grow while the view watched?"""
    return len(view.history) >= 2 and view.history[0][1] != view.history[-1][1]


def model_locations(view: StoreView) -> list[str]:
    """Checkpoints the store names: campaign stage records, the evaluation config, the run metadata."""
    found = []
    for rec in view.attrs.get("stages", {}).values():
        if isinstance(rec, dict) and rec.get("model"):
            found.append(rec["model"])
    cfg = view.attrs.get("config", {})
    if isinstance(cfg, dict) and cfg.get("model"):
        found.append(cfg["model"])
    return list(dict.fromkeys(found))


def training(view: StoreView, extra_models: tuple[str, ...] = (), old: dict | None = None) -> list[dict]:
    """Loss and validation loss per epoch (and the 50-epoch average), epoch times and where each model is.
    old: cache of histories read from checkpoints written before histories were kept beside them."""
    from trainer.history import read_history
    old = {} if old is None else old
    out = []
    for loc in list(dict.fromkeys([*model_locations(view), *extra_models])):
        rec = read_history(loc)
        if rec is None:
            if loc not in old:
                old[loc] = _history_from_checkpoint(loc)
            rec = old[loc]
        if rec is None:
            out.append({"checkpoint": loc, "epochs_done": 0, "history": None})
            continue
        h = rec["history"]
        out.append({"checkpoint": loc, "epochs_done": rec["epoch"], "epochs": rec["epochs"],
                    "arch": rec["config"].get("arch"), "samples": rec["meta"].get("samples"),
                    "levels": rec["meta"].get("levels"), "written": rec["written"],
                    "history": {k: h[k] for k in ("train_loss", "val_loss", "val_loss_ma50", "epoch_s")},
                    "mean_epoch_s": float(np.mean(h["epoch_s"])) if h["epoch_s"] else None})
    return out


def _history_from_checkpoint(location: str) -> dict | None:
    from trainer.checkpoint import read_checkpoint
    state = read_checkpoint(location)
    if state is None:
        return None
    done = len(state["history"]["val_loss"])
    return {"history": state["history"], "meta": state["meta"], "config": state["config"], "epoch": done,
            "epochs": state.get("train", {}).get("epochs", done), "written": None}


def campaign(view: StoreView) -> dict | None:
    """The campaign's stages and its rounds table, when the store is a campaign's."""
    if view.kind != "campaign" or "training" not in view.tables:
        return None
    from .campaign_report import rounds_table
    cfg, stages = view.attrs["config"], view.attrs.get("stages", {})
    kept = view.solutions("training")
    full = np.zeros((len(kept), len(SOLUTION_COLUMNS)))
    full[:, KEPT] = kept                               # rounds_table reads the sampler column only
    header, rows = rounds_table(cfg, stages, full)
    return {"stages": {k: {"finished": v.get("finished")} for k, v in stages.items()},
            "stopped": view.attrs.get("stopped"), "header": header, "rows": rows}


def evaluation(view: StoreView) -> dict | None:
    """The evaluation tables (every method at every test level) of an evaluation store or a campaign's."""
    if view.kind == "evaluation":
        url = view.url
    elif view.kind == "campaign" and any(p.startswith("evaluation/") for p in view.tables):
        url = f"{view.url}/evaluation"
    else:
        return None
    from .evaluation import evaluation_tables
    return evaluation_tables(url)


def scatter(view: StoreView, path: str, alpha: float | None = None) -> dict:
    """Delta-v against tau_s per alpha (at most POINTS_PER_LEVEL points each, evenly spread over the rows) with
    each level's Pareto front (minimum tau_s and delta-v), from every committed row."""
    rows = view.solutions(path)
    out = {}
    for a in sorted({round(float(x), 9) for x in rows[:, 0]}):
        if alpha is not None and not np.isclose(a, alpha):
            continue
        r = rows[np.isclose(rows[:, 0], a)]
        tof, dv = r[:, 2], r[:, 3]
        pick = np.unique(np.linspace(0, len(r) - 1, min(len(r), POINTS_PER_LEVEL)).astype(int))
        front = pareto_mask(tof, dv)
        order = np.argsort(tof[front])
        out[f"{a:g}"] = {"n": int(len(r)), "tau_s": tof[pick].tolist(), "dv_mps": dv[pick].tolist(),
                         "front_tau_s": tof[front][order].tolist(), "front_dv_mps": dv[front][order].tolist()}
    return out


def costates(view: StoreView, path: str, points: int = 4000) -> dict:
    """PCA of the initial costates (each scaled by its range) of a table: the first two components of at most
    `points` rows, their alpha, and the explained variance."""
    lam = view.solutions(path)
    if len(lam) < 3:
        return {"n": int(len(lam)), "pc1": [], "pc2": [], "alpha": [], "explained": []}
    x = lam[:, 4:]
    span = np.ptp(x, axis=0)
    z = (x - x.mean(axis=0)) / np.where(span > 0, span, 1.0)
    fit = z[np.unique(np.linspace(0, len(z) - 1, min(len(z), 20000)).astype(int))]
    _, s, vt = np.linalg.svd(fit - fit.mean(axis=0), full_matrices=False)
    pick = np.unique(np.linspace(0, len(z) - 1, min(len(z), points)).astype(int))
    proj = z[pick] @ vt[:2].T
    return {"n": int(len(lam)), "pc1": proj[:, 0].tolist(), "pc2": proj[:, 1].tolist(),
            "alpha": lam[pick, 0].tolist(), "explained": (s ** 2 / np.sum(s ** 2)).tolist()}


def meta(view: StoreView) -> dict:
    """Problem, store kind and URL, the runs each table recorded (config, start) and the code version."""
    runs, problem, code = [], view.attrs.get("problem_id"), None
    for t in view.tables.values():
        try:
            store = SolutionStore.open(view.table_url(t.path))
        except StoreError:
            continue
        problem = problem or store.problem_id
        code = code or store.metadata.get("code_version")
        for run_id, r in store.group.attrs.get("runs", {}).items():
            rc = r["config"].get("run_config", {})
            runs.append({"table": t.path or "(root)", "run_id": run_id, "started": r.get("started"),
                         "sampler": rc.get("sampler"), "alphas": rc.get("alphas"), "config": rc.get("source")})
    cfg = view.attrs.get("config")
    return {"store": view.url, "kind": view.kind, "problem": problem, "code_version": code,
            "config": cfg.get("source") if isinstance(cfg, dict) else None, "tables": list(view.tables),
            "runs": runs}


def status(view: StoreView) -> dict:
    """Totals per table and overall: what scripts poll."""
    tables = {t.path or "(root)": {"solutions": t.committed, "batches": int(len(t.batches)),
                                   "samples": int(t.batches[:, BAT["samples"]].sum())}
              for t in view.tables.values()}
    return {"store": view.url, "kind": view.kind, "refreshed": view.refreshed, "error": view.error,
            "solutions": sum(v["solutions"] for v in tables.values()),
            "batches": sum(v["batches"] for v in tables.values()), "tables": tables,
            "stopped": view.attrs.get("stopped")}
