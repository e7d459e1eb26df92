"""What the simulated wearer feels of the assistance on `hardware=mock`: the torque profile the
simulated motors actually deliver, measured stride by stride and expressed in the participant's
parameter units (scale %, delay s), and the shared-memory board that carries it from the rig
(in the control-loop process) to the simulated participant (in the session's process).

**The measurement**, per leg and per stride:

- *Strides*: from one maximum hip extension to the next (the wearer's hip velocity turns from
  extending to flexing). The gait model's hip kinematics are noise-free, so the event is exact to
  a tick. It is the boundary because on every task the assistance profile's positive lobe peaks
  0.2–0.4 of a stride after it, at the longest delay (0.3 s) 0.45–0.65, and the lobe stays within
  0.2–0.8 of the stride: a peak never falls on a boundary. Strides shorter than `MIN_STRIDE_S` or
  longer than `MAX_STRIDE_S` (a pause in real time) are not measured, nor is the stride under way
  when the wearer changes task (the gait jumps; `FeltMeter.restart`).
- *Peak and its timing*: the maximum of the positive lobe of the torque the leg's motor delivers
  (the simulated motor's output torque, in the hip frame), and the middle of the samples at that
  maximum: a clamp flattens the top into a plateau, timed at its middle.
- *Reference*: the same controller's own moment estimate on the very same stride (what it scales
  and delays, `AssistController.tau_bio`), which is, × 1/100, the profile a settled, unclamped
  controller set to 1 % and 0 s delivers. Its peak and timing are taken the same way, so

      felt scale_pct = 100 · peak_delivered / peak_reference
      felt delay_s   = timing_delivered − timing_reference

  is the (scale, delay) a settled, unclamped controller would have to be set to in order to deliver
  this stride's profile. The estimator's own lag and gain error are in both terms and cancel. A
  fixed calibration (peak per % and the timing at delay 0, measured once per task ahead of the
  walk) does not work with this controller: its estimate's peak per % changes from one walk of a
  task to the next by up to 18 % (with the cadence, and with the phase between the pelvis's and
  the legs' motion of that walk's gait) and its peak timing by up to 45 ms, all of which a fixed
  calibration would pass on as felt.
- *Both motors*: each leg's strides are measured and the summary averages the last
  `SUMMARY_STRIDES` of them, both legs interleaved (2 strides each: the last ≈ 2–2.5 s of
  walking). The average, not the maximum: both legs get one setting, and where the strides differ
  (under a clamp) the maximum would report the one leg's strongest stride as what was felt.
- *Untimed strides*: when the delivered peak is below `MIN_TIMED_PCT` of the reference there is no
  peak to time: the stride counts for scale (≈ 0) but not for delay; a summary with no timed
  stride reports a delay of 0.0. A stride whose reference estimate stays below `MIN_REFERENCE_NM`
  (the controller estimated no moment), or that held any non-finite sample, is not measured, and
  a non-finite summary is never written.

**Tolerance** (tests/test_felt.py): in steady state and below the torque limit, felt scale is
within 0.05 % (of scale, absolute) and felt delay within 5 ms of the setting applied, on all five
tasks, scale 1–12 % and delay 0–0.3 s (measured: at most 0.003 % and 2.5 ms). What is left is the
motors' 12-bit torque encoding and the 5 ms tick the peaks are timed on. A clamp caps felt scale
at limit / (the estimate's peak per %): with the 10 N·m limit, about 13 % on level ground, 10 %
up ramps and stairs, 15–16 % down them, whatever is set, and times the plateau up to 30 ms early. A
ramp is felt as the setting the motors delivered at each stride's peak, on its way to the target.

**The board** (`FeltBoard`): a fixed record of float64 in a `multiprocessing` RawArray made with the
spawn context, created in the session's process before the loop process starts (`attach_felt`);
it crosses the spawn inside the simulated world (`SimWorld.felt`). The rig writes each stride and
the summary it makes, seqlock-style (the counter odd while writing, even after), and the
participant reads `latest()` (the summary) or `since(mark)` (the strides after a `count()` it
noted, e.g. one walk's), which retry until they read an even, unchanged counter, so they never
see half of one write and half of another. As `exorun.device.channel` notes for its telemetry, this
relies on the stores becoming visible in program order, as on x86-64; ARM64 would need fences.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

MIN_STRIDE_S = 0.5  # the gait model's strides last 0.9–1.6 s
MAX_STRIDE_S = 2.5
MIN_REFERENCE_NM = 1.0  # the estimate's positive lobe peaks at 55–110 N·m while walking
MIN_TIMED_PCT = 0.5  # below this felt scale a stride's peak is too weak to time
SUMMARY_STRIDES = 4  # leg strides per summary: 2 per leg, the last ≈ 2–2.5 s of walking


@dataclass(frozen=True, slots=True)
class Stride:
    """One leg's stride as felt: the delivered peak in parameter units (delay NaN: untimed)."""

    scale_pct: float
    delay_s: float
    peak_torque_nm: float
    start_s: float = math.nan  # the rig's clock at the stride's first boundary

    @property
    def timed(self) -> bool:
        return not math.isnan(self.delay_s)


