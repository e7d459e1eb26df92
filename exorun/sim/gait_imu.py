"""The controller's inputs read off the simulated participant's synthetic gait, and the hip
angle the simulated motors move with."""

from __future__ import annotations

import numpy as np

from exorun.sim.gait import GaitChunk, GaitGenerator
from exorun.sim.world import SimWorld


class GaitImuReader:
    """The simulated participant's gait on the current task of the simulated world."""

    CHUNK = 200

    def __init__(self, world: SimWorld, rate_hz: float, mass_kg: float = 70.0):
        self.world = world
        self.rate_hz = rate_hz
        self.mass_kg = mass_kg
        self._task: str | None = None
        self._gen: GaitGenerator | None = None
        self._chunk: GaitChunk | None = None
        self._rows: tuple[list, list, list] = ([], [], [])  # the chunk, per sample (below)
        self._hips: list[tuple[float, float, float, float]] = []
        self._i = 0
        self._visit = 0
        self._last = (0.0, 0.0, 0.0, 0.0)  # hip angle, velocity (right, left) at the last sample
        self.silent = False  # fault injection: the IMU stops delivering samples

    def _ensure(self) -> None:
        task = self.world.scene.task
        if task != self._task or self._gen is None:
            self._task = task
            self._visit += 1
            body = self.world.body
            self._gen = GaitGenerator(
                task,
                self.rate_hz,
                self.world.seed,
                f"{task}/{self._visit}",
                self.mass_kg,
                body.resting_tilt_deg,
                body.task_lean_deg.get(task, 0.0),
            )
            self._chunk, self._i = None, 0
        if self._chunk is None or self._i >= self.CHUNK:
            c = self._chunk = self._gen.chunk(self.CHUNK)
            self._i = 0
            # Split once per chunk, not once per tick: the rows (views, as indexing gives) and the
            # hip angles and velocities as Python floats (the same doubles, cheaper arithmetic).
            self._rows = (list(c.inputs["right"]), list(c.inputs["left"]), list(c.pelvis_acc))
            self._hips = list(
                zip(
                    c.hip_angle["right"].tolist(),
                    c.hip_angle["left"].tolist(),
                    c.hip_velocity["right"].tolist(),
                    c.hip_velocity["left"].tolist(),
                    strict=True,
                )
            )

    def read(self, now_s: float) -> tuple[np.ndarray, np.ndarray, float | None, np.ndarray]:
        self._ensure()
        i = self._i
        self._i += 1
        self._last = self._hips[i]
        if self.silent:
            return np.zeros(14), np.zeros(14), None, np.zeros(3)
        right, left, pelvis = self._rows
        return right[i], left[i], now_s, pelvis[i]

    def hip(self) -> tuple[np.ndarray, np.ndarray]:
        ar, al, vr, vl = self._last
        return np.array([ar, al]), np.array([vr, vl])

    def hip_sample(self) -> tuple[float, float, float, float]:
        """The last sample's hip (angle right, angle left, velocity right, velocity left), as floats."""
        return self._last
