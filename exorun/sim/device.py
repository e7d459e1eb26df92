"""`hardware=sim`: a decision-level exoskeleton (no control loop) for fast simulation.

It clamps parameters to the safe envelope exactly like the real device's safety layer
and reads the pelvis IMU off the simulated body.
"""

from __future__ import annotations

from typing import Any

from exorun.errors import DeviceFault
from exorun.safety import check_envelope, clamp_params
from exorun.sim.world import SimWorld
from exorun.types import ImuWindow, Params


class SimExo:
    def __init__(self, world: SimWorld, imu_rate_hz: float, scale_max_pct: float, delay_max_s: float):
        check_envelope(scale_max_pct, delay_max_s)  # refused at construction, like the real device
        self.world = world
        self.imu_rate_hz = imu_rate_hz
        self.scale_max_pct = scale_max_pct
        self.delay_max_s = delay_max_s
        self.params = Params(0.0, 0.0)
        self.enabled = False

    def __enter__(self) -> SimExo:
        self.enabled = True
        return self

    def __exit__(self, *exc: object) -> None:
        # Zero assistance on any exit, error or not.
        self.params = Params(0.0, self.params.delay_s)
        self.enabled = False

    def apply(self, params: Params) -> Params:
        self.params = clamp_params(params, self.scale_max_pct, self.delay_max_s)
        return self.params

    def walk(self, duration_s: float, label: str) -> None:
        """Decision-level: walking takes no simulated work here."""

    def stats(self) -> dict[str, Any]:
        return {}

    def read_pelvis_imu(self, duration_s: float, label: str) -> ImuWindow:
        return self.world.pelvis_imu(duration_s, self.imu_rate_hz, label)

    def state(self) -> dict[str, Any]:
        return {"kind": "sim", "enabled": self.enabled, **self.params.to_dict()}

    def checkpoint(self) -> dict[str, Any]:
        """All a resumed session needs: the simulated IMU is keyed by label, not by time."""
        return {"params": self.params.to_dict()}

    def restore(self, saved: dict[str, Any]) -> None:
        params = Params.from_dict(saved["params"])
        if clamp_params(params, self.scale_max_pct, self.delay_max_s) != params:  # refuse, never clamp silently
            raise DeviceFault(f"refusing to restore parameters {params} outside the device's envelope")
        self.params = params
