"""MLflow tracking: one run per session, batched so logging stays a small share of run time.

The JSONL records are the source of truth; MLflow is a view of them. Iteration metrics are
buffered and sent with `log_batch` at lap ends. What a run holds (params, tags, metric names,
a study's summary on its parent run) is docs/tracking.md; its names are stable.

Integrity under concurrency and kills:

- Opening a SQLite store the first time creates its schema (dozens of Alembic migrations).
  Two processes doing that at once leave it stuck mid-migration for good, so every client
  (session trackers, the sync, the sweep callback, a study's parent run) opens the store
  and creates the experiment under `store_lock`, an `fcntl.flock` on `<db>.lock` beside the
  database. Only that: runs are created and logged outside it, so sweep jobs log in parallel.
- A run that already exists (a resumed session, `exorun-sync`) is repaired, not trusted: the
  params, tags, metric steps and artifacts it lacks are sent, nothing it has is sent twice,
  and only then is its terminal status set. A kill at any point is repaired by the next sync.

Test-only crash hook: with `EXORUN_SYNC_KILL_AT=<point>` in the environment, the process
logging the run SIGKILLs itself at that point (see `KILL_POINTS`), so tests can leave a run
exactly as a kill there would. It is meant for the detached sync (`exorun-sync`), but any
process logging through `MlflowTracker` honours it; never set it outside tests.
"""

from __future__ import annotations

import contextlib
import fcntl
import getpass
import json
import math
import os
import queue
import re
import subprocess
import threading
import time
import warnings
from collections.abc import Callable, Collection, Iterator, Mapping, Sequence
from datetime import datetime
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from exorun.errors import ExorunError
from exorun.records.interaction import Interaction
from exorun.tracking.manifest import RUN_ID_FILE, kill_point, mark_synced, read_run_id, write_manifest

MetricRow = tuple[str, float, int, int]  # key, value, timestamp (ms), step

_prefetch: threading.Thread | None = None


def prefetch_mlflow() -> None:
    """Start importing mlflow (≈2.5 s of CPU with its SQLite store, mlflow 3) on a background
    thread now, so it overlaps building the session; every later mlflow import waits for this
    one (two threads importing mlflow at once can see a half-initialised module)."""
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
    def catch_up(self, records: Sequence[Interaction]) -> None: ...
    def log_iteration(self, record: Interaction, step: int) -> None: ...
    def log_lap(self, lap: int, metrics: Mapping[str, Any]) -> None: ...
    def finish(self, status: str, summary: dict[str, Any] | None = None) -> None: ...
    def describe(self) -> str | None:
        return None  # nothing to say where the run went


def flatten(cfg: Mapping[str, Any], prefix: str = "") -> dict[str, str]:
    out: dict[str, str] = {}
    for key, value in cfg.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, name + "."))
        else:
            out[name] = json.dumps(value) if isinstance(value, list | dict) else str(value)
    return out


# Params are what a person compares across runs in `search_runs` or the UI; the whole config is
# the run's config.yaml artifact. A flattened config value is a param unless
#   - it is null: MLflow would show the string "None";
#   - it is a list that holds mappings or lists (the track's tasks, the motor table, a protocol's
#     schedule, questionnaire items), or any value longer than PARAM_MAX_CHARS once written
#     (prompts, phrase banks, long lists) that the overrides did not set: a structure to read,
#     not a column to compare;
#   - its key ends in `_target_`: the settings class, which the `kind`/`name` beside it names;
#   - it is under NOT_COMPARED: where the run is recorded or shown, never what it did;
#   - it is under HIDDEN_PROFILE, a simulated participant's hidden profile (~45 numbers that
#     `user.id` names), unless the run's Hydra overrides set that very key (a sweep over
#     `user.perception.noise_sd` keeps its column).
PARAM_MAX_CHARS = 64
NOT_COMPARED = ("tracking", "store", "ui", "debug", "resume", "hydra")
HIDDEN_PROFILE = ("user.body", "user.preferences", "user.perception", "user.speech", "user.description")
OVERRIDES_FILE = ".hydra/overrides.yaml"


