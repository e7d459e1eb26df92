"""Honest timing of the paced control loop (`ControlLoop.run_paced`) on a scripted clock, and the
lock-free channel between the session and the loop process (`exorun.device.channel`)."""

from __future__ import annotations

import numpy as np
import pytest

from exorun.device.channel import COL, COLUMNS, SetpointBoard, TelemetryRing, pack_setpoint, unpack_setpoint

PERIOD_S = 0.005


class ScriptedClock:
    """Time passes only when the loop sleeps (plus a scripted oversleep) or a tick computes."""

    def __init__(self, oversleep_s: dict[int, float] | None = None):
        self.t = 100.0
        self.sleeps = 0
        self.oversleep_s = oversleep_s or {}

    def __call__(self) -> float:
        return self.t

    def sleep(self, seconds: float) -> None:
        self.t += seconds + self.oversleep_s.get(self.sleeps, 0.0)
        self.sleeps += 1


@pytest.fixture
def paced(make_cfg, tmp_path):
    """The real device on the mock rig, in this process, paced by a scripted clock; tick i's
    compute is `cost_s(i)` of scripted time (enabling and fading out command through the same
    hook: they cost `cost_s` of the tick count at that moment)."""
    from exorun.app.devices import build_device
    from exorun.app.factory import build_world

    def _make(cost_s, clock: ScriptedClock):
        cfg = make_cfg(
            "hardware=mock", "hardware.realtime=true", "hardware.loop.process=false", "hardware.can.log=null"
        )
        mock = build_device(cfg, build_world(cfg), tmp_path)
        loop = mock.device.loop
        loop.clock, loop.sleep = clock, clock.sleep
        step = loop.before_collect

        def compute(now_s: float) -> None:  # keyed by the tick about to be counted
            step(now_s)
            clock.t += cost_s(loop.stats.ticks)

        loop.before_collect = compute
        return mock, loop

    return _make


def test_a_tick_that_finishes_after_its_next_deadline_is_missed_and_the_schedule_reanchors(paced):
    clock = ScriptedClock()
    costs = {10: 0.012, 20: 0.0049}  # 2.4 periods; just inside one period
    mock, loop = paced(lambda i: costs.get(i, 0.001), clock)
    with mock:
        loop.run_paced(clock.t + 39.5 * PERIOD_S)  # 40 releases (half a period clear of float rounding)
        stats = loop.stats
        latency = list(stats.latency_s)
    assert stats.missed == 1  # only the 12 ms tick; the 4.9 ms one finished in time
    assert stats.skipped == 2  # its next two releases had passed: skipped, not run late back to back
    assert latency[10] == pytest.approx(0.012) and latency[20] == pytest.approx(0.0049)
    # Back on the grid right after the overrun: no lasting lag, no burst of late ticks.
    assert latency[11] == pytest.approx(0.001) and max(latency[11:20]) == pytest.approx(0.001)
    assert stats.ticks == 40 - 2


def test_a_late_wakeup_counts_when_the_tick_then_finishes_late(paced):
    """Jitter is measured on completion: a 3 ms oversleep plus 1 ms compute still meets the
    deadline; a 4.5 ms oversleep plus 1 ms does not."""
    clock = ScriptedClock(oversleep_s={5: 0.003, 12: 0.0045})
    mock, loop = paced(lambda i: 0.001, clock)
    with mock:
        loop.run_paced(clock.t + 29.5 * PERIOD_S)
        stats = loop.stats
    assert stats.missed == 1
    summary = stats.summary()
    assert summary["clock"] == "real" and summary["latency_p99_us"] > 4000
    assert summary["achieved_rate_hz"] == pytest.approx(1 / PERIOD_S, rel=0.1)


def test_accelerated_time_counts_compute_over_a_period(paced):
    clock = ScriptedClock()
    mock, loop = paced(lambda i: 0.0, clock)
    with mock:
        loop.stats.compute_s.clear()
        end = loop.run_for(0.1, 0.0, realtime=False)
    assert end == pytest.approx(0.1) and loop.stats.summary()["clock"] == "accelerated"


def test_the_setpoint_board_never_hands_out_a_half_written_pair():
    """One word per setpoint: exact at clamp_params' 1e-6 over the whole envelope, refused outside
    what the word holds (NaN included), a new counter per write; the reader shares the memory."""
    board = SetpointBoard()
    reader = SetpointBoard(raw=board.raw)
    assert reader.read().seq == 0  # nothing written yet
    for scale, delay in ((20.0, 0.1), (30.0, 0.3), (0.0, 0.0), (12.345678, 0.123456)):
        board.write(scale, delay)
        sp = reader.read()
        assert (sp.scale_pct, sp.delay_s) == (scale, delay)
    assert sp.seq == 4
    for bad in ((float("nan"), 0.1), (40.0, 0.1), (10.0, 0.6), (-1.0, 0.0)):
        with pytest.raises(ValueError, match="outside what the board carries"):
            pack_setpoint(*bad, seq=1)
    assert unpack_setpoint(pack_setpoint(5.0, 0.05, seq=(1 << 20) + 3)).seq == 3  # the counter wraps
    board.beat()
    assert reader.last_beat_s > 0


def test_the_telemetry_ring_keeps_order_and_counts_what_it_overwrote():
    ring = TelemetryRing(capacity=8)
    for i in range(5):
        ring.slot()[:] = i
        ring.publish()
    rows = ring.drain()
    assert rows[:, COL["t_s"]].tolist() == [0, 1, 2, 3, 4] and rows.shape[1] == len(COLUMNS)
    assert ring.drain().shape == (0, len(COLUMNS))
    for i in range(5, 25):  # the reader falls more than a ring behind
        ring.slot()[:] = i
        ring.publish()
    rows = ring.drain()
    assert rows[:, 0].tolist() == list(range(18, 25))  # the newest, oldest first; the slot being written excluded
    assert ring.dropped == 13
    assert ring.last_row_age_s < 1.0


def test_the_ring_is_shared_with_a_reader_built_from_its_memory():
    """The loop process attaches to the same RawArrays the session made (as across a spawn)."""
    writer = TelemetryRing(capacity=4)
    reader = TelemetryRing(capacity=4, raw=writer.raw)
    writer.slot()[:] = np.arange(len(COLUMNS))
    writer.publish()
    assert reader.drain()[0].tolist() == list(range(len(COLUMNS)))


def test_the_session_prints_the_loop_in_one_line():
    from exorun.app.cli import device_line

    stats = {
        "clock": "real",
        "rate_hz": 200.0,
        "ticks": 2000,
        "missed_deadlines": 3,
        "missed_rate": 0.0015,
        "compute_median_us": 210.0,
        "compute_p99_us": 400.0,
        "latency_p99_us": 700.0,
        "faults": ["t=1.000s IMU silent for 60 ms"],
        "process": {"realtime": {"scheduler": "SCHED_FIFO", "priority": 80}},
    }
    line = device_line(stats)
    assert "3 missed (0.150%)" in line and "latency p99 700 µs" in line and "SCHED_FIFO 80" in line
    assert "IMU silent" in line
    assert "compute exceeded a period" in device_line({**stats, "clock": "accelerated", "process": {}})
