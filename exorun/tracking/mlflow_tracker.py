"""MLflow tracking: one run per session, batched so logging stays a small share of run time.

The JSONL records are the source of truth; MLflow is a view of them. Iteration metrics are
buffered and sent with `log_batch` at lap ends, and a resumed session first sends whatever
the killed process had not (counted from the run's own metric history).
"""

from __future__ import annotations

import json
import queue
import subprocess
import threading
import time
import warnings
from collections.abc import Callable, Mapping
from datetime import datetime
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

_prefetch: threading.Thread | None = None


def prefetch_mlflow() -> None:
    """Start importing mlflow (≈1.2 s with its SQLite store) on a background thread now, so
    it overlaps building the session; every later mlflow import waits for this one (two
    threads importing mlflow at once can see a half-initialised module)."""
    global _prefetch
    if _prefetch is None:
        _prefetch = threading.Thread(target=_import_mlflow, name="exorun-mlflow-import", daemon=True)
        _prefetch.start()


def _import_mlflow() -> None:
    import mlflow
    import mlflow.entities
    import mlflow.store.tracking.sqlalchemy_store  # noqa: F401


class NullTracker:
    """`tracking=none`."""

    def start(self, session_id: str, resumed: bool = False) -> None: ...
    def catch_up(self, records: list[dict[str, Any]]) -> None: ...
    def log_iteration(self, record: dict[str, Any], step: int) -> None: ...
    def log_lap(self, lap: int, metrics: Mapping[str, Any]) -> None: ...
    def finish(self, status: str, summary: dict[str, Any] | None = None) -> None: ...


def flatten(cfg: Mapping[str, Any], prefix: str = "") -> dict[str, str]:
    out: dict[str, str] = {}
    for key, value in cfg.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, name + "."))
        else:
            out[name] = json.dumps(value) if isinstance(value, list | dict) else str(value)
    return out


