"""Exact resume on the full device path (`hardware=mock`): a killed session continues from its
persisted episode contexts (episodes.jsonl) and device checkpoints (device.jsonl), so what it
writes equals an uninterrupted run's — records, episode contexts and the device state (simulated
clock, parameter ramp, gait walked) at every step."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
from pathlib import Path
from typing import Any

import pytest

from exorun.app.factory import build_components, session_spec
from exorun.records.jsonl import read_jsonl
from exorun.records.validate import validate_record
from exorun.session.session import Session
from tests.conftest import exorun_cmd

# Shorter walks than the default protocol (a mock lap is seconds of CPU), and a ramp longer than
# a trial walk, so the device is checkpointed (and must be restored) in the middle of a ramp.
QUICK = (
    "session.calibration_s=5",
    "session.task_walk_s=1",
    "session.trial_walk_s=1",
    "session.imu_capture_s=1",
    "hardware.safety.ramp_s=1.5",
)
# seed 2: a run whose episodes end satisfied and unsatisfied, with open episodes to kill inside.
MOCK = ("tracking=none", "hardware=mock", "track.laps=1", "ui.progress=false", "seed=2", *QUICK)
VOLATILE = ("timestamp", "session_id", "record_id", "latency_s")


def _stable(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{k: v for k, v in r.items() if k not in VOLATILE} for r in rows]


def _exorun_concurrently(cwd: Path, *runs: tuple[str, ...]) -> list[subprocess.CompletedProcess]:
    """A mock lap is seconds of CPU: the independent runs go side by side."""
    env = {**os.environ, "OMP_NUM_THREADS": "1"}  # one tiny TCN per tick: threads only cost
    procs = [
        subprocess.Popen([*exorun_cmd(), *args], cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        for args in runs
    ]
    done = []
    for args, proc in zip(runs, procs, strict=True):
        out, err = proc.communicate(timeout=180)
        done.append(subprocess.CompletedProcess(args, proc.returncode, out.decode(), err.decode()))
    return done


def _replayable(path: Path) -> list[dict[str, Any]]:
    """device.jsonl without the loop's missed deadlines: they count wall-clock compute time, which no run repeats."""
    lines = read_jsonl(path)
    for line in lines:
        line["device"].get("stats", {}).pop("missed_deadlines", None)
    return lines


def _assert_same_run(run: Path, ref: Path) -> None:
    """Everything a session decides from, and everything it wrote, equals the reference's."""
    records = read_jsonl(run / "interactions.jsonl")
    assert _stable(records) == _stable(read_jsonl(ref / "interactions.jsonl"))  # nothing lost, extra or changed
    assert not any("context" in r for r in records)  # a simulated participant's context is never re-captured
    assert _stable(read_jsonl(run / "episodes.jsonl")) == _stable(read_jsonl(ref / "episodes.jsonl"))
    # Clock, ramp and gait at every step: the resumed run walked at the same simulated times.
    assert _replayable(run / "device.jsonl") == _replayable(ref / "device.jsonl")
    summary, ref_summary = (json.loads((d / "summary.json").read_text()) for d in (run, ref))
    assert summary["laps"] == ref_summary["laps"]


@pytest.fixture(scope="module")
def ref(tmp_path_factory) -> Path:
    """The uninterrupted run every resumed one must equal."""
    run_dir = tmp_path_factory.mktemp("mock") / "ref"
    (proc,) = _exorun_concurrently(run_dir.parent, (*MOCK, f"hydra.run.dir={run_dir}"))
    assert proc.returncode == 0, proc.stderr
    return run_dir


def test_sigkilled_mock_session_resumes_exactly(ref, tmp_path):
    records = read_jsonl(ref / "interactions.jsonl")
    ends = [n for n, r in enumerate(records, 1) if r["episode_end"] is not None]
    open_at = [(n, r["iteration"]) for n, r in enumerate(records, 1) if r["episode_end"] is None]
    kills = {
        "episode_end": ends[0],  # its task not yet done: the session must move on, device where it was
        "mid_episode": next(n for n, it in open_at if it == 2),  # an episode's second record, more to come
        "first_iteration": [n for n, it in open_at if it == 1][-1],  # an episode, right after its first record
    }
    at = {name: records[n - 1] for name, n in kills.items()}  # the last record each killed run keeps
    assert at["episode_end"]["task_index"] < records[-1]["task_index"], "the run changed; pick other points"
    assert at["mid_episode"]["episode_end"] is None and at["mid_episode"]["iteration"] == 2
    assert at["first_iteration"]["episode_end"] is None and at["first_iteration"]["iteration"] == 1

    killed = _exorun_concurrently(
        tmp_path, *((*MOCK, f"hydra.run.dir={name}", f"debug.sigkill_after_records={n}") for name, n in kills.items())
    )
    for (name, n), proc in zip(kills.items(), killed, strict=True):
        assert proc.returncode == -signal.SIGKILL, proc.stderr
        assert len(read_jsonl(tmp_path / name / "interactions.jsonl")) == n

    for proc in _exorun_concurrently(tmp_path, *((f"resume={name}",) for name in kills)):
        assert proc.returncode == 0, proc.stderr
    for name in kills:
        _assert_same_run(tmp_path / name, ref)
        events = read_jsonl(tmp_path / name / "events.jsonl")
        assert any("resumed_from" in e["info"] for e in events)


