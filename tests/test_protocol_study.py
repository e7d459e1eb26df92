"""Protocol studies end to end through the `exorun` CLI: the issue's two-day example on a small
cohort, the dry run, a bad protocol file, and resuming a half-finished study (killed mid-block,
and stopped between blocks) to the same results as an uninterrupted one."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

from tests.conftest import exorun_cmd

pytestmark = pytest.mark.slow

EXAMPLE = ("protocol=two_day_drift", "cohort=2", "tracking=none", "ui.progress=false")


def _run(cwd: Path, *args: str, timeout: int = 600) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run([*exorun_cmd(), *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


def _ok(proc: subprocess.CompletedProcess[str]) -> subprocess.CompletedProcess[str]:
    assert proc.returncode == 0, f"{proc.args} failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}"
    return proc


def _lines(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _answers(study: Path) -> list[tuple]:
    return [
        (a["step"], a["questionnaire"], json.dumps(a["answers"], sort_keys=True))
        for a in _lines(study / "questionnaires.jsonl")
    ]


@pytest.fixture(scope="module")
def example(tmp_path_factory) -> Path:
    """The issue's example, as written, on two simulated participants."""
    cwd = tmp_path_factory.mktemp("example")
    study = cwd / "study"
    _ok(_run(cwd, *EXAMPLE, f"hydra.run.dir={study}"))
    return study


def test_the_two_day_example_runs_and_reports_by_session_and_lap(example):
    summary = json.loads((example / "summary.json").read_text())
    proto = summary["protocol"]
    assert proto["conditions"] == ["f1", "f3"] and proto["compare"] == ["framework"]
    assert proto["by"] == ["session", "lap"]
    assert proto["lap_map"] == {
        "lap_1": {"session": 1, "day": 1, "lap": 1},
        "lap_2": {"session": 1, "day": 1, "lap": 2},
        "lap_3": {"session": 2, "day": 4, "lap": 1},
        "lap_4": {"session": 2, "day": 4, "lap": 2},
    }
    assert set(summary["frameworks"]["f3"]) == {"lap_1", "lap_2", "lap_3", "lap_4", "all"}
    assert "f3_minus_f1" in proto["comparisons"] and "lap_4" in proto["comparisons"]["f3_minus_f1"]
    # every run block is an ordinary run directory, on the day its session is
    sessions = sorted((example / "sessions").iterdir())
    assert len(sessions) == 2 * 2 * 2
    for d in sessions:
        s = json.loads((d / "summary.json").read_text())
        assert set(s["laps"]) == {"lap_1", "lap_2"}
    schedule = json.loads((example / "schedule.json").read_text())
    runs = [r for r in schedule if r["kind"] == "run"]
    assert [r["day"] for r in runs if r["participant"] == "c001"] == [1, 1, 4, 4]
    firsts = [next(r["framework"] for r in runs if r["participant"] == p) for p in ("c001", "c002")]
    assert firsts == ["f1", "f3"]  # the balanced Latin square alternates who starts with what
    assert [r["calibrate"] for r in runs if r["participant"] == "c002"] == [True, False, False, False]


def test_the_example_saves_questionnaires_per_participant_and_block(example):
    answers = _lines(example / "questionnaires.jsonl")
    assert len(answers) == 2 * 2 * 2  # participants × sessions × frameworks
    assert {(a["participant"], a["session"], a["label"]) for a in answers} == {
        (p, s, f) for p in ("c001", "c002") for s in (1, 2) for f in ("f1", "f3")
    }
    for a in answers:
        assert a["questionnaire"] == "nasa_tlx" and a["synthetic"] is True and a["respondent"] == "simulated"
        assert 0 <= a["score"] <= 100 and a["score"] == pytest.approx(sum(a["answers"].values()) / 6)
    breaks = [s for s in _lines(example / "steps.jsonl") if s["kind"] == "break"]
    assert len(breaks) == 2 and all(b["planned_s"] == 120 and b["waited_s"] == 0.0 for b in breaks)
    summary = json.loads((example / "summary.json").read_text())
    tlx = summary["protocol"]["questionnaires"]["nasa_tlx"]
    assert set(tlx) == {"f1", "f3"} and set(tlx["f1"]) == {"session_1", "session_2"}
    report = (example / "report.md").read_text()
    assert "f3 − f1 (paired by participant)" in report and "Questionnaire nasa_tlx" in report
    assert "SYNTHETIC" in report


