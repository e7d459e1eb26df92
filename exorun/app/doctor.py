"""`exorun-doctor DIR [--fix]`: check every file exorun reads back; with --fix, quarantine what is bad.

DIR is a run directory, a participant store (e.g. outputs/participants), a study or a
multirun directory: every file exorun knows under it is checked with the same strict
readers and checks a session uses (`exorun.records.jsonl`, `exorun.records.validate`).

`--fix` deletes nothing: bad lines of a JSONL file are appended (with their line number,
the reason and their exact bytes) to `<stem>.quarantine.jsonl` beside it, and the file is
rewritten atomically without them; a bad `calibration.json` is renamed to
`calibration.json.quarantine` (the next session recalibrates). Files a session never
learns from and that cannot be rebuilt from others (session.json, summary.json,
mlflow.json, questionnaire.json) are reported with how to recover them, not changed.

Exit status: 0 nothing wrong (or --fix repaired everything found); 1 problems found (or
left after --fix); 2 nothing was checked or changed: DIR holds no exorun files, or --fix
refused because a running session holds a `.exorun.lock` of a directory to fix.
"""

from __future__ import annotations

import argparse
import base64
import contextlib
import fcntl
import functools
import json
import os
import sys
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import yaml

from exorun.records.jsonl import (
    RENAMED_ON_FIX,
    Check,
    JsonlWriter,
    inspect_json,
    quarantine_path,
    scan_jsonl,
)
from exorun.records.lock import describe_holder, holder_info
from exorun.records.validate import JSON_CHECKS, JSONL_CHECKS, check_device_checkpoint
from exorun.safety import DELAY_MAX_S, MAX_RATE_HZ, MIN_RATE_HZ, SCALE_MAX_PCT

LOCK_NAME = ".exorun.lock"
SKIPPED_DIRS = {"mlruns", "mlartifacts", "audio", "figures", "__pycache__"}  # never hold exorun's own files
TORN = "torn last line (no newline: a write interrupted by a kill)"

# How to recover a whole JSON file that --fix leaves alone, by its name.
BY_HAND = {
    "session.json": "not changed by --fix: the run's records are intact, but it cannot be resumed until this "
    "file is restored (session_id, participant, framework, seed are in each line of interactions.jsonl)",
    "summary.json": "not changed by --fix: `exorun resume={dir}` rewrites it from the records",
    "mlflow.json": "not changed by --fix: exorun-sync needs it to log the run; restore its fields by hand "
    "(uri, experiment, run_name, tags, launch_dir, status); the records themselves are intact",
    "questionnaire.json": "not changed by --fix: the answers were also appended to the participant's "
    "questionnaires.jsonl",
    "study.json": "not changed by --fix: move it aside and `exorun resume={dir}` falls back to the overrides "
    "Hydra recorded in .hydra/overrides.yaml",
}


@dataclass(frozen=True)
class Finding:
    path: Path
    line: int | None
    what: str
    fix: str  # what --fix does about it, or how to recover by hand
    fixable: bool
    note: bool = False  # a torn last line: harmless, not counted as a problem

    def where(self, root: Path) -> str:
        rel = self.path.relative_to(root) if self.path.is_relative_to(root) else self.path
        return f"{rel} line {self.line}" if self.line is not None else str(rel)


def known_files(root: Path) -> Iterator[Path]:
    """Every file under root that exorun writes and reads back, in a stable order."""
    if root.is_file():
        if root.name in JSONL_CHECKS or root.name in JSON_CHECKS:
            yield root
        return
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = sorted(d for d in dirnames if d not in SKIPPED_DIRS and not d.startswith("."))
        for name in sorted(filenames):
            if name in JSONL_CHECKS or name in JSON_CHECKS:
                yield Path(dirpath) / name


def check_file(path: Path) -> list[Finding]:
    try:
        if path.name in JSONL_CHECKS:
            return _check_jsonl(path)
        return _check_json(path)
    except OSError as exc:
        return [Finding(path, None, f"cannot be read ({exc.strerror})", "check its permissions", fixable=False)]


def jsonl_check(path: Path) -> Check | None:
    """The check for one JSONL file: device.jsonl's against its own run's device (config.yaml
    beside it), so the doctor flags exactly the checkpoints that device refuses on a resume."""
    if path.name != "device.jsonl":
        return JSONL_CHECKS[path.name]
    return functools.partial(check_device_checkpoint, **_device_limits(path.parent / "config.yaml"))


# `hardware.*` keys a device checkpoint is checked against, with the ranges exorun.app.config accepts.
DEVICE_LIMITS = {
    "rate_hz": (MIN_RATE_HZ, MAX_RATE_HZ),
    "scale_max_pct": (0.0, SCALE_MAX_PCT),
    "delay_max_s": (0.0, DELAY_MAX_S),
}


