"""Progress of long commands: a bar redrawn in place (with rate and ETA) when the stream is a terminal, plain
lines with the share done and the ETA otherwise (at most one per LINE_EVERY_S, and the last), so that
`ray job logs --follow` and log files stay readable."""
from __future__ import annotations

import shutil
import time

_started: dict[tuple[int, str], tuple[float, float]] = {}     # (stream, task): (time, done) at its first update
_printed: dict[tuple[int, str], float] = {}                  # (stream, task): when its last plain line went out
BAR = 24
LINE_EVERY_S = 2.0          # plain lines: the first, then at most one per this many seconds, and the last


def _duration(s: float | None) -> str:
    if s is None:
        return "?"
    return f"{s:.0f} s" if s < 90 else f"{s / 60:.1f} min" if s < 5400 else f"{s / 3600:.1f} h"


def report(stream, task: str, done: float, total: float, text: str, unit: str = "") -> None:
    """One update of task (done of total units); text says what just happened. stream None: silent."""
    if stream is None:
        return
    now = time.monotonic()
    key = (id(stream), task)
    t0, d0 = _started.setdefault(key, (now, done))
    rate = (done - d0) / (now - t0) if now > t0 and done > d0 else None
    eta = (total - done) / rate if rate else None
    frac = min(1.0, done / total) if total else 1.0
    finished = done >= total
    if finished:
        _started.pop(key, None)
    if getattr(stream, "isatty", lambda: False)():
        fill = round(BAR * frac)
        speed = f" {rate:.3g}{unit}/s" if rate else ""
        line = (f"{task} [{'#' * fill}{'.' * (BAR - fill)}] {100 * frac:3.0f}% {done:g}/{total:g}{unit}{speed} "
                f"ETA {_duration(0.0 if finished else eta)}  {text}")
        stream.write("\r" + line[:shutil.get_terminal_size().columns - 1] + "\x1b[K" + ("\n" if finished else ""))
        stream.flush()
    elif finished or now - _printed.get(key, -LINE_EVERY_S) >= LINE_EVERY_S:
        _printed[key] = now
        print(f"{text}  [{task}: {100 * frac:.0f}%, ETA {_duration(0.0 if finished else eta)}]", file=stream,
              flush=True)
    if finished:
        _printed.pop(key, None)
