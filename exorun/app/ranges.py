"""The keys whose check needs no other key: one table, used by the composed config's validation
(exorun.app.config) and, before composition, by the front door (exorun.app.precheck).

A key is here only if its check is the same in every config it can appear in: a bound that
depends on another key (the watchdog's lower bound on `hardware.rate_hz`) stays in
exorun.app.config. Light on purpose: importing it costs nothing a rejected command line should
wait for.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from exorun.errors import ConfigError
from exorun.safety import (
    DELAY_MAX_S,
    FADE_MAX_S,
    HARD_TORQUE_LIMIT_NM,
    MAX_RATE_HZ,
    MIN_RATE_HZ,
    RAMP_MAX_S,
    REPLY_TIMEOUT_RANGE_S,
    SCALE_MAX_PCT,
    SLICE_MAX_US,
    SLICE_MIN_US,
    TEMPERATURE_CUTOFF_RANGE_C,
)
from exorun.settings import check_bool, check_integer, check_number

Check = Callable[[str, Any], Any]


def _number(lo: float | None, hi: float | None = None, open_lo: bool = False) -> Check:
    return lambda key, value: check_number(key, value, lo, hi, open_lo)


def _integer(lo: int, hi: int | None = None) -> Check:
    return lambda key, value: check_integer(key, value, lo, hi)


def _slice_us(key: str, value: Any) -> int:
    """0 (the kernel's own slice) or what the kernel accepts as a task's own slice."""
    check_integer(key, value, 0, SLICE_MAX_US)
    if 0 < value < SLICE_MIN_US:
        raise ConfigError(
            f"`{key}` = {value} is out of range: give {SLICE_MIN_US}–{SLICE_MAX_US} µs (Linux's bounds for a "
            "task's own time slice), or 0 for the kernel's default."
        )
    return value


FIXED: dict[str, Check] = {
    "seed": _integer(0),
    "threads": lambda key, value: None if value is None else check_integer(key, value, 1, 256),
    # session
    "session.initial_scale_pct": _number(0.0, SCALE_MAX_PCT),
    "session.initial_delay_s": _number(0.0, DELAY_MAX_S),
    "session.imu_capture_s": _number(0.0, 60.0, open_lo=True),
    "session.calibration_s": _number(5.0, 600.0),
    "session.recalibrate": check_bool,
    "session.task_walk_s": _number(0.0, 600.0),
    "session.trial_walk_s": _number(0.0, 600.0),
    "ui.progress": check_bool,
    "track.laps": _integer(1, 100),
    # the device's envelope and its safety limits (checked again when the device is built)
    "hardware.scale_max_pct": _number(0.0, SCALE_MAX_PCT, open_lo=True),
    "hardware.delay_max_s": _number(0.0, DELAY_MAX_S, open_lo=True),
    "hardware.imu_rate_hz": _number(1.0, 2000.0),
    "hardware.rate_hz": _number(MIN_RATE_HZ, MAX_RATE_HZ),
    "hardware.realtime": check_bool,
    "hardware.mass_kg": _number(20.0, 200.0),
    "hardware.can.reply_timeout_s": _number(*REPLY_TIMEOUT_RANGE_S),
    "hardware.can.bitrate": _integer(10_000, 1_000_000),
    "hardware.safety.torque_limit_nm": _number(0.0, HARD_TORQUE_LIMIT_NM, open_lo=True),
    "hardware.safety.fade_s": _number(0.0, FADE_MAX_S),
    "hardware.safety.ramp_s": _number(0.0, RAMP_MAX_S),
    "motor.temperature_offset_c": _integer(0, 100),
    "motor.max_temperature_c": _number(*TEMPERATURE_CUTOFF_RANGE_C),
    # the control loop's process
    "hardware.loop.process": check_bool,
    "hardware.loop.priority": _integer(0, 99),
    "hardware.loop.nice": _integer(-20, 19),
    "hardware.loop.slice_us": _slice_us,
    "hardware.loop.lock_memory": check_bool,
    "hardware.loop.gc_freeze": check_bool,
    # At least a few heartbeats (10 ms apart) and a few ticks; at most what a wearer should
    # walk with assistance nobody is watching. A session's own Python work can hold the GIL (and
    # so its heartbeat thread) for ~0.5 s (an import, a large collection): hence the 2 s default.
    "hardware.loop.session_timeout_s": _number(0.05, 5.0),
    "hardware.loop.loop_timeout_s": _number(0.05, 2.0),
    "hardware.loop.warn_missed_rate": _number(0.0, 1.0),
    # a simulated participant's hidden profile
    "user.patience_iterations": _integer(1, 100),
    "user.body.resting_tilt_deg": _number(-30.0, 30.0),
    "user.body.sway_deg": _number(0.0, 10.0),
    "user.body.acc_noise_mps2": _number(0.0, 5.0),
}
