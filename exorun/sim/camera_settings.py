"""`camera=sim`'s settings (see `exorun.settings`): the simulator's camera, so they
live in the simulation layer with it, and the system under test's frame sources
(`exorun.perception.camera`) never import the simulator."""

from __future__ import annotations

from dataclasses import dataclass

from exorun.perception.camera import CameraSettings
from exorun.settings import Wiring, integer
from exorun.sim.camera import SimCamera


@dataclass(frozen=True, kw_only=True)
class SimCameraSettings(CameraSettings):
    """`camera=sim`: a synthetic egocentric frame of the simulated scene."""

    KIND = "sim"
    NEEDS_WORLD = True

    size: int = integer(16, 1024)  # pixels per side

    def build(self, wiring: Wiring) -> SimCamera:
        if wiring.world is None:
            raise ValueError("camera=sim renders the simulated world: pass it as Wiring.world")
        return SimCamera(wiring.world, self.size)
