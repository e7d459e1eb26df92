"""The background sync worker: one long-lived process per tracking store that logs many runs.

Importing mlflow 3 (with SQLAlchemy and Alembic) and opening its store costs ≈2.5 s of CPU a
process, more than a simulated session computes; logging one finished run from its files
costs ≈0.2 s after that. So a session with `tracking.mode=background` does not start an
interpreter for its own run: `hand_over` queues the run in the store's spool directory and
starts a worker (`exorun-sync --worker SPOOL`) only when none is alive, else wakes the live
one (`WAKE`). The worker logs every queued run through `sync_run`, then sleeps; once the queue
has been empty for `EXORUN_SYNC_IDLE_S` seconds (default 60; 0: exit as soon as it is empty,
one process per run) it exits. SIGTERM stops it after the run it is logging.

The spool (`spool_dir`) is `<db>.sync/` beside a SQLite store, else `<launch dir>/outputs/mlflow.sync/`:

    queue/<ns>-<run>.json  one per run handed over: {"run_dir", "attempts"}; removed once synced
    worker.lock            an flock the live worker holds for its whole life; it holds the pid
    lock                   an flock held for a moment: a hand-over against a worker's decision to exit
    worker.json            the worker's figures: pid, runs served, CPU seconds so far (`figures`)
    worker.log             the workers' own output (MLflow's messages)

Crash safety. A run's entry leaves the queue only after `mlflow_sync.json` is written, so a
worker killed at any point leaves its run queued: the next hand-over finds `worker.lock` free
(the kernel drops a dead holder's flock), starts a worker, and that one syncs the orphan first
(`sync_run` repairs a half-logged run in place). A run that fails is left queued for the next
worker and a run that killed `MAX_ATTEMPTS` workers is dropped from the queue; either stays
pending on disk (no `mlflow_sync.json`), which `exorun-sync DIR` logs. The session hands the
lock it took on `worker.lock` to the worker it starts (an inherited descriptor: one open file,
one lock), so no second session can start a second worker in between, and a worker exits only
under `lock` with the queue empty, so no run is queued to a worker that is leaving.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import resource
import signal
import subprocess
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from exorun.records.jsonl import write_json_atomic
from exorun.tracking.manifest import LOG, MANIFEST

IDLE_ENV = "EXORUN_SYNC_IDLE_S"
IDLE_DEFAULT_S = 60.0
# A hand-over wakes the worker with this signal, so an idle worker sleeps instead of polling. Its
# default action is to be ignored: one that reaches a worker still starting up (before it blocks
# the signal to wait for it) is harmless, and that worker looks at its queue before it waits.
# The worker runs in a session of its own, with no terminal to send it a real one.
WAKE = signal.SIGWINCH
CHECK_S = 5.0  # an idle worker looks at its queue at least this often, woken or not
MAX_ATTEMPTS = 3  # workers a run may kill (or fail in) before it is left to `exorun-sync`
QUEUE, WORKER_LOCK, MUTEX, FIGURES, WORKER_LOG = "queue", "worker.lock", "lock", "worker.json", "worker.log"
WORKER_LOG_MAX_BYTES = 1 << 20  # a worker starting over a log this long starts it afresh

# sync_run(run_dir, cost=...) -> what mlflow_sync.json says; `cost` is called just before that is written.
SyncFn = Callable[..., Mapping[str, Any]]


def spool_dir(uri: str, launch_dir: Path) -> Path:
    """Where runs for the store at `uri` are queued: one worker serves a store, whichever
    directory its sessions were launched from."""
    from exorun.tracking.mlflow_tracker import sqlite_path  # no mlflow import: plain helpers

    db = sqlite_path(uri)
    if db is not None:
        return db.with_name(db.name + ".sync")
    return launch_dir / "outputs" / "mlflow.sync"


def idle_seconds() -> float:
    try:
        return max(0.0, float(os.environ.get(IDLE_ENV, IDLE_DEFAULT_S)))
    except ValueError:
        return IDLE_DEFAULT_S


class CpuMeter:
    """CPU seconds (user + system, every thread, and waited-for children such as `git`) of this
    process since the previous `take`; the first since the process started, so a worker's
    start-up (the interpreter, mlflow's import, opening the store) is charged to its first run."""

    def __init__(self) -> None:
        self._last = 0.0

    @staticmethod
    def total() -> float:
        own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
        return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime

    def take(self) -> float:
        now = self.total()
        spent, self._last = now - self._last, now
        return spent


def note(run_dir: Path, line: str) -> None:
    """One timestamped line in the run's `mlflow_sync.log` (what happened to its sync); a run
    directory that cannot take it (gone, full disk) costs the line, never the sync."""
    stamp = datetime.now(UTC).isoformat(timespec="seconds")
    try:
        with open(run_dir / LOG, "a", encoding="utf-8") as fh:
            fh.write(f"{stamp} {line}\n")
    except OSError:
        print(f"{stamp} {run_dir}: {line}", flush=True)  # the worker's own log


# -- the session's side -------------------------------------------------------------------------


@dataclass(frozen=True)
class Handover:
    pid: int | None  # the worker that will log the run (None: its pid could not be read)
    started: bool  # True: started for this run; False: it was already running
    figures: Mapping[str, Any] = field(default_factory=dict)  # a running worker's worker.json


def hand_over(run_dir: Path, spool: Path, command: Sequence[str]) -> Handover:
    """Queue `run_dir` for the store's worker, starting `command --worker SPOOL` if none is
    alive. Costs the session two small file writes, two flocks and, at most, one `Popen`."""
    queue = spool / QUEUE
    queue.mkdir(parents=True, exist_ok=True)
    write_json_atomic(queue / f"{time.time_ns()}-{run_dir.name}.json", {"run_dir": str(run_dir), "attempts": 0})
    with _flock(spool / MUTEX):
        fd = os.open(spool / WORKER_LOCK, os.O_RDWR | os.O_CREAT, 0o600)
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:  # a worker is alive and, holding no `lock`, not leaving
                pid = _pid_in(fd)  # under `lock`, the file names the live holder
                if pid is not None:
                    with contextlib.suppress(OSError):
                        os.kill(pid, WAKE)
                return Handover(pid, started=False, figures=figures(spool))
            pid = _start_worker(spool, fd, command)
            os.ftruncate(fd, 0)
            os.pwrite(fd, str(pid).encode(), 0)
            return Handover(pid, started=True)
        finally:
            os.close(fd)  # the worker's inherited copy keeps the lock


def _start_worker(spool: Path, lock_fd: int, command: Sequence[str]) -> int:
    """The worker, detached in its own session (it outlives exorun and ignores the terminal's
    ^C), inheriting the locked `worker.lock` descriptor."""
    log_path = spool / WORKER_LOG
    with contextlib.suppress(OSError):
        if log_path.stat().st_size > WORKER_LOG_MAX_BYTES:
            log_path.unlink()
    with open(log_path, "ab") as log:
        proc = subprocess.Popen(
            [*command, "--worker", str(spool), "--lock-fd", str(lock_fd)],
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=log,
            start_new_session=True,
            close_fds=True,
            pass_fds=(lock_fd,),
        )
    return proc.pid


def _pid_in(fd: int) -> int | None:
    text = os.pread(fd, 32, 0).decode("ascii", errors="replace").strip()
    return int(text) if text.isdigit() else None


def figures(spool: Path) -> dict[str, Any]:
    """The worker's `worker.json` ({} when there is none or it cannot be read: figures only)."""
    try:
        value = json.loads((spool / FIGURES).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return value if isinstance(value, dict) else {}


def _status(run_dir: Path) -> str | None:
    """The manifest's status; None when it cannot be read (the sync says why, in the run's log)."""
    try:
        return str(json.loads((run_dir / MANIFEST).read_text(encoding="utf-8")).get("status"))
    except (OSError, ValueError, AttributeError):
        return None


@contextlib.contextmanager
def _flock(path: Path) -> Iterator[None]:
    with open(path, "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        yield  # closing the file releases it


# -- the worker ---------------------------------------------------------------------------------


class Worker:
    """`exorun-sync --worker SPOOL --lock-fd N`: log the queued runs until idle (see the module
    docstring). `sync` is `exorun.tracking.sync.sync_run` (passed in: that module hands runs
    over here, so this one cannot import it)."""

    def __init__(self, spool: Path, lock_fd: int, sync: SyncFn, idle_s: float) -> None:
        self.spool, self.queue = spool, spool / QUEUE
        self.lock_fd: int | None = lock_fd
        self.sync, self.idle_s = sync, idle_s
        self.meter = CpuMeter()
        self.served = 0
        self.failed: set[str] = set()  # entries this worker could not sync: the next one retries them
        self.started_at = datetime.now(UTC).isoformat(timespec="seconds")

    def run(self) -> int:
        """Serve until idle or SIGTERM; returns the number of runs synced."""
        # Blocked, both signals wait until asked for: a wake-up that comes while a run is being
        # logged is seen right after it, and SIGTERM stops the worker between two runs, not in one.
        # Threads started from here on (MLflow's) inherit the mask.
        waited = {WAKE, signal.SIGTERM}
        mask = signal.pthread_sigmask(signal.SIG_BLOCK, waited)
        try:
            self._write_figures("serving")
            idle_since = time.monotonic()
            while signal.SIGTERM not in signal.sigpending():
                entry = self._next()
                if entry is not None:
                    self._serve(entry)
                    idle_since = time.monotonic()
                    continue
                left = self.idle_s - (time.monotonic() - idle_since)
                if left <= 0 and self._leave_if_idle():
                    break
                got = signal.sigtimedwait(waited, min(max(left, 0.0), CHECK_S))
                if got is not None and got.si_signo == signal.SIGTERM:
                    break
            self._write_figures("exited")
        finally:
            while signal.sigtimedwait(waited, 0) is not None:  # taken, so unblocking delivers none of them
                pass
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        return self.served

    def _next(self) -> Path | None:
        try:
            names = sorted(p.name for p in os.scandir(self.queue) if p.name.endswith(".json"))
        except OSError:  # the spool is gone (its directory deleted): nothing left to serve
            return None
        return next((self.queue / n for n in names if n not in self.failed), None)

    def _leave_if_idle(self) -> bool:
        """Under `lock`: with nothing queued, give `worker.lock` up (a hand-over from now on
        starts a new worker) and say so; else stay."""
        try:
            with _flock(self.spool / MUTEX):
                if self._next() is not None:
                    return False
                if self.lock_fd is not None:
                    os.close(self.lock_fd)
                    self.lock_fd = None
                return True
        except OSError:  # the spool is gone
            return True

    def _serve(self, path: Path) -> None:
        try:
            entry = json.loads(path.read_text(encoding="utf-8"))
            run_dir, attempts = Path(entry["run_dir"]), int(entry["attempts"])
        except (OSError, ValueError, KeyError, TypeError) as exc:  # torn or foreign: not a run to sync
            print(f"dropping {path.name} from the queue: {exc}", flush=True)
            path.unlink(missing_ok=True)
            return
        if not (run_dir / MANIFEST).is_file():
            print(f"dropping {path.name} from the queue: {run_dir} has no {MANIFEST} (moved or deleted?)", flush=True)
            path.unlink(missing_ok=True)
            return
        if _status(run_dir) == "RUNNING":  # restarted (a resume) since it was queued: its end queues it again
            path.unlink(missing_ok=True)
            return
        if attempts >= MAX_ATTEMPTS:
            note(run_dir, f"sync worker: gave up after {attempts} attempts; log it with `exorun-sync {run_dir}`")
            path.unlink(missing_ok=True)
            return
        with contextlib.suppress(OSError):  # counted before the sync, so a run that kills workers is counted
            write_json_atomic(path, {**entry, "attempts": attempts + 1})
        t0 = time.monotonic()

        def cost() -> dict[str, Any]:
            return {
                "by": "worker",
                "pid": os.getpid(),
                "cpu_s": round(self.meter.take(), 4),
                "wall_s": round(time.monotonic() - t0, 4),
                "runs": self.served + 1,
            }

        try:
            done = self.sync(run_dir, cost=cost)
        except Exception as exc:  # one run's failure (any kind) must not stop the worker serving the others
            self.failed.add(path.name)
            what = " ".join(f"{type(exc).__name__}: {exc}".split())
            note(run_dir, f"sync worker (pid {os.getpid()}) failed: {what}; left for the next sync or `exorun-sync`")
            return
        self.served += 1
        sync = done.get("sync") or {}
        note(
            run_dir,
            f"synced by the sync worker (pid {os.getpid()}, run {self.served} it served): MLflow run {done['run_id']} "
            f"{done['status']}, {done['iterations']} iterations, {sync.get('cpu_s', 0):.2f} s CPU",
        )
        path.unlink(missing_ok=True)
        self._write_figures("serving")

    def _write_figures(self, state: str) -> None:
        with contextlib.suppress(OSError):
            write_json_atomic(
                self.spool / FIGURES,
                {
                    "pid": os.getpid(),
                    "state": state,
                    "started_at": self.started_at,
                    "runs": self.served,
                    "cpu_s": round(self.meter.total(), 4),
                },
            )
