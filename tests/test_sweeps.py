"""Sweeps and shared tracking, end to end in subprocesses (launchers, MLflow, a server)."""

import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest
from mlflow import MlflowClient


def _sweep_dir(tmp_path: Path) -> Path:
    (d,) = [p.parent for p in tmp_path.glob("outputs/multirun/*/*/multirun.yaml")]
    return d


def _runs(uri: str):
    client = MlflowClient(tracking_uri=uri)
    exp = client.get_experiment_by_name("exorun")
    return client, client.search_runs([exp.experiment_id])


def test_two_job_joblib_sweep_with_sqlite(cli, tmp_path):
    uri = f"sqlite:///{tmp_path}/ml.db"
    proc = cli(
        "-m",
        "hydra/launcher=joblib",
        "hydra.launcher.n_jobs=2",
        "seed=0,1",
        "track.laps=1",
        f"tracking.uri={uri}",
        timeout=300,
    )
    assert "sweep:" in proc.stdout and "2 jobs" in proc.stdout
    d = _sweep_dir(tmp_path)
    assert (d / "sweep_summary.md").exists() and len(list(d.glob("*/interactions.jsonl"))) == 2
    _, runs = _runs(uri)
    assert len(runs) == 2 and {r.info.status for r in runs} == {"FINISHED"}
    assert {r.data.tags["seed"] for r in runs} == {"0", "1"}


def test_basic_launcher_sweep_summary_groups_by_configuration(cli, tmp_path):
    cli("-m", "bandit.scale_arms=4,7", "seed=0,1", "track.laps=1", "tracking=none", timeout=300)
    import json

    out = json.loads((_sweep_dir(tmp_path) / "sweep_summary.json").read_text())
    assert out["jobs"] == 4
    assert sorted(r["config"] for r in out["configurations"]) == [
        "bandit.scale_arms=4",
        "bandit.scale_arms=7",
    ]
    assert all(r["jobs"] == 2 for r in out["configurations"])


def test_submitit_local_launcher(cli, tmp_path):
    cli("-m", "hydra/launcher=submitit_local", "seed=0,1", "track.laps=1", "tracking=none", timeout=300)
    d = _sweep_dir(tmp_path)
    assert (d / ".submitit").is_dir() and len(list(d.glob("*/summary.json"))) == 2


def test_slurm_launcher_config_composes(cli):
    out = cli("hydra/launcher=slurm", "--cfg", "hydra", "-p", "hydra.launcher").stdout
    assert "SlurmLauncher" in out and "array_parallelism: 64" in out


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def mlflow_server(tmp_path):
    port = _free_port()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mlflow",
            "server",
            "--host",
            "127.0.0.1",
            "--port",
            str(port),
            "--backend-store-uri",
            f"sqlite:///{tmp_path}/server.db",
            "--artifacts-destination",
            str(tmp_path / "artifacts"),
            "--workers",
            "1",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 90
    while True:
        try:
            with urllib.request.urlopen(f"{url}/health", timeout=2) as r:
                if r.status == 200:
                    break
        except OSError:
            if time.monotonic() > deadline or proc.poll() is not None:
                proc.kill()
                pytest.fail("mlflow server did not start on 127.0.0.1")
            time.sleep(0.5)
    yield url
    proc.terminate()
    proc.wait(10)


def test_two_job_sweep_against_a_tracking_server(cli, mlflow_server):
    cli("-m", "seed=0,1", "track.laps=1", f"tracking.uri={mlflow_server}", timeout=300)
    client, runs = _runs(mlflow_server)
    assert len(runs) == 2 and {r.info.status for r in runs} == {"FINISHED"}
    assert {a.path for a in client.list_artifacts(runs[0].info.run_id)} >= {
        "interactions.jsonl",
        "summary.json",
    }


def test_study_logs_parent_and_child_runs(cli, tmp_path):
    uri = f"sqlite:///{tmp_path}/ml.db"
    cli("protocol=pilot_flat", "study.frameworks=[f1,f3]", "track.laps=1", f"tracking.uri={uri}", timeout=300)
    client, runs = _runs(uri)
    parents = [r for r in runs if r.data.tags.get("kind") == "study"]
    children = [r for r in runs if r.data.tags.get("mlflow.parentRunId")]
    assert len(parents) == 1 and len(children) == 6
    assert {c.data.tags["mlflow.parentRunId"] for c in children} == {parents[0].info.run_id}
    artifacts = {a.path for a in client.list_artifacts(parents[0].info.run_id)}
    assert {"report.md", "summary.json", "figures"} <= artifacts
