"""The shared memory between the session and its control-loop process: setpoints one way,
per-tick telemetry the other, both without locks, so nothing the session does can block a tick.

Both live in `multiprocessing` RawArrays (anonymous shared memory handed to the spawned loop
process; no names to leak in /dev/shm when a process is killed).

- `SetpointBoard`: the session writes (scale, delay, a write counter) as one 64-bit word, one
  atomic store; the loop reads the word each tick and applies it when the counter changed. The
  session's heartbeat (its monotonic clock, written by a thread every few ms) sits beside it.
- `TelemetryRing`: the loop appends one row per tick to a ring and then bumps the row count; the
  session copies the rows it has not seen. The loop never waits for the reader: when the session
  falls a whole ring behind, the oldest rows are overwritten and counted as dropped.

The telemetry ring: a single writer, aligned 8-byte stores, the row count written after the row.
On x86-64 (total store order) a reader that sees the new count sees the row too: tested there.
ARM64 (the Jetson) may make stores visible out of order without barriers, so a telemetry row
could be read before all of it has landed (telemetry only: the setpoint word cannot tear);
fences (a tiny C helper) would close that before relying on the ring there.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

# Telemetry columns, one row per tick.
COLUMNS = (
    "t_s",  # the loop's clock at the tick (monotonic in real time, simulated otherwise)
    "torque_cmd_right_nm",
    "torque_cmd_left_nm",
    "torque_meas_right_nm",
    "torque_meas_left_nm",
    "temperature_right_c",
    "temperature_left_c",
    "pelvis_acc_x",
    "pelvis_acc_y",
    "pelvis_acc_z",
    "imu_fresh",  # 1 when this tick brought a new IMU sample
    "compute_s",
    "latency_s",  # completion − release (real time); 0 in accelerated time
    "missed_total",  # missed deadlines so far, this process
    "faulted",  # 1 once the loop has faulted (torque zero)
    "scale_pct",  # the ramped setting in force
    "delay_s",
)
COL = {name: i for i, name in enumerate(COLUMNS)}


@dataclass(frozen=True)
class Setpoint:
    scale_pct: float
    delay_s: float
    seq: int


# One setpoint is one 64-bit word: scale in µ% (25 bits, up to 33.5 %), delay in µs (19 bits, up
# to 0.52 s), a 20-bit write counter. A single aligned 8-byte store is atomic on every 64-bit CPU,
# so the loop can never read a scale from one write and a delay from another, whatever order the
# CPU makes stores visible in. Both fit the envelope (≤ 30 %, ≤ 0.3 s) at clamp_params' 1e-6.
_SCALE_BITS, _DELAY_BITS, _SEQ_BITS = 25, 19, 20
_SCALE_MAX_U = (1 << _SCALE_BITS) - 1
_DELAY_MAX_U = (1 << _DELAY_BITS) - 1


def pack_setpoint(scale_pct: float, delay_s: float, seq: int) -> int:
    """The word for a clamped setpoint (ValueError outside what the word holds, NaN included)."""
    if not (math.isfinite(scale_pct) and math.isfinite(delay_s)):
        raise ValueError(f"setpoint ({scale_pct} %, {delay_s} s) is outside what the board carries")
    scale_u, delay_u = round(scale_pct * 1e6), round(delay_s * 1e6)
    if not (0 <= scale_u <= _SCALE_MAX_U and 0 <= delay_u <= _DELAY_MAX_U):
        raise ValueError(f"setpoint ({scale_pct} %, {delay_s} s) is outside what the board carries")
    return ((seq % (1 << _SEQ_BITS)) << (_SCALE_BITS + _DELAY_BITS)) | (scale_u << _DELAY_BITS) | delay_u


def unpack_setpoint(word: int) -> Setpoint:
    return Setpoint(
        ((word >> _DELAY_BITS) & _SCALE_MAX_U) / 1e6, (word & _DELAY_MAX_U) / 1e6, word >> (_SCALE_BITS + _DELAY_BITS)
    )


class SetpointBoard:
    """The setpoint word (`pack_setpoint`) and the session's heartbeat in shared memory."""

    def __init__(self, raw: tuple[Any, Any] | None = None):
        ctx = mp.get_context("spawn")
        self.raw = raw if raw is not None else (ctx.RawArray("q", 1), ctx.RawArray("d", 1))
        self.word = np.frombuffer(self.raw[0], dtype=np.int64)
        self.beat_s = np.frombuffer(self.raw[1], dtype=np.float64)
        self._seq = 0

    def write(self, scale_pct: float, delay_s: float) -> None:
        """Session side (one writer): one store."""
        self._seq += 1
        self.word[0] = pack_setpoint(scale_pct, delay_s, self._seq)

    def read(self) -> Setpoint:
        """Loop side: the latest setpoint (seq 0: none written yet)."""
        return unpack_setpoint(int(self.word[0]))

    def beat(self) -> None:
        self.beat_s[0] = time.monotonic()

    @property
    def last_beat_s(self) -> float:
        return float(self.beat_s[0])


class TelemetryRing:
    """A single-producer ring of `capacity` telemetry rows and the count of rows written."""

    def __init__(self, capacity: int = 16_384, raw: tuple[Any, Any] | None = None):
        ctx = mp.get_context("spawn")
        self.capacity = capacity
        self.raw = raw if raw is not None else (ctx.RawArray("d", capacity * len(COLUMNS)), ctx.RawArray("q", 2))
        self.rows = np.frombuffer(self.raw[0], dtype=np.float64).reshape(capacity, len(COLUMNS))
        # [rows written, the loop's monotonic clock at its last row in ns]: the loop's heartbeat.
        self.head = np.frombuffer(self.raw[1], dtype=np.int64)
        self.tail = 0  # reader side: rows consumed
        self.dropped = 0

    # -- loop side --------------------------------------------------------------------------
    def slot(self) -> np.ndarray:
        """The row the next `publish` makes visible: fill it in place (no allocation)."""
        return self.rows[self.head[0] % self.capacity]

    def publish(self) -> None:
        self.head[1] = time.monotonic_ns()
        self.head[0] += 1

    # -- session side -----------------------------------------------------------------------
    @property
    def written(self) -> int:
        return int(self.head[0])

    @property
    def last_row_age_s(self) -> float:
        """Seconds since the loop last published (inf before its first row)."""
        ns = int(self.head[1])
        return (time.monotonic_ns() - ns) / 1e9 if ns else float("inf")

    def drain(self) -> np.ndarray:
        """The rows written since the last drain, oldest first (a copy)."""
        head = self.written
        if head - self.tail > self.capacity:
            self.dropped += head - self.tail - self.capacity
            self.tail = head - self.capacity
        idx = np.arange(self.tail, head) % self.capacity
        out = self.rows[idx].copy()
        # Rows the writer may have overwritten while they were copied are not trusted.
        overwritten = self.written - self.capacity + 1 - self.tail
        if overwritten > 0:
            out = out[overwritten:]
            self.dropped += overwritten
        self.tail = head
        return out
