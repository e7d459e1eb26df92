"""Logging a run to MLflow from its files, in a process of its own.

`import mlflow` plus opening its SQLite store costs ≈1.2 s of CPU per process, about twice
what a decision-level simulated session computes. With `tracking.mode=background` the
session process never imports mlflow: it writes a manifest (`mlflow.json`) beside its
records and, when it ends, starts a detached `python -m exorun.tracking.sync RUN_DIR` that
logs the finished run through the same `MlflowTracker` the foreground mode uses. The JSONL
records are the source of truth either way, so `exorun-sync RUN_DIR` can (re-)log any run:
one whose background logging failed, or one killed before it could start it.

Syncing is idempotent: it reuses the run id in `mlflow_run_id`, sends only the iterations
the run does not yet have, and marks completion in `mlflow_sync.json`.
"""

from __future__ import annotations

import argparse
import contextlib
import fcntl
import json
import os
import subprocess
import sys
from collections.abc import Iterator, Mapping
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Protocol

from omegaconf import OmegaConf

from exorun.tracking.mlflow_tracker import sqlite_path

MANIFEST = "mlflow.json"
DONE = "mlflow_sync.json"
LOG = "mlflow_sync.log"


class Tracked(Protocol):
    """What a tracker knows about its run (both `MlflowTracker` and `BackgroundTracker`)."""

    run_dir: Path
    uri: str
    experiment: str
    run_name: str
    tags: dict[str, str]
    launch_dir: Path | None


def write_manifest(run: Tracked, status: str) -> None:
    """`mlflow.json`: what a sync needs to log the run from its files. Written atomically
    (rename), so a sync never reads half of it; a run that (re)starts is no longer synced."""
    run.run_dir.mkdir(parents=True, exist_ok=True)
    if status == "RUNNING":
        (run.run_dir / DONE).unlink(missing_ok=True)
    manifest = {
        "uri": run.uri,
        "experiment": run.experiment,
        "run_name": run.run_name,
        "tags": dict(run.tags),
        "launch_dir": str(run.launch_dir),
        "status": status,
    }
    _write_json(run.run_dir / MANIFEST, manifest)


def mark_synced(run_dir: Path, run_id: str | None, status: str, uri: str, iterations: int) -> dict[str, Any]:
    """`mlflow_sync.json`: MLflow has the whole run (`exorun-sync DIR` skips it)."""
    done = {
        "run_id": run_id,
        "status": status,
        "uri": uri,
        "iterations": iterations,
        "synced_at": datetime.now(UTC).isoformat(timespec="milliseconds"),
    }
    _write_json(run_dir / DONE, done)
    return done


def _write_json(path: Path, obj: Mapping[str, Any]) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(obj, indent=2, sort_keys=True))
    os.replace(tmp, path)


class BackgroundTracker:
    """`tracking.mode=background`: nothing on the session's path but two small JSON writes
    and one `Popen` at the end."""

    def __init__(
        self,
        uri: str,
        experiment: str,
        run_dir: Path,
        tags: Mapping[str, str],
        run_name: str,
        launch_dir: Path,
    ):
        self.run_dir = run_dir
        self.uri = uri
        self.experiment = experiment
        self.tags = dict(tags)
        self.run_name = run_name
        self.launch_dir: Path | None = launch_dir
        self.pid: int | None = None

    def start(self, session_id: str, resumed: bool = False) -> None:
        self.tags["session_id"] = session_id
        write_manifest(self, "RUNNING")

    def catch_up(self, records: list[dict[str, Any]]) -> None: ...
    def log_iteration(self, record: dict[str, Any], step: int) -> None: ...
    def log_lap(self, lap: int, metrics: Mapping[str, Any]) -> None: ...

    def finish(self, status: str, summary: dict[str, Any] | None = None) -> None:
        if self.pid is not None:
            return
        write_manifest(self, status)
        self.pid = spawn_sync(self.run_dir)

    def describe(self) -> str:
        return f"MLflow: logging this run in the background (pid {self.pid}) to {self.uri}; log {self.run_dir / LOG}"


def spawn_sync(run_dir: Path) -> int:
    """A detached child in its own session: it outlives exorun and ignores the terminal's ^C."""
    with open(run_dir / LOG, "ab") as log:
        proc = subprocess.Popen(
            [sys.executable, "-m", "exorun.tracking.sync", "--quiet", str(run_dir)],
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=log,
            start_new_session=True,
            close_fds=True,
        )
    return proc.pid


