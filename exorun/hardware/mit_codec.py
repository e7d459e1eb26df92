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


# The frames below are packed as one 64-bit big-endian integer: the MIT layout is exactly the
# fields' bits concatenated (command p16 v12 kp12 kd12 t12; reply id8 p16 v12 t12 temp8 err8),
# which is the byte list of the firmware's C written in one `to_bytes`. Every field goes through
# the arithmetic of `float_to_uint` / `uint_to_float`, in the same order (bit-exact).


def _uint(x: float, lo: float, hi: float, m: int) -> int:
    """`float_to_uint` with `m` = 2^bits − 1 (the clamp by comparisons: fewer calls, same value)."""
    if not math.isfinite(x):
        raise NonFiniteCommand(f"refusing to encode a non-finite value ({x!r}) for range [{lo}, {hi}]")
    if x < lo:
        x = lo
    elif x > hi:
        x = hi
    return int((x - lo) * m / (hi - lo))


def pack_command(cmd: Command, r: MotorRanges) -> bytes:
    p = _uint(cmd.position_rad, r.p_min, r.p_max, 0xFFFF)
    v = _uint(cmd.velocity_rad_s, r.v_min, r.v_max, 0xFFF)
    kp = _uint(cmd.kp, r.kp_min, r.kp_max, 0xFFF)
    kd = _uint(cmd.kd, r.kd_min, r.kd_max, 0xFFF)
    t = _uint(cmd.torque_nm, r.t_min, r.t_max, 0xFFF)
    return ((p << 48) | (v << 36) | (kp << 24) | (kd << 12) | t).to_bytes(8, "big")


def unpack_command(data: bytes | bytearray, r: MotorRanges) -> Command:
    if len(data) != 8:
        raise ValueError(f"MIT command must be 8 bytes, got {len(data)}")
    n = int.from_bytes(data, "big")
    return Command(
        (n >> 48) * (r.p_max - r.p_min) / 0xFFFF + r.p_min,
        ((n >> 36) & 0xFFF) * (r.v_max - r.v_min) / 0xFFF + r.v_min,
        ((n >> 24) & 0xFFF) * (r.kp_max - r.kp_min) / 0xFFF + r.kp_min,
        ((n >> 12) & 0xFFF) * (r.kd_max - r.kd_min) / 0xFFF + r.kd_min,
        (n & 0xFFF) * (r.t_max - r.t_min) / 0xFFF + r.t_min,
    )


def pack_reply(reply: Reply, r: MotorRanges) -> bytes:
    return pack_reply_fields(
        reply.motor_id,
        reply.position_rad,
        reply.velocity_rad_s,
        reply.torque_nm,
        reply.temperature_c,
        reply.error_code,
        r,
    )


def pack_reply_fields(
    motor_id: int,
    position_rad: float,
    velocity_rad_s: float,
    torque_nm: float,
    temperature_c: int,
    error_code: int,
    r: MotorRanges,
) -> bytes:
    """`pack_reply` without building the `Reply` (what a simulated motor sends every tick)."""
    p = _uint(position_rad, r.p_min, r.p_max, 0xFFFF)
    v = _uint(velocity_rad_s, r.v_min, r.v_max, 0xFFF)
    t = _uint(torque_nm, r.t_min, r.t_max, 0xFFF)
    temp = min(255, max(0, int(temperature_c) + r.temperature_offset_c))
    n = ((motor_id & 0xFF) << 56) | (p << 40) | (v << 28) | (t << 16) | (temp << 8) | (error_code & 0xFF)
    return n.to_bytes(8, "big")


def unpack_reply(data: bytes | bytearray, r: MotorRanges) -> Reply:
    if len(data) != 8:
        raise ValueError(f"MIT reply must be 8 bytes, got {len(data)}")
    n = int.from_bytes(data, "big")
    return Reply(  # positional: a third cheaper than keywords, and this runs twice a tick
        n >> 56,
        ((n >> 40) & 0xFFFF) * (r.p_max - r.p_min) / 0xFFFF + r.p_min,
        ((n >> 28) & 0xFFF) * (r.v_max - r.v_min) / 0xFFF + r.v_min,
        ((n >> 16) & 0xFFF) * (r.t_max - r.t_min) / 0xFFF + r.t_min,
        ((n >> 8) & 0xFF) - r.temperature_offset_c,
        n & 0xFF,
    )


class TorqueCommands:
    """Pure feed-forward commands (position, velocity, kp, kd all zero) for one motor's ranges:
    `pack_command(Command(torque_nm=τ), r)` and the torque that frame decodes to, byte for byte,
    with the four constant fields encoded once."""

    def __init__(self, r: MotorRanges):
        zero = pack_command(Command(), r)
        self._fixed = int.from_bytes(zero, "big") & ~0xFFF  # p, v, kp, kd of the all-zero command
        self.t_min, self.t_max = r.t_min, r.t_max

    def pack(self, torque_nm: float) -> tuple[bytes, float]:
        """(frame, the torque it carries as the firmware decodes it)."""
        lo, hi = self.t_min, self.t_max
        t = _uint(torque_nm, lo, hi, 0xFFF)
        return (self._fixed | t).to_bytes(8, "big"), t * (hi - lo) / 0xFFF + lo
