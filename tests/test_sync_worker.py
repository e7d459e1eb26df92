"""The background sync worker (`exorun.tracking.worker`): one process per tracking store serves
many sessions' runs, a killed worker's run is synced by the next worker, and every sync records
what it cost in the run's `mlflow_sync.json`.

The units drive the hand-over and the worker's loop with stand-ins (a sleeping process for the
worker, a function for `sync_run`); the end-to-end tests run `exorun` sessions as processes
against a real SQLite store."""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Mapping
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import pytest

from exorun.records.jsonl import Problem, write_json_atomic
from exorun.tracking.manifest import KILL_AT_ENV, check_sync_marker
from exorun.tracking.sync import BackgroundTracker
from exorun.tracking.worker import FIGURES, IDLE_ENV, MAX_ATTEMPTS, QUEUE, WORKER_LOCK, Worker, hand_over, spool_dir
from tests.conftest import exorun_cmd, wait_gone

# Stands in for `exorun-sync --worker`: it only holds the inherited worker.lock until stopped.
SLEEPER = (sys.executable, "-c", "import time; time.sleep(120)")


def _run_dir(root: Path, name: str, status: str = "FINISHED") -> Path:
    run = root / name
    run.mkdir(parents=True)
    (run / "mlflow.json").write_text(json.dumps({"status": status}))
    return run


def _queued(spool: Path) -> list[dict[str, Any]]:
    return [json.loads(p.read_text()) for p in sorted((spool / QUEUE).glob("*.json"))]


def _lock_is_held(path: Path) -> bool:
    with open(path, "a") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        return False


def test_the_spool_sits_beside_a_sqlite_store_else_in_the_launch_dir(tmp_path):
    assert spool_dir(f"sqlite:///{tmp_path}/ml.db", tmp_path / "launch") == tmp_path / "ml.db.sync"
    assert spool_dir("http://127.0.0.1:5000", tmp_path) == tmp_path / "outputs" / "mlflow.sync"


def test_a_hand_over_starts_a_worker_only_when_none_is_alive(tmp_path):
    spool = tmp_path / "ml.db.sync"
    first = hand_over(_run_dir(tmp_path, "a"), spool, SLEEPER)
    try:
        assert first.started and first.pid is not None
        assert _lock_is_held(spool / WORKER_LOCK)  # by the worker: the session closed its copy
        second = hand_over(_run_dir(tmp_path, "b"), spool, SLEEPER)
        assert not second.started and second.pid == first.pid  # handed to the live one
        assert [Path(e["run_dir"]).name for e in _queued(spool)] == ["a", "b"]
    finally:
        os.kill(first.pid, signal.SIGTERM)
        os.waitpid(first.pid, 0)
    assert not _lock_is_held(spool / WORKER_LOCK)  # a dead worker holds nothing
    third = hand_over(_run_dir(tmp_path, "c"), spool, SLEEPER)
    try:
        assert third.started and third.pid != first.pid
    finally:
        os.kill(third.pid, signal.SIGTERM)
        os.waitpid(third.pid, 0)


def test_sessions_ending_together_start_one_worker(tmp_path):
    spool = tmp_path / "ml.db.sync"
    runs = [_run_dir(tmp_path, f"r{i}") for i in range(4)]
    with ThreadPoolExecutor(len(runs)) as pool:  # each hand-over opens its own files: they contend as processes do
        handovers = list(pool.map(lambda run: hand_over(run, spool, SLEEPER), runs))
    started = [h for h in handovers if h.started]
    try:
        assert len(started) == 1 and {h.pid for h in handovers} == {started[0].pid}
        assert len(_queued(spool)) == len(runs)
    finally:
        os.kill(started[0].pid, signal.SIGTERM)
        os.waitpid(started[0].pid, 0)


class FakeSync:
    """`sync_run` without MLflow: marks each run synced with the worker's cost figures."""

    def __init__(self, fail: set[str] = frozenset()) -> None:
        self.fail, self.seen = fail, []

    def __call__(self, run_dir: Path, cost: Any = None) -> Mapping[str, Any]:
        self.seen.append(run_dir.name)
        if run_dir.name in self.fail:
            raise RuntimeError("the store is unavailable")
        done = {"run_id": "0" * 32, "status": "FINISHED", "uri": "sqlite:///x", "iterations": 1, "sync": cost()}
        (run_dir / "mlflow_sync.json").write_text(json.dumps(done))
        return done


def _serve(spool: Path, sync: FakeSync) -> int:
    """One worker run over the spool (idle 0: it leaves once the queue is empty)."""
    fd = os.open(spool / WORKER_LOCK, os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX)
    return Worker(spool, fd, sync, idle_s=0).run()


def _queue(spool: Path, run: Path, attempts: int = 0) -> None:
    (spool / QUEUE).mkdir(parents=True, exist_ok=True)
    write_json_atomic(spool / QUEUE / f"{time.time_ns()}-{run.name}.json", {"run_dir": str(run), "attempts": attempts})


