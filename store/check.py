"""Integrity of a store: every committed row of every solution table, read and validated (`lowthrust check`).

A table (solutions or batches) is damaged where a chunk holding committed rows is missing (Zarr would read fill
values for it), cannot be read (a truncated or corrupt chunk: its codec fails), or committed rows hold fill
values (NaN) in the columns every row has (the batch id, the counts). Across the tables: a batch id committed
twice, and solution rows whose batch is not in the batches table or not where the commit order puts them (each
batch's `feasible` rows follow the rows of the batches committed before it).

Repair moves the committed counts back to the end of the longest intact prefix of batches (with exactly their
solution rows) and trims the arrays to it, as a writer reopening the store would; nothing committed before the
first damage is touched, and a rerun of the same run config redoes the batches that were dropped.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
import zarr

from core.records import BAT, BATCH_COLUMNS, SOL, batch_key

from .damage import Damage, table_damage
from .errors import StoreError
from .table import Table
from .zarr_store import SolutionStore


@dataclass
class GroupCheck:
    path: str                           # the solution store's path inside the store ("" for the root)
    committed: tuple[int, int]          # (solutions, batches)
    damage: list[Damage] = field(default_factory=list)
    intact: tuple[int, int] = (0, 0)    # (solutions, batches) of the longest intact batch prefix

    @property
    def name(self) -> str:
        return self.path or "."


@dataclass
class StoreCheck:
    url: str
    groups: list[GroupCheck]
    unusable: str | None = None

    @property
    def exit_code(self) -> int:
        return 2 if self.unusable else (1 if any(g.damage for g in self.groups) else 0)

    def summary(self) -> str:
        if self.unusable:
            return f"store {self.url}: unusable: {self.unusable}"
        rows = sum(g.committed[0] for g in self.groups)
        batches = sum(g.committed[1] for g in self.groups)
        damaged = [g for g in self.groups if g.damage]
        if not damaged:
            return (f"store {self.url}: clean ({len(self.groups)} table group(s), {rows} solution rows, "
                    f"{batches} batches)")
        first = damaged[0]
        more = sum(len(g.damage) for g in damaged) - 1
        return (f"store {self.url}: damaged: {first.name}/{first.damage[0]}"
                + (f" (+{more} more)" if more else "")
                + f"; intact: {first.intact[1]} of {first.committed[1]} batches"
                + ("" if len(damaged) == 1 else f"; {len(damaged)} damaged groups"))


def check_group(group: zarr.Group, path: str) -> GroupCheck:
    c = group.attrs["committed"]
    n_sol, n_bat = int(c["solutions"]), int(c["batches"])
    out = GroupCheck(path, (n_sol, n_bat))
    bat_damage, batches = table_damage(group["batches"], n_bat, "batches")
    sol_damage, solutions = table_damage(group["solutions"], n_sol, "solutions")
    out.damage += bat_damage + sol_damage
    first_bad_batch = min([d.row for d in bat_damage], default=n_bat)
    first_bad_sol = min([d.row for d in sol_damage], default=n_sol)
    if batches is None and first_bad_batch:
        batches = Table(group["batches"]).read(first_bad_batch)
    if batches is None:
        batches = np.zeros((0, len(BATCH_COLUMNS)))
    ids = [batch_key(r[BAT["alpha"]], r[BAT["sampler"]], r[BAT["batch"]]) for r in batches]
    seen: dict = {}
    for i, key in enumerate(ids):
        if key in seen:
            out.damage.append(Damage("batches", i, f"batch id (alpha {key[0]:g}, sampler {key[1]}, batch "
                                                   f"{key[2]}) committed twice (rows {seen[key]} and {i})"))
            first_bad_batch = min(first_bad_batch, i)
            break
        seen[key] = i
    negative = np.flatnonzero((batches[:first_bad_batch, BAT["samples"]] < 0)
                              | (batches[:first_bad_batch, BAT["feasible"]] < 0))
    if len(negative):
        i = int(negative[0])
        out.damage.append(Damage("batches", i, f"batch row {i}: {batches[i, BAT['samples']]:g} samples, "
                                               f"{batches[i, BAT['feasible']]:g} solutions (negative counts)"))
        first_bad_batch = i
    counts = batches[:first_bad_batch, BAT["feasible"]].astype(int)
    offsets = np.r_[0, np.cumsum(counts)]
    if solutions is not None or first_bad_sol:
        sol = solutions if solutions is not None else Table(group["solutions"]).read(first_bad_sol)
        m = min(len(sol), int(offsets[-1]))
        expected = np.repeat(np.arange(len(counts)), counts)[:m]
        got = sol[:m]
        own = np.array([ids[j] for j in expected]) if m else np.zeros((0, 3))
        wrong = np.flatnonzero((np.abs(np.round(got[:, SOL["alpha"]], 9) - own[:, 0]) > 0)
                               | (got[:, SOL["sampler"]] != own[:, 1]) | (got[:, SOL["batch"]] != own[:, 2]))
        known = set(ids)
        orphan = [i for i, r in enumerate(sol) if batch_key(r[SOL["alpha"]], r[SOL["sampler"]], r[SOL["batch"]])
                  not in known]
        if orphan:
            out.damage.append(Damage("solutions", orphan[0], f"{len(orphan)} row(s) of batches not in the "
                                                             f"batches table, from row {orphan[0]}"))
        elif len(wrong):
            out.damage.append(Damage("solutions", int(wrong[0]), f"rows out of commit order from row "
                                                                f"{int(wrong[0])}"))
        first_bad_sol = min([first_bad_sol, int(wrong[0]) if len(wrong) else n_sol] + orphan[:1])
    if not out.damage and int(offsets[-1]) != n_sol:
        out.damage.append(Damage("solutions", min(n_sol, int(offsets[-1])),
                                 f"{n_sol} rows committed, the batches account for {int(offsets[-1])}"))
        first_bad_sol = min(first_bad_sol, int(offsets[-1]))
    k = int(np.searchsorted(offsets, first_bad_sol, side="right")) - 1 if out.damage else len(counts)
    k = max(0, min(k, len(counts)))
    out.intact = (int(offsets[k]), k)
    return out


def solution_groups(root: zarr.Group, prefix: str = ""):
    """(path, group) of every solution store inside root, root included."""
    if "committed" in root.attrs and "schema_version" in root.attrs:
        yield prefix, root
    with warnings.catch_warnings():         # folders that are no Zarr nodes (a campaign's checkpoints)
        warnings.simplefilter("ignore")
        subs = sorted(root.groups())
    for name, sub in subs:
        yield from solution_groups(sub, f"{prefix}/{name}" if prefix else name)


def check_store(url: str) -> StoreCheck:
    try:
        root = zarr.open_group(url, mode="r")
    except (FileNotFoundError, zarr.errors.GroupNotFoundError):
        return StoreCheck(url, [], "not found")
    except Exception as exc:                        # noqa: BLE001 - unreadable metadata: the store is unusable
        return StoreCheck(url, [], f"cannot be opened ({type(exc).__name__}: {str(exc)[:100]})")
    groups = []
    try:
        for path, group in solution_groups(root):
            try:
                SolutionStore.open_group(group, f"{url}/{path}" if path else url)
                if "solutions" not in group or "batches" not in group:
                    raise StoreError(f"store {url}/{path}: tables missing")
            except StoreError as exc:
                return StoreCheck(url, groups, str(exc).split(": ", 1)[-1] + (f" ({path})" if path else ""))
            groups.append(check_group(group, path))
    except Exception as exc:                        # noqa: BLE001 - a group's metadata itself unreadable
        return StoreCheck(url, groups, f"metadata unreadable ({type(exc).__name__}: {str(exc)[:100]})")
    if not groups:
        return StoreCheck(url, [], "no lowthrust solution tables in it")
    return StoreCheck(url, groups)


def repair_store(url: str, result: StoreCheck) -> list[str]:
    """Move every damaged group's committed counts back to its intact prefix and trim its arrays there; returns
    one line per group changed. The caller holds the store's lease."""
    lines = []
    for g in result.groups:
        if not g.damage:
            continue
        group = zarr.open_group(url, mode="r+", path=g.path or None)
        sols, bats = g.intact
        group.attrs["committed"] = {"solutions": sols, "batches": bats}
        for name, n in (("solutions", sols), ("batches", bats)):
            Table(group[name]).resize(n)
        lines.append(f"{g.name}: committed {g.committed[1]} -> {bats} batches, {g.committed[0]} -> {sols} "
                     f"solution rows")
    return lines
