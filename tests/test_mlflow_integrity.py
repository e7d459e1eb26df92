"""MLflow integrity under concurrency and kills, with real processes (`exorun`, `exorun-sync`).

Concurrent first use of a fresh SQLite store, a sync SIGKILLed at each named point and the
next sync repairing the run, and damaged manifests refused in one line.
"""

import json
import os
import re
import shutil
import sqlite3
import subprocess
from pathlib import Path
from typing import Any

import pytest
from mlflow import MlflowClient
from omegaconf import OmegaConf

from exorun.records.jsonl import read_jsonl
from exorun.tracking.manifest import KILL_AT_ENV, KILL_POINTS
from exorun.tracking.mlflow_tracker import OVERRIDES_FILE, comparable_params, overridden_keys, stuck_migration
from tests.conftest import exorun_cmd, wait_gone

ITERATION_METRICS = ("likert", "reward", "scale_pct", "delay_s", "interpreter_latency_s")
ARTIFACTS = ("config.yaml", "interactions.jsonl", "summary.json", "events.jsonl")
SESSION = ("user=p1", "track.laps=1")


def _tracking(uri: str, mode: str) -> tuple[str, str]:
    return f"tracking.uri={uri}", f"tracking.mode={mode}"


def _env(kill_at: str | None) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != KILL_AT_ENV}
    if kill_at is not None:
        env[KILL_AT_ENV] = kill_at
    return env


