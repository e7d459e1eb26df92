"""The control loop in its own process (`exorun.device.loop_process`): setpoints in, telemetry
out, and safety when either side dies — with real processes, real SIGKILLs and the CAN log the
loop process wrote, on `hardware=mock` (the real device on the simulated rig)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import can
import numpy as np
import pytest

from exorun.device.channel import COL
from exorun.errors import DeviceFault
from exorun.hardware.mit_codec import MotorRanges, unpack_command
from exorun.records.jsonl import read_jsonl
from exorun.types import Params
from tests.conftest import exorun_cmd

REALTIME = ("hardware=mock", "hardware.realtime=true", "hardware.safety.ramp_s=0.2")
MOTOR_IDS = (1, 2)


def _loop_device(make_cfg, run_dir: Path, *overrides: str):
    from exorun.app.devices import build_device
    from exorun.app.factory import build_world

    cfg = make_cfg(*REALTIME, *overrides)
    return build_device(cfg, build_world(cfg), run_dir), cfg


def _commands(log: Path) -> list[tuple[float, int, float | None]]:
    """(time, motor id, torque) per command frame the loop sent; torque None for a special frame."""
    ranges = MotorRanges()
    out = []
    for msg in can.LogReader(str(log)):
        if msg.arbitration_id not in MOTOR_IDS:
            continue  # a reply (id 0)
        data = bytes(msg.data)
        torque = None if data[:7] == b"\xff" * 7 else unpack_command(data, ranges).torque_nm
        out.append((msg.timestamp, msg.arbitration_id, torque))
    return out


def _wait_gone(pid: int, timeout_s: float = 10.0) -> bool:
    """The process has exited (a zombie nobody reaps counts as exited)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except (FileNotFoundError, ProcessLookupError):
            return True
        if state in ("Z", "X"):
            return True
        time.sleep(0.01)
    return False


def test_setpoints_and_telemetry_round_trip(make_cfg, tmp_path):
    """A setpoint written by the session reaches the loop; the loop's ticks come back as telemetry."""
    device, cfg = _loop_device(make_cfg, tmp_path, "hardware.can.log=null")
    with device:
        assert device.info["pid"] != os.getpid()
        applied = device.apply(Params(20.0, 0.1))
        assert applied == Params(20.0, 0.1)
        device.walk(0.6, "round trip")  # beyond the 0.2 s ramp
        rows = device.telemetry()
        window = device.read_pelvis_imu(0.3, "imu")
        state = device.state()
        clamped = device.apply(Params(500.0, 9.0))  # clamped by the session, again by the loop
    assert clamped == Params(float(cfg.hardware.scale_max_pct), float(cfg.hardware.delay_max_s))
    assert len(rows) > 50 and np.all(np.diff(rows[:, COL["t_s"]]) > 0)
    last = rows[-1]
    assert last[COL["scale_pct"]] == pytest.approx(20.0) and last[COL["delay_s"]] == pytest.approx(0.1)
    commanded = rows[:, COL["torque_cmd_right_nm"] : COL["torque_cmd_left_nm"] + 1]
    assert np.abs(commanded).max() > 0.5  # assistance flows
    # The motors report, one tick later, the torque they were commanded (to the codec's resolution).
    measured = rows[1:, COL["torque_meas_right_nm"] : COL["torque_meas_left_nm"] + 1]
    assert np.abs(measured - commanded[:-1]).max() < 0.05
    assert np.all(np.isfinite(rows[:, COL["temperature_right_c"]]))
    assert state["kind"] == "mock" and state["fault"] is None and state["scale_pct"] == 20.0
    assert 0.2 * cfg.hardware.rate_hz <= window.acc_mps2.shape[0] <= 0.4 * cfg.hardware.rate_hz
    assert np.abs(window.acc_mps2[:, 0].mean()) > 5  # gravity along the pelvis's vertical axis
    stats = device.stats()  # after exit: the loop's final statistics
    assert stats["clock"] == "real" and stats["ticks"] > 0 and stats["process"]["stopped"] == "stopped by the session"
    assert stats["process"]["realtime"]["scheduler"] in ("SCHED_FIFO", "SCHED_OTHER")
    # Timing percentiles from the telemetry the session read (the loop sends only counters).
    assert 0 < stats["compute_median_us"] <= stats["compute_p99_us"] and stats["latency_p99_us"] > 0


SESSION_SCRIPT = """
import sys, time
from pathlib import Path
from hydra import compose, initialize_config_dir
import exorun.app.cli  # noqa: F401  (resolvers)
from exorun.app.config import shipped_conf
from exorun.app.devices import build_device
from exorun.app.factory import build_world
from exorun.types import Params

with initialize_config_dir(config_dir=str(shipped_conf()), version_base="1.3"):
    cfg = compose("config", overrides=sys.argv[2:])
device = build_device(cfg, build_world(cfg), Path(sys.argv[1]))
with device:
    device.apply(Params(30.0, 0.0))
    device.walk(0.5, "warm")
    print(device.info["pid"], "torch" in sys.modules, flush=True)
    device.walk(60.0 if cfg.hardware.realtime else 6000.0, "killed meanwhile")  # accelerated: minutes of CPU
"""


