"""AK80-9 driver over an injected `can.BusABC` (virtual in tests, socketcan on the device).

`MotorPair` drives both hip motors on one bus: it sends both MIT frames, then collects
both replies within a timeout. Every fault becomes a typed exception the control loop
turns into zero torque.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import can

from exorun.errors import DeviceFault
from exorun.hardware.mit_codec import (
    ENTER_MOTOR_MODE,
    ERROR_CODES,
    EXIT_MOTOR_MODE,
    SET_ZERO,
    MotorRanges,
    Reply,
    TorqueCommands,
    unpack_reply,
)

# The device's own envelope, checked again here whatever the config said (defence in depth).
from exorun.safety import HARD_TORQUE_LIMIT_NM, REPLY_TIMEOUT_RANGE_S, TEMPERATURE_CUTOFF_RANGE_C

# The wire time of one 8-byte standard frame at the motors' 1 Mbit/s (111 bits, stuff bits aside).
# An accelerated clock stands still within a tick: its frames are stamped this far apart, in the
# order the bus carries them, so a CAN tool sees distinct times and a plausible bus load.
WIRE_FRAME_S = 111e-6


def check_motor_list(motors: Sequence[MotorSpec]) -> None:
    """Two motors, one per side, distinct CAN ids, signs ±1: a sign of 2 would double every torque."""
    sides = sorted(m.side for m in motors)
    ids = {m.motor_id for m in motors}
    if sides != ["left", "right"] or len(ids) != 2 or any(m.sign not in (-1.0, 1.0) for m in motors):
        raise DeviceFault(f"motor list {list(motors)} refused: one left and one right motor, distinct ids, sign ±1")


class CommandOutOfEnvelope(DeviceFault):
    """A torque command the device refuses to send (non-finite or beyond the limit)."""


def check_device_limits(
    ranges: MotorRanges, torque_limit_nm: float, max_temperature_c: float, reply_timeout_s: float
) -> None:
    """Refuse limits outside the device's envelope (raises DeviceFault naming the value)."""
    rating_nm = min(abs(ranges.t_min), abs(ranges.t_max))
    if not (math.isfinite(torque_limit_nm) and 0.0 < torque_limit_nm <= min(rating_nm, HARD_TORQUE_LIMIT_NM)):
        raise DeviceFault(
            f"torque limit {torque_limit_nm!r} N·m refused: it must be finite, > 0 and <= "
            f"{min(rating_nm, HARD_TORQUE_LIMIT_NM)} N·m (the motor's range and the 10 N·m cap)"
        )
    lo, hi = TEMPERATURE_CUTOFF_RANGE_C
    if not (math.isfinite(max_temperature_c) and lo <= max_temperature_c <= hi):
        raise DeviceFault(f"temperature cut-off {max_temperature_c!r} °C refused: it must lie in [{lo}, {hi}] °C")
    lo, hi = REPLY_TIMEOUT_RANGE_S
    if not (math.isfinite(reply_timeout_s) and lo <= reply_timeout_s <= hi):
        raise DeviceFault(f"CAN reply timeout {reply_timeout_s!r} s refused: it must lie in [{lo}, {hi}] s")


class MotorFault(DeviceFault):
    def __init__(self, motor_id: int, code: int, detail: str = ""):
        self.motor_id = motor_id
        self.code = code
        name = ERROR_CODES.get(code, f"unknown error {code}")
        super().__init__(f"motor {motor_id:#x}: {name}{f' ({detail})' if detail else ''}; torque zeroed")


class OverTemperature(MotorFault):
    pass


class CanLogFailed(DeviceFault):
    """The session's CAN log failed; the frames of the exchange were sent all the same."""


class MotorTimeout(DeviceFault):
    def __init__(self, motor_ids: Sequence[int], timeout_s: float):
        self.motor_ids = tuple(motor_ids)
        ids = ", ".join(f"{i:#x}" for i in motor_ids)
        super().__init__(f"no reply from motor(s) {ids} within {timeout_s * 1e3:.1f} ms; torque zeroed")