def test_dry_run_prints_the_schedule_and_writes_nothing(tmp_path):
    target = tmp_path / "never"
    proc = _ok(_run(tmp_path, "protocol=two_day_drift", "--dry-run", f"hydra.run.dir={target}"))
    assert "schedule · study two_day_drift · 108 steps" in proc.stdout
    assert "nothing was run or written" in proc.stdout
    assert not target.exists() and not (tmp_path / "outputs").exists()


def test_dry_run_without_a_protocol_is_refused(tmp_path):
    proc = _run(tmp_path, "--dry-run")
    assert proc.returncode == 2 and "protocol=" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.parametrize(
    ("text", "where"),
    [
        (
            "study:\n  name: x\n  participants: [p1, p2]\n  conditions: {framework: [f1, f9]}\n"
            "  sessions: [{day: 1, blocks: [{framework: $framework}]}]\n",
            "study.conditions.framework",
        ),
        (
            "study:\n  name: x\n  participants: [p1, p2]\n  conditions: {framework: [f1, f3, f4]}\n"
            "  order: {framework: balanced_latin_square}\n"
            "  sessions: [{day: 1, blocks: [{framework: $framework}]}]\n",
            "study.order.framework",
        ),
        (
            "study:\n  name: x\n  participants: [p1]\n"
            "  sessions: [{day: 1, blocks: [{framework: f3, questionnaires: [sus]}]}]\n",
            "study.sessions[0].blocks[0].questionnaires[0]",
        ),
        (
            "study:\n  name: x\n  participants: [p1]\n  colour: blue\n"
            "  sessions: [{day: 1, blocks: [{framework: f3}]}]\n",
            "study.colour",
        ),
    ],
)
def test_a_bad_protocol_file_is_one_paragraph_naming_file_and_key(tmp_path, text, where):
    bad = tmp_path / "bad_study.yaml"
    bad.write_text("# @package _global_\n" + text)
    target = tmp_path / "out"
    proc = _run(tmp_path, f"protocol={bad}", f"hydra.run.dir={target}")
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr
    paragraph = proc.stderr.strip().splitlines()[0]
    assert str(bad) in paragraph and f"`{where}`" in paragraph, paragraph
    assert not target.exists()


def test_a_protocol_path_that_is_not_a_file_is_refused(tmp_path):
    proc = _run(tmp_path, "protocol=studies/missing.yaml")
    assert proc.returncode == 2 and "is not a file" in proc.stderr


def test_a_study_killed_mid_block_resumes_to_the_same_results(example, tmp_path):
    study = tmp_path / "study"
    killed = _run(tmp_path, *EXAMPLE, f"hydra.run.dir={study}", "debug.sigkill_after_records=4")
    assert killed.returncode == -9, killed.stdout + killed.stderr
    assert not (study / "summary.json").exists()
    _ok(_run(tmp_path, f"resume={study}"))
    a, b = json.loads((study / "summary.json").read_text()), json.loads((example / "summary.json").read_text())
    assert a["frameworks"] == b["frameworks"] and a["protocol"] == b["protocol"]
    assert _answers(study) == _answers(example)


def test_a_study_stopped_between_blocks_resumes_with_the_next_unfinished_one(example, tmp_path):
    study = tmp_path / "copy"
    subprocess.run(["cp", "-a", str(example), str(study)], check=True)
    # as if killed after session 2's first run of c002: its questionnaire, the last run, its questionnaire to do
    steps = _lines(study / "steps.jsonl")
    answers = _lines(study / "questionnaires.jsonl")
    last_run = sorted((study / "sessions").iterdir())[-1]
    subprocess.run(["rm", "-rf", str(last_run), str(study / "summary.json")], check=True)
    keep = max(s["index"] for s in steps) - 3
    (study / "steps.jsonl").write_text("".join(json.dumps(s) + "\n" for s in steps if s["index"] < keep))
    (study / "questionnaires.jsonl").write_text("".join(json.dumps(a) + "\n" for a in answers if a["step"] < keep))
    # the study config moved with the copy: resume it from its new place
    _ok(_run(study.parent, f"resume={study}"))
    a, b = json.loads((study / "summary.json").read_text()), json.loads((example / "summary.json").read_text())
    assert a["frameworks"] == b["frameworks"]
    assert _answers(study) == _answers(example)
    again = _ok(_run(study.parent, f"resume={study}"))  # finished: nothing runs again
    assert _answers(study) == _answers(example) and "study two_day_drift" in again.stdout
