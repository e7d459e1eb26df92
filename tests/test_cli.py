"""The `exorun` command end to end, in subprocesses, as a user runs it."""

import json
import os
import signal
from pathlib import Path

import pytest

from exorun.tracking.jsonl import read_jsonl

VOLATILE = ("timestamp", "session_id", "record_id", "latency_s")


def _stable(records):
    return [{k: v for k, v in r.items() if k not in VOLATILE} for r in records]


def _run_dir(stdout: str) -> Path:
    line = next(line for line in stdout.splitlines() if line.startswith("run directory:"))
    return Path(line.split(":", 1)[1].strip())


def test_default_session_end_to_end_with_mlflow(cli, tmp_path):
    proc = cli("user=p3", f"tracking.uri=sqlite:///{tmp_path}/ml.db")
    assert "lap" in proc.stdout and "one-shot" in proc.stdout
    run_dir = _run_dir(proc.stdout)
    assert run_dir.is_relative_to(tmp_path / "outputs")
    records = read_jsonl(run_dir / "interactions.jsonl")
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["participant"] == "p3" and summary["interactions"] == len(records)

    from mlflow import MlflowClient

    client = MlflowClient(tracking_uri=f"sqlite:///{tmp_path}/ml.db")
    exp = client.get_experiment_by_name("exorun")
    (run,) = client.search_runs([exp.experiment_id])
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
    assert "framework: f1, f2, f2_loop, f3, f3_single" in help_out and "protocol: pilot" in help_out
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
