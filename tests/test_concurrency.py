"""One writer per run directory and per participant store, with real concurrent processes;
directories that cannot collide; a directory holding a run is continued only by `resume=`;
a rejected invocation leaves no directory behind."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from exorun.records.jsonl import read_jsonl
from exorun.records.lock import DirLock, LockHeld, is_locked
from tests.conftest import exorun_cmd


def _start(cwd: Path, *args: str) -> subprocess.Popen:
    return subprocess.Popen([*exorun_cmd(), *args], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _finish(procs: list[subprocess.Popen], timeout: float = 300) -> list[tuple[int, str, str]]:
    outputs = [p.communicate(timeout=timeout) for p in procs]
    return [(p.returncode, out, err) for p, (out, err) in zip(procs, outputs, strict=True)]


def _ids(path: Path) -> list[str]:
    return [r["record_id"] for r in read_jsonl(path)]


def test_dir_lock_names_its_holder_and_is_released(tmp_path):
    with DirLock(tmp_path / "d", "run directory"):
        assert is_locked(tmp_path / "d")
        with pytest.raises(LockHeld, match=rf"pid {os.getpid()} on .*, started"):
            DirLock(tmp_path / "d", "run directory").acquire()
    assert not is_locked(tmp_path / "d")
    DirLock(tmp_path / "d", "run directory").acquire().release()


def test_existing_run_is_never_reused_without_resume(cli, tmp_path):
    cli("tracking=none", "track.laps=1", "hydra.run.dir=r")
    config_before = (tmp_path / "r" / "config.yaml").read_text()
    hydra_before = (tmp_path / "r" / ".hydra" / "config.yaml").read_text()
    records_before = (tmp_path / "r" / "interactions.jsonl").read_text()
    proc = cli("tracking=none", "hydra.run.dir=r", "user=p2", "framework=f1", check=False)
    assert proc.returncode == 2 and "already holds an exorun run" in proc.stderr and "resume=" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert (tmp_path / "r" / "config.yaml").read_text() == config_before
    assert (tmp_path / "r" / ".hydra" / "config.yaml").read_text() == hydra_before  # refused before Hydra wrote
    assert (tmp_path / "r" / "interactions.jsonl").read_text() == records_before
    # a non-empty directory that is not a run, and a filesystem root, are refused too
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep")
    for target in ("mine", "/"):
        proc = cli("tracking=none", f"hydra.run.dir={target}", check=False)
        assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert sorted(p.name for p in (tmp_path / "mine").iterdir()) == ["notes.txt"]
    assert not Path("/.hydra").exists()


def test_rejected_invocations_leave_no_directory(cli, tmp_path):
    for args in (
        ("bandit.alpha=nan",),
        ("resume=outputs/2026-01-01/typo",),
        ("participant=human", "user=human"),  # no user.id
        ("user.id=../../x", "store=shared"),
        ("user.id=",),
        ("user.id=" + "a" * 300,),
    ):
        proc = cli("tracking=none", *args, check=False)
        assert proc.returncode == 2, (args, proc.stderr)
        assert "Traceback" not in proc.stderr and "AssertionError" not in proc.stderr
        left = [str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*")]
        assert left == [], (args, left)


def test_two_sweeps_started_together_never_share_a_directory(tmp_path):
    args = ("-m", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2", "tracking=none", "track.laps=1", "user=p1,p2")
    results = _finish([_start(tmp_path, *args), _start(tmp_path, *args)])
    assert all(rc == 0 for rc, _, _ in results), results
    sweeps = sorted((tmp_path / "outputs" / "multirun").glob("*/*"))
    assert len(sweeps) == 2, sweeps
    for sweep in sweeps:
        jobs = sorted(p for p in sweep.iterdir() if p.is_dir() and not p.name.startswith("."))
        assert [j.name for j in jobs] == ["0_p1_f3", "1_p2_f3"]
        for job in jobs:
            ids = _ids(job / "interactions.jsonl")
            summary = json.loads((job / "summary.json").read_text())
            assert len(ids) == len(set(ids)) == summary["interactions"]
            assert {r["participant"] for r in read_jsonl(job / "interactions.jsonl")} == {job.name.split("_")[1]}


def test_concurrent_resumes_of_one_run_one_writer(cli, tmp_path):
    # hardware=mock is slow enough (seconds per task) that the two resumes overlap
    base = ("tracking=none", "hardware=mock", "track.laps=1", "hardware.can.log=null", "hydra.run.dir=k")
    killed = cli(*base, "debug.sigkill_after_records=2", check=False)
    assert killed.returncode in (-signal.SIGKILL, 128 + signal.SIGKILL)
    first = _start(tmp_path, "resume=k")
    deadline = time.monotonic() + 60
    while not is_locked(tmp_path / "k") and time.monotonic() < deadline:
        time.sleep(0.05)
    second = _start(tmp_path, "resume=k")
    (rc1, _, err1), (rc2, _, err2) = _finish([first, second])
    assert rc1 == 0, err1
    assert rc2 == 2 and f"pid {first.pid}" in err2 and "in use by another exorun process" in err2, err2
    ids = _ids(tmp_path / "k" / "interactions.jsonl")
    assert len(ids) == len(set(ids)) and len(ids) > 2
    history = _ids(tmp_path / "k" / "participants" / "p1" / "history.jsonl")
    assert history == ids


def test_one_writer_per_participant_store(cli, tmp_path):
    store = tmp_path / "store"
    # a store held by another process: refused, nothing written, no run directory left
    with DirLock(store / "p1", "participant store"):
        proc = cli("tracking=none", "store=shared", f"store.dir={store}", check=False)
    assert proc.returncode == 2 and f"pid {os.getpid()}" in proc.stderr and "participant store" in proc.stderr
    assert not (store / "p1" / "history.jsonl").exists()
    assert not (tmp_path / "outputs").exists() or not any((tmp_path / "outputs").rglob("session.json"))
    # four sessions of one participant at once: each either runs alone or is refused
    procs = [
        _start(tmp_path, "tracking=none", "store=shared", f"store.dir={store}", "track.laps=1", f"seed={i}")
        for i in range(4)
    ]
    results = _finish(procs)
    ok = [r for r in results if r[0] == 0]
    refused = [r for r in results if r[0] == 2]
    assert ok and len(ok) + len(refused) == 4, results
    assert all("in use by another exorun process" in err for _, _, err in refused)
    history = _ids(store / "p1" / "history.jsonl")
    runs = [p for p in (tmp_path / "outputs").rglob("interactions.jsonl")]
    assert len(runs) == len(ok)
    assert len(history) == len(set(history)) == sum(len(_ids(r)) for r in runs)


def test_output_directories_are_checked_in_every_spelling(cli, tmp_path):
    cli("tracking=none", "track.laps=1", "hydra.run.dir=r")
    hydra_overrides = (tmp_path / "r" / ".hydra" / "overrides.yaml").read_text()
    (tmp_path / "proj").mkdir()
    (tmp_path / "proj" / "config.yaml").write_text("my notes")  # a user's file, not a run
    (tmp_path / "empty").mkdir()
    cases = [
        ("++hydra.run.dir=/",),
        ("resume=/",),
        ("hydra.run.dir=r", "resume=", "seed=9"),
        ("hydra.run.dir=r", "resume=''", "seed=9"),
        ("hydra.run.dir=proj", "seed=-1"),
        ("hydra.run.dir=proj",),
        ("resume=empty",),
        ("hydra.run.dir=deep/er/run", "seed=-1"),
    ]
    for args in cases:
        proc = cli("tracking=none", *args, check=False)
        assert proc.returncode == 2 and "Traceback" not in proc.stderr, (args, proc.stderr)
    assert (tmp_path / "r" / ".hydra" / "overrides.yaml").read_text() == hydra_overrides
    assert [p.name for p in (tmp_path / "proj").iterdir()] == ["config.yaml"]
    assert (tmp_path / "proj" / "config.yaml").read_text() == "my notes"
    assert (tmp_path / "empty").is_dir() and not any((tmp_path / "empty").iterdir())
    assert not (tmp_path / "deep").exists()  # the folders made for a rejected run are removed
    assert not any(Path("/").glob(".hydra*")) and not Path("/cli.log").exists()


def test_a_sweep_directory_is_never_reused_and_failed_jobs_fail_the_sweep(cli, tmp_path):
    cli("-m", "hydra.sweep.dir=SW", "tracking=none", "track.laps=1", "seed=0,1")
    before = (tmp_path / "SW" / "0_p1_f3" / ".hydra" / "overrides.yaml").read_text()
    proc = cli("-m", "hydra.sweep.dir=SW", "tracking=none", "track.laps=1", "seed=5,6", check=False)
    assert proc.returncode == 2 and "sweep directory" in proc.stderr
    assert (tmp_path / "SW" / "0_p1_f3" / ".hydra" / "overrides.yaml").read_text() == before
    proc = cli("-m", "tracking=none", "track.laps=1", "bandit.alpha=0.1,nan", check=False)
    assert proc.returncode == 2 and "1 job(s) failed" in proc.stdout and "bandit.alpha" in proc.stdout
    (sweep,) = (tmp_path / "outputs" / "multirun").glob("*/*")
    assert [p.name for p in sweep.iterdir() if p.is_dir() and not p.name.startswith(".")] == ["0_p1_f3"]


def test_hydra_composition_errors_are_bad_input(cli):
    for args in (("foo=1",), ("user=p9",), ("track.laps=[1",)):
        proc = cli(*args, check=False)
        assert proc.returncode == 2, (args, proc.returncode)
