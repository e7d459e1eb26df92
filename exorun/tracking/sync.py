"""Logging a run to MLflow from its files, in a process of its own.

`import mlflow` plus opening its SQLite store costs ≈1.2 s of CPU per process, about twice
what a decision-level simulated session computes. With `tracking.mode=background` the
session process never imports mlflow: it writes a manifest (`mlflow.json`) beside its
records and, when it ends, starts a detached `python -m exorun.tracking.sync RUN_DIR` that
logs the finished run through the same `MlflowTracker` the foreground mode uses. The JSONL
records are the source of truth either way, so `exorun-sync RUN_DIR` can (re-)log any run:
one whose background logging failed, or one killed before it could start it.

Syncing is idempotent and repairs what a kill left half done: it reopens the run named in
`mlflow_run_id` (or, if a kill came before that file was written, the run with the session's
`session_id` tag), sends only the params, tags, metric steps and artifacts the run lacks,
sets the terminal status last, and only then writes `mlflow_sync.json`. Two syncs of one run
directory take turns (an `flock` on the directory), so they never create two runs for it.
Every file read back here (`mlflow.json`, `mlflow_sync.json`, `mlflow_run_id`, the records)
is validated; a damaged one is a `CorruptFileError` naming it, which `exorun-sync` prints as
one line, exiting 2.
"""

from __future__ import annotations

