"""Audio as exorun handles it: mono float32 samples in [-1, 1] at a known rate; WAV in and
out (16-bit PCM, the standard library's `wave`), resampling, levels."""

from __future__ import annotations

import wave
from dataclasses import dataclass
from pathlib import Path

import numpy as np

WHISPER_RATE_HZ = 16_000


@dataclass(frozen=True)
class Audio:
    samples: np.ndarray  # (n,) float32
    rate_hz: int

    @property
    def duration_s(self) -> float:
        return len(self.samples) / self.rate_hz

    def rms_dbfs(self) -> float:
        if len(self.samples) == 0:
            return -120.0
        rms = float(np.sqrt(np.mean(np.square(self.samples, dtype=np.float64))))
        return 20 * np.log10(max(rms, 1e-6))


def read_wav(path: str | Path) -> Audio:
    with wave.open(str(path), "rb") as w:
        rate, width, channels = w.getframerate(), w.getsampwidth(), w.getnchannels()
        raw = w.readframes(w.getnframes())
    if width != 2:
        raise ValueError(f"{path}: only 16-bit PCM WAV is supported (got {8 * width}-bit)")
    data = np.frombuffer(raw, dtype="<i2").astype(np.float32) / 32768.0
    if channels > 1:
        data = data.reshape(-1, channels).mean(axis=1)
    return Audio(data, rate)


def write_wav(path: str | Path, audio: Audio) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    pcm = (np.clip(audio.samples, -1.0, 1.0) * 32767).astype("<i2")
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(int(audio.rate_hz))
        w.writeframes(pcm.tobytes())
    return path


def resample(audio: Audio, rate_hz: int = WHISPER_RATE_HZ) -> Audio:
    """Band-limited resampling (polyphase) to `rate_hz`."""
    if audio.rate_hz == rate_hz:
        return audio
    from math import gcd

    from scipy.signal import resample_poly

    g = gcd(int(audio.rate_hz), int(rate_hz))
    out = resample_poly(audio.samples, rate_hz // g, int(audio.rate_hz) // g).astype(np.float32)
    return Audio(out, rate_hz)


def active_level_dbfs(audio: Audio, frame_s: float = 0.02, floor_db: float = 30.0) -> float:
    """The level of the speech itself: the RMS over the 20 ms frames within `floor_db` of the
    loudest one, so pauses and leading silence do not lower it (as ITU-T P.56's active level)."""
    n = max(1, round(frame_s * audio.rate_hz))
    frames = audio.samples[: len(audio.samples) // n * n].reshape(-1, n).astype(np.float64)
    if frames.size == 0:
        return audio.rms_dbfs()
    power = np.mean(np.square(frames), axis=1)
    loud = power >= power.max() * 10 ** (-floor_db / 10)
    return 10 * float(np.log10(max(float(np.mean(power[loud])), 1e-12)))