@dataclass(frozen=True)
class Summary:
    """The felt assistance over the last few strides (what the board carries, less its counter)."""

    scale_pct: float
    delay_s: float
    peak_torque_nm: float
    strides: int


@dataclass(frozen=True)
class Delivered:
    """Strides felt, summarized, as the participant reads them (`FeltBoard.latest`, `.since`)."""

    scale_pct: float  # felt, in parameter units
    delay_s: float
    peak_torque_nm: float
    strides: int  # how many strides the summary covers
    count: int  # write counter: increases with every stride written (lets the reader know it is fresh)


def measure_stride(
    delivered_peak_nm: float,
    delivered_peak_s: float,
    reference_peak_nm: float,
    reference_peak_s: float,
    duration_s: float,
    start_s: float = math.nan,
) -> Stride | None:
    """One stride's felt (scale, delay) from the peaks of the delivered torque and of the
    controller's estimate (module docstring); None when the stride cannot be measured."""
    if not all(map(math.isfinite, (delivered_peak_nm, delivered_peak_s, reference_peak_nm, reference_peak_s))):
        return None
    if not (MIN_STRIDE_S <= duration_s <= MAX_STRIDE_S and reference_peak_nm >= MIN_REFERENCE_NM):
        return None  # a partial stride, or no moment estimated to compare with
    peak_nm = max(delivered_peak_nm, 0.0)  # no positive torque at all: nothing of this lobe felt
    scale_pct = 100.0 * peak_nm / reference_peak_nm
    delay_s = delivered_peak_s - reference_peak_s if scale_pct >= MIN_TIMED_PCT else math.nan
    return Stride(scale_pct, delay_s, peak_nm, start_s)


def summarize(strides: Sequence[Stride]) -> Summary:
    """The mean of the strides: scale and peak over all of them, delay over the timed ones."""
    n = len(strides)
    timed = [s.delay_s for s in strides if s.timed]
    return Summary(
        scale_pct=sum(s.scale_pct for s in strides) / n,
        delay_s=sum(timed) / len(timed) if timed else 0.0,
        peak_torque_nm=sum(s.peak_torque_nm for s in strides) / n,
        strides=n,
    )


class LegStrides:
    """One leg's running stride: the peaks so far and the stride boundary. `sample` is the
    per-tick part: a few float comparisons and stores; a stride's last tick does the rest."""

    __slots__ = (
        "_out_first_s",
        "_out_last_s",
        "_out_peak",
        "_ref_first_s",
        "_ref_last_s",
        "_ref_peak",
        "_start_s",
        "_sum",
        "_velocity",
    )

    def __init__(self) -> None:
        self.restart()

    def restart(self) -> None:
        """Forget the stride under way (the next boundary starts the first one measured)."""
        self._start_s = math.nan  # no stride boundary seen yet
        self._velocity = math.nan
        self._reset_peaks()

    def _reset_peaks(self) -> None:
        self._sum = 0.0  # of every sample: NaN or infinite once any sample was
        self._out_peak = self._ref_peak = -math.inf
        self._out_first_s = self._out_last_s = self._ref_first_s = self._ref_last_s = 0.0

    def sample(
        self, now_s: float, hip_velocity_rad_s: float, delivered_nm: float, reference_nm: float
    ) -> Stride | None:
        """This tick's hip velocity, delivered torque and the controller's estimate (hip frame);
        the stride's measurement when this tick ends one (None when it does not, or is unmeasurable)."""
        self._sum += delivered_nm + reference_nm  # a comparison would pass a NaN over silently
        if delivered_nm > self._out_peak:
            self._out_peak, self._out_first_s, self._out_last_s = delivered_nm, now_s, now_s
        elif delivered_nm == self._out_peak:
            self._out_last_s = now_s  # a plateau (a clamp): its middle is the peak's timing
        if reference_nm > self._ref_peak:
            self._ref_peak, self._ref_first_s, self._ref_last_s = reference_nm, now_s, now_s
        elif reference_nm == self._ref_peak:
            self._ref_last_s = now_s
        boundary = self._velocity < 0.0 <= hip_velocity_rad_s  # maximum extension (False after NaN)
        self._velocity = hip_velocity_rad_s
        if not boundary:
            return None
        stride = None
        if not math.isnan(self._start_s) and math.isfinite(self._sum):
            stride = measure_stride(
                self._out_peak,
                0.5 * (self._out_first_s + self._out_last_s),
                self._ref_peak,
                0.5 * (self._ref_first_s + self._ref_last_s),
                now_s - self._start_s,
                self._start_s,
            )
        self._start_s = now_s
        self._reset_peaks()
        return stride


