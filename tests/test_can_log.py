"""The session's CAN log as CAN tools read it: one wall-clock time per frame, at its tick (a loop
period apart on the accelerated clock), sent frames marked Tx, a start dated today; read back
with python-can's `can.LogReader` and converted with its own `can.logconvert`.

One short `hardware=mock` run (a real process, a few seconds), plus the driver's stamping rules
on a loopback pair."""

from __future__ import annotations

import datetime
import subprocess
import sys
import time

import can
import numpy as np
import pytest
from omegaconf import OmegaConf

from exorun.hardware.loopback import LoopbackBus
from exorun.hardware.mit_codec import MotorRanges
from exorun.hardware.motor import MotorPair, MotorSpec
from exorun.sim.motors import MotorBank, SimulatedAK80
from tests.conftest import exorun_cmd
from tests.test_resume_integrity import MOCK

DAY_S = 86_400.0


@pytest.fixture(scope="module")
def mock_log(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """A short mock run's CAN log (BLF, the default), its frames and what the run was."""
    cwd = tmp_path_factory.mktemp("canlog")
    proc = subprocess.run(
        [*exorun_cmd(), *MOCK, "hydra.run.dir=run"], cwd=cwd, capture_output=True, text=True, timeout=180
    )
    assert proc.returncode == 0, proc.stderr
    run = cwd / "run"
    cfg = OmegaConf.load(run / "config.yaml")
    with can.LogReader(str(run / "can.blf")) as reader:
        frames = list(reader)
    return {
        "path": run / "can.blf",
        "frames": frames,
        "period_s": 1.0 / float(cfg.hardware.rate_hz),
        "command_ids": {int(m.id) for m in cfg.hardware.motors},
    }


@pytest.mark.slow  # a real exorun process
def test_each_frame_has_its_own_wall_clock_time_at_its_tick(mock_log):
    frames, period = mock_log["frames"], mock_log["period_s"]
    ts = np.array([f.timestamp for f in frames])
    assert len(ts) > 1000
    assert np.all(np.diff(ts) >= 0), "timestamps step back"
    assert len(np.unique(ts)) >= 0.95 * len(ts), f"{len(np.unique(ts))} distinct of {len(ts)}"
    # One command per motor per tick: those frames are a loop period apart, the log as long as the ticks.
    first_id = min(mock_log["command_ids"])
    commands = np.array([f.timestamp for f in frames if f.arbitration_id == first_id])
    assert np.median(np.diff(commands)) == pytest.approx(period, abs=1e-6)
    assert ts[-1] - ts[0] == pytest.approx((len(commands) - 1) * period, rel=0.01)
    assert abs(ts[0] - time.time()) < DAY_S  # Unix time, not seconds since 1970's first
    with can.BLFReader(str(mock_log["path"])) as reader:  # the header's start: the first frame's
        assert reader.start_timestamp == pytest.approx(ts[0], abs=1e-3)


@pytest.mark.slow  # a real exorun process
def test_sent_frames_are_tx_and_replies_rx(mock_log):
    ids = mock_log["command_ids"]
    sent = [f for f in mock_log["frames"] if f.arbitration_id in ids]
    replies = [f for f in mock_log["frames"] if f.arbitration_id not in ids]
    assert sent and replies
    assert not any(f.is_rx for f in sent)
    assert all(f.is_rx for f in replies)


@pytest.mark.slow  # a real exorun process
def test_logconvert_reads_it_and_writes_an_asc_dated_today(mock_log, tmp_path):
    out = tmp_path / "can.asc"
    proc = subprocess.run(
        [sys.executable, "-m", "can.logconvert", str(mock_log["path"]), str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    with can.LogReader(str(out)) as reader:  # ASC times count from the first frame (µs)
        asc = list(reader)
    blf = mock_log["frames"]
    assert len(asc) == len(blf)
    relative = np.array([f.timestamp for f in blf]) - blf[0].timestamp
    assert np.abs(np.array([f.timestamp for f in asc]) - relative).max() < 2e-6
    assert [f.is_rx for f in asc] == [f.is_rx for f in blf]
    year = str(datetime.date.today().year)
    header = out.read_text().splitlines()
    date = next(line for line in header if line.startswith("date "))
    block = next(line for line in header if line.startswith("Begin Triggerblock"))  # the first frame's date
    assert date.endswith(year) and block.endswith(year), (date, block)


# -- the driver's stamping rules ------------------------------------------------------------------
class _Frames(can.Listener):
    def __init__(self) -> None:
        self.frames: list[can.Message] = []

    def on_message_received(self, msg: can.Message) -> None:
        self.frames.append(msg)


def _pair(bus_stamps_rx: bool) -> tuple[MotorPair, MotorBank, _Frames, list[can.BusABC]]:
    ranges = MotorRanges()
    motors_end, device_end = LoopbackBus.pair("stamps")
    bank = MotorBank(motors_end, [SimulatedAK80(motors_end, i, ranges) for i in (1, 2)])
    log = _Frames()
    specs = [MotorSpec(1, "left", -1.0), MotorSpec(2, "right", 1.0)]
    pair = MotorPair(device_end, specs, ranges, 0.01, listeners=[log], bus_stamps_rx=bus_stamps_rx)
    return pair, bank, log, [motors_end, device_end]


@pytest.mark.parametrize("bus_stamps_rx", [True, False])
def test_a_receive_time_the_bus_set_is_kept_else_the_device_stamps_it(bus_stamps_rx):
    pair, bank, log, buses = _pair(bus_stamps_rx)
    tick = [0.0]
    pair.clock, pair.frame_s = (lambda: tick[0]), 1e-4  # an accelerated clock, as ExoDevice sets it
    pair.anchor_log_time()
    try:
        pair.enable()
        bank.poll(12.5)  # the simulated motors stamp their replies with their own (simulated) time
        pair.collect()
        tick[0] = 0.005
        pair.send_torques({})
        bank.poll(12.505)
        pair.collect()
    finally:
        for bus in buses:
            bus.shutdown()
    ts = [f.timestamp for f in log.frames]
    assert [f.is_rx for f in log.frames] == [False, False, True, True] * 2
    if bus_stamps_rx:  # e.g. socketcan's kernel time: left as the bus set it
        assert [t for f, t in zip(log.frames, ts, strict=True) if f.is_rx] == [12.5, 12.5, 12.505, 12.505]
    else:  # on the device's wall-clock time, after the sends, a frame's wire time apart
        assert abs(ts[0] - time.time()) < 60 and np.all(np.diff(ts) > 0)
        # (to a Unix time's float resolution, a quarter of a µs)
        assert np.diff(ts[:4]) == pytest.approx([1e-4] * 3, abs=1e-6) and ts[4] - ts[0] == pytest.approx(
            0.005, abs=1e-6
        )


def test_a_resumed_log_goes_on_from_its_own_start_and_never_steps_back():
    """A resume anchors the log at the checkpoint's clock: its commands follow the enable at
    once, not the killed process's simulated minute later; anchored behind its last frame, the
    log waits for it."""
    pair, _bank, log, buses = _pair(False)
    tick = [0.0]
    pair.clock, pair.frame_s = (lambda: tick[0]), 1e-4
    pair.anchor_log_time()
    try:
        pair.enable()  # at t = 0, before the checkpoint is restored
        pair.anchor_log_time(60.0)  # restored: the clock goes on at t = 60 s
        tick[0] = 60.0
        pair.send_torques({})
        tick[0] = 3600.0  # an hour ahead of the wall clock, then anchored again as if at t = 0
        pair.disable()
        pair.anchor_log_time(0.0)
        tick[0] = 0.0
        pair.disable()
    finally:
        for bus in buses:
            bus.shutdown()
    ts = np.array([f.timestamp for f in log.frames])
    assert np.all(np.diff(ts) > 0)
    assert ts[2] - ts[1] < 1.0  # the commands: right after the enable
    assert ts[6] - ts[5] == pytest.approx(1e-4, abs=1e-6)  # the last disable: right after the one before
