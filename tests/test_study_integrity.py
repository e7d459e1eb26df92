"""A study killed mid-way resumes to the uninterrupted study's result; a study's own settings
are validated before anything is written; exorun-report names a damaged file in one paragraph.

Real processes throughout (`exorun`, `exorun-report`): the pilot protocol with one lap and
tracking=none runs its 9 sessions in about 5 s."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path
from typing import Any

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from exorun.app.study import FIGURES
from exorun.errors import ConfigError, CorruptFileError
from exorun.records.jsonl import read_jsonl
from exorun.records.validate import JSONL_CHECKS, check_oracle

from .conftest import CONF, exorun_cmd

STUDY = ("protocol=pilot_flat", "tracking=none", "track.laps=1")
# Fields that differ between two runs of the same seeded study: wall-clock time and the ids made from it.
VOLATILE = ("record_id", "session_id", "timestamp", "latency_s")
KILL_AFTER = 5  # records: session 00 (p1 · F1) finishes, session 01 (p1 · F2) is killed after its fifth
# What the invocation itself touches in a run directory (Hydra's log, its resume config, the lock).
NOT_OURS = {"cli.log", ".exorun.lock", ".hydra-resume"}


def _run(cwd: Path, *args: str, script: str = "exorun", timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*exorun_cmd(script), *args], cwd=cwd, capture_output=True, text=True, timeout=timeout)


def _ok(proc: subprocess.CompletedProcess[str]) -> subprocess.CompletedProcess[str]:
    assert proc.returncode == 0, f"{proc.args} failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}"
    return proc


def _snapshot(d: Path) -> dict[str, str]:
    """Every file's content hash, but what the invocation itself writes."""
    return {
        str(p.relative_to(d)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(d.rglob("*"))
        if p.is_file() and not NOT_OURS & set(p.relative_to(d).parts)
    }


def _stable(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{k: v for k, v in r.items() if k not in VOLATILE} for r in records]


def _sessions(d: Path) -> list[Path]:
    return sorted(p for p in (d / "sessions").iterdir() if p.is_dir())


def _assert_same_study(resumed: Path, reference: Path) -> None:
    """The resumed study's files say what the uninterrupted one's say, ids and times aside."""
    assert json.loads((resumed / "summary.json").read_text()) == json.loads((reference / "summary.json").read_text())
    assert [s.name for s in _sessions(resumed)] == [s.name for s in _sessions(reference)]
    for mine, theirs in zip(_sessions(resumed), _sessions(reference), strict=True):
        assert _stable(read_jsonl(mine / "interactions.jsonl")) == _stable(read_jsonl(theirs / "interactions.jsonl"))
    records = [r for s in _sessions(resumed) for r in read_jsonl(s / "interactions.jsonl")]
    oracle = read_jsonl(resumed / "oracle.jsonl", check=check_oracle)
    # Each record scored exactly once, with the uninterrupted study's regret.
    assert sorted(o["record_id"] for o in oracle) == sorted(r["record_id"] for r in records)
    regret = {o["record_id"]: o["regret"] for o in oracle}
    ref_records = [r for s in _sessions(reference) for r in read_jsonl(s / "interactions.jsonl")]
    ref_regret = {o["record_id"]: o["regret"] for o in read_jsonl(reference / "oracle.jsonl")}
    assert [regret[r["record_id"]] for r in records] == [ref_regret[r["record_id"]] for r in ref_records]
    assert (resumed / "report.md").is_file() and len(list((resumed / "figures").glob("*.png"))) == len(FIGURES)


@pytest.fixture(scope="module")
def studies(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """An uninterrupted study, and the same study SIGKILLed in its second session, then resumed."""
    cwd = tmp_path_factory.mktemp("studies")
    _ok(_run(cwd, *STUDY, "hydra.run.dir=reference"))
    killed = _run(cwd, *STUDY, f"debug.sigkill_after_records={KILL_AFTER}", "hydra.run.dir=resumed")
    assert killed.returncode == -signal.SIGKILL, killed.stderr
    d = cwd / "resumed"
    at_kill = {s.name: s for s in _sessions(d)}
    assert sorted(at_kill) == ["00_p1_f1", "01_p1_f2"], at_kill
    assert (at_kill["00_p1_f1"] / "summary.json").exists()
    assert (at_kill["01_p1_f2"] / "session.json").exists() and not (at_kill["01_p1_f2"] / "summary.json").exists()
    # Killed after writing the record to the run file, before the participant history: the worst moment.
    assert len(read_jsonl(at_kill["01_p1_f2"] / "interactions.jsonl")) == KILL_AFTER
    before = _snapshot(d / "sessions" / "00_p1_f1")
    resumed = _ok(_run(cwd, f"resume={d}"))
    return {"cwd": cwd, "dir": d, "finished_before": before, "resume": resumed}


def test_killed_study_resumes_to_the_uninterrupted_result(studies):
    _assert_same_study(studies["dir"], studies["cwd"] / "reference")
    assert "study pilot" in studies["resume"].stdout


def test_resume_runs_no_finished_session_again(studies):
    d = studies["dir"]
    # Byte-identical: no record, event or summary was appended to or rewritten.
    assert _snapshot(d / "sessions" / "00_p1_f1") == studies["finished_before"]
    reference = studies["cwd"] / "reference"
    finished, uninterrupted = (s / "sessions" / "00_p1_f1" / "interactions.jsonl" for s in (d, reference))
    assert len(read_jsonl(finished)) == len(read_jsonl(uninterrupted))


def test_resume_keeps_the_study_overrides(studies):
    d = studies["dir"]
    for s in _sessions(d):
        cfg = OmegaConf.load(s / "config.yaml")
        assert (cfg.tracking.kind, cfg.track.laps, cfg.debug.sigkill_after_records) in (
            ("none", 1, None),
            ("none", 1, KILL_AFTER),  # the sessions started before the kill keep their config as written
        ), s
    stored = json.loads((d / "study.json").read_text())["overrides"]
    assert stored == [*STUDY, f"debug.sigkill_after_records={KILL_AFTER}"]
    # tracking=none: no MLflow store appeared anywhere, neither beside the study nor under the launch dir.
    assert not list(studies["cwd"].rglob("mlflow.db*"))


def test_resume_of_a_finished_study_changes_nothing(studies):
    d = studies["dir"]
    before = _snapshot(d)
    again = _ok(_run(studies["cwd"], f"resume={d}"))
    assert _snapshot(d) == before
    assert "study pilot" in again.stdout and "F3" in again.stdout


def test_study_killed_between_sessions_from_outside_resumes(tmp_path, studies):
    """SIGKILL from another process at whatever moment follows the second session's end."""
    d = tmp_path / "st"
    proc = subprocess.Popen(
        [*exorun_cmd(), *STUDY, f"hydra.run.dir={d}"],
        cwd=tmp_path,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 60
    while not list((d / "sessions").glob("01_*/summary.json")) and proc.poll() is None:
        assert time.monotonic() < deadline, "the study never finished its second session"
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    assert proc.wait(timeout=30) == -signal.SIGKILL
    assert not (d / "summary.json").exists()
    _ok(_run(tmp_path, f"resume={d}"))
    _assert_same_study(d, studies["cwd"] / "reference")


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("cohort=nan", "`cohort`"),
        ("cohort=abc", "`cohort`"),
        ("cohort=2.5", "`cohort`"),
        ("cohort=1001", "`cohort`"),
        ("study.bootstrap_resamples=nan", "`study.bootstrap_resamples`"),
        ("study.bootstrap_resamples=-5", "`study.bootstrap_resamples`"),
        ("study.population.scale_sd_pct=-1", "`study.population.scale_sd_pct`"),
        ("study.paired_seeds=abc", "`study.paired_seeds`"),
        ("study.order=random", "`study.order`"),
        ("study.frameworks=[f9]", "`study.frameworks`"),
    ],
)
def test_bad_study_value_exits_2_naming_the_key_and_leaves_nothing(tmp_path, override, key):
    proc = _run(tmp_path, *STUDY, override)
    assert proc.returncode == 2, proc.stderr
    paragraph = proc.stderr.strip()
    assert "\n" not in paragraph and key in paragraph and "ConfigError" in paragraph, paragraph
    assert "Traceback" not in proc.stderr and "disk" not in paragraph
    outputs = tmp_path / "outputs"
    assert not outputs.exists() or not any(outputs.iterdir()), list(outputs.rglob("*"))


@pytest.fixture
def study_cfg():
    def _make(*overrides: str):
        return compose("config", overrides=["protocol=pilot_flat", "tracking=none", *overrides])

    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        yield _make


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("cohort=true", "`cohort`"),
        ("cohort=1", "`cohort`"),
        ("study.bootstrap_resamples=99", "`study.bootstrap_resamples`"),
        ("study.population.weight_cv=inf", "`study.population.weight_cv`"),
        ("study.population.delay_sd_s=0.5", "`study.population.delay_sd_s`"),
        ("study.population.profiles=[p1,p9]", "`study.population.profiles`"),
        ("study.participants=[p1,p1]", "`study.participants`"),
        ("study.frameworks=f3", "`study.frameworks`"),
        ("study.frameworks=[]", "`study.frameworks`"),
        ("study.name='a b'", "`study.name`"),
        ("seed=abc", "`seed`"),
    ],
)
def test_validate_study_names_the_key(study_cfg, override, key):
    from exorun.app.study import validate_study

    with pytest.raises(ConfigError) as exc:
        validate_study(study_cfg(override))
    assert key in str(exc.value) and "\n" not in str(exc.value)