def _device_limits(config: Path) -> dict[str, float]:
    """The run's own rate and envelope; a key that is missing, or a config.yaml that cannot be
    read (its own problem, reported by the resume), leaves that check at the widest any run allows."""
    try:
        hardware: Any = yaml.safe_load(config.read_text(encoding="utf-8"))["hardware"]
    except (OSError, UnicodeDecodeError, yaml.YAMLError, KeyError, TypeError):
        return {}
    if not isinstance(hardware, dict):
        return {}
    limits = {}
    for key, (lo, hi) in DEVICE_LIMITS.items():
        value = hardware.get(key)
        # Outside the range (NaN included) the run's device could never have been built: keep the widest.
        if isinstance(value, int | float) and not isinstance(value, bool) and lo < value <= hi:
            limits[key] = float(value)
    return limits


def _check_jsonl(path: Path) -> list[Finding]:
    moved = f"--fix moves it to {quarantine_path(path).name}"
    out = []
    for line in scan_jsonl(path, jsonl_check(path)):
        if line.torn:
            what = f"{TORN}, {len(line.raw)} bytes; exorun ignores it and drops it on its next write"
            out.append(Finding(path, line.number, what, moved, fixable=True, note=True))
        elif line.problem is not None:
            out.append(Finding(path, line.number, line.problem.removeprefix("is "), moved, fixable=True))
    return out


def _check_json(path: Path) -> list[Finding]:
    _, line, problem = inspect_json(path, JSON_CHECKS[path.name])
    if problem is None:
        return []
    if path.name in RENAMED_ON_FIX:
        fix = f"--fix renames it to {path.name}.quarantine ({RENAMED_ON_FIX[path.name]})"
        return [Finding(path, line, problem.removeprefix("is "), fix, fixable=True)]
    fix = BY_HAND[path.name].format(dir=path.parent)
    return [Finding(path, line, problem.removeprefix("is "), fix, fixable=False)]


def scan(root: Path) -> tuple[int, list[Finding]]:
    """How many files were checked, and what is wrong with them."""
    files = list(known_files(root))
    return len(files), [f for path in files for f in check_file(path)]


# -- fixing ------------------------------------------------------------------------------------
class Busy(Exception):
    """A running session holds the lock of a directory that would be changed."""


@contextmanager
def hold_locks(dirs: set[Path]) -> Iterator[None]:
    """Hold every `.exorun.lock` guarding these directories, or raise Busy holding none.

    A session holds its run directory's and its participant directory's lock with
    `flock(LOCK_EX)`; the directories above are checked too, as a run dir with `store=run`
    holds the participant data inside it.
    """
    locks = {d / LOCK_NAME for d in dirs}
    for d in dirs:
        locks |= {a / LOCK_NAME for a in d.parents if (a / LOCK_NAME).exists()}
    with ExitStack() as stack:
        for lock in sorted(locks):
            # Creating a missing lock in a directory being fixed keeps a session from starting there meanwhile.
            fd = os.open(lock, os.O_RDWR | (os.O_CREAT if lock.parent in dirs else 0), 0o600)
            stack.callback(os.close, fd)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise Busy(lock) from None
            stack.callback(fcntl.flock, fd, fcntl.LOCK_UN)
            # Say who holds it now, so a session refused meanwhile names the doctor, not a past holder.
            os.ftruncate(fd, 0)
            os.pwrite(fd, json.dumps(holder_info()).encode(), 0)
        yield


def fix_file(path: Path) -> list[str]:
    """Quarantine what is wrong with one file (re-checked under the lock); returns what was done."""
    if path.name in JSONL_CHECKS:
        return _fix_jsonl(path)
    if path.name in RENAMED_ON_FIX and _check_json(path):
        target = _free_name(path.with_name(path.name + ".quarantine"))
        os.rename(path, target)
        _fsync_dir(path.parent)
        return [f"renamed {path.name} to {target.name}"]
    return []


