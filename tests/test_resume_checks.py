"""A resume checks what it continues from: the device checkpoints (device.jsonl), the episode
contexts (episodes.jsonl) and that config.yaml is still the config the run began with.

Each tampering stops `exorun resume=` with exit 2 and one paragraph naming the file and line,
before anything is recorded, and `exorun-doctor` reports the damaged line. `hardware=sim`
checkpoints hold only the parameters; the clock, ramp and gait cases need `hardware=mock`.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from exorun.errors import DeviceFault
from exorun.records.jsonl import read_jsonl
from exorun.records.validate import JSONL_CHECKS, check_device_checkpoint, check_episode, check_session
from tests.conftest import exorun_cmd
from tests.test_integrity import doctor_cmd

KILL_AT = 2  # records the killed run keeps: the first episode is still going (its context is reused)
# seed 2: the first episode takes three iterations on both paths, so a kill after two is inside it.
COMMON = ("tracking=none", "track.laps=1", "ui.progress=false", "seed=2")
# Short walks (as in test_resume_device): a killed mock run is a few seconds of CPU.
MOCK = (
    "hardware=mock",
    "session.calibration_s=5",
    "session.task_walk_s=1",
    "session.trial_walk_s=1",
    "session.imu_capture_s=1",
)

Edit = Callable[[dict[str, Any]], None]


def _run(cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*exorun_cmd(), *args], cwd=cwd, capture_output=True, text=True, timeout=180)


def _doctor(cwd: Path, target: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*doctor_cmd(), str(target)], cwd=cwd, capture_output=True, text=True, timeout=60)


def _killed(cwd: Path, *extra: str) -> Path:
    proc = _run(cwd, *COMMON, *extra, "hydra.run.dir=run", f"debug.sigkill_after_records={KILL_AT}")
    assert proc.returncode == -9, proc.stderr
    run = cwd / "run"
    records = read_jsonl(run / "interactions.jsonl")
    assert len(records) == KILL_AT and records[-1]["episode_end"] is None, "the run changed; pick another kill"
    return run


@pytest.fixture(scope="module")
def sim_run(tmp_path_factory) -> Path:
    return _killed(tmp_path_factory.mktemp("sim"))


@pytest.fixture(scope="module")
def mock_run(tmp_path_factory) -> Path:
    return _killed(tmp_path_factory.mktemp("mock"), *MOCK)


def _copy(run: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "run"
    shutil.copytree(run, dst, symlinks=True)
    return dst


def _edit_last_line(path: Path, edit: Edit) -> int:
    """Edit the last line (the checkpoint or context the resume continues from); its 1-based number."""
    lines = path.read_text().splitlines()
    entry = json.loads(lines[-1])
    edit(entry)
    lines[-1] = json.dumps(entry)
    path.write_text("\n".join(lines) + "\n")
    return len(lines)


def _set(*keys: str | int, value: Any) -> Edit:
    def edit(entry: dict[str, Any]) -> None:
        *outer, last = keys
        for key in outer:
            entry = entry[key]
        entry[last] = value

    return edit


def _delete(*keys: str) -> Edit:
    def edit(entry: dict[str, Any]) -> None:
        *outer, last = keys
        for key in outer:
            entry = entry[key]
        del entry[last]

    return edit


def assert_refused(proc: subprocess.CompletedProcess[str], file: Path, line: int | None, *words: str) -> None:
    """Exit 2, one paragraph (the CLI may add one line saying what is on disk), no traceback."""
    out = proc.stdout + proc.stderr
    assert proc.returncode == 2, out
    assert "Traceback" not in out and "unexpected" not in out, out
    assert "\n\n" not in proc.stderr.strip(), proc.stderr
    first = proc.stderr.strip().splitlines()[0]
    assert "CorruptFileError" in first, first
    assert (f"{file} line {line}" if line is not None else str(file)) in first, first
    for word in words:
        assert word in first, first


# -- device.jsonl and episodes.jsonl ---------------------------------------------------------------
TAMPERINGS: dict[str, tuple[str, str, Edit, str]] = {
    # name: (hardware, file, edit of its last line, a word the refusal says)
    "sim_params_list": ("sim", "device.jsonl", _set("device", "params", value=[1e9, 0.3]), "device/params"),
    "sim_params_500": ("sim", "device.jsonl", _set("device", "params", value={"scale_pct": 500}), "500"),
    "mock_ramp_target_1e9": ("mock", "device.jsonl", _set("device", "ramp", "target", value=[1e9, 0.3]), "target"),
    "mock_ramp_target_500": (
        "mock",
        "device.jsonl",
        _set("device", "ramp", "target", value={"scale_pct": 500}),
        "target",
    ),
    "mock_params_500": ("mock", "device.jsonl", _set("device", "params", "scale_pct", value=500.0), "scale_pct"),
    "mock_no_ramp": ("mock", "device.jsonl", _delete("device", "ramp"), "ramp"),
    "mock_clock_abc": ("mock", "device.jsonl", _set("device", "t_s", value="abc"), "t_s"),
    "mock_unknown_task": ("mock", "device.jsonl", _set("device", "walked", 0, 0, value="moonwalk"), "moonwalk"),
    "mock_negative_ticks": ("mock", "device.jsonl", _set("device", "walked", 0, 1, value=-5), "walked"),
    "mock_endless_gait": ("mock", "device.jsonl", _set("device", "walked", 0, 1, value=10**8), "walked"),
    "frame_escapes": ("sim", "episodes.jsonl", _set("frame", value="../../../../etc/hostname"), "frame"),
    "frame_absolute": ("sim", "episodes.jsonl", _set("frame", value="/etc/hostname"), "frame"),
    "frame_dot_dot": ("sim", "episodes.jsonl", _set("frame", value="frames/../../x.png"), "frame"),
    "pitch_not_a_number": ("sim", "episodes.jsonl", _set("pitch_rel_deg", value="level"), "pitch_rel_deg"),
}


@pytest.mark.parametrize("name", sorted(TAMPERINGS))
def test_tampered_resume_state_is_refused_and_reported(name, request, tmp_path):
    hardware, file, edit, word = TAMPERINGS[name]
    run = _copy(request.getfixturevalue(f"{hardware}_run"), tmp_path)
    line = _edit_last_line(run / file, edit)
    before = (run / "interactions.jsonl").read_bytes()

    proc = _run(tmp_path, "resume=run")
    assert_refused(proc, run / file, line, word, "exorun-doctor")
    assert (run / "interactions.jsonl").read_bytes() == before  # nothing recorded

    report = _doctor(tmp_path, run)
    assert report.returncode == 1, report.stdout + report.stderr
    assert f"PROBLEM  {file} line {line}: " in report.stdout, report.stdout


def test_a_frame_linked_outside_the_run_is_not_opened(sim_run, tmp_path):
    """The check allows only frames/<name>.png; a symlink there could still lead anywhere."""
    run = _copy(sim_run, tmp_path)
    (entry,) = read_jsonl(run / "episodes.jsonl")
    frame = run / entry["frame"]
    outside = tmp_path / "outside.png"
    shutil.move(frame, outside)
    frame.symlink_to(outside)
    before = (run / "interactions.jsonl").read_bytes()

    proc = _run(tmp_path, "resume=run")
    assert_refused(proc, run / "episodes.jsonl", 1, "outside the run directory")
    assert "cannot write" not in proc.stderr  # not misreported as a disk error
    assert (run / "interactions.jsonl").read_bytes() == before


def test_a_missing_or_damaged_frame_is_named_not_a_disk_error(sim_run, tmp_path):
    run = _copy(sim_run, tmp_path)
    (entry,) = read_jsonl(run / "episodes.jsonl")
    frame = run / entry["frame"]
    frame.write_bytes(b"not a png")
    proc = _run(tmp_path, "resume=run")
    assert_refused(proc, run / "episodes.jsonl", 1, entry["frame"], "not a readable image")

    frame.unlink()
    proc = _run(tmp_path, "resume=run")
    assert_refused(proc, run / "episodes.jsonl", 1, entry["frame"], "does not exist")
    assert "cannot write" not in proc.stderr
    assert len(read_jsonl(run / "interactions.jsonl")) == KILL_AT


def test_the_checks_accept_what_sessions_write_and_are_registered(sim_run, mock_run):
    assert JSONL_CHECKS["device.jsonl"] is check_device_checkpoint
    assert JSONL_CHECKS["episodes.jsonl"] is check_episode
    for run in (sim_run, mock_run):
        assert read_jsonl(run / "device.jsonl", check_device_checkpoint)
        assert read_jsonl(run / "episodes.jsonl", check_episode)
        proc = _doctor(run.parent, run)
        assert proc.returncode == 0 and "nothing wrong" in proc.stdout, proc.stdout + proc.stderr


# -- defence in depth: the device itself refuses a checkpoint outside its envelope ------------------
@pytest.fixture(scope="module")
def mock_checkpoint(mock_run) -> dict[str, Any]:
    return read_jsonl(mock_run / "device.jsonl")[-1]["device"]


@pytest.fixture
def fresh_mock(make_cfg, tmp_path):
    """A MockExo in the test's process (`hardware.loop.process=false`, so its internals can be read):
    `.device` the real ExoDevice (clock, ramp, counters), `.walked` the simulated wearer's gait."""
    from exorun.app.devices import build_device
    from exorun.app.factory import build_world

    cfg = make_cfg("hardware=mock", "hardware.can.log=null", "hardware.loop.process=false", *MOCK[1:])
    mock = build_device(cfg, build_world(cfg), tmp_path)
    yield mock
    for bus in [mock.device.motors.bus, mock.rig.bus]:
        bus.shutdown()