def test_a_worker_serves_every_queued_run_and_records_each_ones_cost(tmp_path):
    spool = tmp_path / "spool"
    for name in ("a", "b"):
        _queue(spool, _run_dir(tmp_path, name))
    sync = FakeSync()
    assert _serve(spool, sync) == 2 and sync.seen == ["a", "b"]
    assert _queued(spool) == []  # each entry leaves the queue once its run is marked synced
    costs = [json.loads((tmp_path / n / "mlflow_sync.json").read_text())["sync"] for n in ("a", "b")]
    assert [c["runs"] for c in costs] == [1, 2] and {c["by"] for c in costs} == {"worker"}
    assert all(c["cpu_s"] >= 0 and c["wall_s"] >= 0 for c in costs)
    figures = json.loads((spool / FIGURES).read_text())
    assert figures["state"] == "exited" and figures["runs"] == 2 and figures["pid"] == os.getpid()
    assert not _lock_is_held(spool / WORKER_LOCK)  # given up on leaving: the next hand-over starts one
    assert "synced by the sync worker" in (tmp_path / "a" / "mlflow_sync.log").read_text()


def test_a_failed_run_stays_queued_for_the_next_worker_and_one_that_keeps_failing_is_dropped(tmp_path):
    spool = tmp_path / "spool"
    _queue(spool, _run_dir(tmp_path, "bad"))
    _queue(spool, _run_dir(tmp_path, "good"))
    assert _serve(spool, FakeSync(fail={"bad"})) == 1  # the failure does not stop the worker
    (left,) = _queued(spool)
    assert Path(left["run_dir"]).name == "bad" and left["attempts"] == 1
    assert "left for the next sync" in (tmp_path / "bad" / "mlflow_sync.log").read_text()
    for _ in range(MAX_ATTEMPTS - 1):
        _serve(spool, FakeSync(fail={"bad"}))
    sync = FakeSync()
    assert _serve(spool, sync) == 0 and sync.seen == []  # dropped, not tried again
    assert _queued(spool) == [] and "gave up" in (tmp_path / "bad" / "mlflow_sync.log").read_text()


def test_a_run_restarted_since_it_was_queued_is_left_to_its_own_end(tmp_path):
    spool = tmp_path / "spool"
    _queue(spool, _run_dir(tmp_path, "resumed", status="RUNNING"))  # its end queues it again
    _queue(spool, tmp_path / "deleted")  # a run directory removed since
    sync = FakeSync()
    assert _serve(spool, sync) == 0 and sync.seen == [] and _queued(spool) == []


def test_the_sync_marker_may_carry_the_sync_cost_and_it_is_checked():
    done = {"run_id": "0" * 32, "status": "FINISHED", "uri": "sqlite:///x", "iterations": 3, "synced_at": "t"}
    assert check_sync_marker(done) == []
    assert check_sync_marker({**done, "sync": {"by": "worker", "cpu_s": 0.2, "wall_s": 0.4}}) == []
    bad = check_sync_marker({**done, "sync": {"by": "worker", "cpu_s": -1, "wall_s": "0.4"}})
    assert bad == [
        Problem("sync.cpu_s", "should be a number of seconds, at least 0"),
        Problem("sync.wall_s", "should be a number of seconds, at least 0"),
    ]


def test_a_spool_that_cannot_be_written_leaves_the_session_whole_and_says_how_to_log_it(tmp_path):
    (tmp_path / "a_file").write_text("")  # where the store's directory should be
    run = tmp_path / "run"
    tracker = BackgroundTracker(f"sqlite:///{tmp_path}/a_file/ml.db", "exorun", run, {}, "run", tmp_path, ["false"])
    tracker.start("s1")
    tracker.finish("FINISHED")  # does not raise: the records are complete, only MLflow waits
    said = tracker.describe()
    assert tracker.pid is None and "Not a directory" in said and f"exorun-sync {run}" in said
    assert json.loads((run / "mlflow.json").read_text())["status"] == "FINISHED"


# -- end to end: exorun sessions as processes --------------------------------------------------

SESSION = ("user=p1", "track.laps=1", "tracking.mode=background")


def _pid(stdout: str) -> int:
    return int(re.search(r"\(pid (\d+)\)", stdout)[1])


def _wait_synced(run_dir: Path, timeout_s: float = 180) -> dict[str, Any]:
    deadline = time.monotonic() + timeout_s
    while not (run_dir / "mlflow_sync.json").exists():
        assert time.monotonic() < deadline, (run_dir / "mlflow_sync.log").read_text()
        time.sleep(0.05)
    return json.loads((run_dir / "mlflow_sync.json").read_text())


def _runs(uri: str) -> list[Any]:
    from mlflow import MlflowClient

    client = MlflowClient(tracking_uri=uri)
    return client.search_runs([client.get_experiment_by_name("exorun").experiment_id])