def _fix_jsonl(path: Path) -> list[str]:
    data = path.read_bytes()
    bad = [line for line in scan_jsonl(path, jsonl_check(path)) if line.torn or line.problem is not None]
    if not bad:
        return []
    now = datetime.now(UTC).isoformat(timespec="seconds")
    # A fix interrupted after the quarantine was written (a full disk, a kill) is retried as it
    # was: an entry already there for the same line and bytes is not written twice.
    seen = {(e.get("line"), e.get("text"), e.get("text_base64")) for e in _quarantined(quarantine_path(path))}
    with JsonlWriter(quarantine_path(path)) as quarantine:  # durable before the original loses the lines
        for line in bad:
            entry: dict[str, object] = {
                "file": path.name,
                "line": line.number,
                "reason": TORN if line.torn else str(line.problem).removeprefix("is "),
                "quarantined_at": now,
            }
            try:
                entry["text"] = line.raw.decode("utf-8")
            except UnicodeDecodeError:
                entry["text_base64"] = base64.b64encode(line.raw).decode("ascii")  # the exact bytes, not UTF-8
            if (entry["line"], entry.get("text"), entry.get("text_base64")) not in seen:
                quarantine.append(entry)
    dropped = {line.number for line in bad}
    complete = data.split(b"\n")[:-1]  # the last piece is b"" or the torn line
    kept = b"".join(raw + b"\n" for number, raw in enumerate(complete, start=1) if number not in dropped)
    tmp = path.with_name(f".{path.name}.doctor.tmp")
    with open(tmp, "wb") as fh:
        fh.write(kept)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    _fsync_dir(path.parent)
    lines = ", ".join(str(n) for n in sorted(dropped))
    return [f"moved line{'s' if len(dropped) > 1 else ''} {lines} of {path.name} to {quarantine_path(path).name}"]


def _quarantined(path: Path) -> list[dict]:
    if not path.exists():
        return []
    out = []
    for raw in path.read_bytes().splitlines():
        try:
            out.append(json.loads(raw))
        except ValueError:
            continue
    return out


def _free_name(path: Path) -> Path:
    n = 1
    candidate = path
    while candidate.exists():
        candidate = path.with_name(f"{path.name}.{n}")
        n += 1
    return candidate


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)  # the rename itself survives a power loss
    finally:
        os.close(fd)


# -- command line -------------------------------------------------------------------------------
def report(root: Path, n_files: int, findings: list[Finding]) -> None:
    print(f"exorun-doctor: checked {n_files} file{'s' if n_files != 1 else ''} under {root}")
    for f in findings:
        tag = "note   " if f.note else "PROBLEM"
        print(f"{tag}  {f.where(root)}: {f.what}")
        print(f"         → {f.fix}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="exorun-doctor",
        description="Check every file exorun reads back under a run, participant store, study or multirun "
        "directory. Exit 0: nothing wrong; 1: problems found (or left after --fix); 2: nothing checked or changed.",
    )
    parser.add_argument("path", type=Path, help="directory (or single exorun file) to check")
    parser.add_argument(
        "--fix",
        action="store_true",
        help="move bad JSONL lines to <stem>.quarantine.jsonl and a bad calibration.json to "
        "calibration.json.quarantine; nothing is deleted",
    )
    args = parser.parse_args(argv)
    os.umask(0o077)  # quarantine files hold participant data: 0600
    root: Path = args.path.resolve()
    if not root.exists():
        print(f"exorun-doctor: {args.path} does not exist", file=sys.stderr)
        return 2
    n_files, findings = scan(root)
    if n_files == 0:
        print(f"exorun-doctor: no exorun files under {root} (nothing checked)", file=sys.stderr)
        return 2
    report(root, n_files, findings)
    problems = [f for f in findings if not f.note]
    if not args.fix:
        if problems:
            print(
                f"{len(problems)} problem{'s' if len(problems) != 1 else ''}. "
                f"`exorun-doctor {root} --fix` quarantines what it can (nothing is deleted)."
            )
            return 1
        print("nothing wrong.")
        return 0
    to_fix = sorted({f.path for f in findings if f.fixable})
    try:
        with hold_locks({p.parent for p in to_fix}):
            done = [action for path in to_fix for action in fix_file(path)]
    except Busy as busy:
        lock: Path = busy.args[0]
        try:
            holder = describe_holder(lock.read_text(encoding="utf-8", errors="replace"))
        except OSError:
            holder = "holder unknown"
        print(
            f"exorun-doctor: refusing to fix {lock.parent}: another exorun process holds {lock} ({holder}). "
            f"Nothing was changed. Wait for it to end (or stop it), then run `exorun-doctor {root} --fix` again.",
            file=sys.stderr,
        )
        return 2
    except OSError as exc:  # a full disk or a read-only mount: the originals are untouched until the rename
        for path in to_fix:
            with contextlib.suppress(OSError):  # on a read-only mount even this is refused
                path.with_name(f".{path.name}.doctor.tmp").unlink(missing_ok=True)
        print(
            f"exorun-doctor: could not fix {exc.filename or root}: {exc.strerror or exc}. No original file was "
            f"changed (a line may already sit in its quarantine file; a retry does not copy it twice). Free space "
            f"or make the directory writable, then run `exorun-doctor {root} --fix` again.",
            file=sys.stderr,
        )
        return 2
    for action in done:
        print(f"fixed: {action}")
    _, left = scan(root)
    left = [f for f in left if not f.note]
    if left:
        print(f"{len(left)} problem{'s' if len(left) != 1 else ''} left that --fix does not change (see above).")
        return 1
    print("nothing wrong now.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