BAD_CHECKPOINTS: dict[str, Edit] = {
    "params_500": _set("params", "scale_pct", value=500.0),
    "params_negative_delay": _set("params", "delay_s", value=-0.1),
    "params_nan": _set("params", "scale_pct", value=float("nan")),
    "ramp_target_1e9": _set("ramp", "target", value=[1e9, 0.3]),
    "ramp_start_delay_1": _set("ramp", "start", 1, value=1.0),
    "ramp_three_values": _set("ramp", "target", value=[1.0, 0.1, 2.0]),
    "no_ramp": _delete("ramp"),
    "clock_abc": _set("t_s", value="abc"),
    "clock_infinite": _set("t_s", value=float("inf")),
    "ramp_after_clock": _set("ramp", "t0_s", value=1e6),
    "unknown_task": _set("walked", 0, 0, value="moonwalk"),
    "endless_gait": _set("walked", 0, 1, value=10**9),
    "no_gait": _delete("walked"),
    "loop_ahead_of_clock": _set("stats", "ticks", value=10**9),
}


@pytest.mark.parametrize("name", sorted(BAD_CHECKPOINTS))
def test_the_device_refuses_a_checkpoint_outside_its_envelope(name, fresh_mock, mock_checkpoint):
    saved = json.loads(json.dumps(mock_checkpoint))
    BAD_CHECKPOINTS[name](saved)
    device = fresh_mock.device
    ramp = device.controller.ramp
    untouched = (ramp.start.tolist(), ramp.target.tolist(), ramp.t0, device.now_s, device.params)
    with pytest.raises(DeviceFault, match="refusing"):
        fresh_mock.restore(saved)
    assert (ramp.start.tolist(), ramp.target.tolist(), ramp.t0, device.now_s, device.params) == untouched
    assert fresh_mock.walked == []


