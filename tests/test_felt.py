"""What the simulated wearer feels on `hardware=mock` (`exorun.sim.felt`): the delivered torque
profile in parameter units, measured on the rig and carried to the session's process."""

from __future__ import annotations

import itertools
import math
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from exorun.sim.felt import (
    SUMMARY_STRIDES,
    Delivered,
    FeltBoard,
    FeltMeter,
    LegStrides,
    Stride,
    Summary,
    attach_felt,
    measure_stride,
    summarize,
)
from exorun.sim.world import Body, SimWorld
from exorun.types import Params

RATE_HZ = 200.0
# Steady state, no clamp (the module docstring's tolerance).
SCALE_TOL_PCT = 0.05
DELAY_TOL_S = 0.005


# -- the measurement on a synthetic stride (pure) -----------------------------------------------
def _profile(phase: np.ndarray) -> np.ndarray:
    """A moment estimate's shape over a stride (N·m): a positive lobe 0.35 of a stride after the
    boundary, a smaller negative one, as the controller's estimate has."""
    return 60.0 * np.sin(2 * np.pi * (phase - 0.1)) + 15.0 * np.sin(4 * np.pi * phase)


def _signals(
    strides: int,
    scale_pct: float,
    delay_s: float,
    stride_s: float = 1.05,
    limit_nm: float = math.inf,
    shift: float = 0.0,
) -> tuple[np.ndarray, ...]:
    """`strides` strides and a bit (the walk starts mid-stride) of the assistance law
    clip(scale · estimate(t − delay), ±limit): time, hip velocity, delivered torque, estimate."""
    n = round((strides + 1.2) * stride_s * RATE_HZ)
    t = np.arange(n) / RATE_HZ + 0.3
    phase = (t / stride_s + shift) % 1.0
    velocity = np.sin(2 * np.pi * phase) + 1e-9  # turns from − to + at phase 0: maximum extension
    delivered = np.clip(scale_pct / 100 * _profile((phase - delay_s / stride_s) % 1.0), -limit_nm, limit_nm)
    return t, velocity, delivered, _profile(phase)


def _walk(leg: LegStrides, *args: float, poison_stride: int | None = None, **kw: float) -> list[Stride | None]:
    """Feed `_signals(*args, **kw)` to `leg`; what it returned at each stride boundary. In stride
    `poison_stride` (0: the first measured) the estimate is NaN for half the stride."""
    t, velocity, delivered, reference = _signals(*args, **kw)
    out: list[Stride | None] = []
    boundaries = 0
    for i in range(len(t)):
        ref = float(reference[i])
        if boundaries - 1 == poison_stride and velocity[i] < 0:
            ref = math.nan
        result = leg.sample(float(t[i]), float(velocity[i]), float(delivered[i]), ref)
        if i and velocity[i - 1] < 0.0 <= velocity[i]:
            boundaries += 1
            out.append(result)
        else:
            assert result is None  # a leg reports only at a boundary
    return out


def _walk_both(meter: FeltMeter, right: tuple[np.ndarray, ...], left: tuple[np.ndarray, ...]) -> list[int]:
    """Feed both legs' signals to `meter` tick by tick; the board's count after each tick."""
    counts = []
    for i in range(len(right[0])):
        meter.sample(
            float(right[0][i]),
            float(right[1][i]),
            float(left[1][i]),
            float(right[2][i]),
            float(left[2][i]),
            float(right[3][i]),
            float(left[3][i]),
        )
        felt = meter.board.latest()
        counts.append(felt.count if felt else 0)
    return counts


@pytest.mark.parametrize(("scale_pct", "delay_s"), [(1.0, 0.0), (12.0, 0.1), (30.0, 0.3)])
def test_a_stride_is_felt_as_the_setting_that_delivered_it(scale_pct, delay_s):
    strides = _walk(LegStrides(), 4, scale_pct, delay_s)
    assert strides[0] is None  # the first boundary starts the first stride: nothing before it is measured
    assert len(strides) == 5 and all(s is not None for s in strides[1:])
    for s in strides[1:]:
        assert s.scale_pct == pytest.approx(scale_pct, rel=1e-3)
        assert s.delay_s == pytest.approx(delay_s, abs=DELAY_TOL_S)
        assert s.peak_torque_nm == pytest.approx(scale_pct / 100 * _profile(np.linspace(0, 1, 10_001)).max(), rel=1e-3)


