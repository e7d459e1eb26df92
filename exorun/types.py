"""Small value types shared by every layer."""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # numpy only for the annotations here: the config checks that import this need no numpy
    import numpy as np
    from numpy.typing import NDArray


@dataclass(frozen=True)
class Params:
    """The two personalization parameters of the biotorque controller (thesis §3.5)."""

    scale_pct: float
    delay_s: float

    def to_dict(self) -> dict[str, float]:
        return {"scale_pct": round(float(self.scale_pct), 6), "delay_s": round(float(self.delay_s), 6)}

    @classmethod
    def from_dict(cls, d: dict) -> Params:
        return cls(scale_pct=float(d["scale_pct"]), delay_s=float(d["delay_s"]))


@dataclass(frozen=True)
class ImuWindow:
    """Pelvis accelerometer samples, shape (n, 3) in m/s² (x down the trunk, z forward)."""

    acc_mps2: NDArray[np.float64]
    rate_hz: float


@dataclass(frozen=True)
class Frame:
    """One egocentric RGB frame, (h, w, 3) uint8."""

    rgb: NDArray[np.uint8]
    source: str = "unknown"


def keyed_rng(seed: int, *keys: object) -> np.random.Generator:
    """A generator that depends only on `seed` and `keys`, so a resumed run draws the same
    numbers at the same protocol position as an uninterrupted one."""
    import numpy as np

    words = [int(seed) & 0xFFFFFFFF] + [zlib.crc32(str(k).encode()) for k in keys]
    return np.random.default_rng(np.random.SeedSequence(words))