def comparable_params(cfg: Mapping[str, Any], overridden: Collection[str] = ()) -> dict[str, str]:
    """The params of a run of `cfg` (a plain container): see the rule above. `overridden`: the
    keys the run's overrides set (`overridden_keys`)."""

    def under(key: str, groups: Sequence[str]) -> bool:
        return any(key == g or key.startswith(g + ".") for g in groups)

    out = {}
    for key, value in flatten(_without_structures(cfg)).items():
        if value == "None" or (len(value) > PARAM_MAX_CHARS and key not in overridden):
            continue
        if key.endswith("_target_") or under(key, NOT_COMPARED):
            continue
        if under(key, HIDDEN_PROFILE) and key not in overridden:
            continue
        out[key] = value
    return out


def _without_structures(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """`cfg` without the lists that hold lists or mappings (its mappings are flattened)."""
    out: dict[str, Any] = {}
    for key, value in cfg.items():
        if isinstance(value, Mapping):
            out[key] = _without_structures(value)
        elif isinstance(value, list) and any(isinstance(v, Mapping | list) for v in value):
            continue
        else:
            out[key] = value
    return out


def overrides_file(run_dir: Path) -> Path | None:
    """The Hydra overrides the run was launched with: its own `.hydra/overrides.yaml` (a session,
    a sweep job, a study), else, for a study's session (`<study>/sessions/<name>`), the study's."""
    for d in (run_dir, run_dir.parent.parent if run_dir.parent.name == "sessions" else None):
        if d is not None and (d / OVERRIDES_FILE).is_file():
            return d / OVERRIDES_FILE
    return None


def overridden_keys(run_dir: Path) -> frozenset[str]:
    """The config keys `overrides.yaml` sets (`a.b=1`, `+a.b=1`, `~a.b`; a group choice such as
    `user=p2` names no param). Unreadable or absent: none."""
    path = overrides_file(run_dir)
    if path is None:
        return frozenset()
    try:
        lines = OmegaConf.load(path)
    except Exception:  # a damaged overrides file costs some columns, never the run's logging
        return frozenset()
    if not OmegaConf.is_list(lines):
        return frozenset()
    return frozenset(str(o).lstrip("+~").split("=", 1)[0].split("@", 1)[0] for o in lines)


def standard_tags(commit: str) -> dict[str, str]:
    """MLflow's own tags, which its UI shows and `search_runs` filters on like those the fluent
    API sets (`MlflowClient.create_run` sets none of them but `mlflow.runName`)."""
    try:
        user = getpass.getuser()
    except (KeyError, OSError):  # no login name and no passwd entry (some containers)
        user = "unknown"
    return {"mlflow.source.git.commit": commit, "mlflow.user": user, "mlflow.source.name": "exorun"}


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


class StoreError(ExorunError):
    """The MLflow store cannot be opened; the message names it and says what to do."""


@contextlib.contextmanager
def store_lock(uri: str) -> Iterator[None]:
    """Hold an exclusive `flock` on `<db>.lock` beside a SQLite store (a no-op for other
    backends, which create their schema once, server-side). The kernel drops it when the
    holder dies, so a killed process never leaves the store locked."""
    db = sqlite_path(uri)
    if db is None:
        yield
        return
    db.parent.mkdir(parents=True, exist_ok=True)
    with open(db.with_name(db.name + ".lock"), "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        yield  # closing the file releases the lock


def open_experiment(uri: str, name: str) -> tuple[Any, str]:
    """A client of the store at `uri` and the experiment's id. Constructing the client opens
    the store (creating its schema on first use), so both happen under `store_lock`, with the
    experiment's creation. A SQLite store that cannot be opened is a `StoreError`."""
    from mlflow import MlflowClient

    with store_lock(uri):
        try:
            client = MlflowClient(tracking_uri=uri)
            return client, experiment_id(client, uri, name)
        except Exception as exc:
            db = sqlite_path(uri)
            if db is None:
                raise
            raise store_error(db, exc) from exc


def stuck_migration(db: Path) -> list[str]:
    """Tables an interrupted schema migration left in `db` (Alembic's `_alembic_tmp_*`)."""
    import sqlite3  # only when a store failed to open

    try:
        with contextlib.closing(sqlite3.connect(f"file:{db}?mode=ro", uri=True)) as con:
            rows = con.execute(
                "SELECT name FROM sqlite_master WHERE type = 'table' AND name GLOB '_alembic_tmp_*'"
            ).fetchall()
    except sqlite3.Error:
        return []
    return sorted(name for (name,) in rows)


def store_error(db: Path, exc: Exception) -> StoreError:
    first_line = (str(exc).strip().splitlines() or [type(exc).__name__])[0][:300]
    leftovers = stuck_migration(db)
    if leftovers:
        return StoreError(
            f"The MLflow store {db} is stuck in the middle of a schema migration (it holds "
            f"{', '.join(leftovers)}, left by an interrupted migration or by two processes that created it at "
            f"once), so MLflow cannot open it. Move it aside (`mv {db} {db}.stuck`); the next run creates a fresh "
            "store. Every run's records are intact on disk: `exorun-sync <run dir>` logs any of them again. "
            f"MLflow said: {first_line}"
        )
    return StoreError(
        f"MLflow could not open its store {db}: {first_line}. The run's records are intact on disk; once "
        "the store opens again (or after moving it aside for a fresh one), `exorun-sync <run dir>` logs them."
    )


def experiment_id(client: Any, uri: str, name: str) -> str:
    """The experiment's id, creating it if needed (call it through `open_experiment`). On a
    SQLite store its artifacts go beside the database (outputs/mlartifacts), not into ./mlruns
    of whatever directory exorun ran in."""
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


def iteration_metrics(record: Interaction, step: int) -> list[MetricRow]:
    """One interaction record as (key, value, timestamp ms, step) metrics."""
    ts = int(1000 * datetime.fromisoformat(record.timestamp).timestamp())
    after = record.params_after.to_dict()  # the values as recorded
    return [
        (key, float(value), ts, step)
        for key, value in (
            ("likert", record.likert),
            ("reward", record.reward),
            ("scale_pct", after["scale_pct"]),
            ("delay_s", after["delay_s"]),
            ("interpreter_latency_s", record.latency_s["interpreter"]),
        )
    ]


def lap_metrics(lap: int, metrics: Mapping[str, Any], ts: int) -> list[MetricRow]:
    """A finished lap's metrics twice: `lap_<stat>` with the lap as step (its history plots the
    laps), and `lap_<n>.<stat>`, one key per lap, so `search_runs` has a column for every lap
    and not only the latest value."""
    rows = []
    for key, value in metrics.items():
        if (number := _number(value)) is not None:
            rows += [(f"lap_{key}", number, ts, lap), (f"lap_{lap}.{key}", number, ts, lap)]
    return rows


def study_metrics(summary: Mapping[str, Any]) -> dict[str, float]:
    """A study summary's numbers as a parent run's metrics (none for a session's summary):
    `<condition>.<lap>.<stat>` (lap `lap_<n>` or `all`) with `.ci95_low`/`.ci95_high`;
    `cmp.<name>.<stat>` for a flat study's last-lap-minus-first comparisons and
    `cmp.<name>.<lap>.<stat>` for a protocol's condition differences, each with its CI and
    `.p_value`. A null is left out. Every part of a name is MLflow-safe (`metric_part`)."""
    out: dict[str, float] = {}
    for condition, laps in (summary.get("frameworks") or {}).items():
        for lap, stats in laps.items():
            _statistics(out, f"{metric_part(condition)}.{metric_part(lap)}", stats)
    for name, comparison in (summary.get("comparisons") or {}).items():
        _comparison(out, f"cmp.{metric_part(name)}", comparison)
    protocol = summary.get("protocol") or {}
    for name, per_lap in (protocol.get("comparisons") or {}).items():
        for lap, comparison in per_lap.items():
            _comparison(out, f"cmp.{metric_part(name)}.{metric_part(lap)}", comparison)
    return out


def metric_part(name: object) -> str:
    """One dot-separated part of a metric name: a protocol's condition label may hold `·`, spaces
    or dots, which MLflow refuses or would read as more parts; each becomes `_`."""
    return re.sub(r"[^A-Za-z0-9_-]", "_", str(name)) or "_"


def _statistics(out: dict[str, float], prefix: str, stats: Mapping[str, Any]) -> None:
    for stat, value in stats.items():
        if stat == "ci95" and isinstance(value, Mapping):
            for name, ci in value.items():
                _ci(out, f"{prefix}.{metric_part(name)}", ci)
        elif (number := _number(value)) is not None:
            out[f"{prefix}.{metric_part(stat)}"] = number


def _comparison(out: dict[str, float], prefix: str, comparison: Mapping[str, Any]) -> None:
    for stat, entry in comparison.items():
        if not isinstance(entry, Mapping):
            continue
        name = f"{prefix}.{metric_part(stat)}"
        if (difference := _number(entry.get("difference"))) is not None:
            out[name] = difference
        _ci(out, name, entry.get("ci95"))
        if (p := _number(entry.get("p_value"))) is not None:
            out[f"{name}.p_value"] = p


def _ci(out: dict[str, float], name: str, ci: Any) -> None:
    if isinstance(ci, Sequence) and not isinstance(ci, str) and len(ci) == 2:
        for bound, value in zip(("ci95_low", "ci95_high"), ci, strict=True):
            if (number := _number(value)) is not None:
                out[f"{name}.{bound}"] = number


def _number(value: Any) -> float | None:
    """A finite number as a float; None for a null, a flag, text or NaN (no comparable value)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value) if math.isfinite(value) else None


class ParentRun:
    """A study's parent run as a worker process sees it: its id only (the parent itself, with its
    logging thread, stays in the study's process). Sessions log under it as children."""

    def __init__(self, run_id: str) -> None:
        self.run_id: str | None = run_id
        self.started = threading.Event()
        self.started.set()


class MlflowTracker:
    """Every MLflow call runs on one worker thread, in order, so the session never waits on
    the tracking backend (import ≈2.5 s, SQLite commits, HTTP); `finish` drains the queue.

    `start(..., resumed=True)` reopens the run this directory logged to before (a resumed
    session, `exorun-sync`) and repairs it: see the module docstring."""

    def __init__(
        self,
        uri: str,
        experiment: str,
        cfg: DictConfig,
        run_dir: Path,
        tags: Mapping[str, str],
        run_name: str,
        parent: MlflowTracker | ParentRun | None = None,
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
        self.params = comparable_params(OmegaConf.to_container(cfg, resolve=True), overridden_keys(run_dir))  # type: ignore[arg-type]
        self.parent = parent
        self.launch_dir = launch_dir
        self.artifacts = artifacts
        self.run_id: str | None = None
        self.started = threading.Event()
        self.error: BaseException | None = None
        self._pending: list[MetricRow] = []
        # A resumed run: the metric steps it already has, per key (fetched on first use), so
        # nothing is sent twice. None for a fresh session's run: it has nothing yet.
        self._have: dict[str, set[int]] | None = None
        # This tracker created the run (also a resumed one whose run was not found, e.g. a sync of a
        # run never logged): the store holds only what this tracker sent, which `_have` already
        # knows, so nothing is asked of the store (≈40 % of a warm sync's CPU for a new run).
        self._created = False
        self._resumed = False
        self._queue: queue.Queue[Callable[[], None] | None] = queue.Queue()
        self._client: Any = None
        self._experiment_id = ""
        prefetch_mlflow()
        self._worker = threading.Thread(target=self._work, name="exorun-mlflow", daemon=True)
        self._worker.start()

    # -- session side: enqueue only -----------------------------------------------------
    def start(self, session_id: str, resumed: bool = False) -> None:
        self._resumed = resumed
        self._write_manifest(session_id, "RUNNING")
        self._queue.put(lambda: self._start(session_id, resumed))

    def catch_up(self, records: Sequence[Interaction]) -> None:
        batch = [m for step, rec in enumerate(records, start=1) for m in iteration_metrics(rec, step)]
        self._queue.put(lambda: self._log_metrics(batch))

    def log_iteration(self, record: Interaction, step: int) -> None:
        self._pending.extend(iteration_metrics(record, step))

    def log_lap(self, lap: int, metrics: Mapping[str, Any]) -> None:
        self._pending.extend(lap_metrics(lap, metrics, int(time.time() * 1000)))
        self._send_pending()

    def finish(
        self, status: str, summary: dict[str, Any] | None = None, timeout_s: float = 60.0, warn: bool = True
    ) -> None:
        if self._resumed and status == "FINISHED" and summary is not None:
            # A resumed session re-enters no lap it had finished, and the killed process may
            # not have sent those laps: send every lap (what the run has is skipped).
            for key, metrics in summary.get("laps", {}).items():
                self.log_lap(int(key.removeprefix("lap_")), metrics)
        if summary is not None:  # a study's parent: its summary, one value each (step 0)
            ts = int(time.time() * 1000)
            self._pending.extend((key, value, ts, 0) for key, value in study_metrics(summary).items())
        self._send_pending()
        self._write_manifest(None, status)
        self._queue.put(lambda: self._finish(status))
        self._queue.put(None)
        self._worker.join(timeout_s)
        if self.launch_dir is not None and self.complete:
            from exorun.records.jsonl import iter_jsonl

            iterations = sum(1 for _ in iter_jsonl(self.run_dir / "interactions.jsonl"))
            mark_synced(self.run_dir, self.run_id, status, self.uri, iterations)
        if self.error is not None and warn:
            warnings.warn(
                f"MLflow logging failed ({self.error}); the run's records are complete on disk in "
                f"{self.run_dir}: log them again with `exorun-sync {self.run_dir}`.",
                stacklevel=2,
            )

    @property
    def complete(self) -> bool:
        """MLflow has everything this tracker was given (only true once `finish` has drained it)."""
        return self.error is None and self.run_id is not None and not self._worker.is_alive()

    def describe(self) -> str:
        if self.error is not None or self.run_id is None:
            return f"MLflow: logging failed; log the run with `exorun-sync {self.run_dir}`"
        return f"MLflow: run {self.run_id} in {self.uri}"

    def _write_manifest(self, session_id: str | None, status: str) -> None:
        """What `exorun-sync` needs to log this run again from its files (sessions only)."""
        if self.launch_dir is None:
            return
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
            self._client, self._experiment_id = open_experiment(self.uri, self.experiment)
        return self._client

    def _start(self, session_id: str, resumed: bool) -> None:
        try:
            self._create_or_reopen(session_id, resumed)
        finally:
            self.started.set()

    def _create_or_reopen(self, session_id: str, resumed: bool) -> None:
        client = self._client_()  # first: it waits for the prefetching import
        tags = {**self.tags, "session_id": session_id}
        tags.setdefault("git_commit", git_commit(Path.cwd()))
        tags.update(standard_tags(tags["git_commit"]))
        if self.parent is not None:
            self.parent.started.wait(120)
            if self.parent.run_id:
                tags["mlflow.parentRunId"] = self.parent.run_id
        if resumed:
            self._have = {}  # the run may hold any part of what is sent again: send each step once
        run = self._existing_run(client, session_id) if resumed else None
        if run is not None:
            self.run_id = run.info.run_id
            if not (self.run_dir / RUN_ID_FILE).exists():  # found by its session_id tag
                _write_atomic(self.run_dir / RUN_ID_FILE, self.run_id)
            self._log_params(client, {k: v for k, v in self.params.items() if k not in run.data.params})
            self._log_tags(client, {k: v for k, v in tags.items() if k not in run.data.tags})
            client.update_run(self.run_id, status="RUNNING")
            return
        run = client.create_run(self._experiment_id, run_name=self.run_name, tags=tags)
        self.run_id = run.info.run_id
        self._created = True
        _write_atomic(self.run_dir / RUN_ID_FILE, self.run_id)
        kill_point("after_create_run")
        self._log_params(client, self.params)
        kill_point("after_params")

    def _existing_run(self, client: Any, session_id: str) -> Any:
        """The run this directory logged to before, if this store has it: by the id on disk,
        else by its session_id tag (a kill between `create_run` and writing the id)."""
        from mlflow.exceptions import MlflowException

        id_file = self.run_dir / RUN_ID_FILE
        if id_file.exists():
            try:
                return client.get_run(read_run_id(id_file))
            except MlflowException as exc:
                if exc.error_code != "RESOURCE_DOES_NOT_EXIST":
                    raise
                return None  # logged to another store (one moved aside, `exorun-sync --uri`): log it anew
        if "'" in session_id:  # not expressible in a filter string; ids exorun makes never hold one
            return None
        query = f"tags.session_id = '{session_id}'"
        found = client.search_runs([self._experiment_id], filter_string=query, max_results=1)
        return found[0] if found else None

    def _log_params(self, client: Any, params: Mapping[str, str]) -> None:
        from mlflow.entities import Param

        items = [Param(k, v[:6000]) for k, v in params.items()]
        for i in range(0, len(items), 100):  # log_batch takes at most 100 params a request
            client.log_batch(self.run_id, params=items[i : i + 100])

    def _log_tags(self, client: Any, tags: Mapping[str, str]) -> None:
        from mlflow.entities import RunTag

        items = [RunTag(k, v) for k, v in tags.items()]
        for i in range(0, len(items), 100):
            client.log_batch(self.run_id, tags=items[i : i + 100])

    def _log_metrics(self, batch: list[MetricRow]) -> None:
        client = self._client_()  # first: it waits for the prefetching import
        from mlflow.entities import Metric

        if self._have is not None:
            batch = self._not_yet_logged(client, batch)
        metrics = [Metric(k, v, ts, step) for k, v, ts, step in batch]
        for i in range(0, len(metrics), 1000):
            client.log_batch(self.run_id, metrics=metrics[i : i + 1000])
            kill_point("after_metrics_batch")

    def _not_yet_logged(self, client: Any, batch: list[MetricRow]) -> list[MetricRow]:
        """The metrics of `batch` whose (key, step) the resumed run lacks, each once: every
        exorun metric has one value per step (an interaction's index, or a lap)."""
        assert self._have is not None
        out = []
        for metric in batch:
            key, step = metric[0], metric[3]
            if key not in self._have:
                history = () if self._created else client.get_metric_history(self.run_id, key)
                self._have[key] = {m.step for m in history}
            if step not in self._have[key]:
                self._have[key].add(step)
                out.append(metric)
        return out

    def _finish(self, status: str) -> None:
        client = self._client_()
        # A resumed run may hold some artifacts already, or an older copy of a file that grew
        # since (a killed session's interactions.jsonl): send only what is missing or differs
        # in size. A directory goes as a whole; its files that did not change are overwritten
        # with themselves.
        have = self._artifact_sizes(client) if self._have is not None and not self._created else {}
        # The overrides go with every run that has them, whatever `artifacts` a caller set: with
        # config.yaml they say how to launch the run again.
        for name in dict.fromkeys((*self.artifacts, OVERRIDES_FILE)):
            path = self.run_dir / name
            if path.is_file():
                if have.get(name) != path.stat().st_size:  # stored under the same relative path
                    folder = Path(name).parent.as_posix()
                    client.log_artifact(self.run_id, str(path), artifact_path=None if folder == "." else folder)
            elif path.is_dir():
                files = (f for f in path.rglob("*") if f.is_file())
                if any(have.get(f.relative_to(self.run_dir).as_posix()) != f.stat().st_size for f in files):
                    client.log_artifacts(self.run_id, str(path), artifact_path=name)
        kill_point("before_set_terminated")
        client.set_terminated(self.run_id, status=status)

    def _artifact_sizes(self, client: Any, path: str | None = None) -> dict[str, int]:
        """Every artifact file of the run under `path`, by its path, with its size."""
        sizes: dict[str, int] = {}
        for info in client.list_artifacts(self.run_id, path):
            if info.is_dir:
                sizes.update(self._artifact_sizes(client, info.path))
            else:
                sizes[info.path] = int(info.file_size or 0)
        return sizes


def _write_atomic(path: Path, text: str) -> None:
    """Write `path` so a reader (or a process killed mid-write) sees all of it or none."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)
