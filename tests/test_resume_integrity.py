"""What a resume must not lose or run past: the CAN log written before the kill, the loop's
statistics of the killed process, the lock of a session directory a study is running, a device
checkpoint the device refuses (a dead end without the doctor), and a study config edited since
the study began.

Real processes (`exorun`, `exorun-doctor`) with the short walks of test_resume_device: a killed
mock run is a few seconds of CPU, a killed sim study about two."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
from pathlib import Path
from typing import Any

import can
import pytest
from omegaconf import OmegaConf

from exorun.app.devices import _unused_log_path, motor_ranges
from exorun.control.loop import LoopStats
from exorun.hardware.mit_codec import unpack_command
from exorun.records.jsonl import read_jsonl
from exorun.records.lock import DirLock
from exorun.records.validate import MAX_TORQUE_NM, check_device_checkpoint, check_study
from exorun.safety import HARD_TORQUE_LIMIT_NM
from tests.conftest import exorun_cmd
from tests.test_integrity import doctor_cmd

QUICK = ("session.calibration_s=5", "session.task_walk_s=1", "session.trial_walk_s=1", "session.imu_capture_s=1")
MOCK = ("tracking=none", "hardware=mock", "track.laps=1", "ui.progress=false", *QUICK)
STUDY = ("protocol=pilot_flat", "tracking=none", "track.laps=1")
KILL_AT = 5  # records
# python-can's BLFWriter buffers up to one container (128 KiB, ~2700 frames) before it writes:
# a SIGKILL loses what it held. Anything beyond that missing, or duplicated, is our bug.
BLF_CONTAINER_FRAMES = 3000
NOT_OURS = {"cli.log", ".exorun.lock", ".hydra-resume"}  # what an invocation itself touches


def _popen(cwd: Path, *args: str) -> subprocess.Popen[str]:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}  # one tiny TCN per tick: threads only cost
    return subprocess.Popen(
        [*exorun_cmd(), *args], cwd=cwd, env=env, text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )


def _run(cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    proc = _popen(cwd, *args)
    out, err = proc.communicate(timeout=180)
    return subprocess.CompletedProcess(args, proc.returncode, out, err)


def _doctor(cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*doctor_cmd(), *args], cwd=cwd, capture_output=True, text=True, timeout=60)


def _ok(proc: subprocess.CompletedProcess[str]) -> subprocess.CompletedProcess[str]:
    assert proc.returncode == 0, f"{proc.args} failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}"
    return proc


def _refused(proc: subprocess.CompletedProcess[str], *words: str) -> str:
    """Exit 2 with one paragraph naming `words`; the paragraph."""
    assert proc.returncode == 2, f"{proc.returncode}:\n{proc.stdout}\n{proc.stderr}"
    assert "Traceback" not in proc.stderr, proc.stderr
    paragraph = proc.stderr.strip().splitlines()[0]
    for word in words:
        assert word in paragraph, f"{word!r} not in: {paragraph}"
    return paragraph


def _snapshot(d: Path) -> dict[str, str]:
    return {
        str(p.relative_to(d)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(d.rglob("*"))
        if p.is_file() and not NOT_OURS & set(p.relative_to(d).parts)
    }


def _frames(path: Path) -> list[can.Message]:
    with can.BLFReader(str(path)) as reader:
        return list(reader)


@pytest.fixture(scope="module")
def mock_runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """An uninterrupted mock run and the same run SIGKILLed after KILL_AT records (side by side)."""
    cwd = tmp_path_factory.mktemp("mock")
    ref = _popen(cwd, *MOCK, "hydra.run.dir=ref")
    killed = _popen(cwd, *MOCK, "hydra.run.dir=killed", f"debug.sigkill_after_records={KILL_AT}")
    for proc in (ref, killed):
        _, err = proc.communicate(timeout=180)
        assert proc.returncode in (0, -signal.SIGKILL), err
    assert killed.returncode == -signal.SIGKILL and ref.returncode == 0
    assert len(read_jsonl(cwd / "killed" / "interactions.jsonl")) == KILL_AT
    return {"cwd": cwd, "ref": cwd / "ref", "killed": cwd / "killed"}


@pytest.fixture(scope="module")
def resumed(mock_runs: dict[str, Path]) -> dict[str, Any]:
    d = mock_runs["cwd"] / "resumed"
    shutil.copytree(mock_runs["killed"], d)
    log_before = (d / "can.blf").read_bytes()
    _ok(_run(mock_runs["cwd"], f"resume={d}"))
    return {"dir": d, "log_before": log_before}


# -- 1: the CAN log written before the kill is kept; the resume's goes beside it ---------------------
@pytest.mark.slow  # real exorun processes
def test_a_resume_keeps_the_can_log_and_writes_its_own_beside_it(mock_runs, resumed):
    d = resumed["dir"]
    assert (d / "can.blf").read_bytes() == resumed["log_before"]  # not truncated, not appended to
    assert sorted(p.name for p in d.glob("can*.blf")) == ["can.blf", "can.resume-1.blf"]
    before, after = _frames(d / "can.blf"), _frames(d / "can.resume-1.blf")
    assert before and after
    reference = len(_frames(mock_runs["ref"] / "can.blf"))
    total = len(before) + len(after)
    assert reference - BLF_CONTAINER_FRAMES <= total <= reference + 50, (len(before), len(after), reference)


def test_the_log_path_of_a_later_process_is_the_first_free_one(tmp_path):
    log = tmp_path / "can.asc"
    assert _unused_log_path(log) == log
    log.touch()
    (tmp_path / "can.resume-1.asc").symlink_to(tmp_path / "nowhere")  # a dangling link is not free either
    assert _unused_log_path(log) == tmp_path / "can.resume-2.asc"


# -- 2: the summary's loop statistics cover the whole run ------------------------------------------
@pytest.mark.slow  # real exorun processes
def test_the_resumed_summary_counts_the_ticks_and_torque_before_the_kill(mock_runs, resumed):
    device = json.loads((resumed["dir"] / "summary.json").read_text())["device"]
    ref = json.loads((mock_runs["ref"] / "summary.json").read_text())["device"]
    assert abs(device["ticks"] - ref["ticks"]) <= 5, (device["ticks"], ref["ticks"])
    assert device["includes_earlier_processes"] is True and ref["includes_earlier_processes"] is False
    assert device["faults"] == ref["faults"] == []
    # The largest torque the killed process's frames carried, decoded from its own CAN log.
    ranges = motor_ranges(OmegaConf.load(mock_runs["killed"] / "config.yaml").motor)
    commands = [m for m in _frames(resumed["dir"] / "can.blf") if m.arbitration_id != 0 and m.data[:7] != b"\xff" * 7]
    before_kill = max(abs(unpack_command(bytes(m.data), ranges).torque_nm) for m in commands)
    assert before_kill > 0 and device["max_abs_torque_nm"] >= before_kill - 1e-9


def test_loop_counters_merge_and_round_trip():
    stats = LoopStats(0.005, ticks=10, missed=1, max_torque_nm=2.0, faults=["t=1.000s later"])
    stats.merge(ticks=100, missed=2, max_torque_nm=3.5, faults=["t=0.500s earlier"])
    assert stats.counters() == {
        "ticks": 110,
        "missed_deadlines": 3,
        "max_abs_torque_nm": 3.5,
        "faults": ["t=0.500s earlier", "t=1.000s later"],
    }
    assert stats.summary()["includes_earlier_processes"] is True
    assert MAX_TORQUE_NM == HARD_TORQUE_LIMIT_NM


def _checkpoint(**stats: Any) -> dict[str, Any]:
    counters = {"ticks": 400, "missed_deadlines": 0, "max_abs_torque_nm": 4.0, "faults": [], **stats}
    return {
        "at": "L1/T0/I1",
        "device": {
            "params": {"scale_pct": 10.0, "delay_s": 0.1},
            "t_s": 2.0,
            "ramp": {"start": [0.0, 0.0], "target": [10.0, 0.1], "t0_s": 1.0},
            "walked": [["level_ground_walking", 400]],
            "stats": counters,
        },
    }


@pytest.mark.parametrize(
    ("stats", "key"),
    [
        ({"ticks": -1}, "device/stats/ticks"),
        ({"ticks": 400.0}, "device/stats/ticks"),
        ({"missed_deadlines": 401}, "device/stats/missed_deadlines"),
        ({"max_abs_torque_nm": 10.5}, "device/stats/max_abs_torque_nm"),
        ({"max_abs_torque_nm": -0.1}, "device/stats/max_abs_torque_nm"),
        ({"faults": [3]}, "device/stats/faults/0"),
        ({"ticks": 100_000}, "device/stats/ticks"),  # more than 2 s allows at any rate
    ],
)
def test_the_checkpoints_loop_counters_are_checked(stats, key):
    assert check_device_checkpoint(_checkpoint()) == []
    assert key in [p.key for p in check_device_checkpoint(_checkpoint(**stats))]
    line = _checkpoint()
    del line["device"]["stats"]  # a line from before the counters were carried
    assert check_device_checkpoint(line) == []


# -- 3: a study's session directory is locked while the study runs it ------------------------------
@pytest.mark.slow  # real exorun processes
def test_a_session_dir_in_use_refuses_a_direct_resume_and_the_study_holds_it(tmp_path):
    killed = _run(tmp_path, *STUDY, *MOCK[1:], "hydra.run.dir=st", "debug.sigkill_after_records=2")
    assert killed.returncode == -signal.SIGKILL, killed.stderr
    session = tmp_path / "st" / "sessions" / "00_p1_f1"
    before = _snapshot(session)
    assert "can.blf" in before
    with DirLock(session, "run directory"):  # what the study running the session holds
        _refused(_run(tmp_path, f"resume={session}"), "LockHeld", str(session))
        # The study itself takes that lock for the session it runs, before it builds the device.
        _refused(_run(tmp_path, f"resume={tmp_path / 'st'}"), "LockHeld", str(session))
    assert _snapshot(session) == before  # the CAN log included: not truncated, no can.resume-1.blf


# -- 4: a checkpoint the device refuses is named, and the doctor flags and quarantines it ------------
@pytest.mark.slow  # real exorun processes
def test_a_checkpoint_the_device_refuses_is_named_and_the_doctor_quarantines_it(mock_runs, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(mock_runs["killed"], run)
    path = run / "device.jsonl"
    lines = path.read_text().splitlines()
    line = json.loads(lines[-1])
    device = line["device"]
    # A clock just behind the gait at the run's own 200 Hz, far ahead of it at the widest 5000 Hz.
    device["t_s"] = device["ramp"]["t0_s"]
    walked = sum(ticks for _, ticks in device["walked"])
    assert walked > device["t_s"] * 200 + len(device["walked"]), "the run changed; pick another clock"
    assert check_device_checkpoint(line) == []  # the session's read allows the widest any run does
    lines[-1] = json.dumps(line)
    path.write_text("\n".join(lines) + "\n")
    number = len(lines)
    records = (run / "interactions.jsonl").read_bytes()

    proc = _run(tmp_path, "resume=run")
    _refused(proc, "CorruptFileError", f"{path} line {number}", "device refuses", f"exorun-doctor {run} --fix")
    assert "After exorun-doctor --fix, resume with" in proc.stderr
    assert (run / "interactions.jsonl").read_bytes() == records

    report = _doctor(tmp_path, str(run))
    assert report.returncode == 1 and f"PROBLEM  device.jsonl line {number}: " in report.stdout, report.stdout
    _ok(_doctor(tmp_path, str(run), "--fix"))
    assert read_jsonl(run / "device.quarantine.jsonl")[0]["line"] == number
    _ok(_run(tmp_path, "resume=run"))  # no longer a dead end
    assert len(read_jsonl(run / "interactions.jsonl")) > KILL_AT and (run / "summary.json").exists()


# -- 5: a study resumes only under the config it began with, and only its own sessions --------------
@pytest.mark.slow  # real exorun processes
def test_a_study_resumes_only_under_its_own_config_and_sessions(tmp_path):
    killed = _run(tmp_path, *STUDY, "hydra.run.dir=st", f"debug.sigkill_after_records={KILL_AT}")
    assert killed.returncode == -signal.SIGKILL, killed.stderr
    st = tmp_path / "st"
    config = st / "config.yaml"
    meta = json.loads((st / "study.json").read_text())
    assert meta["config_sha256"] == hashlib.sha256(config.read_bytes()).hexdigest() and check_study(meta) == []
    assert check_study({**meta, "config_sha256": "abc"})
    original = config.read_text()
    before = _snapshot(st)

    assert "order: declared" in original
    config.write_text(original.replace("order: declared", "order: counterbalanced"))
    _refused(_run(tmp_path, f"resume={st}"), "CorruptFileError", str(config), "no longer matches the study")
    config.write_text(original)
    assert _snapshot(st) == before  # nothing ran under the edited plan

    stray = st / "sessions" / "07_p9_f1"
    stray.mkdir()
    _refused(_run(tmp_path, f"resume={st}"), "RecordError", "07_p9_f1", str(st / "sessions"))
    stray.rmdir()
    assert _snapshot(st) == before

    _ok(_run(tmp_path, f"resume={st}"))
    assert (st / "summary.json").exists()
