"""The solution CSV shared by `lowthrust screen`, `search` and `export`: one row per solution, lambda at t0,
the terminal point used, m_f in kg; extra columns may follow the fixed header."""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from core.records import HEADER


def write_csv(path: str | Path, rows: np.ndarray, extra: dict[str, np.ndarray] | None = None) -> None:
    extra = extra or {}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(list(HEADER) + list(extra))
        for i, row in enumerate(rows):
            w.writerow([repr(float(v)) for v in row] + [extra[k][i] for k in extra])


def read_csv(path: str | Path) -> tuple[np.ndarray, dict[str, list[str]]]:
    """Rows in HEADER order and any extra columns as strings; a missing column is an error naming it."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        missing = [c for c in HEADER if c not in (reader.fieldnames or [])]
        if missing:
            raise ValueError(f"{path}: missing columns: {', '.join(missing)}")
        records = list(reader)
    try:
        rows = np.array([[float(r[c]) for c in HEADER] for r in records]).reshape(-1, len(HEADER))
    except ValueError as exc:
        raise ValueError(f"{path}: non-numeric value ({exc})") from None
    extras = {c: [r[c] for r in records] for c in (reader.fieldnames or []) if c not in HEADER}
    return rows, extras
