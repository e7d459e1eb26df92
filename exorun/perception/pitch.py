"""Pelvis pitch from the pelvis IMU and the per-participant calibration (thesis §3.6.5)."""

from __future__ import annotations

import math

import numpy as np

from exorun.types import ImuWindow


def pitch_deg(acc_mps2: np.ndarray) -> np.ndarray:
    """Per-sample pelvis pitch, atan2(a_z, −a_x), in degrees (positive = forward lean)."""
    acc = np.asarray(acc_mps2, dtype=np.float64).reshape(-1, 3)
    return np.degrees(np.arctan2(acc[:, 2], -acc[:, 0]))


def mean_pitch_deg(window: ImuWindow) -> float:
    """Average pitch over a window; averaging per sample follows the thesis's calibration."""
    if len(window.acc_mps2) == 0:
        raise ValueError("empty IMU window")
    return float(np.mean(pitch_deg(window.acc_mps2)))


def calibrate_baseline_deg(window: ImuWindow, min_duration_s: float = 5.0) -> float:
    """Baseline pitch from level-ground walking; refuses windows too short to average gait."""
    duration_s = len(window.acc_mps2) / window.rate_hz
    if duration_s + 1e-9 < min_duration_s:
        raise ValueError(f"calibration needs at least {min_duration_s:.0f} s of walking, got {duration_s:.1f} s")
    baseline = mean_pitch_deg(window)
    if not math.isfinite(baseline):
        raise ValueError("calibration produced a non-finite pitch")
    return baseline
