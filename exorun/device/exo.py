"""The exoskeleton device: two AK80-9 motors on CAN, the TCN biotorque controller, the
assistance law and its safety, driven by a control loop.

`hardware=mock` runs all of it — codec, virtual CAN bus, simulated motors, controller — in
accelerated simulated time; `hardware=exo` runs it on socketcan in real time. Either way
the device is a context manager that always leaves zero torque and disabled motors behind.
"""

from __future__ import annotations

import math
import uuid
from pathlib import Path
from typing import Any

import can
import numpy as np

from exorun.control.loop import AssistController, ControlLoop
from exorun.errors import DeviceFault
from exorun.hardware.imu import ImuReader
from exorun.hardware.motor import MotorPair
from exorun.interpret.schema import TASKS
from exorun.safety import HARD_TORQUE_LIMIT_NM, clamp_params
from exorun.sim.motors import MotorBank, SimulatedAK80
from exorun.types import ImuWindow, Params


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
        sim_motors: list[SimulatedAK80] | None = None,
        can_log: can.Listener | None = None,
        extra_buses: list[can.BusABC] | None = None,
        kind: str = "mock",
    ):
        self.motors = motors
        self.controller = controller
        self.imu = imu
        self.rate_hz = rate_hz
        self.scale_max_pct = scale_max_pct
        self.delay_max_s = delay_max_s
        self.realtime = realtime
        self.sim_motors = sim_motors or []
        self.can_log = can_log
        self.extra_buses = extra_buses or []
        self.kind = kind
        self.bank = MotorBank(self.sim_motors[0].bus, self.sim_motors) if self.sim_motors else None
        self.now_s = 0.0
        self.params = Params(0.0, 0.0)
        self.enabled = False
        # The simulated wearer's walking so far as (task, control ticks) runs: the gait stream's
        # position is a function of it, so a resumed session replays it (see `restore`).
        self.walked: list[tuple[str, int]] = []
        self.loop = ControlLoop(
            controller,
            motors,
            imu.read,
            rate_hz,
            before_collect=self._advance_world if self.sim_motors else None,
        )
        motors.clock = lambda: self.now_s if not realtime else self.loop.clock()

    # -- lifecycle ------------------------------------------------------------------------
    def __enter__(self) -> ExoDevice:
        try:
            self.motors.enable()
            if self.sim_motors:
                self._advance_world(self.now_s)
            self.motors.collect(timeout_s=0.2)  # both motors answer before any torque is sent
        except BaseException:
            self.__exit__()
            raise
        self.enabled = True
        if self.realtime:
            self.now_s = self.loop.clock()
        return self

    def __exit__(self, *exc: object) -> None:
        """Fade to zero, disable, close the CAN log — on every exit, error or not."""
        try:
            self.now_s = self.loop.fade_out(self.now_s)
        finally:
            try:
                self.motors.disable()
                if self.sim_motors:
                    self._advance_world(self.now_s)
            finally:
                self.enabled = False
                if self.can_log is not None:
                    self.can_log.stop()
                for bus in [self.motors.bus, *self.extra_buses]:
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
            "kind": self.kind,
            "enabled": self.enabled,
            "t_s": round(self.now_s, 3),
            **self.params.to_dict(),
            "fault": self.loop.faulted,
        }

    def stats(self) -> dict[str, Any]:
        return self.loop.stats.summary()

    # -- resume ---------------------------------------------------------------------------
    def checkpoint(self) -> dict[str, Any] | None:
        """What decides the rest of a simulated session: the clock, the parameter ramp and the
        gait walked so far; and the loop's counters, so a resumed run's summary counts the ticks
        and torque of the process before the kill too. None in real time: a real clock and
        wearer cannot be rewound."""
        if not self.sim_motors or self.realtime:
            return None
        ramp = self.controller.ramp
        return {
            "t_s": self.now_s,
            "params": self.params.to_dict(),
            "ramp": {"start": ramp.start.tolist(), "target": ramp.target.tolist(), "t0_s": ramp.t0},
            "walked": [list(run) for run in self.walked],
            "stats": self.loop.stats.counters(),
        }

    def restore(self, saved: dict[str, Any]) -> None:
        """Continue a fresh simulated device from `checkpoint()`'s state. The gait is replayed
        through the IMU reader (no control loop: fast); the controller's filters and the motors
        start from rest and settle within a few strides, which no record depends on.

        The ramp is written straight into the controller, past `apply`'s clamp, so everything
        is checked first and a checkpoint outside the envelope is refused, never clamped: it
        is not what this device wrote, and a silently corrected one would not resume exactly.
        """
        if self.walked:
            raise RuntimeError("a device restores a checkpoint only before it has walked")
        try:
            t_s = _clock(saved["t_s"])
            params = self._in_envelope(Params.from_dict(saved["params"]))
            ramp_saved = saved["ramp"]
            start, target = (self._in_envelope(Params(*map(float, ramp_saved[k]))) for k in ("start", "target"))
            t0_s = _clock(ramp_saved["t0_s"])
            walked = [(str(task), int(ticks)) for task, ticks in saved["walked"]]
            # Optional: checkpoints written before the counters were carried have none.
            counters = _counters(saved["stats"]) if "stats" in saved else None
        except (KeyError, TypeError, ValueError) as exc:
            raise DeviceFault(
                f"refusing a malformed device checkpoint ({type(exc).__name__}: {exc}); torque stays at zero"
            ) from None
        # Every tick walked advanced the clock by 1 / rate_hz: a longer gait was never walked here.
        if t0_s > t_s or sum(t for _, t in walked) > t_s * self.rate_hz + len(walked):
            raise DeviceFault(
                f"refusing a device checkpoint whose ramp or gait is ahead of its clock (t_s = {t_s}); "
                "torque stays at zero"
            )
        if any(ticks < 0 or task not in TASKS for task, ticks in walked):
            raise DeviceFault(
                f"refusing a device checkpoint with a gait no wearer walks ({walked}); torque stays at zero"
            )
        # The same bound as the gait's: the loop cannot have ticked more often than its clock allows.
        if counters is not None and counters[0] > t_s * self.rate_hz + len(walked):
            raise DeviceFault(
                f"refusing a device checkpoint whose loop counted {counters[0]} ticks, more than its clock "
                f"(t_s = {t_s}) allows; torque stays at zero"
            )
        world = self.imu.world  # the mock's IMU reads the simulated wearer (GaitImuReader)
        for task, ticks in walked:
            world.enter(task, world.scene.environment)
            for _ in range(ticks):
                self.imu.read(0.0)
            self.walked.append((task, ticks))
        self.now_s = t_s
        self.params = params
        ramp = self.controller.ramp
        ramp.start = np.array([start.scale_pct, start.delay_s])
        ramp.target = np.array([target.scale_pct, target.delay_s])
        ramp.t0 = t0_s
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
        ticks = self.loop.stats.ticks
        self.now_s = self.loop.run_for(duration_s, start, self.realtime)
        if self.sim_motors:
            self._note_walk(self.loop.stats.ticks - ticks)
        self._raise_if_faulted()

    def _note_walk(self, ticks: int) -> None:
        task = self.imu.world.scene.task
        if self.walked and self.walked[-1][0] == task:
            ticks += self.walked.pop()[1]
        self.walked.append((task, ticks))

    def _raise_if_faulted(self) -> None:
        if self.loop.faulted:
            raise DeviceFault(f"device fault: {self.loop.faulted}; torque faded to zero, motors will be disabled")

    def _advance_world(self, now_s: float) -> None:
        """Simulated physics between a command and its reply: the motors read the bus, answer,
        and move with the wearer's hip."""
        angle, velocity = self.imu.hip()
        dt = 1.0 / self.rate_hz
        assert self.bank is not None
        self.bank.poll(now_s)
        for m, spec in zip(self.sim_motors, self.motors.motors, strict=True):
            i = 0 if spec.side == "right" else 1
            m.step(dt, now_s, spec.sign * angle[i], spec.sign * velocity[i])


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


def virtual_channel(prefix: str = "exorun") -> str:
    """A private virtual CAN channel per device, so parallel sessions never share a bus."""
    return f"{prefix}-{uuid.uuid4().hex[:12]}"


def socketcan_is_up(channel: str) -> bool:
    """The interface exists and is administratively up (IFF_UP); CAN links often report
    operstate "unknown", so the flag, not operstate, is the test."""
    flags = Path(f"/sys/class/net/{channel}/flags")
    return flags.exists() and int(flags.read_text().strip(), 16) & 0x1 == 1