def _start(cwd: Path, *args: str, script: str = "exorun", kill_at: str | None = None) -> subprocess.Popen:
    return subprocess.Popen(
        [*exorun_cmd(script), *args],
        cwd=cwd,
        env=_env(kill_at),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _run(cwd: Path, *args: str, script: str = "exorun", kill_at: str | None = None) -> subprocess.CompletedProcess:
    proc = _start(cwd, *args, script=script, kill_at=kill_at)
    out, err = proc.communicate(timeout=240)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def _sync(cwd: Path, *args: str) -> subprocess.CompletedProcess:
    return _run(cwd, *args, script="exorun-sync")


def _runs(client: MlflowClient) -> list[Any]:
    exp = client.get_experiment_by_name("exorun")
    return client.search_runs([exp.experiment_id])


def _artifacts(client: MlflowClient, run_id: str, path: str | None = None) -> dict[str, int]:
    sizes: dict[str, int] = {}
    for info in client.list_artifacts(run_id, path):
        if info.is_dir:
            sizes.update(_artifacts(client, run_id, info.path))
        else:
            sizes[info.path] = info.file_size
    return sizes


def _identity(path: Path) -> tuple[int, int]:
    """Inode and change time: MLflow copies an artifact's mtime, but a new copy gets new ones of these."""
    st = path.stat()
    return st.st_ino, st.st_ctime_ns


def _snapshot(client: MlflowClient, run_id: str) -> tuple:
    """Everything a sync could add to a run, with each metric value's timestamp and each
    stored artifact file's identity (so a re-sent copy shows even when its content is the same)."""
    run = client.get_run(run_id)
    history = {
        k: sorted((m.step, m.value, m.timestamp) for m in client.get_metric_history(run_id, k))
        for k in run.data.metrics
    }
    root = Path(run.info.artifact_uri.removeprefix("file://"))
    stored = {p.relative_to(root).as_posix(): _identity(p) for p in root.rglob("*") if p.is_file()}
    return run.info.status, run.data.params, run.data.tags, history, stored


def _assert_complete(client: MlflowClient, run_dir: Path) -> str:
    """The run `run_dir` logged holds everything its files say, each metric step once (a resumed
    session's params are those of config.yaml too: `resume` is not a param)."""
    run_id = (run_dir / "mlflow_run_id").read_text()
    run = client.get_run(run_id)
    records = read_jsonl(run_dir / "interactions.jsonl")
    summary = json.loads((run_dir / "summary.json").read_text())
    cfg = OmegaConf.to_container(OmegaConf.load(run_dir / "config.yaml"), resolve=True)
    assert run.info.status == "FINISHED"
    assert run.data.params == comparable_params(cfg, overridden_keys(run_dir))
    assert run.data.params["bandit.scale_arms"] == "7"
    tags = run.data.tags
    assert tags["participant"] == cfg["user"]["id"] and tags["seed"] == str(cfg["seed"])
    assert tags["session_id"] == json.loads((run_dir / "session.json").read_text())["session_id"]
    assert tags["framework"] == "f3" and tags["git_commit"]
    assert records
    for key in ITERATION_METRICS:
        history = sorted(client.get_metric_history(run_id, key), key=lambda m: m.step)
        assert [m.step for m in history] == list(range(1, len(records) + 1)), key  # every step, once
    likert = sorted(client.get_metric_history(run_id, "likert"), key=lambda m: m.step)
    assert [m.value for m in likert] == [r["likert"] for r in records]
    lap_1 = {k: float(v) for k, v in summary["laps"]["lap_1"].items() if v is not None}
    # each lap's metric under `lap_<stat>` (step = lap) and under its own key `lap_1.<stat>`
    laps = {**{f"lap_{k}": v for k, v in lap_1.items()}, **{f"lap_1.{k}": v for k, v in lap_1.items()}}
    assert lap_1
    for key, value in laps.items():
        assert [(m.step, m.value) for m in client.get_metric_history(run_id, key)] == [(1, value)], key
    assert set(run.data.metrics) == {*ITERATION_METRICS, *laps}
    sizes = _artifacts(client, run_id)
    names = [*ARTIFACTS, *[OVERRIDES_FILE] * (run_dir / OVERRIDES_FILE).is_file()]
    assert {name: sizes.get(name) for name in names} == {n: (run_dir / n).stat().st_size for n in names}
    done = json.loads((run_dir / "mlflow_sync.json").read_text())
    assert (done["run_id"], done["status"], done["iterations"]) == (run_id, "FINISHED", len(records))
    return run_id


# -- (a) concurrent first use of a fresh store ---------------------------------------------


def test_two_sessions_on_a_fresh_store_at_once_both_log_completely(tmp_path):
    db = tmp_path / "mlflow.db"
    uri = f"sqlite:///{db}"
    procs = [
        _start(tmp_path, *SESSION, f"seed={i}", *_tracking(uri, "foreground"), f"hydra.run.dir=s{i}") for i in (0, 1)
    ]
    for proc in procs:
        out, err = proc.communicate(timeout=240)
        assert proc.returncode == 0, err
        assert "MLflow logging failed" not in err and "MLflow: run " in out
    assert stuck_migration(db) == []
    client = MlflowClient(tracking_uri=uri)
    assert len(_runs(client)) == 2
    assert len({_assert_complete(client, tmp_path / f"s{i}") for i in (0, 1)}) == 2


def test_two_sweeps_on_a_fresh_store_at_once_both_log_completely(tmp_path):
    db = tmp_path / "mlflow.db"
    uri = f"sqlite:///{db}"
    launchers = (("hydra/launcher=joblib", "hydra.launcher.n_jobs=2"), ("hydra/launcher=basic",))
    procs = [
        _start(tmp_path, "-m", *launcher, "seed=0,1", "track.laps=1", f"tracking.uri={uri}", f"hydra.sweep.dir=sw{i}")
        for i, launcher in enumerate(launchers)
    ]
    for proc in procs:
        out, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
        assert "2 jobs" in out and "MLflow logging failed" not in err
    assert stuck_migration(db) == []
    client = MlflowClient(tracking_uri=uri)
    jobs = sorted(p.parent for p in tmp_path.glob("sw*/*/interactions.jsonl"))
    assert len(jobs) == 4 and len(_runs(client)) == 4
    assert len({_assert_complete(client, job) for job in jobs}) == 4


# -- (b) a kill at any point is repaired by the next sync ----------------------------------

# What each kill point leaves in MLflow: (status, params?, iteration metrics?, lap metrics?, artifacts?)
LEFT_BY_KILL = {
    "after_create_run": ("RUNNING", False, False, False, False),
    "after_params": ("RUNNING", True, False, False, False),
    "after_metrics_batch": ("RUNNING", True, True, False, False),
    "before_set_terminated": ("RUNNING", True, True, True, True),
    "before_mark_synced": ("FINISHED", True, True, True, True),
}


def _left(client: MlflowClient, run: Any) -> tuple:
    metrics = set(run.data.metrics)
    return (
        run.info.status,
        bool(run.data.params),
        "likert" in metrics,
        any(k.startswith("lap_") for k in metrics),
        bool(client.list_artifacts(run.info.run_id)),
    )


def test_every_kill_point_is_covered():
    assert set(LEFT_BY_KILL) == set(KILL_POINTS)


@pytest.mark.parametrize("point", KILL_POINTS)
def test_a_sync_killed_at_any_point_is_repaired_by_the_next_and_a_third_adds_nothing(tmp_path, point):
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    run_dir = tmp_path / "run"
    # The session itself never imports mlflow; the detached sync it starts inherits the hook.
    proc = _run(tmp_path, *SESSION, *_tracking(uri, "background"), "hydra.run.dir=run", kill_at=point)
    assert proc.returncode == 0, proc.stderr
    wait_gone(int(re.search(r"\(pid\s+(\d+)\)", proc.stdout)[1]))
    assert not (run_dir / "mlflow_sync.json").exists(), (run_dir / "mlflow_sync.log").read_text()
    client = MlflowClient(tracking_uri=uri)
    (partial,) = _runs(client)
    assert _left(client, partial) == LEFT_BY_KILL[point]

    sync = _sync(tmp_path, str(run_dir))
    assert sync.returncode == 0, sync.stderr
    run_id = _assert_complete(client, run_dir)
    assert run_id == partial.info.run_id and len(_runs(client)) == 1  # repaired in place, not logged anew
    before = _snapshot(client, run_id)

    again = _sync(tmp_path, str(run_dir))
    assert again.returncode == 0, again.stderr
    assert _snapshot(client, run_id) == before
    assert len(_runs(client)) == 1


def test_a_session_killed_after_create_run_is_repaired_by_its_resume(tmp_path):
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    run_dir = tmp_path / "run"
    args = (*SESSION, f"tracking.uri={uri}", "tracking.mode=foreground", "hydra.run.dir=run")
    killed = _run(tmp_path, *args, kill_at="after_create_run")
    assert killed.returncode == -9, killed.stderr
    client = MlflowClient(tracking_uri=uri)
    (partial,) = _runs(client)
    assert not partial.data.params and not (run_dir / "mlflow_sync.json").exists()

    # Killed after the session had finished (its summary written), the resume completes the run
    # from its files as exorun-sync does; killed earlier, the resumed session logs it.
    resumed = _run(tmp_path, f"resume={run_dir}")
    assert resumed.returncode == 0, resumed.stderr
    assert _assert_complete(client, run_dir) == partial.info.run_id and len(_runs(client)) == 1


def test_a_kill_before_the_run_id_is_written_finds_the_run_by_its_session_id(tmp_path):
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    run_dir = tmp_path / "run"
    proc = _run(tmp_path, *SESSION, f"tracking.uri={uri}", "tracking.mode=background", "hydra.run.dir=run")
    assert proc.returncode == 0, proc.stderr
    wait_gone(int(re.search(r"\(pid\s+(\d+)\)", proc.stdout)[1]))
    (run_dir / "mlflow_run_id").unlink()  # as if killed between create_run and writing the id
    (run_dir / "mlflow_sync.json").unlink()
    assert _sync(tmp_path, str(tmp_path)).returncode == 0
    client = MlflowClient(tracking_uri=uri)
    (run,) = _runs(client)
    assert _assert_complete(client, run_dir) == run.info.run_id


# -- (c) damaged manifests and stores: one line, exit 2 --------------------------------------


@pytest.fixture(scope="module")
def synced_run(tmp_path_factory) -> tuple[Path, str]:
    """One session logged completely (foreground); tests damage copies of its directory."""
    root = tmp_path_factory.mktemp("synced")
    uri = f"sqlite:///{root}/mlflow.db"
    proc = _run(root, *SESSION, f"tracking.uri={uri}", "tracking.mode=foreground", "hydra.run.dir=run")
    assert proc.returncode == 0, proc.stderr
    return root / "run", uri


def _truncate(path: Path) -> None:
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


def _bad_status(path: Path) -> None:
    path.write_text(json.dumps({**json.loads(path.read_text()), "status": "DONE"}))


DAMAGE = {
    "truncated manifest": ("mlflow.json", _truncate, "not valid JSON"),
    "manifest with an unknown status": ("mlflow.json", _bad_status, "status"),
    "truncated run id": ("mlflow_run_id", _truncate, "truncated"),
    "truncated sync marker": ("mlflow_sync.json", _truncate, "not valid JSON"),
}


@pytest.mark.parametrize("case", DAMAGE)
def test_a_damaged_file_is_one_line_exit_2_and_touches_nothing(synced_run, tmp_path, case):
    original, uri = synced_run
    name, damage, what = DAMAGE[case]
    run_dir = tmp_path / "runs" / "r"
    shutil.copytree(original, run_dir)
    damage(run_dir / name)
    # A marked run is synced only when named itself; a damaged marker is found scanning its parent.
    target = run_dir.parent if name == "mlflow_sync.json" else run_dir
    proc = _sync(tmp_path, str(target))
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert proc.stderr.startswith("exorun-sync: ") and proc.stderr.count("\n") == 1, proc.stderr
    assert str(run_dir / name) in proc.stderr and what in proc.stderr
    assert "Traceback" not in proc.stderr
    assert len(_runs(MlflowClient(tracking_uri=uri))) == 1  # nothing logged anew from a damaged run


def _stuck_store(db: Path) -> None:
    """What two processes creating a store at once left behind (a partial Alembic batch migration)."""
    with sqlite3.connect(db) as con:
        con.execute("CREATE TABLE _alembic_tmp_metrics (x INTEGER)")


def test_a_store_stuck_mid_migration_is_one_paragraph_naming_it(synced_run, tmp_path):
    original, _ = synced_run
    run_dir = tmp_path / "r"
    shutil.copytree(original, run_dir)
    for name in ("mlflow_run_id", "mlflow_sync.json"):
        (run_dir / name).unlink()
    db = tmp_path / "stuck.db"
    _stuck_store(db)
    proc = _sync(tmp_path, "--uri", f"sqlite:///{db}", str(run_dir))
    assert proc.returncode == 2, proc.stderr
    (line,) = [line for line in proc.stderr.splitlines() if line.startswith("exorun-sync:")]  # MLflow logs the rest
    assert str(db) in line and "_alembic_tmp_metrics" in line and f"mv {db}" in line
    assert "Traceback" not in proc.stderr and not (run_dir / "mlflow_sync.json").exists()


def test_a_sweep_on_a_stuck_store_starts_no_job(tmp_path):
    db = tmp_path / "stuck.db"
    _stuck_store(db)
    proc = _run(tmp_path, "-m", "seed=0,1", "track.laps=1", f"tracking.uri=sqlite:///{db}", "hydra.sweep.dir=sw")
    assert proc.returncode == 2, proc.stderr
    assert "StoreError" in proc.stderr and str(db) in proc.stderr and "Traceback" not in proc.stderr
    assert not list(tmp_path.glob("sw/*/interactions.jsonl"))