def test_a_clamped_stride_is_felt_weaker():
    free = _walk(LegStrides(), 3, 30.0, 0.1)[-1]
    clamped = _walk(LegStrides(), 3, 30.0, 0.1, limit_nm=8.0)[-1]
    assert free is not None and clamped is not None
    assert clamped.peak_torque_nm == pytest.approx(8.0)
    # the limit over the estimate's peak, whatever was set: 8 N·m of a 49 N·m lobe, 16.4 %
    assert clamped.scale_pct == pytest.approx(100 * 8.0 / _profile(np.linspace(0, 1, 10_001)).max(), rel=1e-3)
    assert clamped.scale_pct < free.scale_pct - 10
    assert clamped.timed  # at the plateau's middle, which moves with the lobe's asymmetry


def test_no_assistance_is_felt_as_none_and_untimed():
    strides = _walk(LegStrides(), 2, 0.0, 0.1)[1:]
    assert all(s is not None and s.scale_pct == 0.0 and not s.timed for s in strides)
    summary = summarize([s for s in strides if s is not None])
    assert summary.scale_pct == 0.0 and summary.delay_s == 0.0 and summary.strides == 2


def test_the_summary_averages_scale_and_peak_over_all_and_delay_over_the_timed():
    summary = summarize([Stride(10.0, 0.1, 7.0), Stride(12.0, 0.2, 9.0), Stride(0.2, math.nan, 0.1)])
    assert summary == Summary(
        scale_pct=pytest.approx(22.2 / 3),
        delay_s=pytest.approx(0.15),
        peak_torque_nm=pytest.approx(16.1 / 3),
        strides=3,
    )


@pytest.mark.parametrize(
    "args",
    [
        (math.nan, 0.4, 60.0, 0.3, 1.0),
        (5.0, 0.4, math.nan, 0.3, 1.0),
        (math.inf, 0.4, 60.0, 0.3, 1.0),
        (5.0, 0.4, math.inf, 0.3, 1.0),
        (5.0, math.nan, 60.0, 0.3, 1.0),
        (5.0, 0.4, 60.0, 0.3, math.nan),
        (5.0, 0.4, 0.5, 0.3, 1.0),  # the controller estimated (next to) no moment
        (5.0, 0.4, 60.0, 0.3, 0.2),  # a partial stride
        (5.0, 0.4, 60.0, 0.3, 4.0),  # a pause
    ],
)
def test_an_unmeasurable_stride_is_no_stride(args):
    assert measure_stride(*args) is None
    assert measure_stride(5.0, 0.4, 60.0, 0.3, 1.0) == Stride(pytest.approx(100 * 5 / 60), pytest.approx(0.1), 5.0)


def test_a_non_finite_sample_voids_its_stride_and_nothing_non_finite_is_published():
    strides = _walk(LegStrides(), 4, 10.0, 0.1, poison_stride=1)
    assert strides[2] is None  # the poisoned stride; its neighbours are measured
    assert all(strides[i] is not None for i in (1, 3, 4))

    board = FeltBoard()
    good_stride, good_summary = Stride(10.0, 0.1, 7.0), Summary(10.0, 0.1, 7.0, 3)
    for bad in (math.nan, math.inf, -math.inf):
        assert not board.publish(good_stride, Summary(10.0, bad, 7.0, 3))
        assert not board.publish(good_stride, Summary(bad, 0.1, 7.0, 3))
        assert not board.publish(good_stride, Summary(10.0, 0.1, bad, 3))
        assert not board.publish(Stride(bad, 0.1, 7.0), good_summary)
        assert not board.publish(Stride(10.0, 0.1, bad), good_summary)
        if not math.isnan(bad):  # (a NaN delay is an untimed stride, kept as 0.0 and not timed)
            assert not board.publish(Stride(10.0, bad, 7.0), good_summary)
    assert board.latest() is None and board.count() == 0  # nothing was written, the counter did not move
    assert board.publish(good_stride, good_summary)
    assert board.latest() == Delivered(10.0, 0.1, 7.0, 3, 1)
    assert not board.publish(Stride(math.nan, 0.1, 7.0), good_summary)
    assert board.latest() == Delivered(10.0, 0.1, 7.0, 3, 1) and board.count() == 1
    assert np.isfinite(board._buf).all()


