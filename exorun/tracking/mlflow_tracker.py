"""MLflow tracking: one run per session, batched so logging stays a small share of run time.

The JSONL records are the source of truth; MLflow is a view of them. Iteration metrics are
buffered and sent with `log_batch` at lap ends, and a resumed session first sends whatever
the killed process had not (counted from the run's own metric history).
"""

from __future__ import annotations

import json
import subprocess
import threading
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf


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


def git_commit() -> str:
    try:
        return subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=2,
            cwd=Path(__file__).resolve().parent,
        ).stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


class MlflowTracker:
    def __init__(self, uri: str, experiment: str, cfg: DictConfig, run_dir: Path,
                 tags: Mapping[str, str], run_name: str):
        self.uri = uri
        self.experiment = experiment
        self.run_dir = run_dir
        self.tags = dict(tags)
        self.run_name = run_name
        self.params = flatten(OmegaConf.to_container(cfg, resolve=True))  # type: ignore[arg-type]
        self._pending: list[Any] = []
        self._client: Any = None
        self.run_id: str | None = None
        # Importing mlflow costs ~0.7 s; do it while the session calibrates and runs.
        self._import = threading.Thread(target=_import_mlflow, daemon=True)
        self._import.start()

    def _ensure_client(self) -> Any:
        if self._client is None:
            self._import.join()
            from mlflow import MlflowClient

            self._client = MlflowClient(tracking_uri=self.uri)
        return self._client

    def _experiment_id(self, client: Any) -> str:
        exp = client.get_experiment_by_name(self.experiment)
        if exp is not None:
            return exp.experiment_id
        try:
            return client.create_experiment(self.experiment)
        except Exception:  # another job created it first (sweeps): use theirs
            return client.get_experiment_by_name(self.experiment).experiment_id

    def start(self, session_id: str, resumed: bool = False) -> None:
        from mlflow.entities import Param, RunTag

        client = self._ensure_client()
        id_file = self.run_dir / "mlflow_run_id"
        if resumed and id_file.exists():
            self.run_id = id_file.read_text().strip()
            client.update_run(self.run_id, status="RUNNING")
            return
        run = client.create_run(
            self._experiment_id(client), run_name=self.run_name,
            tags={**self.tags, "session_id": session_id},
        )
        self.run_id = run.info.run_id
        id_file.write_text(self.run_id)
        params = [Param(k, v[:6000]) for k, v in self.params.items()]
        # log_batch accepts at most 100 params per request.
        for i in range(0, len(params), 100):
            client.log_batch(self.run_id, params=params[i : i + 100],
                             tags=[RunTag("git_commit", git_commit())] if i == 0 else [])

    def catch_up(self, records: list[dict[str, Any]]) -> None:
        client = self._ensure_client()
        logged = len(client.get_metric_history(self.run_id, "likert"))
        for step, rec in enumerate(records[logged:], start=logged + 1):
            self.log_iteration(rec, step)
        self._flush()

    def log_iteration(self, record: dict[str, Any], step: int) -> None:
        from mlflow.entities import Metric

        ts = int(1000 * _epoch(record["timestamp"]))
        after = record["params_after"]
        for key, value in (("likert", record["likert"]), ("reward", record["reward"]),
                           ("scale_pct", after["scale_pct"]), ("delay_s", after["delay_s"])):
            self._pending.append(Metric(key, float(value), ts, step))

    def log_lap(self, lap: int, metrics: Mapping[str, Any]) -> None:
        import time

        from mlflow.entities import Metric

        ts = int(time.time() * 1000)
        for key, value in metrics.items():
            if value is not None:
                self._pending.append(Metric(f"lap_{key}", float(value), ts, lap))
        self._flush()

    def _flush(self) -> None:
        client = self._ensure_client()
        for i in range(0, len(self._pending), 1000):
            client.log_batch(self.run_id, metrics=self._pending[i : i + 1000])
        self._pending.clear()

    def finish(self, status: str, summary: dict[str, Any] | None = None) -> None:
        if self.run_id is None:
            return
        client = self._ensure_client()
        self._flush()
        for name in ("config.yaml", "interactions.jsonl", "summary.json", "events.jsonl"):
            path = self.run_dir / name
            if path.exists():
                client.log_artifact(self.run_id, str(path))
        client.set_terminated(self.run_id, status=status)


def _import_mlflow() -> None:
    import mlflow
    import mlflow.entities  # noqa: F401


def _epoch(timestamp: str) -> float:
    from datetime import datetime

    return datetime.fromisoformat(timestamp).timestamp()