class FeltMeter:
    """Both legs' strides: each one measured is published to `board` with the summary of the
    last `summary_strides`."""

    def __init__(self, board: FeltBoard, summary_strides: int = SUMMARY_STRIDES):
        self.board = board
        self.right = LegStrides()
        self.left = LegStrides()
        self.recent: deque[Stride] = deque(maxlen=summary_strides)

    def restart(self) -> None:
        """The wearer's gait jumped (a new task, a replayed checkpoint): drop the strides under way."""
        self.right.restart()
        self.left.restart()

    def sample(
        self,
        now_s: float,
        velocity_right: float,
        velocity_left: float,
        delivered_right_nm: float,
        delivered_left_nm: float,
        reference_right_nm: float,
        reference_left_nm: float,
    ) -> None:
        self.board.tick(now_s)
        stride = self.right.sample(now_s, velocity_right, delivered_right_nm, reference_right_nm)
        if stride is not None:
            self._add(stride)
        stride = self.left.sample(now_s, velocity_left, delivered_left_nm, reference_left_nm)
        if stride is not None:
            self._add(stride)

    def _add(self, stride: Stride) -> None:
        self.recent.append(stride)
        self.board.publish(stride, summarize(self.recent))


class FeltBoard:
    """What the wearer felt, in shared memory: one record of float64,

        [0]    the seqlock counter: odd while a write is under way, even after; count = counter / 2
        [1:5]  the summary of the last strides: scale %, delay s, peak N·m, strides
        [5]    the rig's clock at its last tick (s; one aligned store per tick, outside the seqlock)
        [6:]   the last `RING` strides themselves: scale %, delay s, peak N·m, timed (1 or 0) and
               the clock at the stride's start each; the k-th stride written (k = 1, 2, …) in slot
               (k − 1) % RING

    One writer (the rig), any number of readers: `latest` (the summary), `count` (strides written
    so far) and `since(mark)` (the strides written after the count was `mark`)."""

    RING = 64  # strides kept for `since`: about 30 s of walking
    READ_TRIES = 100_000  # a write takes microseconds; only a writer killed mid-write exhausts these
    _CLOCK, _HEAD, _FIELDS = 5, 6, 5

    def __init__(self, raw: Any = None):
        size = self._HEAD + self._FIELDS * self.RING
        self.raw = raw if raw is not None else mp.get_context("spawn").RawArray("d", size)
        self._buf = np.frombuffer(self.raw, dtype=np.float64)

    # Pickled (as part of the world) only while the loop process is spawned: the RawArray itself
    # crosses, and the view over it is made again on the far side.
    def __getstate__(self) -> dict[str, Any]:
        return {"raw": self.raw}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["raw"])

    def __repr__(self) -> str:
        return f"FeltBoard({self.latest()})"

    # -- the writer (the rig) -------------------------------------------------------------------
    def publish(self, stride: Stride, summary: Summary) -> bool:
        """One more stride and the summary it makes, unless any of either is not finite (then
        nothing is written). An untimed stride's delay is kept as 0.0 with its flag at 0."""
        timed = stride.timed
        row = (
            stride.scale_pct,
            stride.delay_s if timed else 0.0,
            stride.peak_torque_nm,
            1.0 if timed else 0.0,
            stride.start_s if math.isfinite(stride.start_s) else -1.0,
        )
        head = (summary.scale_pct, summary.delay_s, summary.peak_torque_nm, float(summary.strides))
        if not all(math.isfinite(v) for v in (*row, *head)):
            return False
        buf = self._buf
        seq = float(buf[0])
        slot = self._HEAD + self._FIELDS * (int(seq) // 2 % self.RING)
        buf[0] = seq + 1.0  # odd: a reader that sees this (or sees it change) reads again
        buf[1 : self._CLOCK] = head
        buf[slot : slot + self._FIELDS] = row
        buf[0] = seq + 2.0
        return True

    def tick(self, now_s: float) -> None:
        """The rig's clock, every tick: where a reader's `walked_since` mark stands."""
        self._buf[self._CLOCK] = now_s

    # -- the readers (the participant) --------------------------------------------------------
    def latest(self) -> Delivered | None:
        """The last summary written (None before the first stride)."""
        values = self._read()
        if values is None or values[0] == 0.0:
            return None
        scale, delay, peak, strides = values[1 : self._CLOCK]
        return Delivered(scale, delay, peak, int(strides), int(values[0]) // 2)

    def count(self) -> int:
        """Strides written so far (a write under way not yet among them)."""
        return int(self._buf[0]) // 2

    def since(self, mark: int) -> Delivered | None:
        """The strides written after the count was `mark` (e.g. `count()` before a walk: that walk's),
        summarized as `latest` is; the last `RING` of them when there were more. None if none."""
        values = self._read()
        if values is None:
            return None
        count = int(values[0]) // 2
        n = min(count - max(mark, 0), self.RING)
        if n <= 0:
            return None
        strides = []
        for k in range(count - n, count):  # the (k + 1)-th stride written
            at = self._HEAD + self._FIELDS * (k % self.RING)
            scale, delay, peak, timed, _start = values[at : at + self._FIELDS]
            strides.append(Stride(scale, delay if timed else math.nan, peak))
        summary = summarize(strides)
        return Delivered(summary.scale_pct, summary.delay_s, summary.peak_torque_nm, summary.strides, count)

    def clock_s(self) -> float:
        """The rig's clock at its last tick (−inf before the first): a mark for `walked_since`."""
        now_s = float(self._buf[self._CLOCK])
        return now_s if now_s > 0.0 else -math.inf

    def walked_since(self, mark_s: float) -> Delivered | None:
        """The strides that began at or after the clock read `mark_s` (`clock_s()` before a walk):
        only what that walk delivered, never a stride begun under the setting before. A resumed
        session (whose rig restarted its strides) therefore feels exactly what an uninterrupted one
        did. None when no stride began and ended since."""
        values = self._read()
        if values is None:
            return None
        count = int(values[0]) // 2
        strides = []
        for k in range(max(0, count - self.RING), count):
            at = self._HEAD + self._FIELDS * (k % self.RING)
            scale, delay, peak, timed, start_s = values[at : at + self._FIELDS]
            # A stride starting on the mark's own tick holds only later samples; 1 µs absorbs clock rounding.
            if start_s >= mark_s - 1e-6:
                strides.append(Stride(scale, delay if timed else math.nan, peak, start_s))
        if not strides:
            return None
        summary = summarize(strides)
        return Delivered(summary.scale_pct, summary.delay_s, summary.peak_torque_nm, summary.strides, count)

    def _read(self) -> list[float] | None:
        """A copy of the record no write overlapped: the counter even before, and the same after
        (None if the writer was killed mid-write and the record stays torn)."""
        buf = self._buf
        for _ in range(self.READ_TRIES):
            before = float(buf[0])
            if before % 2.0 == 0.0:
                values = buf.tolist()
                if float(buf[0]) == before:
                    values[0] = before
                    return values
            time.sleep(0)  # let a writer in this process (another thread) finish
        return None


class _HasFelt(Protocol):
    felt: FeltBoard | None


def attach_felt(world: _HasFelt) -> FeltBoard:
    """Give the simulated world its board (`hardware=mock`): call it in the session's process
    before the device is built, so the loop process gets the board with the world. Idempotent."""
    if world.felt is None:
        world.felt = FeltBoard()
    return world.felt