def test_the_meter_publishes_every_stride_of_either_leg_and_skips_a_void_one():
    meter = FeltMeter(FeltBoard())
    right = _signals(4, 10.0, 0.1)
    left = _signals(4, 20.0, 0.1, shift=0.5)  # half a stride later, as the other leg walks
    counts = _walk_both(meter, right, left)
    assert counts[-1] == 8  # 4 measured strides per leg, each published
    assert all(b - a in (0, 1) for a, b in itertools.pairwise(counts))
    felt = meter.board.latest()
    assert felt is not None and felt.strides == SUMMARY_STRIDES
    assert felt.scale_pct == pytest.approx(15.0, rel=1e-3)  # 3 of each leg: both legs count alike

    meter = FeltMeter(FeltBoard())
    t, velocity, delivered, reference = _signals(4, 10.0, 0.1)
    reference = reference.copy()
    reference[len(t) // 2] = math.nan  # one bad estimate in the right leg's walk
    counts = _walk_both(meter, (t, velocity, delivered, reference), left)
    assert counts[-1] == 7
    felt = meter.board.latest()
    assert felt is not None and all(math.isfinite(v) for v in (felt.scale_pct, felt.delay_s, felt.peak_torque_nm))


# -- the board ----------------------------------------------------------------------------------
def _write(board: FeltBoard, k: int) -> None:
    """The k-th write of the tests below: every field follows from k."""
    assert board.publish(Stride(float(k), k + 0.5, 2.0 * k), Summary(float(k), k + 0.5, 2.0 * k, k % 7))


def _consistent(felt: Delivered) -> bool:
    """`latest` after `_write(board, k)`: k everywhere it belongs."""
    k = felt.scale_pct
    return felt.delay_s == k + 0.5 and felt.peak_torque_nm == 2 * k and felt.strides == int(k) % 7 and felt.count == k


def test_since_summarizes_the_strides_written_after_a_mark():
    board = FeltBoard()
    assert board.since(0) is None and board.count() == 0
    for k in range(1, 11):
        _write(board, k)
    assert board.count() == 10
    assert board.since(7) == Delivered(9.0, 9.5, 18.0, 3, 10)  # strides 8, 9 and 10
    assert board.since(-1) == board.since(0) == Delivered(5.5, 6.0, 11.0, 10, 10)
    assert board.since(10) is None and board.since(99) is None
    for k in range(11, 71):  # past the ring's end: the last RING strides are kept
        _write(board, k)
    assert board.since(0) == Delivered(38.5, 39.0, 77.0, FeltBoard.RING, 70)
    board.publish(Stride(0.0, math.nan, 0.0), Summary(0.0, 0.0, 0.0, 1))  # untimed: no delay to average
    assert board.since(70) == Delivered(0.0, 0.0, 0.0, 1, 71)
    assert board.since(69).delay_s == pytest.approx(70.5)  # the timed one's delay alone


def test_a_reader_never_sees_a_torn_record_while_a_writer_races_it():
    board = FeltBoard()
    stop = threading.Event()

    def write() -> None:
        k = 0
        while not stop.is_set():
            k += 1
            _write(board, k)

    saved = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # switch threads as often as CPython will: mid-write too
    writer = threading.Thread(target=write)
    writer.start()
    seen: set[int] = set()
    try:
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            felt = board.latest()
            if felt is None:
                continue
            assert _consistent(felt), felt
            seen.add(felt.count)
            last = board.since(felt.count - 3)  # 3 strides (or more, written meanwhile): means of k
            assert last is not None and last.strides >= min(3, felt.count), last
            assert last.delay_s == pytest.approx(last.scale_pct + 0.5) and last.peak_torque_nm == 2 * last.scale_pct
            assert last.scale_pct == pytest.approx(last.count - (last.strides - 1) / 2), last
    finally:
        stop.set()
        writer.join()
        sys.setswitchinterval(saved)
    assert len(seen) > 10  # the reader did read while the writer wrote


def test_a_write_in_progress_is_never_read():
    board = FeltBoard()
    _write(board, 1)
    buf = board._buf
    buf[0] += 1  # a writer stopped half-way: counter odd, the summary half old, half new
    buf[1] = 2.0
    board.READ_TRIES = 50
    assert board.latest() is None and board.since(0) is None
    assert board.count() == 1  # the write under way is not counted
    buf[2:5] = (2.5, 4.0, 2.0)
    buf[11:16] = (2.0, 2.5, 4.0, 1.0, 0.0)  # the second stride's slot (after the clock at [5])
    buf[0] += 1
    assert board.latest() == Delivered(2.0, 2.5, 4.0, 2, 2) and board.since(1) == Delivered(2.0, 2.5, 4.0, 1, 2)


def test_a_read_overtaken_by_a_write_is_read_again():
    """The counter was even before the record was copied and had moved after: copy again."""
    board = FeltBoard()
    _write(board, 1)

    class Racing:
        """The board's memory, with a writer that completes a whole write while the reader
        copies the record the first time round."""

        def __init__(self, buf: np.ndarray):
            self.buf, self.raced = buf, False

        def __getitem__(self, key):
            return self.buf[key]

        def tolist(self) -> list[float]:
            copy = self.buf.tolist()
            if not self.raced:
                self.raced = True
                board._buf = self.buf  # the writer's own stores go straight to memory
                _write(board, 2)
                board._buf = self
                copy[1] = 2.0  # the copy caught the new scale and the old rest: torn
            return copy

    board._buf = Racing(board._buf)  # type: ignore[assignment]
    felt = board.latest()
    assert felt == Delivered(2.0, 2.5, 4.0, 2, 2) and _consistent(felt)
    assert board._buf.raced


def test_the_board_goes_with_the_world_and_only_where_attached():
    world = SimWorld(Body(resting_tilt_deg=0.0, task_lean_deg={}), seed=1)
    assert world.felt is None  # hardware=sim and every existing world: no board
    board = attach_felt(world)
    assert world.felt is board and attach_felt(world) is board  # idempotent: the loop may hold it already
    assert board.latest() is None


# -- on the mock device ------------------------------------------------------------------------
@pytest.fixture
def felt_mock(make_cfg, tmp_path):
    """`hardware=mock` in the test's process, its world carrying a board: (device, world)."""
    from exorun.app.devices import build_device
    from exorun.app.factory import build_world

    def _make(*overrides: str):
        cfg = make_cfg("hardware=mock", "hardware.can.log=null", "hardware.loop.process=false", *overrides)
        world = build_world(cfg)
        attach_felt(world)
        return build_device(cfg, world, tmp_path), world

    return _make


def _felt_after(device, world: SimWorld, params: Params, settle_s: float = 2.5, walk_s: float = 4.0):
    """Apply, let the ramp (1 s) end and a stride straddling it pass, walk: what was felt, and how
    many strides the walk itself wrote."""
    device.apply(params)
    device.walk(settle_s, "settle")
    before = world.felt.latest()
    device.walk(walk_s, "felt")
    felt = world.felt.latest()
    assert felt is not None
    return felt, felt.count - (before.count if before else 0)


def test_steady_state_without_a_clamp_is_felt_as_applied(felt_mock):
    # Below the 10 N·m limit on each task (the estimate's peak per % differs by task).
    cases = [
        ("level_ground_walking", Params(2.0, 0.0)),
        ("level_ground_walking", Params(6.0, 0.15)),
        ("level_ground_walking", Params(11.0, 0.3)),
        ("ramp_descent", Params(12.0, 0.05)),
        ("stair_ascent", Params(4.0, 0.2)),
    ]
    mock, world = felt_mock()
    errors = []
    with mock:
        for task, params in cases:
            world.enter(task, "indoor")  # a new task: the strides under way are dropped, not mixed
            felt, written = _felt_after(mock, world, params)
            assert written >= felt.strides == SUMMARY_STRIDES  # the summary is this walk's alone
            errors.append((felt.scale_pct - params.scale_pct, felt.delay_s - params.delay_s))
            assert 0.0 < felt.peak_torque_nm < 10.0
    scale_err, delay_err = np.abs(np.array(errors)).max(axis=0)
    assert scale_err <= SCALE_TOL_PCT and delay_err <= DELAY_TOL_S, errors


def test_a_task_change_never_mixes_two_gaits_in_one_stride(felt_mock):
    """The gait jumps when the wearer changes task: the stride under way is dropped, so every
    summary read while the new tasks begin is still the setting. (The first jump here falls
    where a stride straddling it would be felt a second early.)"""
    mock, world = felt_mock("hardware.safety.ramp_s=0.0")  # no ramp: every stride is the setting
    tasks = [("stair_descent", 4.0), ("stair_ascent", 2.5), ("level_ground_walking", 2.25), ("ramp_descent", 2.0)]
    readings, counts = [], [0]
    with mock:
        mock.apply(Params(6.0, 0.1))
        for task, walk_s in tasks:
            world.enter(task, "indoor")
            for _ in range(round(walk_s / 0.25)):
                mock.walk(0.25, task)
                readings.append(world.felt.latest())
            counts.append(readings[-1].count)
    assert all(b > a for a, b in itertools.pairwise(counts))  # each task's own strides were measured
    for r in (r for r in readings if r is not None):
        assert r.scale_pct == pytest.approx(6.0, abs=SCALE_TOL_PCT), r
        assert r.delay_s == pytest.approx(0.1, abs=DELAY_TOL_S), r


def test_a_torque_clamp_is_felt_as_less_than_applied(felt_mock):
    mock, world = felt_mock("hardware.safety.torque_limit_nm=5.0")
    with mock:
        low, _ = _felt_after(mock, world, Params(3.0, 0.1))
        high, _ = _felt_after(mock, world, Params(20.0, 0.1))
    assert low.scale_pct == pytest.approx(3.0, abs=SCALE_TOL_PCT)  # unclamped below the limit
    nm_per_pct = low.peak_torque_nm / low.scale_pct  # this gait's estimate, per %
    assert high.peak_torque_nm <= 5.0 + 1e-9
    assert high.scale_pct == pytest.approx(5.0 / nm_per_pct, rel=0.05)  # the limit, in parameter units
    assert high.scale_pct < 20.0 - 10.0
    assert high.delay_s == pytest.approx(0.1, abs=0.03)


def test_during_a_ramp_felt_lags_the_new_target_and_reaches_it(felt_mock):
    mock, world = felt_mock("hardware.safety.ramp_s=4.0")
    target = Params(10.0, 0.2)
    with mock:
        start, _ = _felt_after(mock, world, Params(2.0, 0.0), settle_s=5.0)
        mock.apply(target)
        readings = []
        for _ in range(9):
            mock.walk(1.0, "ramp")
            felt = world.felt.latest()
            assert felt is not None
            readings.append(felt)
    assert start.scale_pct == pytest.approx(2.0, abs=SCALE_TOL_PCT)
    first, last = readings[1], readings[-1]
    assert first.scale_pct < target.scale_pct - 3.0 and first.delay_s < target.delay_s - 0.05
    scales = [r.scale_pct for r in readings]
    assert all(b >= a - 0.01 for a, b in itertools.pairwise(scales))  # on its way, never back
    assert last.scale_pct == pytest.approx(target.scale_pct, abs=SCALE_TOL_PCT)
    assert last.delay_s == pytest.approx(target.delay_s, abs=DELAY_TOL_S)


def test_a_rig_with_a_board_needs_the_controller(make_cfg):
    from exorun.app.devices import motor_ranges, motor_specs
    from exorun.sim.rig import MockRig, virtual_channel

    cfg = make_cfg("hardware=mock")
    world = SimWorld(Body(resting_tilt_deg=0.0, task_lean_deg={}), seed=1)
    attach_felt(world)
    with pytest.raises(ValueError, match="controller"):
        MockRig(world, motor_specs(cfg.hardware), motor_ranges(cfg.motor), 200.0, 70.0, virtual_channel(), "loopback")


def _spawned_walk(make_cfg, run_dir: Path, *overrides: str) -> tuple[Delivered | None, Delivered, Delivered, Delivered]:
    """The loop in its own process (spawned; the world crosses inside its arguments): what the
    session's process reads before walking, after 3 s and after 3 s more at (6 %, 0.1 s), and
    the second walk's strides alone."""
    from exorun.app.devices import build_device
    from exorun.app.factory import build_world
    from exorun.device.loop_process import LoopProcess

    cfg = make_cfg("hardware=mock", "hardware.can.log=null", *overrides)
    world = build_world(cfg)
    board = attach_felt(world)
    device = build_device(cfg, world, run_dir)
    assert isinstance(device, LoopProcess)
    with device:
        before = board.latest()
        device.apply(Params(6.0, 0.1))
        device.walk(3.0, "one")
        first = board.latest()
        mark = board.count()
        device.walk(3.0, "two")
        second, walk_two = board.latest(), board.since(mark)
    assert first is not None and second is not None and walk_two is not None
    assert mark == first.count and walk_two.count == second.count and walk_two.strides == second.count - mark
    return before, first, second, walk_two


def test_the_session_reads_what_the_loop_process_felt(make_cfg, tmp_path):
    before, first, second, walk_two = _spawned_walk(make_cfg, tmp_path)
    assert before is None
    assert first.count >= 3 and 3.0 < first.scale_pct <= 6.0 + SCALE_TOL_PCT  # the ramp's first second in it
    assert 0.0 < first.peak_torque_nm < 10.0
    assert second.count >= first.count + 5 and second.strides == SUMMARY_STRIDES
    for felt in (second, walk_two):
        assert felt.scale_pct == pytest.approx(6.0, abs=SCALE_TOL_PCT)
        assert felt.delay_s == pytest.approx(0.1, abs=DELAY_TOL_S)


@pytest.mark.slow
def test_the_session_reads_what_the_loop_process_felt_in_real_time(make_cfg, tmp_path):
    overrides = ("hardware.realtime=true", "hardware.safety.ramp_s=0.2")
    before, first, second, walk_two = _spawned_walk(make_cfg, tmp_path, *overrides)
    assert before is None
    assert second.count >= first.count + 4 and second.strides == SUMMARY_STRIDES
    for felt in (second, walk_two):  # real time: the ticks' own jitter is in the timing
        assert felt.scale_pct == pytest.approx(6.0, abs=0.1)
        assert felt.delay_s == pytest.approx(0.1, abs=0.02)


def test_a_walk_is_felt_from_the_strides_that_began_in_it():
    """`walked_since(clock before the walk)`: a stride begun under the previous setting is left out,
    so a resumed session (whose rig restarts its strides) feels what an uninterrupted one did."""
    board = FeltBoard()
    assert board.clock_s() == -math.inf and board.walked_since(-math.inf) is None
    board.tick(1.0)
    board.publish(Stride(5.0, 0.1, 3.0, start_s=0.2), summarize([Stride(5.0, 0.1, 3.0)]))  # began before
    mark = board.clock_s()
    board.tick(1.5)
    board.publish(Stride(9.0, 0.2, 6.0, start_s=1.0), summarize([Stride(9.0, 0.2, 6.0)]))  # on the mark's tick
    board.publish(Stride(11.0, 0.2, 7.0, start_s=1.4), summarize([Stride(11.0, 0.2, 7.0)]))
    felt = board.walked_since(mark)
    assert mark == 1.0 and board.clock_s() == 1.5
    assert (felt.strides, felt.scale_pct, felt.count) == (2, 10.0, 3)
    assert board.walked_since(1.45) is None
    assert board.walked_since(-math.inf).strides == 3