def test_the_pilot_protocol_is_valid(study_cfg):
    from exorun.app.study import validate_study

    validate_study(study_cfg())
    validate_study(study_cfg("cohort=30", "study.order=counterbalanced"))


def test_a_session_that_cannot_be_composed_is_a_config_error(study_cfg, tmp_path):
    from exorun.app.study import plan_sessions, session_config

    cfg = study_cfg()
    planned = plan_sessions(cfg.study, 0, None)[0]
    with pytest.raises(ConfigError) as exc:
        session_config(["tracking=nope"], planned, cfg, tmp_path)
    text = str(exc.value)
    assert "\n" not in text and "tracking/nope" in text and "study.frameworks" in text
    assert not tmp_path.joinpath("participants").exists()


def test_oracle_lines_are_checked_by_the_doctor():
    assert JSONL_CHECKS["oracle.jsonl"] is check_oracle
    assert check_oracle({"record_id": "p1-f1-x/L1/T0/I1", "regret": 1.5}) == []
    assert [p.key for p in check_oracle({"record_id": "", "regret": -1})] == ["record_id", "regret"]
    assert [p.key for p in check_oracle({"record_id": "r", "regret": True})] == ["regret"]


def _nan_line(d: Path) -> Path:
    path = d / "sessions" / "01_p1_f2" / "interactions.jsonl"
    lines = path.read_text().splitlines(keepends=True)
    lines[1] = lines[1].replace('"likert":', '"likert":NaN,"was":', 1)
    path.write_text("".join(lines))
    return path


