"""CCSDS Orbit Ephemeris Message (OEM, CCSDS 502.0-B-3) in KVN text: the exchange format GMAT, STK and FreeFlyer
read. One file per trajectory, one segment per arc (thrust or coast), so that no reader interpolates across a
switch of the throttle, where the acceleration jumps. States are given by the caller in km and km/s."""
from __future__ import annotations

import datetime as dt
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class Segment:
    """One arc: its epochs as seconds after the message's epoch (increasing), states (n, 6) [km, km/s] and
    comment lines (what the arc is)."""
    seconds: np.ndarray
    states: np.ndarray
    comments: tuple[str, ...] = ()


def epoch_text(epoch: dt.datetime, seconds: float) -> str:
    """ISO epoch with microseconds (the precision OEM readers keep)."""
    return (epoch + dt.timedelta(seconds=float(seconds))).strftime("%Y-%m-%dT%H:%M:%S.%f")


def write_oem(path: str | Path, object_name: str, center: str, frame: str, epoch: dt.datetime,
              segments: list[Segment], header_comments: tuple[str, ...] = (), time_system: str = "TDB",
              originator: str = "lowthrust") -> Path:
    """Write the segments as one OEM (version 2.0); Lagrange interpolation of degree 7 is declared."""
    lines = ["CCSDS_OEM_VERS = 2.0", *(f"COMMENT {c}" for c in header_comments),
             f"CREATION_DATE = {dt.datetime.now(dt.UTC).strftime('%Y-%m-%dT%H:%M:%S')}",
             f"ORIGINATOR = {originator}", ""]
    for seg in segments:
        t, y = np.asarray(seg.seconds, float), np.asarray(seg.states, float)
        if len(t) < 2 or y.shape != (len(t), 6) or np.any(np.diff(t) <= 0) or not np.all(np.isfinite(y)):
            raise ValueError(f"{path}: a segment needs >= 2 increasing epochs and finite states (n, 6)")
        lines += ["META_START", f"OBJECT_NAME = {object_name}", f"OBJECT_ID = {object_name}",
                  f"CENTER_NAME = {center}", f"REF_FRAME = {frame}", f"TIME_SYSTEM = {time_system}",
                  f"START_TIME = {epoch_text(epoch, t[0])}", f"STOP_TIME = {epoch_text(epoch, t[-1])}",
                  "INTERPOLATION = LAGRANGE", f"INTERPOLATION_DEGREE = {min(7, len(t) - 1)}", "META_STOP", ""]
        lines += [f"COMMENT {c}" for c in seg.comments]
        lines += [epoch_text(epoch, s) + " " + " ".join(f"{v: .15e}" for v in row) for s, row in zip(t, y)]
        lines.append("")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines))
    return path
