"""Logging a run to MLflow from its files, in a process other than the session's.

`import mlflow` plus opening its SQLite store costs ≈2.5 s of CPU a process (mlflow 3), more
than a decision-level simulated session computes. With `tracking.mode=background` the session
process never imports mlflow: it writes a manifest (`mlflow.json`) beside its records and, when
it ends, hands the run to the store's sync worker (`exorun.tracking.worker`): one long-lived
`exorun-sync --worker` process that logs many sessions' runs through the same `MlflowTracker` the
foreground mode uses, so the import is paid once per worker, not once per session. The JSONL
records are the source of truth either way, so `exorun-sync RUN_DIR` can (re-)log any run: one
whose background logging failed, or one killed before it could hand it over.

Syncing is idempotent and repairs what a kill left half done: it reopens the run named in
`mlflow_run_id` (or, if a kill came before that file was written, the run with the session's
`session_id` tag), sends only the params, tags, metric steps and artifacts the run lacks,
sets the terminal status last, and only then writes `mlflow_sync.json`, with what the sync
cost the process that did it (`sync`: its CPU and wall seconds). Two syncs of one run
directory take turns (an `flock` on the directory), so they never create two runs for it.
Every file read back here (`mlflow.json`, `mlflow_sync.json`, `mlflow_run_id`, the records)
is validated; a damaged one is a `CorruptFileError` naming it, which `exorun-sync` prints as
one line, exiting 2.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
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
    write_manifest,
)
from exorun.tracking.worker import Handover, hand_over, note, spool_dir


class BackgroundTracker:
    """`tracking.mode=background`: nothing on the session's path but a few small file writes
    and, when no sync worker is alive for the store, one `Popen` at the end."""

    def __init__(
        self,
        uri: str,
        experiment: str,
        run_dir: Path,
        tags: Mapping[str, str],
        run_name: str,
        launch_dir: Path,
        sync_command: Sequence[str],
    ):
        self.run_dir = run_dir
        # What syncs the run when it ends (`exorun-sync`'s module, given by the composition root:
        # the command line is the application's, this layer only starts it).
        self.sync_command = list(sync_command)
        self.uri = uri
        self.experiment = experiment
        self.tags = dict(tags)
        self.run_name = run_name
        self.launch_dir: Path | None = launch_dir
        self.handover: Handover | None = None
        self.error: OSError | None = None
        self.where = run_dir  # what `finish` was writing when it failed

    @property
    def pid(self) -> int | None:
        """The sync worker that logs this run (None until the session has ended)."""
        return self.handover.pid if self.handover is not None else None

    def start(self, session_id: str, resumed: bool = False) -> None:
        self.tags["session_id"] = session_id
        write_manifest(self, "RUNNING")

    def catch_up(self, records: Sequence[Interaction]) -> None: ...
    def log_iteration(self, record: Interaction, step: int) -> None: ...
    def log_lap(self, lap: int, metrics: Mapping[str, Any]) -> None: ...

    def finish(self, status: str, summary: dict[str, Any] | None = None) -> None:
        if self.handover is not None or self.error is not None:
            return
        assert self.launch_dir is not None
        spool = spool_dir(self.uri, self.launch_dir)
        # A full disk, say: the session's records are complete, only MLflow waits. Where it failed
        # is kept, as a failed write often carries no file name.
        try:
            self.where = self.run_dir
            write_manifest(self, status)
            self.where = spool
            self.handover = hand_over(self.run_dir, spool, self.sync_command)
        except OSError as exc:
            self.error = exc
            return
        h = self.handover
        note(self.run_dir, f"queued for the sync worker (pid {h.pid}, {'started for it' if h.started else 'running'})")

    def describe(self) -> str:
        if self.error is not None:
            exc = self.error
            where = f" ({exc.filename or self.where})"
            return (
                f"MLflow: the run could not be handed to the background sync: {exc.strerror or exc}{where}. Its "
                f"records are complete in {self.run_dir}; once that is fixed (a full disk: free some space), log "
                f"it with `exorun-sync {self.run_dir}`"
            )
        h = self.handover
        if h is None:
            return f"MLflow: the run will be logged in the background to {self.uri} when the session ends"
        if h.started:
            worker = "by a new sync worker"
        else:
            runs, cpu = h.figures.get("runs"), h.figures.get("cpu_s")
            served = f"{runs} run{'' if runs == 1 else 's'}"
            so_far = f" ({served} and {cpu:.1f} s CPU so far)" if isinstance(cpu, int | float) else ""
            worker = f"by the sync worker already running{so_far}"
        log = self.run_dir / LOG
        return f"MLflow: logging this run in the background (pid {h.pid}) to {self.uri}, {worker}; log {log}"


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


def sync_run(
    run_dir: Path, uri: str | None = None, cost: Callable[[], Mapping[str, Any]] | None = None
) -> dict[str, Any]:
    """Log (or complete, or repair) the run in `run_dir` from its files; returns what
    `mlflow_sync.json` says. `cost`: called once MLflow has the run, what the sync cost this
    process (its `sync` figures). A damaged file is a `CorruptFileError`, an unusable store a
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
        return mark_synced(run_dir, tracker.run_id, status, uri, len(records), cost() if cost else None)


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