def _bad_yaml(d: Path) -> Path:
    (d / "config.yaml").write_text("study: [unclosed\n  name: {\n")
    return d / "config.yaml"


def _missing_session_config(d: Path) -> Path:
    (d / "sessions" / "03_p2_f1" / "config.yaml").unlink()
    return d / "sessions" / "03_p2_f1" / "config.yaml"


def _bad_oracle(d: Path) -> Path:
    with open(d / "oracle.jsonl", "a") as fh:
        fh.write('{"record_id": "x", "regret": -3}\n')
    return d / "oracle.jsonl"


@pytest.mark.parametrize("damage", [_nan_line, _bad_yaml, _missing_session_config, _bad_oracle])
def test_exorun_report_names_a_damaged_study_file(studies, tmp_path, damage):
    d = tmp_path / "study"
    shutil.copytree(studies["cwd"] / "reference", d)
    (d / "summary.json").unlink()
    bad = damage(d)
    proc = _run(tmp_path, str(d), script="exorun-report")
    assert proc.returncode == 2, proc.stdout + proc.stderr
    paragraph = proc.stderr.strip()
    assert "\n" not in paragraph and str(bad) in paragraph, paragraph
    assert "Traceback" not in proc.stderr
    assert not (d / "summary.json").exists()


def _sweep(tmp_path: Path, reference: Path) -> Path:
    """A two-job sweep directory built from real session summaries."""
    sweep = tmp_path / "sweep"
    for i in range(2):
        job = sweep / f"{i}_p1_f3"
        (job / ".hydra").mkdir(parents=True)
        shutil.copy(reference / "sessions" / "02_p1_f3" / "summary.json", job / "summary.json")
        (job / ".hydra" / "overrides.yaml").write_text(f"- seed={i}\n")
    return sweep


def test_exorun_report_names_malformed_sweep_jobs(studies, tmp_path):
    sweep = _sweep(tmp_path, studies["cwd"] / "reference")
    _ok(_run(tmp_path, str(sweep), script="exorun-report"))
    (sweep / "0_p1_f3" / "summary.json").write_text('{"laps": {')
    summary = json.loads((sweep / "1_p1_f3" / "summary.json").read_text())
    del summary["laps"]["lap_1"]["one_shot_rate"]
    (sweep / "1_p1_f3" / "summary.json").write_text(json.dumps(summary))
    proc = _run(tmp_path, str(sweep), script="exorun-report")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    paragraph = proc.stderr.strip()
    assert "\n" not in paragraph and "laps.lap_1.one_shot_rate" in paragraph, paragraph
    for job in ("0_p1_f3", "1_p1_f3"):
        assert str(sweep / job / "summary.json") in paragraph
    out = json.loads((sweep / "sweep_summary.json").read_text())
    assert out["jobs"] == 0 and [s["dir"] for s in out["skipped"]] == ["0_p1_f3", "1_p1_f3"]


def test_summarize_sweep_skips_a_malformed_job_and_keeps_the_rest(studies, tmp_path):
    from exorun.app.sweep import summarize_sweep

    sweep = _sweep(tmp_path, studies["cwd"] / "reference")
    (sweep / "1_p1_f3" / "summary.json").write_text("[]")
    out = summarize_sweep(sweep)
    assert out["jobs"] == 1 and out["skipped"][0]["dir"] == "1_p1_f3"
    assert "1_p1_f3/summary.json" in (sweep / "sweep_summary.md").read_text()


def test_overrides_of_a_study_from_before_study_json_come_from_hydra(tmp_path):
    from exorun.app.study import stored_overrides

    (tmp_path / ".hydra").mkdir()
    (tmp_path / ".hydra" / "overrides.yaml").write_text("- protocol=pilot_flat\n- tracking=none\n")
    assert stored_overrides(tmp_path) == ["protocol=pilot_flat", "tracking=none"]
    (tmp_path / "study.json").write_text('{"overrides": "tracking=none"}')
    with pytest.raises(CorruptFileError, match=r"study\.json"):
        stored_overrides(tmp_path)
