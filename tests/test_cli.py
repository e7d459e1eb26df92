"""The `exorun` command end to end, in subprocesses, as a user runs it."""

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from exorun.records.jsonl import read_jsonl
from tests.conftest import exorun_cmd

VOLATILE = ("timestamp", "session_id", "record_id", "latency_s")


def _stable(records):
    return [{k: v for k, v in r.items() if k not in VOLATILE} for r in records]


def _run_dir(stdout: str) -> Path:
    line = next(line for line in stdout.splitlines() if line.startswith("run directory:"))
    return Path(line.split(":", 1)[1].strip())


def _wait_for_sync(run_dir: Path, timeout_s: float = 90) -> dict:
    deadline = time.monotonic() + timeout_s
    while not (run_dir / "mlflow_sync.json").exists():
        assert time.monotonic() < deadline, (run_dir / "mlflow_sync.log").read_text()
        time.sleep(0.05)
    return json.loads((run_dir / "mlflow_sync.json").read_text())


def _mlflow_runs(uri: str):
    from mlflow import MlflowClient

    client = MlflowClient(tracking_uri=uri)
    exp = client.get_experiment_by_name("exorun")
    return client, client.search_runs([exp.experiment_id])


def test_default_session_end_to_end_with_mlflow(cli, tmp_path):
    uri = f"sqlite:///{tmp_path}/ml.db"
    proc = cli("user=p3", f"tracking.uri={uri}")
    assert "lap" in proc.stdout and "one-shot" in proc.stdout
    assert "MLflow: logging this run in the background" in proc.stdout
    run_dir = _run_dir(proc.stdout)
    assert run_dir.is_relative_to(tmp_path / "outputs")
    records = read_jsonl(run_dir / "interactions.jsonl")
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["participant"] == "p3" and summary["interactions"] == len(records)

    done = _wait_for_sync(run_dir)  # the detached exorun-sync the session started at its end
    client, (run,) = _mlflow_runs(uri)
    assert done["run_id"] == run.info.run_id and done["iterations"] == len(records)
    assert run.info.status == "FINISHED"
    assert run.data.tags["participant"] == "p3" and run.data.tags["framework"] == "f3"
    assert run.data.tags["seed"] == "0" and "git_commit" in run.data.tags
    assert run.data.params["bandit.scale_arms"] == "7"
    assert run.data.params["user.id"] == "p3"
    likert = client.get_metric_history(run.info.run_id, "likert")
    assert [m.value for m in sorted(likert, key=lambda m: m.step)] == [r["likert"] for r in records]
    assert run.data.metrics["lap_episodes"] == summary["laps"]["lap_2"]["episodes"]
    artifacts = {a.path for a in client.list_artifacts(run.info.run_id)}
    assert {"config.yaml", "interactions.jsonl", "summary.json"} <= artifacts


def test_foreground_and_background_log_the_same_run(cli, tmp_path):
    uri = f"sqlite:///{tmp_path}/ml.db"
    cli("user=p2", "track.laps=1", f"tracking.uri={uri}", "tracking.mode=foreground", "hydra.run.dir=fg")
    assert (tmp_path / "fg" / "mlflow_sync.json").exists()  # logged live, complete before the process exited
    cli("user=p2", "track.laps=1", f"tracking.uri={uri}", "tracking.mode=background", "hydra.run.dir=bg")
    _wait_for_sync(tmp_path / "bg")
    client, runs = _mlflow_runs(uri)

    def content(run):
        run_id = run.info.run_id
        history = {k: [(m.step, m.value) for m in client.get_metric_history(run_id, k)] for k in run.data.metrics}
        history["interpreter_latency_s"] = len(history["interpreter_latency_s"])  # timing differs run to run
        tags = {k: v for k, v in run.data.tags.items() if not k.startswith("mlflow.") and k != "session_id"}
        params = {k: v for k, v in run.data.params.items() if k != "tracking.mode"}  # the one override that differs
        return run.info.status, tags, params, {k: sorted(v) if isinstance(v, list) else v for k, v in history.items()}

    by_name = {r.info.run_name: r for r in runs}
    assert content(by_name["fg"]) == content(by_name["bg"])


