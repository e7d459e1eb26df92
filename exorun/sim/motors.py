"""A simulated AK80-9 that sits on the (virtual) CAN bus and behaves like the firmware:
it answers every frame (special frames too), runs MIT-mode impedance + feed-forward on a
simple rotor coupled to the wearer's hip, heats with current, zeroes its command after a
CAN timeout, and can be told to drop replies, report an error code or overheat."""

from __future__ import annotations

import math
from dataclasses import dataclass

import can

from exorun.hardware.mit_codec import SPECIAL_FRAMES, Command, MotorRanges, pack_reply_fields, unpack_command


@dataclass
class RotorModel:
    inertia_kgm2: float = 0.05  # rotor + gearbox reflected + cuff
    damping_nms: float = 0.2
    human_stiffness_nm_rad: float = 400.0  # the wearer's thigh drives the joint
    human_damping_nms: float = 8.0
    torque_constant_nm_a: float = 0.9  # AK80-9 output side (≈0.1 N·m/A × 9:1)
    winding_ohm: float = 0.17
    thermal_capacity_j_k: float = 60.0
    thermal_resistance_k_w: float = 1.2
    ambient_c: float = 25.0


class SimulatedAK80:
    def __init__(
        self,
        bus: can.BusABC,
        motor_id: int,
        ranges: MotorRanges,
        model: RotorModel | None = None,
        can_timeout_s: float = 0.1,
    ):
        self.bus = bus
        self.motor_id = motor_id
        self.ranges = ranges
        self.m = model or RotorModel()
        self.can_timeout_s = can_timeout_s
        self.enabled = False
        self.command = Command()
        self.position_rad = 0.0
        self.velocity_rad_s = 0.0
        self.torque_nm = 0.0
        self.temperature_c = self.m.ambient_c
        self.last_frame_s = 0.0
        # Fault injection
        self.drop_replies = 0  # drop the next N replies
        self.error_code = 0
        self.frames_seen = 0
        self.timed_out = False

    def poll(self, now_s: float) -> int:
        """Handle every pending frame on this motor's own bus; returns how many were its own."""
        handled = 0
        while (msg := self.bus.recv(timeout=0.0)) is not None:
            handled += self.handle(msg, now_s)
        return handled

    def handle(self, msg: can.Message, now_s: float) -> bool:
        """One frame, as the firmware treats it: special frames, commands; always a reply."""
        if msg.arbitration_id != self.motor_id or len(msg.data) != 8:
            return False
        self.frames_seen += 1
        self.last_frame_s = now_s
        self.timed_out = False
        data = msg.data
        # Special frames start 0xFF; a torque command's first byte is the position's high byte.
        special = SPECIAL_FRAMES.get(bytes(data)) if data[0] == 0xFF else None
        if special == "enter":
            self.enabled = True
        elif special == "exit":
            self.enabled = False
            self.command = Command()
        elif special == "zero":
            self.position_rad = 0.0  # the encoder's new zero is where the joint is now
        else:
            self.command = unpack_command(data, self.ranges)
        self._reply(now_s)
        return True

    def _reply(self, now_s: float) -> None:
        if self.drop_replies > 0:
            self.drop_replies -= 1
            return
        data = pack_reply_fields(
            self.motor_id,
            self.position_rad,
            self.velocity_rad_s,
            self.torque_nm,
            round(self.temperature_c),
            self.error_code,
            self.ranges,
        )
        self.bus.send(can.Message(arbitration_id=0, data=data, is_extended_id=False, timestamp=now_s))

    def step(self, dt_s: float, now_s: float, hip_angle_rad: float = 0.0, hip_velocity_rad_s: float = 0.0) -> None:
        """Advance the rotor, the firmware's CAN watchdog and the thermal model by dt."""
        if self.enabled and now_s - self.last_frame_s > self.can_timeout_s:
            self.command = Command()  # firmware: no frame for too long → zero command
            self.timed_out = True
        c = self.command
        if self.enabled:
            tau = c.kp * (c.position_rad - self.position_rad) + c.kd * (c.velocity_rad_s - self.velocity_rad_s)
            tau += c.torque_nm
            tau = min(self.ranges.t_max, max(self.ranges.t_min, tau))
        else:
            tau = 0.0
        self.torque_nm = tau
        m = self.m
        human = m.human_stiffness_nm_rad * (hip_angle_rad - self.position_rad) + m.human_damping_nms * (
            hip_velocity_rad_s - self.velocity_rad_s
        )
        accel = (tau + human - m.damping_nms * self.velocity_rad_s) / m.inertia_kgm2
        # Semi-implicit Euler: stable for the stiff human coupling at control-loop steps.
        self.velocity_rad_s += accel * dt_s
        self.position_rad += self.velocity_rad_s * dt_s
        current_a = tau / m.torque_constant_nm_a
        heat_w = current_a**2 * m.winding_ohm
        self.temperature_c += (
            dt_s * (heat_w - (self.temperature_c - m.ambient_c) / m.thermal_resistance_k_w) / (m.thermal_capacity_j_k)
        )
        if not math.isfinite(self.position_rad):
            self.position_rad = self.velocity_rad_s = 0.0

    def overheat(self, temperature_c: float = 95.0) -> None:
        self.temperature_c = temperature_c


class MotorBank:
    """Several simulated motors behind one bus connection (as on one CAN bus): each frame is
    dispatched by CAN id, so a virtual bus copies every frame once, not once per motor."""

    def __init__(self, bus: can.BusABC, motors: list[SimulatedAK80]):
        self.bus = bus
        self.by_id = {m.motor_id: m for m in motors}

    def poll(self, now_s: float) -> None:
        recv, by_id = self.bus.recv, self.by_id
        while (msg := recv(timeout=0.0)) is not None:
            motor = by_id.get(msg.arbitration_id)
            if motor is not None:
                motor.handle(msg, now_s)
