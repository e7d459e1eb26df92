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
        for a in _lines(study / "answers.jsonl")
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
    assert set(proto["by_session"]["f1"]) == {"session_1", "session_2"}  # analysis.by: [session, lap]
    assert proto["by_session"]["f3"]["session_2"]["episodes"] == sum(
        summary["frameworks"]["f3"][f"lap_{k}"]["episodes"] for k in (3, 4)
    )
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
    answers = _lines(example / "answers.jsonl")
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


def test_a_protocol_file_without_the_package_line_still_declares_a_study(tmp_path):
    plain = tmp_path / "plain.yaml"
    plain.write_text(
        "study:\n  name: plain\n  participants: [p1, p2]\n  sessions: [{day: 1, blocks: [{track: five_task}]}]\n"
    )
    proc = _ok(_run(tmp_path, f"protocol={plain}", "framework=f4", "--dry-run"))
    assert "schedule · study plain · 2 steps" in proc.stdout and "run f4" in proc.stdout  # the command line's
    assert not list(tmp_path.glob("outputs"))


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
    answers = _lines(study / "answers.jsonl")
    last_run = sorted((study / "sessions").iterdir())[-1]
    subprocess.run(["rm", "-rf", str(last_run), str(study / "summary.json")], check=True)
    keep = max(s["index"] for s in steps) - 3
    (study / "steps.jsonl").write_text("".join(json.dumps(s) + "\n" for s in steps if s["index"] < keep))
    (study / "answers.jsonl").write_text("".join(json.dumps(a) + "\n" for a in answers if a["step"] < keep))
    # the study config moved with the copy: resume it from its new place
    _ok(_run(study.parent, f"resume={study}"))
    a, b = json.loads((study / "summary.json").read_text()), json.loads((example / "summary.json").read_text())
    assert a["frameworks"] == b["frameworks"]
    assert _answers(study) == _answers(example)
    again = _ok(_run(study.parent, f"resume={study}"))  # finished: nothing runs again
    assert _answers(study) == _answers(example) and "study two_day_drift" in again.stdout


def test_the_pilot_in_the_protocol_language_runs_the_flat_pilots_sessions(tmp_path):
    """protocols/pilot.yaml (sessions and blocks) and protocols/pilot_flat.yaml (the flat form):
    the same people, frameworks, seeds and order, so the same records and numbers."""
    quick = ("tracking=none", "ui.progress=false", "track.laps=1")
    new, flat = tmp_path / "new", tmp_path / "flat"
    _ok(_run(tmp_path, "protocol=pilot", *quick, f"hydra.run.dir={new}"))
    _ok(_run(tmp_path, "protocol=pilot_flat", *quick, f"hydra.run.dir={flat}"))
    a, b = json.loads((new / "summary.json").read_text()), json.loads((flat / "summary.json").read_text())
    assert a["frameworks"] == b["frameworks"] and a["comparisons"] == b["comparisons"]
    answers = _lines(new / "answers.jsonl")
    assert sorted({a["questionnaire"] for a in answers}) == ["nasa_tlx", "usability"]
    assert len(answers) == 3 * 3 + 3  # a NASA-TLX per framework, the usability survey at the end
    rests = [s for s in _lines(new / "steps.jsonl") if s["kind"] == "break"]
    assert len(rests) == 3 * 2  # a rest between the three frameworks


@pytest.mark.parametrize("launcher", ["joblib", "submitit"])
def test_parallel_participants_give_the_sequential_results(example, tmp_path, launcher):
    study = tmp_path / "par"
    _ok(_run(tmp_path, *EXAMPLE, "++study.jobs=2", f"++study.launcher={launcher}", f"hydra.run.dir={study}"))
    a, b = json.loads((study / "summary.json").read_text()), json.loads((example / "summary.json").read_text())
    assert a["frameworks"] == b["frameworks"] and a["protocol"] == b["protocol"]
    assert _answers(study) == _answers(example)
    for d in (example / "sessions").iterdir():
        ours = [json.loads(x) for x in (study / "sessions" / d.name / "interactions.jsonl").read_text().splitlines()]
        theirs = [json.loads(x) for x in (d / "interactions.jsonl").read_text().splitlines()]
        keep = ("participant", "framework", "lap", "task", "iteration", "likert", "transcript", "params_after")
        assert [{k: r[k] for k in keep} for r in ours] == [{k: r[k] for k in keep} for r in theirs]


ENROLLED = """# @package _global_
study:
  name: lab_two_days
  participants: {enrolled: [P07, P08]}
  sessions:
    - day: 1
      blocks: [{framework: f3, track: five_task, laps: 1, questionnaires: [nasa_tlx]}]
    - day: 2
      blocks: [{framework: f3, track: five_task, laps: 1}]
"""


def test_a_study_of_real_participants_runs_one_session_per_invocation(tmp_path):
    from exorun.app.enroll import enroll
    from tests.test_console import Terminal

    data = tmp_path / "data"
    for pid in ("P07", "P08"):
        enroll(pid, data)
    (tmp_path / "lab.yaml").write_text(ENROLLED)
    args = ["protocol=lab.yaml", "store=lab", f"store.dir={data}", "tracking=none", "hydra.run.dir=study"]
    t = Terminal([*exorun_cmd(), *args], tmp_path)
    t.expect(r"\[e\] start an episode")  # level walking: one request, rated well
    t.send("e")
    t.expect(r"feedback \(typed\) >")
    t.send("more help please")
    t.expect(r"Likert rating 1–7")
    t.send("6")
    for _ in range(4):  # the other four tasks: the participant asks for nothing
        t.expect(r"\[e\] start an episode")
        t.send("n")
    t.expect(r"NASA-TLX")
    for answer in ("40", "fifty", "55", "35", "60", "20", "10"):  # "fifty" is re-asked
        t.expect(r"> ", timeout=30)
        t.send(answer)
    t.expect(r"Next: P08 · session 1 \(day 1\)")
    assert t.wait() == 0
    answers = _lines(tmp_path / "study" / "answers.jsonl")
    assert len(answers) == 1 and answers[0]["respondent"] == "operator" and answers[0]["synthetic"] is False
    assert answers[0]["answers"]["physical_demand"] == 55
    assert len(_lines(tmp_path / "study" / "sessions" / "000_P07_s1b1_f3" / "interactions.jsonl")) == 1
    assert not (tmp_path / "study" / "summary.json").exists()
    # the next participant's first session, when they are here
    r = Terminal([*exorun_cmd(), "resume=study"], tmp_path)
    for _ in range(5):
        r.expect(r"\[e\] start an episode")
        r.send("n")
    r.expect(r"NASA-TLX")
    for answer in ("40", "55", "35", "60", "20", "10"):
        r.expect(r"> ", timeout=30)
        r.send(answer)
    r.expect(r"Next: P07 · session 2 \(day 2\)")
    assert r.wait() == 0
    assert len(_lines(tmp_path / "study" / "answers.jsonl")) == 2
    assert (data / "P07" / "calibration.json").exists()  # a real participant's data stays in the lab store
