"""Every safety limit of exorun in one place, as named constants, and the checks and clamps
built on them.

The config (`exorun.app.config`) refuses values outside these limits before a session starts;
the device checks them again at construction (`SafetyConfig`, `exorun.hardware.motor`) and
clamps every parameter it applies (`clamp_params`): defence in depth, so a bad config, a
malformed checkpoint or a policy bug can never command more than the thesis allows
(*User Intent-Driven and Context-Aware Personalization for Assistive Exoskeletons*, ch. 3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from exorun.errors import DeviceFault
from exorun.types import Params

HARD_TORQUE_LIMIT_NM = 10.0  # assistance is capped at 10 N·m per side
SCALE_MAX_PCT = 30.0  # assistance scale: 0–30 % of the estimated biological moment
DELAY_MAX_S = 0.3  # assistance delay: 0–0.3 s behind the estimated moment
# Over-temperature cut-off: exorun's envelope for the AK80-9 (the firmware's own
# over-temperature error trips near the top of it; a cut-off above it would never act).
TEMPERATURE_CUTOFF_RANGE_C = (40.0, 100.0)
REPLY_TIMEOUT_RANGE_S = (1e-4, 0.1)  # how long the driver waits for a motor's reply
MIN_RATE_HZ = 10.0  # the slowest control loop the config accepts (ticks per second)
MAX_RATE_HZ = 5000.0  # the fastest
# The bounds Linux clamps a task's own scheduler slice to (sched_setattr, 6.12+): the loop's `slice_us`.
SLICE_MIN_US, SLICE_MAX_US = 100, 100_000
# Upper bounds of the loop's own timing limits (the lower bounds are > 0 or >= 0, below).
WATCHDOG_MAX_S = 1.0
FADE_MAX_S = 2.0
RAMP_MAX_S = 10.0


@dataclass(frozen=True)
class SafetyConfig:
    """The control loop's limits, refused at construction when outside the envelope."""

    torque_limit_nm: float = HARD_TORQUE_LIMIT_NM
    watchdog_s: float = 0.05  # no motor reply / IMU sample for this long → zero torque + fault
    fade_s: float = 0.05  # torque fades to zero over this on any stop
    ramp_s: float = 1.0  # parameter changes are ramped over this

    def __post_init__(self) -> None:
        # Checked here as well as in the config: a NaN limit compares false with everything
        # and once reached the codec as full negative torque.
        checks = {  # name: (value, may be zero, upper bound)
            "torque_limit_nm": (self.torque_limit_nm, False, HARD_TORQUE_LIMIT_NM),
            "watchdog_s": (self.watchdog_s, False, WATCHDOG_MAX_S),
            "fade_s": (self.fade_s, True, FADE_MAX_S),
            "ramp_s": (self.ramp_s, True, RAMP_MAX_S),
        }
        for name, (value, zero_ok, hi) in checks.items():
            if not (math.isfinite(value) and (value >= 0.0 if zero_ok else value > 0.0) and value <= hi):
                raise DeviceFault(
                    f"safety.{name} = {value!r} refused by the device: it must be finite, "
                    f"{'>= 0' if zero_ok else '> 0'} and <= {hi}"
                )


def check_envelope(scale_max_pct: float, delay_max_s: float) -> None:
    """A device's parameter envelope must lie inside the hard one (refused, never trimmed)."""
    if not (math.isfinite(scale_max_pct) and 0.0 < scale_max_pct <= SCALE_MAX_PCT):
        raise DeviceFault(f"scale_max_pct = {scale_max_pct!r} refused by the device: not in (0, {SCALE_MAX_PCT}]")
    if not (math.isfinite(delay_max_s) and 0.0 < delay_max_s <= DELAY_MAX_S):
        raise DeviceFault(f"delay_max_s = {delay_max_s!r} refused by the device: not in (0, {DELAY_MAX_S}]")


def clamp_params(params: Params, scale_max_pct: float = SCALE_MAX_PCT, delay_max_s: float = DELAY_MAX_S) -> Params:
    """Parameters inside the envelope; a non-finite value is refused, never clamped (NaN
    compares false with everything, so min/max would pass it through or hide it). Rounded to
    the resolution records keep (`Params.to_dict`): what is applied is exactly what is
    recorded, so a session resumed from its records continues with the very same values."""
    if not (math.isfinite(params.scale_pct) and math.isfinite(params.delay_s)):
        raise DeviceFault(f"refusing non-finite parameters {params}; assistance left unchanged")
    scale_max_pct, delay_max_s = min(scale_max_pct, SCALE_MAX_PCT), min(delay_max_s, DELAY_MAX_S)
    return Params(
        scale_pct=min(scale_max_pct, max(0.0, round(params.scale_pct, 6))),  # rounded first: never past a limit
        delay_s=min(delay_max_s, max(0.0, round(params.delay_s, 6))),
    )