def test_exorun_sync_logs_a_killed_run_and_the_resume_completes_it(cli, tmp_path):
    uri = f"sqlite:///{tmp_path}/ml.db"
    args = ("user=p1", "track.laps=1", f"tracking.uri={uri}", "tracking.mode=background", "hydra.run.dir=k")
    proc = cli(*args, "debug.sigkill_after_records=6", check=False)
    assert proc.returncode == -signal.SIGKILL
    run_dir = tmp_path / "k"
    assert json.loads((run_dir / "mlflow.json").read_text())["status"] == "RUNNING"
    assert not (run_dir / "mlflow_sync.json").exists()  # a SIGKILL leaves no time to start the sync

    sync = subprocess.run([*exorun_cmd("exorun-sync"), str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert sync.returncode == 0, sync.stderr
    client, (run,) = _mlflow_runs(uri)
    assert run.info.status == "KILLED" and len(client.get_metric_history(run.info.run_id, "likert")) == 6

    cli(f"resume={run_dir}")
    done = _wait_for_sync(run_dir)
    records = read_jsonl(run_dir / "interactions.jsonl")
    client, (again,) = _mlflow_runs(uri)  # the same run, completed: nothing lost, nothing twice
    assert again.info.run_id == run.info.run_id == done["run_id"] and again.info.status == "FINISHED"
    likert = sorted(client.get_metric_history(run.info.run_id, "likert"), key=lambda m: m.step)
    assert [(m.step, m.value) for m in likert] == [(i + 1, r["likert"]) for i, r in enumerate(records)]
    assert len(client.get_metric_history(run.info.run_id, "lap_episodes")) == 1

    nothing = subprocess.run([*exorun_cmd("exorun-sync"), str(tmp_path)], capture_output=True, text=True)
    assert nothing.returncode == 0 and "already in MLflow" in nothing.stdout
    (tmp_path / "empty").mkdir()
    wrong = subprocess.run([*exorun_cmd("exorun-sync"), str(tmp_path / "empty")], capture_output=True, text=True)
    assert wrong.returncode == 2 and "no exorun run" in wrong.stderr and "Traceback" not in wrong.stderr
    resync = subprocess.run([*exorun_cmd("exorun-sync"), str(run_dir)], capture_output=True, text=True, timeout=120)
    assert resync.returncode == 0, resync.stderr  # idempotent: a synced run synced again adds nothing
    assert len(client.get_metric_history(run.info.run_id, "likert")) == len(records)
    assert len(client.get_metric_history(run.info.run_id, "lap_episodes")) == 1


def test_bad_override_is_one_paragraph_and_writes_no_state(cli, tmp_path):
    proc = cli("tracking=none", "bandit.scale_arms=0", check=False)
    assert proc.returncode == 2
    assert "bandit.scale_arms" in proc.stderr and "Traceback" not in proc.stderr + proc.stdout
    assert not list(tmp_path.glob("outputs/**/interactions.jsonl"))
    assert not list(tmp_path.glob("outputs/**/session.json"))


def test_unknown_choice_lists_the_options(cli):
    proc = cli("user=p9", check=False)
    assert proc.returncode != 0
    assert "p1" in proc.stderr and "p3" in proc.stderr and "Traceback" not in proc.stderr


def test_help_and_cfg_job(cli):
    help_out = cli("--help").stdout
    assert "exorun" in help_out and "resume=" in help_out
    assert "framework: f1, f2, f2_loop, f3, f3_single" in help_out
    protocols = next(line for line in help_out.splitlines() if line.startswith("protocol: "))
    assert {"drift", "pilot"} <= set(protocols.removeprefix("protocol: ").split(", "))
    job = cli("--cfg", "job", "bandit.scale_arms=13").stdout
    assert "scale_arms: 13" in job and "preferences" in job
    completion = cli("-sc", "install=bash").stdout
    assert "complete" in completion


@pytest.mark.parametrize("where", ["mid_episode", "episode_end", "task_after_episode", "last"])
def test_sigkill_then_resume(cli, tmp_path, where):
    """Kill at a point of each kind; the resumed run's records equal an uninterrupted run's."""
    cli("tracking=none", "user=p2", "seed=4", "hydra.run.dir=ref")
    ref_records = read_jsonl(tmp_path / "ref" / "interactions.jsonl")
    ends = [i for i, r in enumerate(ref_records) if r["episode_end"] is not None]
    kill_at = {
        "mid_episode": next(i for i, r in enumerate(ref_records) if r["episode_end"] is None) + 1,
        "episode_end": ends[0] + 1,
        "task_after_episode": ends[len(ends) // 2] + 1,
        "last": len(ref_records),
    }[where]

    killed = cli(
        "tracking=none", "user=p2", "seed=4", "hydra.run.dir=k", f"debug.sigkill_after_records={kill_at}", check=False
    )
    assert killed.returncode in (-signal.SIGKILL, 128 + signal.SIGKILL)
    assert len(read_jsonl(tmp_path / "k" / "interactions.jsonl")) == kill_at
    # Killed between the run file and the participant history: one record behind.
    assert len(read_jsonl(tmp_path / "k" / "participants" / "p2" / "history.jsonl")) == kill_at - 1

    cli("resume=k")
    resumed = read_jsonl(tmp_path / "k" / "interactions.jsonl")
    history = read_jsonl(tmp_path / "k" / "participants" / "p2" / "history.jsonl")
    assert _stable(resumed) == _stable(ref_records)  # nothing lost, nothing duplicated
    assert [h["record_id"] for h in history] == [r["record_id"] for r in resumed]
    assert len({r["record_id"] for r in resumed}) == len(resumed)
    events = read_jsonl(tmp_path / "k" / "events.jsonl")
    assert any("resumed_from" in e["info"] for e in events)
    assert (
        json.loads((tmp_path / "k" / "summary.json").read_text())["laps"]
        == json.loads((tmp_path / "ref" / "summary.json").read_text())["laps"]
    )


def test_resume_of_a_finished_run_changes_nothing(cli, tmp_path):
    cli("tracking=none", "hydra.run.dir=done", "track.laps=1")
    before = (tmp_path / "done" / "interactions.jsonl").read_text()
    cli("resume=done")
    assert (tmp_path / "done" / "interactions.jsonl").read_text() == before


def test_resume_of_nonexistent_dir_is_a_clear_error(cli):
    proc = cli("resume=nowhere", check=False)
    assert proc.returncode == 2 and "cannot resume" in proc.stderr


def test_runs_from_any_directory(cli, tmp_path):
    sub = tmp_path / "deep" / "dir"
    sub.mkdir(parents=True)
    os.chdir(sub)
    proc = cli("tracking=none", "track.laps=1")
    assert proc.returncode == 0


def test_a_failed_session_is_logged_in_the_background_as_failed(make_cfg, tmp_path):
    from omegaconf import OmegaConf

    from exorun.app.factory import build_components, session_spec
    from exorun.session.session import Session
    from exorun.tracking.sync import BackgroundTracker

    uri = f"sqlite:///{tmp_path}/ml.db"
    cfg = make_cfg("tracking=mlflow", f"tracking.uri={uri}", "tracking.mode=background", "track.laps=1")
    run_dir = tmp_path / "r"
    run_dir.mkdir()
    OmegaConf.save(cfg, run_dir / "config.yaml", resolve=True)
    parts = build_components(cfg, run_dir, tmp_path)
    assert isinstance(parts.tracker, BackgroundTracker)
    interpret, calls = parts.interpreter.interpret, []

    def crash_on_the_fifth(*a, **k):
        calls.append(1)
        if len(calls) == 5:
            raise RuntimeError("interpreter crashed")
        return interpret(*a, **k)

    parts.interpreter.interpret = crash_on_the_fifth
    with pytest.raises(RuntimeError):
        Session(session_spec(cfg), parts, run_dir, []).run()
    assert parts.tracker.pid is not None  # the sync was started on the way out
    done = _wait_for_sync(run_dir)
    client, (run,) = _mlflow_runs(uri)
    assert done["status"] == run.info.status == "FAILED" and done["iterations"] == 4
    assert len(client.get_metric_history(run.info.run_id, "likert")) == 4