def test_the_device_restores_a_valid_checkpoint_exactly(fresh_mock, mock_checkpoint):
    fresh_mock.restore(mock_checkpoint)
    assert fresh_mock.checkpoint() == mock_checkpoint


def test_the_real_device_restores_its_own_part_without_the_gait(fresh_mock, mock_checkpoint):
    """Clock, parameters, ramp and counters are the real device's (any accelerated clock); the gait is the rig's."""
    own = {k: v for k, v in mock_checkpoint.items() if k != "walked"}
    fresh_mock.device.restore(own)
    assert fresh_mock.device.checkpoint() == own and fresh_mock.walked == []
    with pytest.raises(RuntimeError, match="only before it has walked"):
        fresh_mock.device.restore(own)  # its counters now include the earlier process's ticks


# -- config.yaml is the run's own ---------------------------------------------------------------
def _edit_config(run: Path, user: str = "p2", seed: int = 7) -> None:
    path = run / "config.yaml"
    text = path.read_text()
    edited = text.replace("\nseed: 2\n", f"\nseed: {seed}\n").replace("user:\n  id: p1\n", f"user:\n  id: {user}\n")
    assert edited.count(f"seed: {seed}") == 1 and f"id: {user}" in edited, "config.yaml layout changed"
    path.write_text(edited)


