"""One writer per store, enforced: a lease file (`lease.json` at the store's root) naming the run that writes the
store (command, host, process, a random token) with a heartbeat. A second run on the same store is refused with
a message naming the holder, or waits for it (wait_s); a lease whose holder is gone (same host, process not
alive) or whose heartbeat is older than stale_after_s is taken over.

Guarantees per backend:
- local path: the lease is created with an exclusive link (atomic on POSIX), so of two runs racing for a free
  store exactly one gets it; taking over a stale lease removes it and links a new one, and the taker re-reads it
  after SETTLE_S, so that of two takers racing over the same stale lease only one keeps it;
- fsspec URL (s3://, gs://, memory://, ...): object stores have no exclusive create through fsspec, so the lease
  is written and read back after SETTLE_S (the last writer wins, and the loser sees it and stops): two runs
  started within SETTLE_S of each other on the same store may both start; leases are a convention the
  project's writers keep, not a lock the backend enforces.
"""
from __future__ import annotations

import json
import os
import secrets
import signal
import socket
import sys
import threading
import time
from dataclasses import asdict, dataclass

import fsspec
from fsspec.implementations.local import LocalFileSystem

from .errors import StoreError

NAME = "lease.json"
SETTLE_S = 0.5                # a new lease is read back after this long (the race window of two takers)
RENEW_S = 10.0                # heartbeat period
STALE_AFTER_S = 120.0         # a lease from another host with no heartbeat for this long is taken over


class LeaseError(StoreError):
    """The store is written by another run (the message names it), or this run lost its lease."""


@dataclass(frozen=True)
class Lease:
    url: str
    token: str
    command: str
    host: str
    pid: int
    acquired: float
    heartbeat: float


def _location(url: str) -> tuple[fsspec.AbstractFileSystem, str, bool]:
    fs, path = fsspec.core.url_to_fs(url)
    return fs, f"{path.rstrip('/')}/{NAME}", isinstance(fs, LocalFileSystem)


def read_lease(url: str) -> dict | None:
    """The lease record at url, or None if the store has none."""
    fs, path, _ = _location(url)
    try:
        # one whole-object GET: a file handle's ranged read is conditional on the ETag seen when it opened, and
        # the holder's heartbeat rewrites the lease in between (s3fs FileExpired in a second run's check)
        return json.loads(fs.cat_file(path))
    except FileNotFoundError:
        return None
    except (json.JSONDecodeError, UnicodeDecodeError):
        return {"token": "?", "command": "unreadable lease", "host": "?", "pid": -1, "heartbeat": 0.0}


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:                   # a process of another user: alive
        return True
    return True


def why_free(rec: dict, stale_after_s: float, now: float | None = None) -> str | None:
    """Why the lease rec no longer holds the store (None: it still does)."""
    now = time.time() if now is None else now
    if rec.get("host") == socket.gethostname() and not _alive(int(rec.get("pid", -1))):
        return f"its process {rec.get('pid')} on this host is gone"
    age = now - float(rec.get("heartbeat", 0.0))
    if age > stale_after_s:
        return f"its last heartbeat was {age:.0f} s ago (stale after {stale_after_s:g} s)"
    return None


def _describe(rec: dict) -> str:
    age = time.time() - float(rec.get("heartbeat", 0.0))
    return (f"{rec.get('command', '?')} (host {rec.get('host')}, pid {rec.get('pid')}, heartbeat {age:.0f} s "
            f"ago)")


def _write(fs, path: str, local: bool, record: dict, exclusive: bool) -> bool:
    """Write record at path; exclusive: only if there is none (local: atomic; else best effort)."""
    text = json.dumps(record)
    if local:
        os.makedirs(os.path.dirname(path), exist_ok=True)
        tmp = f"{path}.{record['token']}"
        with open(tmp, "w") as f:
            f.write(text)
        try:
            if exclusive:
                os.link(tmp, path)
            else:
                os.replace(tmp, path)
                return True
        except FileExistsError:
            return False
        finally:
            if os.path.exists(tmp):
                os.remove(tmp)
        return True
    if exclusive and fs.exists(path):
        return False
    with fs.open(path, "w") as f:
        f.write(text)
    return True


