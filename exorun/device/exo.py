"""The exoskeleton device: two AK80-9 motors on CAN, the TCN biotorque controller, the
assistance law and its safety, driven by a control loop.

`ExoDevice` knows the motors, the controller, the IMU, the loop rate, the parameter envelope
and its clock: real time (`hardware=exo` on socketcan) or accelerated (time just counts, as in
`hardware=mock`, whose simulated rig wraps this very device). It knows nothing of what answers
on the bus: whatever must happen between sending the commands and collecting the replies (a
plant answering on a virtual bus) is the optional `before_collect` hook. Either way the device
is a context manager that always leaves zero torque and disabled motors behind.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can
import numpy as np

from exorun.control.loop import AssistController, ControlLoop
from exorun.errors import DeviceFault
from exorun.hardware.imu import ImuReader
from exorun.hardware.motor import WIRE_FRAME_S, MotorPair
from exorun.safety import HARD_TORQUE_LIMIT_NM, check_envelope, clamp_params
from exorun.types import ImuWindow, Params


@dataclass(frozen=True)
class DeviceCheckpoint:
    """A checked `ExoDevice.checkpoint()`: the clock, the parameters, the ramp and the loop's
    counters (None: written before the counters were carried)."""

    t_s: float
    params: Params
    ramp_start: Params
    ramp_target: Params
    ramp_t0_s: float
    counters: tuple[int, int, float, list[str]] | None


class ExoDevice:
    def __init__(
        self,
        motors: MotorPair,
        controller: AssistController,
        imu: ImuReader,
        rate_hz: float,
        scale_max_pct: float,
        delay_max_s: float,
        realtime: bool,
        can_log: can.Listener | None = None,
        buses: Sequence[can.BusABC] = (),
        before_collect: Callable[[float], None] | None = None,
    ):
        """`buses`: further buses to shut down on exit (the motors' own always is);
        `before_collect(now_s)`: called after each command (and after enable and disable),
        before the replies are collected."""
        check_envelope(scale_max_pct, delay_max_s)  # refused at construction, never trimmed
        self.motors = motors
        self.controller = controller
        self.imu = imu
        self.rate_hz = rate_hz
        self.scale_max_pct = scale_max_pct
        self.delay_max_s = delay_max_s
        self.realtime = realtime
        self.can_log = can_log
        self.buses = list(buses)
        self.before_collect = before_collect
        self.now_s = 0.0
        self.params = Params(0.0, 0.0)
        self.enabled = False
        self.loop = ControlLoop(controller, motors, imu.read, rate_hz, before_collect=before_collect)
        # The CAN log's clock. Real time: the loop's monotonic clock, read as each frame goes
        # out. Accelerated: the exchange's simulated time, so a log's frames are a loop period
        # apart (`now_s` only moves between walks), their order on the wire kept (`frame_s`).
        if realtime:
            motors.clock, motors.frame_s = self.loop.clock, 0.0
        else:
            motors.clock, motors.frame_s = (lambda: self.loop.tick_s), WIRE_FRAME_S
        motors.anchor_log_time()  # the log starts now, on the wall clock

    # -- lifecycle ------------------------------------------------------------------------
    def __enter__(self) -> ExoDevice:
        try:
            self.motors.enable()
            self._before_collect()
            self.motors.collect(timeout_s=0.2)  # both motors answer before any torque is sent
        except BaseException:
            self.__exit__()
            raise
        self.enabled = True
        if self.realtime:
            self.now_s = self.loop.clock()
            # The watchdogs measure silence from the last sample and reply: both are "now", not 0.
            self.loop.last_imu_s = self.loop.last_reply_s = self.now_s
        return self

    def __exit__(self, *exc: object) -> None:
        """Fade to zero, disable, close the CAN log and the buses — on every exit, error or not."""
        try:
            self.now_s = self.loop.fade_out(self.now_s, paced=self.realtime)
        finally:
            try:
                self.motors.disable()
                self._before_collect()
            finally:
                self.enabled = False
                try:
                    if self.can_log is not None:
                        self.can_log.stop()
                finally:  # a log that cannot be closed still leaves the buses shut down
                    for bus in [self.motors.bus, *self.buses]:
                        bus.shutdown()

    # -- what the session does ----------------------------------------------------------
    def apply(self, params: Params) -> Params:
        self._raise_if_faulted()
        safe = clamp_params(params, self.scale_max_pct, self.delay_max_s)
        if safe != self.params:  # re-applying the setting in force must not restart its ramp
            self.controller.ramp.set_target(safe.scale_pct, safe.delay_s, self.now_s)
        self.params = safe
        return safe

    def walk(self, duration_s: float, label: str) -> None:
        self._run(duration_s)

    def read_pelvis_imu(self, duration_s: float, label: str) -> ImuWindow:
        self.loop.capture = []
        try:
            self._run(duration_s)
            samples = self.loop.capture
        finally:
            self.loop.capture = None
        if not samples:
            raise DeviceFault("the pelvis IMU delivered no samples; torque zeroed")
        return ImuWindow(np.asarray(samples), self.rate_hz)

    def state(self) -> dict[str, Any]:
        return {
            "kind": "exo",
            "enabled": self.enabled,
            "t_s": round(self.now_s, 3),
            **self.params.to_dict(),
            "fault": self.loop.faulted,
        }

    def stats(self) -> dict[str, Any]:
        return self.loop.stats.summary()

    # -- resume ---------------------------------------------------------------------------
    def checkpoint(self) -> dict[str, Any] | None:
        """What decides the rest of an accelerated-clock session: the clock and the parameter
        ramp; and the loop's counters, so a resumed run's summary counts the ticks and torque of
        the process before the kill too. None in real time: a real clock cannot be rewound."""
        if self.realtime:
            return None
        ramp = self.controller.ramp
        return {
            "t_s": self.now_s,
            "params": self.params.to_dict(),
            "ramp": {"start": ramp.start.tolist(), "target": ramp.target.tolist(), "t0_s": ramp.t0},
            "stats": self.loop.stats.counters(),
        }

    def restore(self, saved: dict[str, Any]) -> None:
        """Continue a fresh device from `checkpoint()`'s state: `read_checkpoint`, then `resume`."""
        if self.loop.stats.ticks:
            raise RuntimeError("a device restores a checkpoint only before it has walked")
        self.resume(self.read_checkpoint(saved))

    def read_checkpoint(self, saved: dict[str, Any]) -> DeviceCheckpoint:
        """`checkpoint()`'s clock, parameters, ramp and counters, checked (DeviceFault if not).

        The ramp is written straight into the controller, past `apply`'s clamp, so everything
        is checked first and a checkpoint outside the envelope is refused, never clamped: it
        is not what this device wrote, and a silently corrected one would not resume exactly.
        """
        try:
            t_s = _clock(saved["t_s"])
            params = self._in_envelope(Params.from_dict(saved["params"]))
            ramp_saved = saved["ramp"]
            start, target = (self._in_envelope(Params(*map(float, ramp_saved[k]))) for k in ("start", "target"))
            t0_s = _clock(ramp_saved["t0_s"])
            # Optional: checkpoints written before the counters were carried have none.
            counters = _counters(saved["stats"]) if "stats" in saved else None
        except (KeyError, TypeError, ValueError) as exc:
            raise malformed_checkpoint(exc) from None
        if t0_s > t_s:
            raise ahead_of_clock(t_s)
        return DeviceCheckpoint(t_s, params, start, target, t0_s, counters)

    def resume(self, saved: DeviceCheckpoint, slack_ticks: int = 1) -> None:
        """Continue from a checked checkpoint. The controller's filters and the motors start
        from rest and settle within a few strides, which no record depends on.

        The loop cannot have ticked more often than its clock allows: each run of ticks advanced
        the clock by ticks / rate_hz, to float rounding, which `slack_ticks` (one per run) absorbs."""
        counters = saved.counters
        if counters is not None and counters[0] > saved.t_s * self.rate_hz + slack_ticks:
            raise DeviceFault(
                f"refusing a device checkpoint whose loop counted {counters[0]} ticks, more than its clock "
                f"(t_s = {saved.t_s}) allows; torque stays at zero"
            )
        self.now_s = self.loop.tick_s = saved.t_s
        self.motors.anchor_log_time(saved.t_s)  # this process's log goes on from its own start, not t_s later
        self.params = saved.params
        ramp = self.controller.ramp
        ramp.start = np.array([saved.ramp_start.scale_pct, saved.ramp_start.delay_s])
        ramp.target = np.array([saved.ramp_target.scale_pct, saved.ramp_target.delay_s])
        ramp.t0 = saved.ramp_t0_s
        # The watchdogs measure silence from the last sample and reply: both are "now".
        self.loop.last_imu_s = self.loop.last_reply_s = self.now_s
        if counters is not None:  # last: a refused checkpoint leaves the counters as they were
            self.loop.stats.merge(*counters)

    def _in_envelope(self, params: Params) -> Params:
        """`params` when `clamp_params` leaves it as it is (to its 1e-6 rounding), else DeviceFault."""
        safe = clamp_params(params, self.scale_max_pct, self.delay_max_s)  # refuses NaN/Infinity itself
        if abs(safe.scale_pct - params.scale_pct) > 1e-6 or abs(safe.delay_s - params.delay_s) > 1e-6:
            raise DeviceFault(
                f"refusing a device checkpoint outside the envelope ({params}; scale 0–{self.scale_max_pct} %, "
                f"delay 0–{self.delay_max_s} s); torque stays at zero"
            )
        # Unrounded, but inside the envelope: a ramp's start is a mid-ramp value, and an exact
        # resume continues from that very value.
        return Params(
            min(self.scale_max_pct, max(0.0, params.scale_pct)), min(self.delay_max_s, max(0.0, params.delay_s))
        )

    # -- internals ------------------------------------------------------------------------
    def _run(self, duration_s: float) -> None:
        self._raise_if_faulted()
        start = self.loop.clock() if self.realtime else self.now_s
        self.now_s = self.loop.run_for(duration_s, start, self.realtime)
        self._raise_if_faulted()

    def _before_collect(self) -> None:
        """Whatever answers on the bus gets its turn after enable and disable too."""
        if self.before_collect is not None:
            self.before_collect(self.now_s)

    def _raise_if_faulted(self) -> None:
        if self.loop.faulted:
            raise DeviceFault(f"device fault: {self.loop.faulted}; torque faded to zero, motors will be disabled")


def malformed_checkpoint(exc: Exception) -> DeviceFault:
    return DeviceFault(f"refusing a malformed device checkpoint ({type(exc).__name__}: {exc}); torque stays at zero")


def ahead_of_clock(t_s: float) -> DeviceFault:
    return DeviceFault(
        f"refusing a device checkpoint whose ramp or gait is ahead of its clock (t_s = {t_s}); torque stays at zero"
    )


def _clock(value: Any) -> float:
    """A checkpoint's simulated time: finite and not before the start."""
    t = float(value)
    if not (math.isfinite(t) and t >= 0.0):
        raise ValueError(f"simulated time {value!r} is not a finite number ≥ 0")
    return t


def _counters(value: Any) -> tuple[int, int, float, list[str]]:
    """A checkpoint's loop counters (`LoopStats.counters`): whole counts ≥ 0, no more missed
    deadlines than ticks, a torque within the hard limit, the faults as text."""
    ticks, missed = (value[k] for k in ("ticks", "missed_deadlines"))
    if any(isinstance(n, bool) or not isinstance(n, int) or n < 0 for n in (ticks, missed)):
        raise ValueError(f"tick counts {ticks!r}, {missed!r} are not whole numbers ≥ 0")
    if missed > ticks:
        raise ValueError(f"{missed} missed deadlines is more than the {ticks} ticks")
    torque = float(value["max_abs_torque_nm"])
    if not (math.isfinite(torque) and 0.0 <= torque <= HARD_TORQUE_LIMIT_NM):
        raise ValueError(f"max_abs_torque_nm {value['max_abs_torque_nm']!r} is not within 0–{HARD_TORQUE_LIMIT_NM}")
    faults = value["faults"]
    if not isinstance(faults, list) or not all(isinstance(f, str) for f in faults):
        raise TypeError(f"faults {faults!r} is not a list of texts")
    return ticks, missed, torque, list(faults)


def socketcan_is_up(channel: str) -> bool:
    """The interface exists and is administratively up (IFF_UP); CAN links often report
    operstate "unknown", so the flag, not operstate, is the test."""
    flags = Path(f"/sys/class/net/{channel}/flags")
    return flags.exists() and int(flags.read_text().strip(), 16) & 0x1 == 1