def _cut(ref: Path, dst: Path, tasks_done: int, iterations: int = 0) -> None:
    """The run directory a kill leaves behind after `tasks_done` finished tasks and `iterations`
    records of the next one (laps=1): each file cut where that kill would have cut it."""
    shutil.copytree(ref, dst)
    for leftover in ("summary.json", "events.jsonl"):
        (dst / leftover).unlink()
    records = read_jsonl(ref / "interactions.jsonl")
    kept = [r for r in records if r["task_index"] < tasks_done]
    kept += [r for r in records if r["task_index"] == tasks_done][:iterations]
    at = f"L1/T{tasks_done}/I{iterations}" if iterations else f"L1/T{tasks_done - 1}/end"
    device = read_jsonl(ref / "device.jsonl")
    stop = next(i for i, line in enumerate(device) if line["at"] == at) + 1
    episodes = {r["episode"] for r in kept}

    def write(path: Path, rows: list[dict[str, Any]]) -> None:
        path.write_text("".join(json.dumps(row) + "\n" for row in rows))

    write(dst / "interactions.jsonl", kept)
    write(dst / "participants" / "p1" / "history.jsonl", kept)
    write(dst / "progress.jsonl", read_jsonl(ref / "progress.jsonl")[:tasks_done])
    write(dst / "device.jsonl", device[:stop])
    write(dst / "episodes.jsonl", [e for e in read_jsonl(ref / "episodes.jsonl") if e["episode"] in episodes])


def _session(cfg, run_dir: Path, launch: Path, kind: str | None = None) -> Session:
    parts = build_components(cfg, run_dir, launch)
    if kind is not None:
        parts.participant.kind = kind
    return Session(session_spec(cfg), parts, run_dir)


def test_resume_after_a_finished_task_mid_ramp(ref, tmp_path):
    """A kill that leaves a finished task as the last step (no SIGKILL point gets there): the
    next task starts from the task's end checkpoint, here in the middle of a parameter ramp."""
    device = read_jsonl(ref / "device.jsonl")
    end = next(line["device"] for line in device if line["at"] == "L1/T1/end")
    assert end["ramp"]["t0_s"] > end["t_s"] - 1.5, "the ramp should still be moving at the task's end"
    _cut(ref, tmp_path / "k", tasks_done=2)
    (proc,) = _exorun_concurrently(tmp_path, ("resume=k",))
    assert proc.returncode == 0, proc.stderr
    _assert_same_run(tmp_path / "k", ref)


def test_a_real_participants_resumed_episode_is_recaptured_and_flagged(make_cfg, tmp_path):
    """A person's context cannot be replayed: the episode is captured again and its remaining
    records say so; the next episode is captured normally."""
    cfg = make_cfg("track.laps=1")
    ref = tmp_path / "ref"
    _session(cfg, ref, tmp_path).run()
    records = read_jsonl(ref / "interactions.jsonl")
    task = 1
    first = [r for r in records if r["task_index"] == task]
    assert len(first) >= 2 and first[0]["episode_end"] is None, "the run changed; pick another task"
    _cut(ref, tmp_path / "k", tasks_done=task, iterations=1)
    _session(cfg, tmp_path / "k", tmp_path, kind="human").run()

    resumed = read_jsonl(tmp_path / "k" / "interactions.jsonl")
    assert len(resumed) == len(records)
    for r in resumed:
        validate_record(r)
        again = r["task_index"] == task and r["iteration"] > 1
        assert r.get("context") == ({"recaptured": True} if again else None)
    episode = first[0]["episode"]
    contexts = [e for e in read_jsonl(tmp_path / "k" / "episodes.jsonl") if e["episode"] == episode]
    assert [e["recaptured"] for e in contexts] == [False, True]
    assert contexts[1]["frame"] is None  # a person's surroundings are not written to disk
    later = [e for e in read_jsonl(tmp_path / "k" / "episodes.jsonl") if e["episode"] > episode]
    assert later and not any(e["recaptured"] for e in later)
