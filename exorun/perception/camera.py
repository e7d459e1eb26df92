"""Frame sources behind one interface: an image file, a directory of recorded frames
replayed in order (optionally one folder per task), no camera. The simulator's camera is
`exorun.sim.camera.SimCamera`.

A live Project Aria stream plugs in as another `FrameSource`: wrap the Aria client SDK's
RGB-camera callback (`projectaria_tools` / `aria.sdk`, an optional dependency, imported
lazily inside the class) so `capture()` returns the newest frame, rectified if wanted,
as an (h, w, 3) uint8 array. Give it a settings class like those below and a
`conf/camera/<name>.yaml` whose `_target_` names it; nothing else changes.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from exorun.errors import ConfigError
from exorun.settings import Option, Wiring, boolean, file_path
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


@dataclass(frozen=True, kw_only=True)
class CameraSettings(Option):
    """The `camera` group's options; `camera=sim` is `exorun.sim.camera_settings.SimCameraSettings`
    (the simulator's, so that nothing here imports it)."""

    SECTION = "camera"
    NEEDS_WORLD = False  # renders the simulated world (the factory then builds one)


@dataclass(frozen=True, kw_only=True)
class ImageFileSettings(CameraSettings):
    """`camera=file`: one image for every capture."""

    KIND = "file"

    path: str = file_path("/path/to/frame.jpg")

    def check(self) -> None:
        if not Path(self.path).is_file():
            raise ConfigError(f"`camera.path` = {self.path} is not an image file.")

    def build(self, wiring: Wiring) -> ImageFileSource:
        return ImageFileSource(self.path)


@dataclass(frozen=True, kw_only=True)
class DirectorySettings(CameraSettings):
    """`camera=directory`: recorded frames replayed in name order."""

    KIND = "directory"

    path: str = file_path("/path/to/frames")
    by_task: bool = boolean()  # frames in <path>/<task>/

    def check(self) -> None:
        if not Path(self.path).is_dir():
            raise ConfigError(f"`camera.path` = {self.path} is not a directory of frames.")

    def build(self, wiring: Wiring) -> DirectorySource:
        return DirectorySource(self.path, by_task=self.by_task)


@dataclass(frozen=True, kw_only=True)
class NoCameraSettings(CameraSettings):
    """`camera=none`: the interpreter relies on the transcript and the IMU."""

    KIND = "none"

    def build(self, wiring: Wiring) -> NoCamera:
        return NoCamera()
