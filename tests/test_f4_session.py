"""F4 in a whole session: pre-emption at task start is recorded with what it read and set, and a
session killed mid-episode resumes to exactly the records and progress of an uninterrupted one."""

from __future__ import annotations

import signal

import pytest

from exorun.records.jsonl import read_jsonl
from tests.test_cli import _stable

COMMON = ("framework=f4", "tracking=none", "user=p2", "seed=4", "track.laps=3")


@pytest.mark.slow  # real exorun processes
def test_f4_preempts_at_task_start_and_records_what_it_set(cli, tmp_path):
    cli(*COMMON, "hydra.run.dir=ref")
    progress = read_jsonl(tmp_path / "ref" / "progress.jsonl")
    assert len(progress) == 15  # 3 laps × 5 tasks
    preempted = [p for p in progress if p.get("preempt")]
    assert preempted, "F4 never set a task's assistance at its start"
    for p in preempted:
        assert p["preempt"]["scene_task"] == p["task"]  # the scene was read as the task walked (IMU + frame)
        assert (
            p["preempt"]["detail"]["p_satisfied"][p["preempt"]["detail"]["preempt"]]
            > (p["preempt"]["detail"]["p_satisfied"]["carried"])
        )
    records = read_jsonl(tmp_path / "ref" / "interactions.jsonl")
    assert all(0 < r["decision"]["propensity"] <= 1 for r in records)
    # An episode of a pre-empted task keeps the context read at its start (one capture, not two).
    contexts = read_jsonl(tmp_path / "ref" / "episodes.jsonl")
    assert len(contexts) == len({(r["lap"], r["task_index"], r["episode"]) for r in records})


@pytest.mark.slow  # real exorun processes
@pytest.mark.parametrize("framework", ["f4", "f4_static"])
@pytest.mark.parametrize("where", ["mid_episode", "episode_end"])
def test_f4_killed_resumes_to_the_uninterrupted_records_and_progress(cli, tmp_path, framework, where):
    common = (*COMMON, f"framework={framework}")
    cli(*common, "hydra.run.dir=ref")
    ref = read_jsonl(tmp_path / "ref" / "interactions.jsonl")
    ends = {"mid_episode": lambda r: r["episode_end"] is None, "episode_end": lambda r: r["episode_end"] is not None}
    kill_at = next(i for i, r in enumerate(ref) if ends[where](r)) + 1
    killed = cli(*common, "hydra.run.dir=k", f"debug.sigkill_after_records={kill_at}", check=False)
    assert killed.returncode in (-signal.SIGKILL, 128 + signal.SIGKILL)
    cli("resume=k")
    assert _stable(read_jsonl(tmp_path / "k" / "interactions.jsonl")) == _stable(ref)
    strip = lambda lines: [{k: v for k, v in p.items() if k != "timestamp"} for p in lines]  # noqa: E731
    assert strip(read_jsonl(tmp_path / "k" / "progress.jsonl")) == strip(
        read_jsonl(tmp_path / "ref" / "progress.jsonl")
    )
