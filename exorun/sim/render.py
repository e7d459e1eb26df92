"""Synthetic egocentric frames of the simulated scene (labelled synthetic everywhere).

A frame is a small RGB picture: the upper band shows ceiling (indoor), sky (outdoor) or
both (transitional); the floor shows stairs as alternating tread/riser bands that get
wider towards the viewer, a ramp as a smooth floor with converging side rails, level
ground as a smooth floor. Ascent and descent look alike on purpose: the thesis found a
VLM cannot tell them apart from a frame either (Fig 3.3), which is why the IMU is used.
"""

from __future__ import annotations

import numpy as np

from exorun.types import Frame, keyed_rng

SKY = np.array([120, 170, 235], dtype=np.float64)
CEILING = np.array([150, 150, 150], dtype=np.float64)
FLOOR = np.array([110, 100, 90], dtype=np.float64)


def render_scene(task: str, environment: str, seed: int, label: str, size: int = 96) -> Frame:
    rng = keyed_rng(seed, "frame", label)
    h = w = size
    img = np.empty((h, w, 3))
    horizon = h // 3
    img[:horizon] = SKY if environment == "outdoor" else CEILING
    if environment == "transitional":
        img[:horizon, : w // 2] = SKY
    rows = np.arange(h - horizon)[:, None, None] / (h - horizon)
    img[horizon:] = FLOOR * (0.7 + 0.3 * rows)
    if task.startswith("stair"):
        # Tread/riser bands in perspective: spacing grows towards the bottom of the image.
        y = horizon
        step = 3.0
        dark = False
        while y < h:
            y1 = min(h, round(y + step))
            if dark:
                img[y:y1] *= 0.55
            dark = not dark
            y = y1
            step *= 1.18
    elif task.startswith("ramp"):
        for r in range(horizon, h):
            frac = (r - horizon) / (h - horizon)
            half = int(4 + frac * (w // 2 - 6))
            for c in (w // 2 - half, w // 2 + half):
                if 0 <= c < w:
                    img[r, max(0, c - 1) : c + 1] = (40, 40, 40)
    img += rng.normal(0.0, 4.0, size=img.shape)
    return Frame(rgb=np.clip(img, 0, 255).astype(np.uint8), source="synthetic")
