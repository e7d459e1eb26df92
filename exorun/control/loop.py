"""The control loop: per tick read the IMU and both motors, estimate the hip moment
(streaming TCN, both sides as one batch, left mirrored), low-pass it, delay it, scale and
clip it, and command both motors. Any fault, a silent motor or IMU past the watchdog,
a stop, SIGINT or an exception fades torque to zero and disables the motors.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from exorun.control.assistance import DelayLine, ParamRamp, assist_torque
from exorun.control.tcn import MIRROR_SIGNS, LowPass, StreamingTCN
from exorun.errors import DeviceFault
from exorun.hardware.motor import CanLogFailed, CommandOutOfEnvelope, MotorPair, MotorTimeout
from exorun.safety import DELAY_MAX_S, SafetyConfig


@dataclass
class LoopStats:
    """Deadline and timing statistics of a session's control loop.

    In real time a tick is released on the period grid and its deadline is the next release: it
    is missed when it *finishes* after that. Latency is completion − release, so it includes a
    late wake-up as well as the tick's own compute; jitter is the spread of that latency. In
    accelerated time there is no clock to be late against: a tick counts as missed when its
    compute alone took longer than a period (it would miss on the device)."""

    period_s: float
    ticks: int = 0
    missed: int = 0
    skipped: int = 0  # release slots passed over after an overrun (the schedule re-anchors)
    realtime: bool = False
    # Bounded: a long real-time session keeps the last 100k ticks, not one float per tick forever.
    compute_s: deque[float] = field(default_factory=lambda: deque(maxlen=100_000))
    latency_s: deque[float] = field(default_factory=lambda: deque(maxlen=100_000))
    elapsed_s: float = 0.0  # wall-clock time the paced ticks spanned (real time only)
    max_torque_nm: float = 0.0  # the largest |torque| the CAN frames carried (decoded from their bytes)
    faults: list[str] = field(default_factory=list)
    # The counters above include earlier processes of the run (a resume merged a checkpoint's);
    # the compute and latency percentiles never do: they are this process's own.
    includes_earlier_processes: bool = False

    def counters(self) -> dict[str, int | float | list[str]]:
        """What a checkpoint carries so a resumed process continues the counts (`merge`)."""
        return {
            "ticks": self.ticks,
            "missed_deadlines": self.missed,
            "max_abs_torque_nm": self.max_torque_nm,
            "faults": list(self.faults),
        }

    def merge(self, ticks: int, missed: int, max_torque_nm: float, faults: list[str]) -> None:
        """Add an earlier process's counters (`counters()`, checked by the caller) to this one's."""
        self.ticks += ticks
        self.missed += missed
        self.max_torque_nm = max(self.max_torque_nm, max_torque_nm)
        self.faults[:0] = faults  # the earlier process's faults came first
        self.includes_earlier_processes = True

    def summary(self, percentiles: bool = True) -> dict[str, float | int | bool | str | list[str]]:
        """The counters and, unless `percentiles` is False (they sort up to 100k samples: a few ms
        a real-time loop does not spend between ticks), the timing percentiles."""
        achieved = self.ticks / self.elapsed_s if self.realtime and self.elapsed_s > 0 else None
        out = {
            "clock": "real" if self.realtime else "accelerated",
            "rate_hz": 1.0 / self.period_s,
            "achieved_rate_hz": achieved,
            "ticks": self.ticks,
            "missed_deadlines": self.missed,
            "missed_rate": self.missed / max(1, self.ticks),
            "skipped_ticks": self.skipped,
            "max_abs_torque_nm": self.max_torque_nm,
            "faults": list(self.faults),
            "includes_earlier_processes": self.includes_earlier_processes,
        }
        if percentiles:
            out |= timing_percentiles(np.asarray(self.compute_s), np.asarray(self.latency_s))
        return out


def timing_percentiles(compute_s: np.ndarray, latency_s: np.ndarray) -> dict[str, float]:
    """Tick compute (median, p99), latency (p99) and jitter (p99 of |latency − its median|), µs."""
    c = compute_s if len(compute_s) else np.zeros(1)
    lat = latency_s if len(latency_s) else np.zeros(1)
    return {
        "compute_median_us": float(np.median(c) * 1e6),
        "compute_p99_us": float(np.percentile(c, 99) * 1e6),
        "latency_p99_us": float(np.percentile(lat, 99) * 1e6),
        "jitter_p99_us": float(np.percentile(np.abs(lat - np.median(lat)), 99) * 1e6),
    }


class AssistController:
    """The per-tick computation, free of I/O: inputs → torques (tested directly)."""

    def __init__(
        self,
        tcn: StreamingTCN,
        rate_hz: float,
        safety: SafetyConfig,
        lowpass_hz: float = 6.0,
        scale_pct: float = 0.0,
        delay_s: float = 0.0,
    ):
        self.tcn = tcn
        self.rate_hz = rate_hz
        self.safety = safety
        self.lowpass = LowPass(lowpass_hz, rate_hz, 2)
        self.delay = DelayLine(DELAY_MAX_S, rate_hz, 2)
        self.ramp = ParamRamp(scale_pct, delay_s, safety.ramp_s)
        self._x = np.zeros((2, tcn.mean.shape[0]))
        self.tau_bio = np.zeros(2)

    def step(self, inputs_right: np.ndarray, inputs_left: np.ndarray, now_s: float) -> np.ndarray:
        """(right, left) assistance torques for this tick, N·m."""
        self._x[0] = inputs_right
        self._x[1] = inputs_left * MIRROR_SIGNS  # the left leg as a mirrored right leg
        tau = self.lowpass.step(self.tcn.step(self._x))
        self.tau_bio = tau
        self.delay.push(tau)
        scale_pct, delay_s = self.ramp.value(now_s)
        return assist_torque(self.delay.read(delay_s), scale_pct, self.safety.torque_limit_nm)


class ControlLoop:
    """Runs ticks against a motor pair; `clock` and `sleep` are injected (real or simulated)."""

    def __init__(
        self,
        controller: AssistController,
        motors: MotorPair,
        read_inputs: Callable[[float], tuple],
        rate_hz: float,
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] | None = time.sleep,
        before_collect: Callable[[float], None] | None = None,
        after_tick: Callable[[float], bool | None] | None = None,
    ):
        """`after_tick(now_s)`: called after every tick (the loop process publishes telemetry and
        reads setpoints there); returning False ends `run_paced`."""
        self.c = controller
        self.motors = motors
        self.read_inputs = read_inputs  # now → (inputs_right, inputs_left, imu_time_s, pelvis_acc)
        self.period_s = 1.0 / rate_hz
        self.clock = clock
        self.sleep = sleep
        self.before_collect = before_collect  # the simulated world advances here
        self.after_tick = after_tick
        self.stats = LoopStats(self.period_s)
        self.torque = np.zeros(2)
        self.pelvis = np.zeros(3)  # the last pelvis accelerometer sample
        self.imu_fresh = False  # whether the last tick brought a new IMU sample
        self.faulted: str | None = None
        self.last_reply_s = 0.0
        self.last_imu_s = 0.0
        # The time of the exchange under way (a tick's or a fade step's): an accelerated clock
        # is only this, and the device stamps the exchange's CAN frames on it.
        self.tick_s = 0.0
        self.capture: list[np.ndarray] | None = None  # pelvis samples, only while one is requested

    def tick(self, now_s: float) -> None:
        t0 = time.perf_counter()
        if self.faulted:
            self.imu_fresh = False
            self._command(np.zeros(2), now_s)
            self.stats.compute_s.append(time.perf_counter() - t0)
            return
        right, left, imu_t, pelvis = self.read_inputs(now_s)
        self.imu_fresh = imu_t is not None
        if imu_t is not None:
            self.last_imu_s = imu_t
            self.pelvis = pelvis
            if self.capture is not None:
                self.capture.append(pelvis)
        torque = self.c.step(right, left, now_s) if imu_t is not None else np.zeros(2)
        if not np.isfinite(self.c.tau_bio).all():  # a sensor glitch poisons the estimate: stop, never guess
            self.fault("the controller's moment estimate is not finite (bad IMU/encoder input)", now_s)
            torque = np.zeros(2)
        if now_s - self.last_imu_s > self.c.safety.watchdog_s:
            self.fault(f"IMU silent for {(now_s - self.last_imu_s) * 1e3:.0f} ms", now_s)
            torque = np.zeros(2)
        self._command(torque, now_s)
        self.stats.compute_s.append(time.perf_counter() - t0)

    def _command(self, torque: np.ndarray, now_s: float) -> None:
        self.tick_s = now_s
        try:
            sent = self.motors.send_torques({"right": float(torque[0]), "left": float(torque[1])})
        except (CommandOutOfEnvelope, CanLogFailed, ValueError) as exc:  # fault, command zero at once
            self.fault(str(exc), now_s)
            torque = np.zeros(2)
            sent = self.motors.send_torques({"right": 0.0, "left": 0.0})
        self.torque = torque
        self.stats.max_torque_nm = max(self.stats.max_torque_nm, abs(sent["right"]), abs(sent["left"]))
        if self.before_collect:
            self.before_collect(now_s)
        try:
            self.motors.collect()
            self.last_reply_s = now_s
        except MotorTimeout as exc:
            if now_s - self.last_reply_s > self.c.safety.watchdog_s:
                self.fault(str(exc), now_s)
        except DeviceFault as exc:
            self.fault(str(exc), now_s)

    def fault(self, reason: str, now_s: float) -> None:
        if self.faulted is None:
            self.faulted = reason
            self.stats.faults.append(f"t={now_s:.3f}s {reason}")
            self.torque = np.zeros(2)

    def run_for(self, duration_s: float, start_s: float, realtime: bool) -> float:
        """Ticks for `duration_s`; real time paces on the clock (`run_paced`), simulated time just
        counts. Returns the time after the last tick."""
        if realtime:
            return self.run_paced(start_s + duration_s)
        n = max(1, round(duration_s / self.period_s))
        for i in range(n):
            self.tick(start_s + i * self.period_s)
            self.stats.ticks += 1
            if self.stats.compute_s[-1] > self.period_s:
                self.stats.missed += 1
            if self.after_tick is not None:
                self.after_tick(start_s + i * self.period_s)
        return start_s + n * self.period_s

    def run_paced(self, until_s: float = math.inf) -> float:
        """Ticks released on the period grid from now until `until_s` (or until `after_tick`
        returns False). The loop sleeps to each release and never spins: under SCHED_FIFO a
        spinning loop eats the kernel's real-time budget and gets throttled for tens of ms.
        After an overrun the schedule re-anchors on the grid ahead of the clock (the slots in
        between are skipped and counted) rather than running late ticks back to back forever."""
        self.stats.realtime = True
        period = self.period_s
        release = first = self.clock()
        earlier_s = self.stats.elapsed_s  # earlier paced runs of this loop
        while release < until_s:
            now = self.clock()
            if now < release and self.sleep is not None:
                self.sleep(release - now)
                now = self.clock()
            self.tick(now)
            done = self.clock()
            self.stats.ticks += 1
            self.stats.latency_s.append(done - release)
            release += period
            if done > release:  # finished after its next deadline
                self.stats.missed += 1
                behind = math.ceil((done - release) / period)
                self.stats.skipped += behind
                release += behind * period
            self.stats.elapsed_s = earlier_s + done - first
            if self.after_tick is not None and self.after_tick(now) is False:
                break
        return release

    def fade_out(self, now_s: float, paced: bool = False) -> float:
        """Ramp the last torque to zero over fade_s, then send zero; returns the new time.
        `paced`: one step per period of the real clock (in accelerated time the steps just
        count), so a person feels the fade rather than a step to zero."""
        steps = max(1, round(self.c.safety.fade_s / self.period_s))
        start = self.torque.copy()
        for i in range(1, steps + 1):
            if paced and self.sleep is not None:
                self.sleep(self.period_s)
                now_s = self.clock()
            else:
                now_s += self.period_s
            try:
                self._command(start * (1 - i / steps), now_s)
            except Exception:
                break
        self.torque = np.zeros(2)
        return now_s