def test_session_json_records_the_config_hash(sim_run):
    meta = json.loads((sim_run / "session.json").read_text())
    assert meta["config_sha256"] == hashlib.sha256((sim_run / "config.yaml").read_bytes()).hexdigest()
    assert check_session(meta) == []
    assert check_session({**meta, "config_sha256": None}) == []
    assert check_session({**meta, "config_sha256": "abc"})


def test_an_edited_config_is_refused_with_hydras_identical_copy(sim_run, tmp_path):
    run = _copy(sim_run, tmp_path)
    assert (run / ".hydra" / "config.yaml").read_bytes() == (run / "config.yaml").read_bytes()
    _edit_config(run)
    before = (run / "interactions.jsonl").read_bytes()
    proc = _run(tmp_path, "resume=run")
    assert_refused(proc, run / "config.yaml", None, "no longer matches the run", "seed", "user.id")
    assert f"cp {run / '.hydra' / 'config.yaml'} {run / 'config.yaml'}" in proc.stderr
    assert (run / "interactions.jsonl").read_bytes() == before
    assert not read_jsonl(run / "participants" / "p2" / "history.jsonl")  # nothing for p2 either

    shutil.copy(run / ".hydra" / "config.yaml", run / "config.yaml")  # the advice works
    proc = _run(tmp_path, "resume=run")
    assert proc.returncode == 0, proc.stderr
    records = read_jsonl(run / "interactions.jsonl")
    assert len(records) > KILL_AT and {(r["participant"], r["seed"]) for r in records} == {("p1", 2)}


def test_an_edited_config_without_an_identical_copy_says_restore_the_original(mock_run, tmp_path):
    run = _copy(mock_run, tmp_path)
    # Hydra keeps its copy unresolved (the mock's imu_rate_hz is an interpolation), so it is no backup.
    assert (run / ".hydra" / "config.yaml").read_bytes() != (run / "config.yaml").read_bytes()
    _edit_config(run)
    proc = _run(tmp_path, "resume=run")
    assert_refused(proc, run / "config.yaml", None, "no longer matches the run", "Restore the original config.yaml")


def test_a_run_without_a_hash_still_checks_participant_and_seed(sim_run, tmp_path):
    run = _copy(sim_run, tmp_path)
    meta = json.loads((run / "session.json").read_text())
    del meta["config_sha256"]  # a run from before the hash
    (run / "session.json").write_text(json.dumps(meta))
    _edit_config(run)
    proc = _run(tmp_path, "resume=run")
    assert_refused(proc, run / "config.yaml", None, "no longer matches the run", "'p2'", "seed 7")


def test_an_edited_session_json_is_named(sim_run, tmp_path):
    run = _copy(sim_run, tmp_path)
    meta = json.loads((run / "session.json").read_text())
    (run / "session.json").write_text(json.dumps({**meta, "seed": 3}))
    proc = _run(tmp_path, "resume=run")
    assert_refused(proc, run / "session.json", None, "unchanged since the run began")


def test_an_untampered_kill_still_resumes(sim_run, tmp_path):
    run = _copy(sim_run, tmp_path)
    proc = _run(tmp_path, "resume=run")
    assert proc.returncode == 0, proc.stderr
    assert len(read_jsonl(run / "interactions.jsonl")) > KILL_AT
    assert (run / "summary.json").exists()