import argparse
import contextlib
import fcntl
import os
import subprocess
import sys
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from exorun.errors import ConfigError, CorruptFileError, ExorunError
from exorun.records.interaction import Interaction
from exorun.tracking.manifest import (
    LOG,
    MANIFEST,
    RUN_ID_FILE,
    mark_synced,
    read_manifest,
    read_run_id,
    read_sync_marker,
    write_manifest,
)
from exorun.tracking.remote import check_uri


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

    def catch_up(self, records: Sequence[Interaction]) -> None: ...
    def log_iteration(self, record: Interaction, step: int) -> None: ...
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
def run_lock(run_dir: Path) -> Iterator[None]:
    """One sync of `run_dir` at a time (a background one and a manual `exorun-sync` may
    overlap): the second waits, then finds the run complete. An `flock` on the directory
    itself, not the session's `.exorun.lock`, which the session may hold while its sync starts."""
    fd = os.open(run_dir, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the lock


def sync_run(run_dir: Path, uri: str | None = None) -> dict[str, Any]:
    """Log (or complete, or repair) the run in `run_dir` from its files; returns what
    `mlflow_sync.json` says. A damaged file is a `CorruptFileError`, an unusable store a
    `StoreError` (both `ExorunError`); MLflow failing otherwise is a `RuntimeError`."""
    from exorun.metrics.episodes import per_lap_metrics
    from exorun.records.validate import read_interactions
    from exorun.tracking.mlflow_tracker import MlflowTracker, git_commit

    if not (run_dir / MANIFEST).exists():
        raise ConfigError(
            f"{run_dir} has no {MANIFEST}: it is not an exorun session directory, or it ran with tracking=none."
        )
    manifest = read_manifest(run_dir)
    if (run_dir / RUN_ID_FILE).exists():
        read_run_id(run_dir / RUN_ID_FILE)  # damaged: say so before touching MLflow
    uri = uri or manifest["uri"]
    cfg = _load_config(run_dir / "config.yaml")
    records = read_interactions(run_dir / "interactions.jsonl")
    # A manifest still RUNNING means the session never reached its end: it was killed.
    status = manifest["status"] if manifest["status"] != "RUNNING" else "KILLED"
    tags = {**manifest["tags"], "git_commit": git_commit(Path(manifest["launch_dir"]))}
    with run_lock(run_dir):
        tracker = MlflowTracker(uri, manifest["experiment"], cfg, run_dir, tags, manifest["run_name"])
        tracker.start(tags.get("session_id", run_dir.name), resumed=True)  # reopen and repair, if it exists
        tracker.catch_up(records)
        finished_laps = {r.lap for r in records} if status == "FINISHED" else set()
        for lap in sorted(finished_laps):
            tracker.log_lap(lap, per_lap_metrics([r for r in records if r.lap == lap], lap)[f"lap_{lap}"])
        tracker.finish(status, timeout_s=600, warn=False)
        if isinstance(tracker.error, ExorunError):
            raise tracker.error
        if not tracker.complete:
            why = tracker.error or "it did not finish within 10 minutes"
            raise RuntimeError(f"MLflow logging of {run_dir} failed: {why}") from tracker.error
        return mark_synced(run_dir, tracker.run_id, status, uri, len(records))


def _load_config(path: Path) -> Any:
    try:
        cfg = OmegaConf.load(path)
    except FileNotFoundError:
        raise CorruptFileError(f"{path} is missing: the run's config is needed to log its params.") from None
    except Exception as exc:  # yaml's and OmegaConf's parse errors share no base class
        what = " ".join(str(exc).split())[:200]
        raise CorruptFileError(f"{path} is not a valid config ({what}); nothing was logged from this run.") from None
    if not OmegaConf.is_dict(cfg):
        raise CorruptFileError(f"{path} is not a valid config (not a mapping); nothing was logged from this run.")
    return cfg


def pending_runs(root: Path) -> tuple[list[Path], list[CorruptFileError]]:
    """Run directories under `root` that have a manifest but no completed sync, and the
    damaged `mlflow_sync.json` files found on the way (those runs are left alone)."""
    pending, damaged = [], []
    for manifest in sorted(root.rglob(MANIFEST)):
        try:
            if read_sync_marker(manifest.parent) is None:
                pending.append(manifest.parent)
        except CorruptFileError as exc:
            damaged.append(exc)
    return pending, damaged


def one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def main(argv: list[str] | None = None) -> int:
    """Exit 0 when every run is in MLflow; 2 when a file or the store needs the operator
    (printed as one line each, no traceback); 1 when MLflow failed otherwise."""
    parser = argparse.ArgumentParser(
        prog="exorun-sync",
        description="Log exorun runs to MLflow from their files (idempotent; a run left half-logged by a kill "
        "is repaired). A run directory is synced even if it was synced before; a parent directory syncs every "
        "run under it not yet synced.",
    )
    parser.add_argument("paths", nargs="+", type=Path, help="run directories, or directories containing them")
    parser.add_argument("--uri", help="tracking URI to log to instead of the one the run recorded")
    parser.add_argument("--quiet", action="store_true", help="no progress lines (the background mode)")
    parser.add_argument(
        "--allow-remote",
        action="store_true",
        help="allow a --uri off this machine (it receives interactions.jsonl, i.e. every transcript)",
    )
    args = parser.parse_args(argv)
    os.umask(0o077)  # what it writes beside the records is participant data too
    if args.uri:
        try:
            check_uri(args.uri, allow_remote=args.allow_remote, key="--uri")
        except ExorunError as exc:
            print(f"exorun-sync: {one_line(exc)} (for exorun-sync: pass --allow-remote)", file=sys.stderr)
            return 2

    runs: list[Path] = []
    rc = 0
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
            pending, damaged = pending_runs(path)
            runs.extend(pending)
            for exc in damaged:
                print(f"exorun-sync: {one_line(exc)}", file=sys.stderr)
                rc = 2
    if not runs and rc == 0:
        print(f"every run under {', '.join(map(str, args.paths))} is already in MLflow")
        return 0
    for run_dir in runs:
        try:
            done = sync_run(run_dir.resolve(), args.uri)
        except ExorunError as exc:  # a damaged file or an unusable store: the operator's to fix
            print(f"exorun-sync: {run_dir}: {one_line(exc)}", file=sys.stderr)
            rc = 2
            continue
        except (RuntimeError, OSError, ValueError) as exc:
            print(f"exorun-sync: {run_dir}: {one_line(exc)}", file=sys.stderr)
            rc = max(rc, 1)
            continue
        if not args.quiet:
            print(f"{run_dir}: run {done['run_id']} {done['status']}, {done['iterations']} iterations → {done['uri']}")
    return rc


if __name__ == "__main__":
    sys.exit(main())
