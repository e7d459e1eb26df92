"""Frames to the bytes a VLM server receives: downscaled, JPEG, base64."""

from __future__ import annotations

import base64
import io

from PIL import Image

from exorun.types import Frame


def encode_jpeg(frame: Frame, max_side: int = 448, quality: int = 85) -> bytes:
    """JPEG of the frame with its longer side at most `max_side` pixels (aspect kept)."""
    img = Image.fromarray(frame.rgb)
    w, h = img.size
    factor = max(w, h) / max_side
    if factor > 1.0:
        # An integer box reduction of the full frame is ~5x cheaper than a fractional filter
        # over it; the small remainder is then area-averaged (BOX) to the exact size.
        k = int(factor)
        if k >= 2:
            img = img.reduce(k)
        target = (max(1, round(w / factor)), max(1, round(h / factor)))
        if img.size != target:
            img = img.resize(target, Image.BOX)
    buf = io.BytesIO()
    img.save(buf, format="JPEG", quality=quality)
    return buf.getvalue()


def jpeg_base64(frame: Frame, max_side: int = 448, quality: int = 85) -> str:
    return base64.b64encode(encode_jpeg(frame, max_side, quality)).decode("ascii")
