"""The simulated participant's egocentric camera: renders the simulated scene (synthetic)."""

from __future__ import annotations

from exorun.sim.render import render_scene
from exorun.sim.world import SimWorld
from exorun.types import Frame


class SimCamera:
    """Renders what the simulated participant would see (a synthetic frame)."""

    def __init__(self, world: SimWorld, size: int = 96):
        self.world = world
        self.size = size

    def capture(self, label: str, task: str | None = None) -> Frame:
        s = self.world.scene
        return render_scene(s.task, s.environment, self.world.seed, label, self.size)
