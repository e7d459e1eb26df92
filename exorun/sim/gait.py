"""Synthetic gait per task (labelled synthetic): hip angles, thigh and pelvis IMU signals in
SI units (m/s², rad/s), and a biological hip-moment profile, for both legs.

The controller's 14 inputs per side are, in order: thigh acc x,y,z (m/s²), thigh gyro
x,y,z (rad/s), pelvis acc x,y,z, pelvis gyro x,y,z, hip angle (rad), hip velocity (rad/s).
Sagittal motion is about the gyro z axis. The left leg's sensors are mounted mirrored,
so their lateral axes (acc y, gyro x and y) have the opposite sign; the controller mirrors
them back (`exorun.control.tcn.MIRROR_SIGNS`). Pelvis pitch = task lean + the wearer's resting
tilt, so calibration through the IMU stream sees what a real one would.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exorun.control.tcn import MIRROR_SIGNS
from exorun.types import keyed_rng

G = 9.80665
N_INPUTS = 14


@dataclass(frozen=True)
class TaskGait:
    stride_hz: float
    hip_offset_rad: float  # mean hip flexion
    hip_amp_rad: float
    moment_nm_per_kg: float  # peak biological hip moment
    moment_phase: float  # phase shift of the moment profile
    pelvis_lean_deg: float  # default extra lean (overridden by the participant's body)


TASKS: dict[str, TaskGait] = {
    "level_ground_walking": TaskGait(0.95, 0.12, 0.38, 0.9, 0.00, 0.0),
    "ramp_ascent": TaskGait(0.90, 0.25, 0.45, 1.2, 0.05, 5.5),
    "ramp_descent": TaskGait(0.92, 0.05, 0.33, 0.8, -0.05, -4.5),
    "stair_ascent": TaskGait(0.80, 0.55, 0.55, 1.4, 0.10, 8.5),
    "stair_descent": TaskGait(0.85, 0.20, 0.35, 0.9, -0.08, -5.5),
}


@dataclass(frozen=True)
class GaitChunk:
    """n samples; per-side arrays are (n,) or (n, 14); `pelvis_acc` is (n, 3)."""

    inputs: dict[str, np.ndarray]
    hip_angle: dict[str, np.ndarray]
    hip_velocity: dict[str, np.ndarray]
    tau_bio: dict[str, np.ndarray]
    pelvis_acc: np.ndarray


class GaitGenerator:
    """Continuous synthetic walking on one task; `chunk(n)` returns the next n samples."""

    def __init__(
        self,
        task: str,
        rate_hz: float,
        seed: int,
        label: str = "",
        mass_kg: float = 70.0,
        resting_tilt_deg: float = 0.0,
        lean_deg: float | None = None,
        noise: float = 1.0,
    ):
        spec = TASKS[task]
        rng = keyed_rng(seed, "gait", task, label)
        self.spec = spec
        self.rate_hz = rate_hz
        self.mass_kg = mass_kg
        self.stride_hz = spec.stride_hz * (1 + 0.05 * rng.standard_normal())
        self.phase0 = rng.uniform(0, 1)
        self.lean_deg = spec.pelvis_lean_deg if lean_deg is None else lean_deg
        self.tilt_deg = resting_tilt_deg
        self.noise = noise
        self.rng = rng
        self.t_index = 0

    def chunk(self, n: int) -> GaitChunk:
        t = (self.t_index + np.arange(n)) / self.rate_hz
        self.t_index += n
        s = self.spec
        w = 2 * np.pi * self.stride_hz
        out_inputs, angle, vel, tau = {}, {}, {}, {}
        pitch = np.radians(self.tilt_deg + self.lean_deg + 1.5 * np.sin(2 * w * t))
        pitch_rate = np.radians(1.5) * 2 * w * np.cos(2 * w * t)
        fwd = 0.8 * np.sin(2 * w * t)
        pelvis_acc = np.stack([-G * np.cos(pitch), 0.3 * np.sin(w * t), G * np.sin(pitch) + fwd], axis=1)
        pelvis_gyro = np.stack([0.05 * np.sin(w * t), 0.03 * np.cos(w * t), pitch_rate], axis=1)
        for side, shift in (("right", 0.0), ("left", 0.5)):
            phi = w * t + 2 * np.pi * (self.phase0 + shift)
            th = s.hip_offset_rad + s.hip_amp_rad * np.sin(phi) + 0.06 * np.sin(2 * phi + 0.7)
            thd = w * (s.hip_amp_rad * np.cos(phi) + 0.12 * np.cos(2 * phi + 0.7))
            thdd = -(w**2) * (s.hip_amp_rad * np.sin(phi) + 0.24 * np.sin(2 * phi + 0.7))
            # Biological hip moment: extension early in stance, flexion push-off late (N·m).
            psi = phi + 2 * np.pi * s.moment_phase
            moment = self.mass_kg * s.moment_nm_per_kg * (0.8 * np.cos(psi) + 0.35 * np.sin(2 * psi + 0.4))
            r = 0.25  # IMU 25 cm down the thigh
            thigh_acc = np.stack(
                [
                    -G * np.cos(th) - r * thd**2,
                    0.2 * np.sin(phi),
                    G * np.sin(th) + r * thdd,
                ],
                axis=1,
            )
            thigh_gyro = np.stack([0.1 * np.sin(phi), 0.05 * np.cos(phi), thd], axis=1)
            x = np.concatenate([thigh_acc, thigh_gyro, pelvis_acc, pelvis_gyro, th[:, None], thd[:, None]], axis=1)
            x = x + self.noise * self.rng.normal(0, 1, x.shape) * np.array(
                [0.15] * 3 + [0.02] * 3 + [0.15] * 3 + [0.02] * 3 + [0.002, 0.02]
            )
            if side == "left":
                x = x * MIRROR_SIGNS  # mirrored mounting: the controller mirrors back
            out_inputs[side], angle[side], vel[side], tau[side] = x, th, thd, moment
        return GaitChunk(out_inputs, angle, vel, tau, pelvis_acc)
