"""Discrete arms over a parameter's safe range and the direction mask F3 applies to them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

MASK_MODES = ("inclusive", "strict", "off")


@dataclass(frozen=True)
class ArmGrid:
    """`n` evenly spaced values over [lo, hi] (both ends are arms)."""

    lo: float
    hi: float
    n: int

    @property
    def values(self) -> NDArray[np.float64]:
        return np.linspace(self.lo, self.hi, self.n)

    def nearest(self, value: float) -> int:
        return int(np.argmin(np.abs(self.values - value)))

    def direction_mask(self, direction: str, current: float, mode: str = "inclusive") -> NDArray:
        """Arms allowed by the spoken direction (thesis §3.6.8: a selection constraint only).

        `inclusive` keeps arms at or beyond the current value, `strict` only those beyond it;
        when nothing is left (already at the range end), the arm nearest the current value
        is the only one allowed, so a request never pushes a parameter out of range.
        """
        values = self.values
        if mode == "off" or direction == "none":
            return np.ones(self.n, dtype=bool)
        eps = 1e-9 * max(1.0, abs(self.hi - self.lo))
        if direction == "increase":
            mask = values > current + eps if mode == "strict" else values >= current - eps
        elif direction == "decrease":
            mask = values < current - eps if mode == "strict" else values <= current + eps
        else:
            raise ValueError(f"unknown direction {direction!r}")
        if not mask.any():
            mask = np.zeros(self.n, dtype=bool)
            mask[self.nearest(current)] = True
        return mask