@dataclass(frozen=True)
class MotorSpec:
    motor_id: int
    side: str  # "left" | "right"
    sign: float  # +1 / −1: maps hip flexion-positive torque to the motor's direction


class MotorPair:
    def __init__(
        self,
        bus: can.BusABC,
        motors: Sequence[MotorSpec],
        ranges: MotorRanges,
        reply_timeout_s: float = 0.005,
        max_temperature_c: float = 80.0,
        listeners: Sequence[can.Listener] = (),
        torque_limit_nm: float = HARD_TORQUE_LIMIT_NM,
        bus_stamps_rx: bool = False,
    ):
        """`bus_stamps_rx`: the bus stamps the frames it receives with their true wall-clock
        time (socketcan: the kernel's receive time), which the log then keeps."""
        check_device_limits(ranges, torque_limit_nm, max_temperature_c, reply_timeout_s)
        check_motor_list(motors)
        self.bus = bus
        self.motors = tuple(motors)
        self.ranges = ranges
        self.reply_timeout_s = reply_timeout_s
        self.max_temperature_c = max_temperature_c
        self.torque_limit_nm = torque_limit_nm
        self.listeners = list(listeners)  # e.g. a python-can logger writing the session's CAN log
        self.last: dict[int, Reply] = {}
        # Frames are stamped on the device's clock (seconds), read once per frame, as wall-clock
        # time: CAN tools read a log's times as Unix time (BLF's and ASC's start date is the first
        # frame's). The device sets the clock, `frame_s` (WIRE_FRAME_S on an accelerated clock)
        # and `anchor_log_time`.
        self.clock: Callable[[], float] = time.monotonic
        self.frame_s = 0.0
        self.bus_stamps_rx = bus_stamps_rx
        self._next_stamp_s = 0.0  # the earliest time the next frame can have (the wire is busy until then)
        self._wall_offset_s = 0.0
        self.anchor_log_time()
        self._torque = TorqueCommands(ranges)  # torque-only frames with the constant fields encoded once
        self._step_nm = (ranges.t_max - ranges.t_min) / 4095
        self._ids = frozenset(m.motor_id for m in self.motors)

    def anchor_log_time(self, now_s: float | None = None) -> None:
        """From here on a frame at device time t is stamped (wall clock now) + (t − `now_s`), the
        device's time now (default: its clock). Anchored again (a resume), the log never steps back."""
        now = self.clock() if now_s is None else now_s
        self._wall_offset_s = max(time.time(), self._next_stamp_s) - now

    def _stamp(self) -> float:
        """The log time of the next frame on the wire."""
        t = self._wall_offset_s + self.clock()
        if t < self._next_stamp_s:  # an accelerated clock: the tick's earlier frames are still on the wire
            t = self._next_stamp_s
        self._next_stamp_s = t + self.frame_s
        return t

    def _send(self, motor_id: int, data: bytes) -> can.Message:
        # is_rx=False: the log marks it sent (Tx), as CAN tools expect of the node that wrote it.
        msg = can.Message(
            arbitration_id=motor_id, data=data, is_extended_id=False, timestamp=self._stamp(), channel=0, is_rx=False
        )
        self.bus.send(msg)
        return msg

    def _log(self, *msgs: can.Message) -> None:
        """Hand frames to the listeners, after every frame of the exchange is on the bus: a log that
        fails (a full or pulled disk) must never keep a motor from its command or its disable. A
        failing listener is dropped and reported (CanLogFailed) once the others have the frames."""
        failed = []
        for listener in list(self.listeners):
            try:
                for msg in msgs:
                    listener.on_message_received(msg)
            except Exception as exc:
                self.listeners.remove(listener)
                failed.append(f"{type(exc).__name__}: {exc}")
        if failed:
            raise CanLogFailed(f"the CAN log stopped accepting frames ({'; '.join(failed)}); torque zeroed")

    def send_special(self, frame: bytes) -> None:
        self._log(*[self._send(m.motor_id, frame) for m in self.motors])

    def enable(self) -> None:
        self.send_special(ENTER_MOTOR_MODE)

    def disable(self) -> None:
        self.send_special(EXIT_MOTOR_MODE)

    def set_zero(self) -> None:
        """Zero the encoders (the firmware keeps the bus silent for about a second)."""
        self.send_special(SET_ZERO)

    def send_torques(self, torques_nm: dict[str, float]) -> dict[str, float]:
        """Pure feed-forward torque per side (kp = kd = 0), with each motor's sign.

        Every command is checked and encoded before any frame goes out, so a refused command
        (non-finite, or beyond the limit) sends nothing. Returns the torque per side that the
        frames actually carry, decoded back from their bytes (what the motors will apply)."""
        frames = []
        for m in self.motors:
            tau = float(torques_nm.get(m.side, 0.0))
            if not (math.isfinite(tau) and abs(m.sign * tau) <= self.torque_limit_nm):
                raise CommandOutOfEnvelope(
                    f"refused torque command {tau!r} N·m for the {m.side} motor (limit ±{self.torque_limit_nm} N·m)"
                )
            frames.append((m, *self._pack_within_limit(m.sign * tau)))
        sent: dict[str, float] = {}
        msgs = []
        for m, data, decoded_nm in frames:
            msgs.append(self._send(m.motor_id, data))
            sent[m.side] = m.sign * decoded_nm
        if self.listeners:
            self._log(*msgs)
        return sent

    def _pack_within_limit(self, torque_nm: float) -> tuple[bytes, float]:
        """The frame and the torque it decodes to. The firmware's codec truncates toward the range
        minimum, and float rounding can overshoot too, so a command at the limit can decode a hair
        beyond it; then encode one step toward zero instead."""
        data, decoded = self._torque.pack(torque_nm)
        if abs(decoded) > self.torque_limit_nm:
            data, decoded = self._torque.pack(torque_nm - math.copysign(self._step_nm, decoded))
        return data, decoded

    def collect(self, timeout_s: float | None = None) -> dict[int, Reply]:
        """One reply per motor, or MotorTimeout; fault codes raise MotorFault."""
        timeout = self.reply_timeout_s if timeout_s is None else timeout_s
        wanted = self._ids
        got: dict[int, Reply] = {}  # only ever wanted ids: complete when as long as `wanted`
        received: list[can.Message] = []  # for the listeners, once the exchange is over
        deadline = time.monotonic() + timeout
        while len(got) < len(wanted):
            remaining = deadline - time.monotonic()
            msg = self.bus.recv(timeout=max(0.0, remaining))
            if msg is None:
                if remaining <= 0:
                    raise MotorTimeout(sorted(wanted - got.keys()), timeout)
                continue
            if self.listeners:
                msg.channel = 0  # loggers want an int channel
                # socketcan stamped the frame when the kernel received it: the truest time there
                # is, kept, never overwritten (it is the system clock's, which NTP may slew away
                # from the sent frames' monotonic advance over a long session). Any other bus
                # stamped it on a clock of its own (the rig: simulated time; python-can's virtual
                # bus: wall time, not the tick's), so it gets the device's.
                if not self.bus_stamps_rx:
                    msg.timestamp = self._stamp()
                received.append(msg)
            data = msg.data
            if len(data) != 8 or data[0] not in wanted:
                continue  # another node's traffic
            reply = unpack_reply(data, self.ranges)
            got[reply.motor_id] = reply
        if received:
            self._log(*received)
        for reply in got.values():
            if reply.error_code == 1 or reply.temperature_c > self.max_temperature_c:
                raise OverTemperature(reply.motor_id, 1, f"{reply.temperature_c} °C")
            if reply.error_code:
                raise MotorFault(reply.motor_id, reply.error_code)
        self.last = got
        return got
