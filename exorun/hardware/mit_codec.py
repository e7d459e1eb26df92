"""CubeMars/T-Motor AK-series MIT-mode CAN codec, byte for byte (pure functions).

Command (8 bytes, CAN id = motor id): p 16 bit, v 12, kp 12, kd 12, t_ff 12, packed
    p[15:8] p[7:0] v[11:4] v[3:0]|kp[11:8] kp[7:0] kd[11:4] kd[3:0]|t[11:8] t[7:0]
Reply: byte0 motor id, p 16 bit, v 12, torque 12, byte6 temperature, byte7 error code.
Special frames: 7 × 0xFF then 0xFC (enter motor mode), 0xFD (exit), 0xFE (set zero).

Floats map to unsigned integers as in the firmware's reference C (`float_to_uint`):
x → int((x − min) · (2^bits − 1) / (max − min)), i.e. truncation, which is what makes the
all-zero command pack to `7f ff 7f f0 00 00 07 ff` (rounding would give `80 00 …`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

ENTER_MOTOR_MODE = bytes([0xFF] * 7 + [0xFC])
EXIT_MOTOR_MODE = bytes([0xFF] * 7 + [0xFD])
SET_ZERO = bytes([0xFF] * 7 + [0xFE])
SPECIAL_FRAMES = {ENTER_MOTOR_MODE: "enter", EXIT_MOTOR_MODE: "exit", SET_ZERO: "zero"}

ERROR_CODES = {
    0: "ok",
    1: "over-temperature",
    2: "over-current",
    3: "over-voltage",
    4: "under-voltage",
    5: "encoder fault",
    6: "phase current imbalance",
}


@dataclass(frozen=True)
class MotorRanges:
    """Physical ranges of one motor model + firmware (config, not constants)."""

    p_min: float = -12.5
    p_max: float = 12.5
    v_min: float = -50.0
    v_max: float = 50.0
    kp_min: float = 0.0
    kp_max: float = 500.0
    kd_min: float = 0.0
    kd_max: float = 5.0
    t_min: float = -18.0
    t_max: float = 18.0
    temperature_offset_c: int = 40  # reply byte 6 = temperature + offset

    def __post_init__(self) -> None:
        for name in ("p", "v", "kp", "kd", "t"):
            lo, hi = getattr(self, f"{name}_min"), getattr(self, f"{name}_max")
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError(f"motor range {name}: [{lo}, {hi}] must be finite with min < max")


@dataclass(frozen=True)
class Command:
    position_rad: float = 0.0
    velocity_rad_s: float = 0.0
    kp: float = 0.0
    kd: float = 0.0
    torque_nm: float = 0.0


@dataclass(frozen=True)
class Reply:
    motor_id: int
    position_rad: float
    velocity_rad_s: float
    torque_nm: float
    temperature_c: int
    error_code: int


class NonFiniteCommand(ValueError):
    """A NaN or infinite value reached the codec: it is never encoded (NaN would clamp to the
    range minimum, i.e. full negative torque). The control loop turns this into a fault."""


def float_to_uint(x: float, lo: float, hi: float, bits: int) -> int:
    if not math.isfinite(x):
        raise NonFiniteCommand(f"refusing to encode a non-finite value ({x!r}) for range [{lo}, {hi}]")
    x = min(hi, max(lo, x))
    return int((x - lo) * ((1 << bits) - 1) / (hi - lo))


def uint_to_float(u: int, lo: float, hi: float, bits: int) -> float:
    return u * (hi - lo) / ((1 << bits) - 1) + lo


def pack_command(cmd: Command, r: MotorRanges) -> bytes:
    p = float_to_uint(cmd.position_rad, r.p_min, r.p_max, 16)
    v = float_to_uint(cmd.velocity_rad_s, r.v_min, r.v_max, 12)
    kp = float_to_uint(cmd.kp, r.kp_min, r.kp_max, 12)
    kd = float_to_uint(cmd.kd, r.kd_min, r.kd_max, 12)
    t = float_to_uint(cmd.torque_nm, r.t_min, r.t_max, 12)
    return bytes(
        [
            p >> 8,
            p & 0xFF,
            v >> 4,
            ((v & 0xF) << 4) | (kp >> 8),
            kp & 0xFF,
            kd >> 4,
            ((kd & 0xF) << 4) | (t >> 8),
            t & 0xFF,
        ]
    )


def unpack_command(data: bytes, r: MotorRanges) -> Command:
    if len(data) != 8:
        raise ValueError(f"MIT command must be 8 bytes, got {len(data)}")
    p = (data[0] << 8) | data[1]
    v = (data[2] << 4) | (data[3] >> 4)
    kp = ((data[3] & 0xF) << 8) | data[4]
    kd = (data[5] << 4) | (data[6] >> 4)
    t = ((data[6] & 0xF) << 8) | data[7]
    return Command(
        uint_to_float(p, r.p_min, r.p_max, 16),
        uint_to_float(v, r.v_min, r.v_max, 12),
        uint_to_float(kp, r.kp_min, r.kp_max, 12),
        uint_to_float(kd, r.kd_min, r.kd_max, 12),
        uint_to_float(t, r.t_min, r.t_max, 12),
    )


def pack_reply(reply: Reply, r: MotorRanges) -> bytes:
    p = float_to_uint(reply.position_rad, r.p_min, r.p_max, 16)
    v = float_to_uint(reply.velocity_rad_s, r.v_min, r.v_max, 12)
    t = float_to_uint(reply.torque_nm, r.t_min, r.t_max, 12)
    temp = min(255, max(0, int(reply.temperature_c) + r.temperature_offset_c))
    return bytes(
        [
            reply.motor_id & 0xFF,
            p >> 8,
            p & 0xFF,
            v >> 4,
            ((v & 0xF) << 4) | (t >> 8),
            t & 0xFF,
            temp,
            reply.error_code & 0xFF,
        ]
    )


def unpack_reply(data: bytes, r: MotorRanges) -> Reply:
    if len(data) != 8:
        raise ValueError(f"MIT reply must be 8 bytes, got {len(data)}")
    p = (data[1] << 8) | data[2]
    v = (data[3] << 4) | (data[4] >> 4)
    t = ((data[4] & 0xF) << 8) | data[5]
    return Reply(
        motor_id=data[0],
        position_rad=uint_to_float(p, r.p_min, r.p_max, 16),
        velocity_rad_s=uint_to_float(v, r.v_min, r.v_max, 12),
        torque_nm=uint_to_float(t, r.t_min, r.t_max, 12),
        temperature_c=data[6] - r.temperature_offset_c,
        error_code=data[7],
    )
