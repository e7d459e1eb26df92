"""The assistance law (pure pieces): torque = clip(scale × τ_bio(t − delay), ±limit) per side,
the delay from a history buffer, parameter changes ramped smoothly."""

from __future__ import annotations

import numpy as np

from exorun.safety import HARD_TORQUE_LIMIT_NM, SCALE_MAX_PCT


def assist_torque(
    tau_bio_delayed_nm: np.ndarray, scale_pct: float, limit_nm: float = HARD_TORQUE_LIMIT_NM
) -> np.ndarray:
    """Assistance for each side from the delayed biological moment; never beyond ±limit."""
    limit = min(abs(limit_nm), HARD_TORQUE_LIMIT_NM)
    scale = min(SCALE_MAX_PCT, max(0.0, scale_pct)) / 100.0
    # = clip(scale · nan_to_num(τ, nan=posinf=neginf=0), ±limit), in three plain ufuncs: both
    # numpy helpers cost more in Python-level argument handling than the arithmetic itself.
    tau = np.asarray(tau_bio_delayed_nm)
    out = np.multiply(scale, np.where(np.isfinite(tau), tau, 0.0))
    np.maximum(out, -limit, out=out)
    return np.minimum(out, limit, out=out)


class DelayLine:
    """τ_bio history per side; `read(delay_s)` returns the sample delay_s ago (linear interp)."""

    def __init__(self, max_delay_s: float, rate_hz: float, channels: int = 2):
        self.rate_hz = rate_hz
        self.n = int(np.ceil(max_delay_s * rate_hz)) + 2
        self.buf = np.zeros((self.n, channels))
        self.pos = -1

    def push(self, x: np.ndarray) -> None:
        self.pos = (self.pos + 1) % self.n
        self.buf[self.pos] = x

    def read(self, delay_s: float) -> np.ndarray:
        lag = min(max(0.0, delay_s) * self.rate_hz, self.n - 2)
        i = int(lag)
        frac = lag - i
        a = self.buf[(self.pos - i) % self.n]
        b = self.buf[(self.pos - i - 1) % self.n]
        return (1 - frac) * a + frac * b


class ParamRamp:
    """Moves (scale, delay) linearly from the old to a new target over `ramp_s`."""

    def __init__(self, scale_pct: float, delay_s: float, ramp_s: float):
        self.ramp_s = max(0.0, ramp_s)
        self.start = np.array([scale_pct, delay_s], dtype=float)
        self.target = self.start.copy()
        self.t0 = 0.0

    def set_target(self, scale_pct: float, delay_s: float, now_s: float) -> None:
        self.start = self.value(now_s)
        self.target = np.array([scale_pct, delay_s], dtype=float)
        self.t0 = now_s

    def value(self, now_s: float) -> np.ndarray:
        if self.ramp_s == 0:
            return self.target.copy()
        a = min(1.0, max(0.0, (now_s - self.t0) / self.ramp_s))
        return self.start + a * (self.target - self.start)

    def settled(self, now_s: float) -> bool:
        return now_s - self.t0 >= self.ramp_s