def git_commit(*dirs: Path) -> str:
    """HEAD of the first git checkout among `dirs` (launch dir first, then exorun's source)."""
    for d in (*dirs, Path(__file__).resolve().parent):
        try:
            out = subprocess.run(
                ["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=2, cwd=d
            ).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            continue
        if out:
            return out
    return "unknown"


SQLITE_PREFIX = "sqlite:///"


def sqlite_path(uri: str) -> Path | None:
    """The database file of a `sqlite:///` tracking URI (None for any other backend)."""
    return Path(uri[len(SQLITE_PREFIX) :]) if uri.startswith(SQLITE_PREFIX) else None


def experiment_id(client: Any, uri: str, name: str) -> str:
    """The experiment's id, creating it if needed. On a SQLite store its artifacts go beside
    the database (outputs/mlartifacts), not into ./mlruns of whatever directory exorun ran in."""
    exp = client.get_experiment_by_name(name)
    if exp is not None:
        return exp.experiment_id
    db = sqlite_path(uri)
    location = str(db.parent / "mlartifacts") if db is not None else None
    try:
        return client.create_experiment(name, artifact_location=location)
    except Exception:  # another job created it first (sweeps): use theirs
        exp = client.get_experiment_by_name(name)
        if exp is None:
            raise
        return exp.experiment_id


class MlflowTracker:
    """Every MLflow call runs on one worker thread, in order, so the session never waits on
    the tracking backend (import ≈0.7 s, SQLite commits, HTTP); `finish` drains the queue."""

    def __init__(
        self,
        uri: str,
        experiment: str,
        cfg: DictConfig,
        run_dir: Path,
        tags: Mapping[str, str],
        run_name: str,
        parent: MlflowTracker | None = None,
        launch_dir: Path | None = None,
        artifacts: tuple[str, ...] = (
            "config.yaml",
            "interactions.jsonl",
            "summary.json",
            "events.jsonl",
            "can.blf",
            "can.asc",
            "can.log",
        ),
    ):
        self.uri = uri
        self.experiment = experiment
        self.run_dir = run_dir
        self.tags = dict(tags)
        self.run_name = run_name
        self.params = flatten(OmegaConf.to_container(cfg, resolve=True))  # type: ignore[arg-type]
        self.parent = parent
        self.launch_dir = launch_dir
        self.artifacts = artifacts
        self.run_id: str | None = None
        self.started = threading.Event()
        self.error: BaseException | None = None
        self._pending: list[tuple[str, float, int, int]] = []
        self._queue: queue.Queue[Callable[[], None] | None] = queue.Queue()
        self._client: Any = None
        prefetch_mlflow()
        self._worker = threading.Thread(target=self._work, name="exorun-mlflow", daemon=True)
        self._worker.start()

    # -- session side: enqueue only -----------------------------------------------------
    def start(self, session_id: str, resumed: bool = False) -> None:
        self._write_manifest(session_id, "RUNNING")
        self._queue.put(lambda: self._start(session_id, resumed))

    def catch_up(self, records: list[dict[str, Any]]) -> None:
        self._queue.put(lambda: self._catch_up(list(records)))

    def log_iteration(self, record: dict[str, Any], step: int) -> None:
        ts = int(1000 * datetime.fromisoformat(record["timestamp"]).timestamp())
        after = record["params_after"]
        for key, value in (
            ("likert", record["likert"]),
            ("reward", record["reward"]),
            ("scale_pct", after["scale_pct"]),
            ("delay_s", after["delay_s"]),
            ("interpreter_latency_s", record["latency_s"]["interpreter"]),
        ):
            self._pending.append((key, float(value), ts, step))

    def log_lap(self, lap: int, metrics: Mapping[str, Any], once: bool = False) -> None:
        """`once`: skip a lap the run already has (re-syncing a run from its files)."""
        ts = int(time.time() * 1000)
        batch = [(f"lap_{key}", float(value), ts, lap) for key, value in metrics.items() if value is not None]
        if once:
            self._send_pending()
            self._queue.put(lambda: self._log_lap_once(lap, batch))
            return
        self._pending.extend(batch)
        self._send_pending()

    def finish(
        self, status: str, summary: dict[str, Any] | None = None, timeout_s: float = 60.0, warn: bool = True
    ) -> None:
        self._send_pending()
        self._write_manifest(None, status)
        self._queue.put(lambda: self._finish(status))
        self._queue.put(None)
        self._worker.join(timeout_s)
        if self.error is None and self.launch_dir is not None and not self._worker.is_alive():
            from exorun.tracking.jsonl import iter_jsonl
            from exorun.tracking.sync import mark_synced

            iterations = sum(1 for _ in iter_jsonl(self.run_dir / "interactions.jsonl"))
            mark_synced(self.run_dir, self.run_id, status, self.uri, iterations)
        if self.error is not None and warn:
            warnings.warn(
                f"MLflow logging failed ({self.error}); the run's records are complete on disk in "
                f"{self.run_dir}: log them again with `exorun-sync {self.run_dir}`.",
                stacklevel=2,
            )

    def describe(self) -> str:
        if self.error is not None or self.run_id is None:
            return f"MLflow: logging failed; log the run with `exorun-sync {self.run_dir}`"
        return f"MLflow: run {self.run_id} in {self.uri}"

    def _write_manifest(self, session_id: str | None, status: str) -> None:
        """What `exorun-sync` needs to log this run again from its files (sessions only)."""
        if self.launch_dir is None:
            return
        from exorun.tracking.sync import write_manifest

        if session_id is not None:
            self.tags["session_id"] = session_id
        write_manifest(self, status)

    def _send_pending(self) -> None:
        batch, self._pending = self._pending, []
        if batch:
            self._queue.put(lambda: self._log_metrics(batch))

    # -- worker side --------------------------------------------------------------------
    def _work(self) -> None:
        while (job := self._queue.get()) is not None:
            if self.error is not None:
                continue  # the backend failed once: keep draining, the JSONL stays the record
            try:
                job()
            except Exception as exc:
                self.error = exc

    def _client_(self) -> Any:
        if self._client is None:
            prefetch_mlflow()
            assert _prefetch is not None
            _prefetch.join()
            from mlflow import MlflowClient

            self._client = MlflowClient(tracking_uri=self.uri)
        return self._client

    def _start(self, session_id: str, resumed: bool) -> None:
        try:
            self._create_or_reopen(session_id, resumed)
        finally:
            self.started.set()

    def _create_or_reopen(self, session_id: str, resumed: bool) -> None:
        client = self._client_()  # first: it waits for the prefetching import
        from mlflow.entities import Param

        id_file = self.run_dir / "mlflow_run_id"
        if resumed and id_file.exists():
            self.run_id = id_file.read_text().strip()
            client.update_run(self.run_id, status="RUNNING")
            return
        tags = {**self.tags, "session_id": session_id}
        tags.setdefault("git_commit", git_commit(Path.cwd()))
        if self.parent is not None:
            self.parent.started.wait(120)
            if self.parent.run_id:
                tags["mlflow.parentRunId"] = self.parent.run_id
        run = client.create_run(experiment_id(client, self.uri, self.experiment), run_name=self.run_name, tags=tags)
        self.run_id = run.info.run_id
        id_file.write_text(self.run_id)
        params = [Param(k, v[:6000]) for k, v in self.params.items()]
        for i in range(0, len(params), 100):  # log_batch takes at most 100 params a request
            client.log_batch(self.run_id, params=params[i : i + 100])

    def _catch_up(self, records: list[dict[str, Any]]) -> None:
        logged = len(self._client_().get_metric_history(self.run_id, "likert"))
        for step, rec in enumerate(records[logged:], start=logged + 1):
            self.log_iteration(rec, step)
        batch, self._pending = self._pending, []
        self._log_metrics(batch)

    def _log_metrics(self, batch: list[tuple[str, float, int, int]]) -> None:
        self._client_()  # first: it waits for the prefetching import
        from mlflow.entities import Metric

        metrics = [Metric(k, v, ts, step) for k, v, ts, step in batch]
        for i in range(0, len(metrics), 1000):
            self._client_().log_batch(self.run_id, metrics=metrics[i : i + 1000])

    def _log_lap_once(self, lap: int, batch: list[tuple[str, float, int, int]]) -> None:
        if batch and lap not in {m.step for m in self._client_().get_metric_history(self.run_id, batch[0][0])}:
            self._log_metrics(batch)

    def _finish(self, status: str) -> None:
        client = self._client_()
        for name in self.artifacts:
            path = self.run_dir / name
            if path.is_file():
                client.log_artifact(self.run_id, str(path))
            elif path.is_dir():
                client.log_artifacts(self.run_id, str(path), artifact_path=name)
        client.set_terminated(self.run_id, status=status)