def acquire(url: str, command: str | None = None, stale_after_s: float = STALE_AFTER_S, wait_s: float = 0.0,
            poll_s: float = 2.0) -> Lease:
    """Take the store's lease for this process, or raise LeaseError naming the run that holds it (after waiting
    up to wait_s for it to finish or go stale)."""
    fs, path, local = _location(url)
    now = time.time()
    lease = Lease(url, secrets.token_hex(8), command or " ".join(["lowthrust", *sys.argv[1:]]),
                  socket.gethostname(), os.getpid(), now, now)
    deadline = now + wait_s
    while True:
        rec = read_lease(url)
        if rec is not None and why_free(rec, stale_after_s) is not None:
            try:
                os.remove(path) if local else fs.rm_file(path)
            except FileNotFoundError:
                pass
            rec = None
        if rec is None and _write(fs, path, local, asdict(lease), exclusive=True):
            time.sleep(SETTLE_S)
            mine = read_lease(url)
            if mine is not None and mine.get("token") == lease.token:
                return lease
            rec = mine
        if rec is not None and time.time() >= deadline:
            raise LeaseError(f"store {url}: written by another run: {_describe(rec)}; wait for it to finish "
                             f"(--wait-for-lease SECONDS) or stop it; a lease is taken over once its process on "
                             f"this host is gone or its heartbeat is older than {stale_after_s:g} s")
        time.sleep(poll_s if rec is not None else 0.05)


def heartbeat(lease: Lease) -> Lease:
    """Renew the lease; LeaseError if another run holds it now."""
    fs, path, local = _location(lease.url)
    rec = read_lease(lease.url)
    if rec is None or rec.get("token") != lease.token:
        raise LeaseError(f"store {lease.url}: this run lost its lease to "
                         f"{_describe(rec) if rec else 'nobody (the lease file was removed)'}")
    renewed = Lease(**{**asdict(lease), "heartbeat": time.time()})
    _write(fs, path, local, asdict(renewed), exclusive=False)
    return renewed


def release(lease: Lease) -> None:
    """Give the lease back (only if it is still this run's). A store that cannot be written or reached any more
    (read-only, full, its server gone) keeps it: the run's error is what the user needs, and a dead holder's
    lease is taken over anyway."""
    fs, path, _ = _location(lease.url)
    try:
        rec = read_lease(lease.url)
        if rec is not None and rec.get("token") == lease.token:
            fs.rm(path)
    except Exception:                     # noqa: BLE001 - any backend's error (botocore's are not OSErrors)
        pass


def _interrupt_main(signum, frame):
    raise KeyboardInterrupt


class Held:
    """The lease of a store for the duration of a `with` block, renewed every renew_s by a daemon thread. A lost
    lease interrupts the main thread (interrupt=True) and is raised as LeaseError on leaving the block."""

    def __init__(self, url: str, stale_after_s: float = STALE_AFTER_S, wait_s: float = 0.0,
                 renew_s: float = RENEW_S, interrupt: bool = True):
        self.url, self.stale_after_s, self.wait_s, self.renew_s = url, stale_after_s, wait_s, renew_s
        self.interrupt = interrupt
        self.lease: Lease | None = None
        self.lost: LeaseError | None = None
        self._stop = threading.Event()

    def __enter__(self) -> Held:
        self.lease = acquire(self.url, stale_after_s=self.stale_after_s, wait_s=self.wait_s)
        # The interrupt comes as SIGUSR1 raising KeyboardInterrupt, not as SIGINT: a run started in the
        # background (`cmd &`, nohup) inherits SIGINT ignored and would go on writing for minutes.
        self._previous = None
        if self.interrupt and threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGUSR1, _interrupt_main)
        self._thread = threading.Thread(target=self._renew, name="store-lease", daemon=True)
        self._thread.start()
        return self

    def _renew(self) -> None:
        while not self._stop.wait(self.renew_s):
            try:
                self.lease = heartbeat(self.lease)
            except LeaseError as exc:         # another run writes the store now: stop this one
                self.lost = exc
                if self.interrupt:                # a real signal: it also wakes a blocking wait
                    os.kill(os.getpid(), signal.SIGINT if self._previous is None else signal.SIGUSR1)
                return
            except Exception:             # noqa: BLE001 - a storage error of any backend: the next renewal
                continue                  # tries again (the writer's own error stops the run if it persists)

    def check(self) -> None:
        if self.lost is not None:
            raise self.lost

    def __exit__(self, exc_type, exc, tb) -> None:
        self._stop.set()
        self._thread.join(timeout=self.renew_s + 5)
        if self._previous is not None:
            signal.signal(signal.SIGUSR1, self._previous)
        if self.lost is None:
            release(self.lease)
        elif exc_type is None or exc_type is KeyboardInterrupt:
            raise self.lost from None
