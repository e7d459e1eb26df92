"""Frame sources behind one interface: an image file, a directory of recorded frames
replayed in order (optionally one folder per task), no camera. The simulator's camera is
`exorun.sim.camera.SimCamera`.

A live Project Aria stream plugs in as another `FrameSource`: wrap the Aria client SDK's
RGB-camera callback (`projectaria_tools` / `aria.sdk`, an optional dependency, imported
lazily inside the class) so `capture()` returns the newest frame, rectified if wanted,
as an (h, w, 3) uint8 array. Register it in `exorun.app.factory` under a new
`camera.kind`; nothing else changes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import numpy as np

from exorun.errors import ConfigError
from exorun.types import Frame

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png")


class FrameSource(Protocol):
    def capture(self, label: str, task: str | None = None) -> Frame | None: ...


def load_image(path: Path) -> Frame:
    from PIL import Image

    with Image.open(path) as img:
        return Frame(rgb=np.asarray(img.convert("RGB")), source=str(path))


class ImageFileSource:
    """The same image for every capture (a fixed scene)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.is_file():
            raise ConfigError(f"`camera.path` = {self.path} is not an image file.")
        self.frame = load_image(self.path)

    def capture(self, label: str, task: str | None = None) -> Frame:
        return self.frame


class DirectorySource:
    """Recorded frames replayed in name order; with `by_task`, from `<dir>/<task>/`."""

    def __init__(self, path: str | Path, by_task: bool = False):
        self.path = Path(path)
        if not self.path.is_dir():
            raise ConfigError(f"`camera.path` = {self.path} is not a directory of frames.")
        self.by_task = by_task
        self._cursor: dict[str, int] = {}

    def _files(self, task: str | None) -> list[Path]:
        folder = self.path / task if self.by_task and task else self.path
        return sorted(p for p in folder.glob("*") if p.suffix.lower() in IMAGE_SUFFIXES)

    def capture(self, label: str, task: str | None = None) -> Frame | None:
        files = self._files(task)
        if not files:
            return None  # the interpreter then relies on the IMU
        key = task or ""
        i = self._cursor.get(key, 0)
        self._cursor[key] = i + 1
        return load_image(files[i % len(files)])


class NoCamera:
    def capture(self, label: str, task: str | None = None) -> None:
        return None
