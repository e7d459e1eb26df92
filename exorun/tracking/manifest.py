"""The files that tie a run directory to MLflow: the manifest a sync logs the run from
(`mlflow.json`), the run's id (`mlflow_run_id`), the marker that MLflow has all of it
(`mlflow_sync.json`, with what the sync cost), and the test-only kill points of a sync. Shared
by the in-process tracker and the background sync, so neither imports the other's module for them."""

from __future__ import annotations

import os
import re
import signal
from collections.abc import Mapping
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Protocol

from exorun.errors import CorruptFileError
from exorun.records.jsonl import Problem, read_json, write_json_atomic
from exorun.records.validate import MANIFEST_STATUSES, check_manifest

RUN_ID_FILE = "mlflow_run_id"
KILL_AT_ENV = "EXORUN_SYNC_KILL_AT"
KILL_POINTS = (
    "after_create_run",  # the run exists, its id is on disk, it has no params yet
    "after_params",  # params logged, no metrics
    "after_metrics_batch",  # the first metric batch is in, the rest (laps) is not
    "before_set_terminated",  # everything logged, the run still RUNNING
    "before_mark_synced",  # the run is complete in MLflow, mlflow_sync.json not yet written
)
# MLflow's stores name runs by uuid4().hex; anything else in the file is damage.
_RUN_ID = re.compile(r"[0-9a-f]{32}")


def kill_point(name: str) -> None:
    """Test-only: SIGKILL this process here when `EXORUN_SYNC_KILL_AT` names this point."""
    assert name in KILL_POINTS, name
    if os.environ.get(KILL_AT_ENV) == name:
        os.kill(os.getpid(), signal.SIGKILL)


def read_run_id(path: Path) -> str:
    """The id in `mlflow_run_id`, or `CorruptFileError` when the file holds anything else."""
    text = path.read_text(encoding="utf-8", errors="replace").strip()
    if not _RUN_ID.fullmatch(text):
        raise CorruptFileError(
            f"{path} is invalid: it should hold one MLflow run id (32 hex digits) but holds {text[:40]!r}"
            f"{' (truncated?)' if re.fullmatch(r'[0-9a-f]{0,31}', text) else ''}. Delete it and run "
            f"`exorun-sync {path.parent}`: the sync finds the run by its session_id tag, or logs it anew."
        )
    return text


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
    write_json_atomic(run.run_dir / MANIFEST, manifest)


def read_manifest(run_dir: Path) -> dict[str, Any]:
    """`mlflow.json`, validated: anything wrong with it is a `CorruptFileError` naming it."""
    return read_json(run_dir / MANIFEST, check=check_manifest)


def check_sync_marker(done: dict[str, Any]) -> list[Problem]:
    """What `mark_synced` writes; extra keys are allowed (a newer exorun may add some)."""
    expected = {"run_id": str, "status": str, "uri": str, "iterations": int, "synced_at": str}
    problems = [
        Problem(key, f"should be a {kind.__name__}")
        for key, kind in expected.items()
        if not isinstance(done.get(key), kind) or isinstance(done.get(key), bool)
    ]
    if not problems and done["status"] not in MANIFEST_STATUSES:
        problems.append(Problem("status", f"{done['status']!r} is not one of {', '.join(MANIFEST_STATUSES)}"))
    if "sync" in done:
        problems += _check_sync_cost(done["sync"])
    return problems


def _check_sync_cost(sync: Any) -> list[Problem]:
    """The `sync` figures a separate sync process adds (see `mark_synced`)."""
    if not isinstance(sync, dict):
        return [Problem("sync", "should be an object")]
    problems = [Problem(f"sync.{key}", "should be a string") for key in ("by",) if not isinstance(sync.get(key), str)]
    for key in ("cpu_s", "wall_s"):
        value = sync.get(key)
        if isinstance(value, bool) or not isinstance(value, int | float) or value < 0:
            problems.append(Problem(f"sync.{key}", "should be a number of seconds, at least 0"))
    return problems


def read_sync_marker(run_dir: Path) -> dict[str, Any] | None:
    """`mlflow_sync.json` (None when the run is not marked synced), validated like the manifest."""
    path = run_dir / DONE
    if not path.exists():
        return None
    try:
        return read_json(path, check=check_sync_marker)
    except CorruptFileError as exc:
        raise CorruptFileError(f"{exc} `exorun-sync {run_dir}` logs the run again and rewrites it.") from None


def mark_synced(
    run_dir: Path,
    run_id: str | None,
    status: str,
    uri: str,
    iterations: int,
    sync: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """`mlflow_sync.json`: MLflow has the whole run (`exorun-sync DIR` skips it). Written last,
    once MLflow has everything, so a kill before it leaves the run pending, never falsely done.
    `sync`: what logging the run cost the process that did it, when that was not the session
    (`by`, `pid`, `cpu_s`, `wall_s`, `runs`: docs/records.md)."""
    kill_point("before_mark_synced")
    done: dict[str, Any] = {
        "run_id": run_id,
        "status": status,
        "uri": uri,
        "iterations": iterations,
        "synced_at": datetime.now(UTC).isoformat(timespec="milliseconds"),
    }
    if sync is not None:
        done["sync"] = dict(sync)
    write_json_atomic(run_dir / DONE, done)
    return done
