"""One writer per directory: an exclusive `fcntl.flock` on `<dir>/.exorun.lock`.

A run directory and a participant store are each written by one process at a time. The
lock is held for as long as the writer runs and released by the kernel when the process
dies (SIGKILL included), so a crashed session never leaves a stale lock behind. The file
records who holds it (pid, host, start time, command) so a refused second writer can say so.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import socket
import sys
from datetime import UTC, datetime
from pathlib import Path
from types import TracebackType
from typing import Any

from exorun.errors import ExorunError

LOCK_NAME = ".exorun.lock"


class LockHeld(ExorunError):
    """Another process is writing this directory."""


class DirLock:
    """`with DirLock(path, "run directory"):` — or `acquire()` / `release()`."""

    def __init__(self, directory: str | Path, what: str):
        self.dir = Path(directory)
        self.what = what
        self.path = self.dir / LOCK_NAME
        self._fh: Any = None

    @property
    def held(self) -> bool:
        return self._fh is not None

    def acquire(self) -> DirLock:
        """Take the lock or raise LockHeld naming the holder; never waits."""
        if self._fh is not None:
            return self
        self.dir.mkdir(parents=True, exist_ok=True)
        fh = open(self.path, "a+", encoding="utf-8")  # noqa: SIM115 - held until release()
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            holder = describe_holder(fh.read())
            fh.close()
            raise LockHeld(
                f"the {self.what} {self.dir} is in use by another exorun process ({holder}). "
                "Wait for it to finish, or stop it; exorun writes nothing here while it runs."
            ) from None
        except BaseException:
            fh.close()
            raise
        fh.seek(0)
        fh.truncate()
        fh.write(json.dumps(holder_info()))
        fh.flush()
        self._fh = fh
        return self

    def release(self) -> None:
        if self._fh is None:
            return
        with contextlib.suppress(OSError):  # a full disk must not keep the lock
            fcntl.flock(self._fh, fcntl.LOCK_UN)
        with contextlib.suppress(OSError):
            self._fh.close()
        self._fh = None

    def __enter__(self) -> DirLock:
        return self.acquire()

    def __exit__(self, t: type[BaseException] | None, e: BaseException | None, tb: TracebackType | None) -> None:
        self.release()


def holder_info() -> dict[str, Any]:
    return {
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "started": datetime.now(UTC).isoformat(timespec="seconds"),
        "command": " ".join(os.path.basename(a) if i == 0 else a for i, a in enumerate(sys.argv))[:200],
    }


def is_locked(directory: str | Path) -> bool:
    """True while another process holds the directory's lock (a probe that never blocks)."""
    path = Path(directory) / LOCK_NAME
    if not path.exists():
        return False
    with open(path, "a+", encoding="utf-8") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        fcntl.flock(fh, fcntl.LOCK_UN)
    return False


def describe_holder(text: str) -> str:
    """Who holds a lock, from its file's text (what `holder_info` wrote)."""
    try:
        info = json.loads(text)
        return f"pid {info['pid']} on {info['host']}, started {info['started']}: {info.get('command', '?')}"
    except (ValueError, KeyError, TypeError):
        return "holder unknown"
