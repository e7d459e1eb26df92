"""Where the controller's inputs come from: per tick, 14 values per side and the pelvis
accelerometer. A lab's IMU/encoder board plugs in its own reader (`hardware.imu._target_`); the
mock rig's is the simulated wearer's gait (`exorun.sim.gait_imu.GaitImuReader`). The device only
ever calls `read`."""

from __future__ import annotations

from typing import Protocol

import numpy as np


class ImuReader(Protocol):
    def read(self, now_s: float) -> tuple[np.ndarray, np.ndarray, float | None, np.ndarray]:
        """(inputs_right (14,), inputs_left (14,), sample time or None if no new sample, pelvis acc (3,))."""
