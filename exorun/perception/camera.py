"""Frame sources. Issue 2 ships the simulator's camera; file/directory/Aria sources plug in here."""

from __future__ import annotations

from typing import Protocol

from exorun.participants.world import SimWorld
from exorun.perception.render import render_scene
from exorun.types import Frame


class FrameSource(Protocol):
    def capture(self, label: str) -> Frame | None: ...


class SimCamera:
    """Renders what the simulated participant would see (a synthetic frame)."""

    def __init__(self, world: SimWorld, size: int = 96):
        self.world = world
        self.size = size

    def capture(self, label: str) -> Frame:
        s = self.world.scene
        return render_scene(s.task, s.environment, self.world.seed, label, self.size)


class NoCamera:
    def capture(self, label: str) -> None:
        return None
