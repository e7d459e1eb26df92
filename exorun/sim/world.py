"""The simulated physical world: where the participant walks and how their trunk tilts.

Only the simulated device (IMU) and simulated camera read it, the way a real IMU and
camera read a real body and scene. The system under test never sees it. On `hardware=mock` it
also carries the assistance the wearer's body receives (`felt`, `exorun.sim.felt`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from exorun.types import ImuWindow, keyed_rng

if TYPE_CHECKING:
    from exorun.sim.felt import FeltBoard

GRAVITY_MPS2 = 9.80665


@dataclass(frozen=True)
class Body:
    """A participant's trunk: resting tilt plus a lean per task (degrees, + = forward)."""

    resting_tilt_deg: float
    task_lean_deg: dict[str, float]
    sway_deg: float = 1.5  # pitch oscillation at step frequency
    step_hz: float = 0.9
    acc_noise_mps2: float = 0.25
    forward_acc_mps2: float = 0.8  # fore-aft gait acceleration amplitude


@dataclass
class Scene:
    task: str = "level_ground_walking"
    environment: str = "indoor"


@dataclass
class SimWorld:
    body: Body
    seed: int
    scene: Scene = field(default_factory=Scene)
    # The torque the simulated motors deliver to the body, as the wearer feels it: written by the
    # mock rig (in the loop process: this world's pickled copy shares the board), read by the
    # simulated participant. None where nothing measures it (`hardware=sim`).
    felt: FeltBoard | None = None

    def enter(self, task: str, environment: str) -> None:
        self.scene = Scene(task=task, environment=environment)

    def pelvis_imu(self, duration_s: float, rate_hz: float, label: str) -> ImuWindow:
        """Accelerometer samples of walking the current task for `duration_s`."""
        rng = keyed_rng(self.seed, "imu", label)
        n = max(1, round(duration_s * rate_hz))
        t = np.arange(n) / rate_hz
        phase = rng.uniform(0, 2 * np.pi)
        lean = self.body.resting_tilt_deg + self.body.task_lean_deg.get(self.scene.task, 0.0)
        theta = np.radians(lean + self.body.sway_deg * np.sin(2 * np.pi * self.body.step_hz * t + phase))
        fwd = self.body.forward_acc_mps2 * np.sin(4 * np.pi * self.body.step_hz * t + phase)
        acc = np.empty((n, 3))
        # Specific force of gravity in a frame with x down the trunk and z forward.
        acc[:, 0] = -GRAVITY_MPS2 * np.cos(theta)
        acc[:, 1] = 0.0
        acc[:, 2] = GRAVITY_MPS2 * np.sin(theta) + fwd
        acc += rng.normal(0.0, self.body.acc_noise_mps2, size=acc.shape)
        return ImuWindow(acc_mps2=acc, rate_hz=rate_hz)
