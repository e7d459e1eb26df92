"""AK80-9 driver over an injected `can.BusABC` (virtual in tests, socketcan on the device).

`MotorPair` drives both hip motors on one bus: it sends both MIT frames, then collects
both replies within a timeout. Every fault becomes a typed exception the control loop
turns into zero torque.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import can

from exorun.errors import DeviceFault
from exorun.hardware.mit_codec import (
    ENTER_MOTOR_MODE,
    ERROR_CODES,
    EXIT_MOTOR_MODE,
    SET_ZERO,
    Command,
    MotorRanges,
    Reply,
    pack_command,
    unpack_reply,
)


class MotorFault(DeviceFault):
    def __init__(self, motor_id: int, code: int, detail: str = ""):
        self.motor_id = motor_id
        self.code = code
        name = ERROR_CODES.get(code, f"unknown error {code}")
        super().__init__(f"motor {motor_id:#x}: {name}{f' ({detail})' if detail else ''}; torque zeroed")


class OverTemperature(MotorFault):
    pass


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
    ):
        self.bus = bus
        self.motors = tuple(motors)
        self.ranges = ranges
        self.reply_timeout_s = reply_timeout_s
        self.max_temperature_c = max_temperature_c
        self.listeners = list(listeners)  # e.g. a python-can logger writing the session's CAN log
        self.last: dict[int, Reply] = {}
        self.clock = time.monotonic

    def _send(self, motor_id: int, data: bytes) -> None:
        msg = can.Message(arbitration_id=motor_id, data=data, is_extended_id=False, timestamp=self.clock(), channel=0)
        self.bus.send(msg)
        for listener in self.listeners:
            listener.on_message_received(msg)

    def send_special(self, frame: bytes) -> None:
        for m in self.motors:
            self._send(m.motor_id, frame)

    def enable(self) -> None:
        self.send_special(ENTER_MOTOR_MODE)

    def disable(self) -> None:
        self.send_special(EXIT_MOTOR_MODE)

    def set_zero(self) -> None:
        """Zero the encoders (the firmware keeps the bus silent for about a second)."""
        self.send_special(SET_ZERO)

    def send_torques(self, torques_nm: dict[str, float]) -> None:
        """Pure feed-forward torque per side (kp = kd = 0), with each motor's sign."""
        for m in self.motors:
            cmd = Command(torque_nm=m.sign * torques_nm.get(m.side, 0.0))
            self._send(m.motor_id, pack_command(cmd, self.ranges))

    def collect(self, timeout_s: float | None = None) -> dict[int, Reply]:
        """One reply per motor, or MotorTimeout; fault codes raise MotorFault."""
        timeout = self.reply_timeout_s if timeout_s is None else timeout_s
        wanted = {m.motor_id for m in self.motors}
        got: dict[int, Reply] = {}
        deadline = time.monotonic() + timeout
        while wanted - got.keys():
            remaining = deadline - time.monotonic()
            msg = self.bus.recv(timeout=max(0.0, remaining))
            if msg is None:
                if remaining <= 0:
                    raise MotorTimeout(sorted(wanted - got.keys()), timeout)
                continue
            if self.listeners:
                msg.channel, msg.timestamp = 0, self.clock()  # loggers want an int channel, our clock
                for listener in self.listeners:
                    listener.on_message_received(msg)
            if len(msg.data) != 8 or msg.data[0] not in wanted:
                continue  # another node's traffic
            reply = unpack_reply(bytes(msg.data), self.ranges)
            got[reply.motor_id] = reply
        for reply in got.values():
            if reply.error_code == 1 or reply.temperature_c > self.max_temperature_c:
                raise OverTemperature(reply.motor_id, 1, f"{reply.temperature_c} °C")
            if reply.error_code:
                raise MotorFault(reply.motor_id, reply.error_code)
        self.last = got
        return got