def test_one_worker_serves_two_sessions(cli, tmp_path, monkeypatch):
    monkeypatch.setenv(IDLE_ENV, "300")  # alive between the two sessions; stopped below
    uri = f"sqlite:///{tmp_path}/ml.db"
    first = cli(*SESSION, f"tracking.uri={uri}", "hydra.run.dir=a")
    pid = _pid(first.stdout)
    try:
        assert "a new sync worker" in first.stdout
        a = _wait_synced(tmp_path / "a")
        second = cli(*SESSION, f"tracking.uri={uri}", "hydra.run.dir=b")
        assert _pid(second.stdout) == pid and "by the sync worker already running (1 run and" in second.stdout
        b = _wait_synced(tmp_path / "b")
    finally:
        os.kill(pid, signal.SIGTERM)  # stops it between runs
        wait_gone(pid)
    assert (a["sync"]["pid"], a["sync"]["runs"]) == (pid, 1) and (b["sync"]["pid"], b["sync"]["runs"]) == (pid, 2)
    # The worker's start-up (mlflow's import, opening the store) is charged to its first run.
    assert a["sync"]["cpu_s"] > b["sync"]["cpu_s"] > 0
    assert {r.info.run_name: r.info.status for r in _runs(uri)} == {"a": "FINISHED", "b": "FINISHED"}
    figures = json.loads((tmp_path / "ml.db.sync" / FIGURES).read_text())
    assert figures["state"] == "exited" and figures["runs"] == 2


def test_a_killed_workers_run_is_synced_by_the_next_worker(cli, tmp_path, monkeypatch):
    uri = f"sqlite:///{tmp_path}/ml.db"
    monkeypatch.setenv(KILL_AT_ENV, "after_metrics_batch")  # the worker inherits it and dies mid-run
    killed = cli(*SESSION, f"tracking.uri={uri}", "hydra.run.dir=a")
    wait_gone(_pid(killed.stdout))
    assert not (tmp_path / "a" / "mlflow_sync.json").exists()
    (partial,) = _runs(uri)
    assert partial.info.status == "RUNNING"
    (queued,) = _queued(tmp_path / "ml.db.sync")
    assert queued["run_dir"] == str(tmp_path / "a")  # still queued: only a synced run leaves the queue

    monkeypatch.delenv(KILL_AT_ENV)
    after = cli(*SESSION, f"tracking.uri={uri}", "hydra.run.dir=b")
    assert "a new sync worker" in after.stdout and _pid(after.stdout) != _pid(killed.stdout)
    a, b = _wait_synced(tmp_path / "a"), _wait_synced(tmp_path / "b")
    assert a["sync"]["pid"] == b["sync"]["pid"] == _pid(after.stdout)
    runs = {r.info.run_name: r for r in _runs(uri)}
    assert set(runs) == {"a", "b"} and runs["a"].info.run_id == partial.info.run_id  # repaired, not logged anew
    assert {r.info.status for r in runs.values()} == {"FINISHED"}
    assert _queued(tmp_path / "ml.db.sync") == []

    by_hand = subprocess.run([*exorun_cmd("exorun-sync"), str(tmp_path / "a")], capture_output=True, text=True)
    assert by_hand.returncode == 0 and "s CPU" in by_hand.stdout, by_hand.stderr
    again = json.loads((tmp_path / "a" / "mlflow_sync.json").read_text())
    assert again["sync"]["by"] == "exorun-sync" and again["sync"]["cpu_s"] > 0


@contextlib.contextmanager
def _full_disk(path: Path):
    """A 64 KiB tmpfs filled up (the CI runs as root); skipped where mounting is not allowed."""
    path.mkdir()
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(path)], capture_output=True)
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {proc.stderr.decode().strip()}")
    try:
        with contextlib.suppress(OSError), open(path / "filler", "wb", buffering=0) as fh:
            while True:
                fh.write(b"x" * 4096)
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], check=False)


def test_a_full_disk_under_the_store_is_one_clear_line_and_the_run_syncs_later(cli, tmp_path):
    with _full_disk(tmp_path / "disk") as disk:
        uri = f"sqlite:///{disk}/ml.db"  # its spool, beside it, cannot be written
        proc = cli(*SESSION, f"tracking.uri={uri}", "hydra.run.dir=run")  # the session itself succeeds
        (line,) = [line for line in proc.stdout.splitlines() if line.startswith("MLflow:")]
        assert "No space left on device" in line and f"exorun-sync {tmp_path / 'run'}" in line
        assert "Traceback" not in proc.stdout + proc.stderr
        (disk / "filler").unlink()  # space freed, enough for a store
        subprocess.run(["mount", "-o", "remount,size=16m", str(disk)], check=True)
        sync = subprocess.run([*exorun_cmd("exorun-sync"), str(tmp_path / "run")], capture_output=True, text=True)
        assert sync.returncode == 0, sync.stderr
        assert {r.info.status for r in _runs(uri)} == {"FINISHED"}
