"""The shared memory between the session and its control-loop process: setpoints one way,
per-tick telemetry the other, both without locks, so nothing the session does can block a tick.

Both live in `multiprocessing` RawArrays (anonymous shared memory handed to the spawned loop
process; no names to leak in /dev/shm when a process is killed).

- `SetpointBoard`: the session writes (scale, delay) under a sequence counter (a seqlock: odd
  while a write is in progress); the loop reads the pair only when the counter is even and
  unchanged across the read, else keeps the setpoint it had. The session's heartbeat (its
  monotonic clock, written by a thread every few ms) sits beside it.
- `TelemetryRing`: the loop appends one row per tick to a ring and then bumps the row count; the
  session copies the rows it has not seen. The loop never waits for the reader: when the session
  falls a whole ring behind, the oldest rows are overwritten and counted as dropped.

Single writer per field, aligned 8-byte stores, each atomic, and the counter written after the
data it publishes. On x86-64 (total store order) a reader that sees the new counter sees the data
too: tested there. ARM64 (the Jetson) may make stores visible out of order without barriers: a
torn setpoint would still be within the envelope (the loop clamps it), but before relying on this
channel there, pack the setpoint and its sequence into one int64 or add fences.
"""

from __future__ import annotations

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


class SetpointBoard:
    """[seq, scale_pct, delay_s, session_beat_s] in shared memory."""

    def __init__(self, raw: Any = None):
        self.raw = raw if raw is not None else mp.get_context("spawn").RawArray("d", 4)
        self.a = np.frombuffer(self.raw, dtype=np.float64)

    def write(self, scale_pct: float, delay_s: float) -> None:
        """Session side (one writer)."""
        seq = self.a[0]
        self.a[0] = seq + 1  # odd: a write is in progress
        self.a[1] = scale_pct
        self.a[2] = delay_s
        self.a[0] = seq + 2

    def read(self) -> Setpoint | None:
        """Loop side: the latest complete setpoint, or None while a write is in progress."""
        seq = self.a[0]
        if seq % 2:
            return None
        scale, delay = float(self.a[1]), float(self.a[2])
        if self.a[0] != seq:
            return None
        return Setpoint(scale, delay, int(seq))

    def beat(self) -> None:
        self.a[3] = time.monotonic()

    @property
    def last_beat_s(self) -> float:
        return float(self.a[3])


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