@pytest.mark.parametrize("realtime", [True, False])
def test_a_killed_session_leaves_zero_torque_and_disabled_motors(tmp_path, realtime):
    """SIGKILL the session mid-walk: within the watchdog period the loop process fades to zero
    and disables both motors (read back from its CAN log), then exits."""
    script = tmp_path / "session.py"
    script.write_text(textwrap.dedent(SESSION_SCRIPT))
    overrides = ["tracking=none", "hardware=mock", "hardware.can.log=can.log", f"hardware.realtime={realtime}"]
    proc = subprocess.Popen(
        [sys.executable, str(script), str(tmp_path), *overrides],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    pid, torch_loaded = proc.stdout.readline().split()
    loop_pid = int(pid)
    assert torch_loaded == "False"  # the session process never imports torch (2 s); the loop reads weights without it
    time.sleep(0.3)
    killed_at = time.time()  # the log's times are Unix time (paced by the loop's monotonic clock)
    proc.kill()
    proc.wait(10)
    assert _wait_gone(loop_pid), "the loop process outlived its session"
    frames = _commands(tmp_path / "can.log")
    exits = [f for f in frames if f[2] is None][-2:]
    assert {f[1] for f in exits} == set(MOTOR_IDS) and frames[-2:] == exits  # both disabled, last
    torques = [f for f in frames if f[2] is not None]
    assert max(abs(t) for _, _, t in torques) > 0.5  # assistance was flowing before the kill
    last_nonzero = max(t for t, _, tau in torques if abs(tau) > 0.02)
    assert all(abs(tau) <= 0.02 for t, _, tau in torques if t > last_nonzero)  # zero from then on
    if realtime:  # the log's clock is the wall clock, advanced by the loop's: the kill's time is comparable
        watchdog_s, fade_s = 0.05, 0.05
        assert last_nonzero - killed_at <= watchdog_s + fade_s
        assert exits[-1][0] - killed_at <= watchdog_s + fade_s + 0.05


def test_a_frozen_session_is_noticed_by_its_heartbeat(make_cfg, tmp_path):
    """A session alive but silent (here: its heartbeat thread stopped) past `session_timeout_s`:
    the loop fades, disables and exits, and the session's next call says why."""
    device, _ = _loop_device(make_cfg, tmp_path, "hardware.can.log=null", "hardware.loop.session_timeout_s=0.1")
    with device:
        device.apply(Params(20.0, 0.0))
        device.walk(0.3, "warm")
        device._beating.clear()  # the heartbeat stops, as when the process is frozen
        time.sleep(0.5)
        with pytest.raises(DeviceFault, match="heartbeat stopped"):
            device.walk(0.2, "after")
    assert device.stats()["process"]["stopped"].startswith("the session's heartbeat stopped")


def _loop_children(pid: int) -> list[int]:
    """The spawned loop processes of `pid` (not, e.g., multiprocessing's resource tracker)."""
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        for child in (task / "children").read_text().split():
            try:
                cmdline = Path(f"/proc/{child}/cmdline").read_bytes()
            except FileNotFoundError:  # it exited meanwhile
                continue
            if b"spawn_main" in cmdline:
                out.append(int(child))
    return out


def test_a_killed_loop_aborts_the_session_cleanly_and_it_resumes(tmp_path):
    """SIGKILL the loop process mid-session: the session stops with a message (no traceback),
    keeps its run directory, and `exorun resume=` finishes it."""
    run = tmp_path / "run"
    args = [
        "tracking=none",
        "hardware=mock",
        "track.laps=1",
        "ui.progress=false",
        "session.calibration_s=5",
        "session.task_walk_s=1",
        "session.trial_walk_s=1",
        "session.imu_capture_s=1",
        f"hydra.run.dir={run}",
    ]
    proc = subprocess.Popen([*exorun_cmd(), *args], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    loops: list[int] = []
    end = time.monotonic() + 60
    while not loops and time.monotonic() < end and proc.poll() is None:
        time.sleep(0.05)
        loops = _loop_children(proc.pid)
    assert loops, "the session started no loop process"
    while not (run / "interactions.jsonl").exists() and time.monotonic() < end:
        time.sleep(0.05)
    time.sleep(0.3)  # mid-session: after its first record
    os.kill(loops[0], signal.SIGKILL)
    _, err = proc.communicate(timeout=60)
    err = " ".join(err.decode().split())  # the console wraps long lines
    assert proc.returncode not in (0, -signal.SIGKILL), err
    assert "Traceback" not in err and "control-loop process" in err and "signal 9 (SIGKILL)" in err, err
    assert "resume" in err
    kept = len(read_jsonl(run / "interactions.jsonl"))
    done = subprocess.run([*exorun_cmd(), f"resume={run}"], cwd=tmp_path, capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stderr
    summary = json.loads((run / "summary.json").read_text())
    assert summary["interactions"] >= kept and summary["device"]["ticks"] > 0


def test_sim_sessions_start_no_loop_process(make_cfg, run_session, monkeypatch):
    """`hardware=sim` has no control loop: nothing is spawned and its device summary stays empty."""
    from exorun.device import loop_process

    def refuse(self):
        raise AssertionError("hardware=sim started a loop process")

    monkeypatch.setattr(loop_process.LoopProcess, "start", refuse)
    result, _ = run_session(make_cfg("hardware=sim", "track.laps=1"))
    assert result.summary["device"] == {}


def test_sigterm_to_the_loop_fades_and_disables_before_it_exits(make_cfg, tmp_path):
    device, _ = _loop_device(make_cfg, tmp_path, "hardware.can.log=can.log")
    with device:
        device.apply(Params(30.0, 0.0))
        device.walk(0.4, "warm")
        os.kill(device.info["pid"], signal.SIGTERM)
        with pytest.raises(DeviceFault, match="SIGTERM"):
            device.walk(1.0, "after")
    frames = _commands(tmp_path / "can.log")
    assert [f[2] for f in frames[-2:]] == [None, None]  # both motors disabled, last
    fade = [abs(tau) for _, motor, tau in frames[-22:-2] if motor == MOTOR_IDS[0]]  # the last 10 (50 ms at 200 Hz)
    assert fade[-1] <= 0.02 and fade == sorted(fade, reverse=True)  # faded down to zero, not cut