@contextlib.contextmanager
def store_lock(uri: str) -> Iterator[None]:
    """Serialise syncs on one SQLite file: concurrent first writers race on MLflow's schema
    creation, and later ones on the file lock."""
    db = sqlite_path(uri)
    if db is None:
        yield
        return
    lock_path = db.with_suffix(".sync.lock")
    lock_path.parent.mkdir(parents=True, exist_ok=True)
    with open(lock_path, "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def sync_run(run_dir: Path, uri: str | None = None) -> dict[str, Any]:
    """Log (or complete) the run in `run_dir` from its files; returns what `mlflow_sync.json` says."""
    from exorun.analysis.metrics import per_lap_metrics
    from exorun.errors import ConfigError
    from exorun.tracking.jsonl import read_jsonl
    from exorun.tracking.mlflow_tracker import MlflowTracker, git_commit

    manifest_path = run_dir / MANIFEST
    if not manifest_path.exists():
        raise ConfigError(
            f"{run_dir} has no {MANIFEST}: it is not an exorun session directory, or it ran with tracking=none."
        )
    manifest = json.loads(manifest_path.read_text())
    uri = uri or manifest["uri"]
    cfg = OmegaConf.load(run_dir / "config.yaml")
    records = read_jsonl(run_dir / "interactions.jsonl")
    # A manifest still RUNNING means the session never reached its end: it was killed.
    status = manifest["status"] if manifest["status"] != "RUNNING" else "KILLED"
    tags = {**manifest["tags"], "git_commit": git_commit(Path(manifest["launch_dir"]))}
    with store_lock(uri):
        tracker = MlflowTracker(uri, manifest["experiment"], cfg, run_dir, tags, manifest["run_name"])
        tracker.start(tags.get("session_id", run_dir.name), resumed=(run_dir / "mlflow_run_id").exists())
        tracker.catch_up(records)
        finished_laps = {r["lap"] for r in records} if status == "FINISHED" else set()
        for lap in sorted(finished_laps):
            metrics = per_lap_metrics([r for r in records if r["lap"] == lap], lap)[f"lap_{lap}"]
            tracker.log_lap(lap, metrics, once=True)
        tracker.finish(status, warn=False)
    if tracker.error is not None:
        raise RuntimeError(f"MLflow logging of {run_dir} failed: {tracker.error}") from tracker.error
    return mark_synced(run_dir, tracker.run_id, status, uri, len(records))


def pending_runs(root: Path) -> list[Path]:
    """Run directories under `root` that have a manifest but no completed sync."""
    return sorted(p.parent for p in root.rglob(MANIFEST) if not (p.parent / DONE).exists())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="exorun-sync",
        description="Log exorun runs to MLflow from their files (idempotent). A run directory is "
        "synced even if it was synced before; a parent directory syncs every run under it not yet synced.",
    )
    parser.add_argument("paths", nargs="+", type=Path, help="run directories, or directories containing them")
    parser.add_argument("--uri", help="tracking URI to log to instead of the one the run recorded")
    parser.add_argument("--quiet", action="store_true", help="no progress lines (the background mode)")
    args = parser.parse_args(argv)
    from exorun.errors import ExorunError

    runs: list[Path] = []
    for path in args.paths:
        if not path.is_dir():
            print(f"exorun-sync: {path} is not a directory", file=sys.stderr)
            return 2
        if (path / MANIFEST).exists():
            runs.append(path)
        elif not any(path.rglob(MANIFEST)):
            print(f"exorun-sync: no exorun run with MLflow tracking under {path}", file=sys.stderr)
            return 2
        else:
            runs.extend(pending_runs(path))
    if not runs:
        print(f"every run under {', '.join(map(str, args.paths))} is already in MLflow")
        return 0
    failed = 0
    for run_dir in runs:
        try:
            done = sync_run(run_dir.resolve(), args.uri)
        except (ExorunError, RuntimeError, OSError, ValueError) as exc:  # ValueError: a corrupt JSON file
            failed += 1
            print(f"exorun-sync: {run_dir}: {exc}", file=sys.stderr)
            continue
        if not args.quiet:
            print(f"{run_dir}: run {done['run_id']} {done['status']}, {done['iterations']} iterations → {done['uri']}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
