"""Audio sources behind one interface: WAV files (a file, or a folder replayed in name
order) and a microphone through `sounddevice` (push-to-talk or fixed-length capture).

`sounddevice` needs PortAudio (Debian: libportaudio2) and a microphone, so it is imported
only when a microphone source is built. The Aria glasses' seven-channel microphone array
plugs in as another `AudioSource`: wrap the Aria client SDK's audio callback (an optional
dependency imported inside the class), mix or beamform to mono, and return `Audio`.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Protocol

import numpy as np

from exorun.errors import ConfigError
from exorun.perception.audio import Audio, read_wav


class AudioSource(Protocol):
    def capture(self) -> Audio: ...


class WavSource:
    def __init__(self, path: str | Path):
        p = Path(path)
        self.files = sorted(p.glob("*.wav")) if p.is_dir() else [p]
        if not self.files or not all(f.is_file() for f in self.files):
            raise ConfigError(f"`asr.source.path` = {path}: no WAV files there.")
        self.i = 0

    def capture(self) -> Audio:
        f = self.files[self.i % len(self.files)]
        self.i += 1
        return read_wav(f)


class MicrophoneSource:
    def __init__(
        self,
        rate_hz: int = 16000,
        mode: str = "push_to_talk",
        seconds: float = 4.0,
        wait_key: Callable[[str], str] = input,
    ):
        try:
            import sounddevice
        except (ImportError, OSError) as exc:
            raise ConfigError(
                f"the microphone needs sounddevice and PortAudio ({exc}): pip install sounddevice; "
                "apt-get install -y libportaudio2 — or use asr.source.kind=wav"
            ) from None
        if mode not in ("push_to_talk", "fixed"):
            raise ConfigError(f"`asr.source.mode` = {mode!r}; choose push_to_talk or fixed.")
        self.sd = sounddevice
        self.rate_hz, self.mode, self.seconds, self.wait_key = rate_hz, mode, seconds, wait_key

    def capture(self) -> Audio:
        if self.mode == "fixed":
            data = self.sd.rec(int(self.seconds * self.rate_hz), samplerate=self.rate_hz, channels=1, dtype="float32")
            self.sd.wait()
            return Audio(data[:, 0].copy(), self.rate_hz)
        chunks: list[np.ndarray] = []
        with self.sd.InputStream(
            samplerate=self.rate_hz,
            channels=1,
            dtype="float32",
            callback=lambda indata, *_: chunks.append(indata[:, 0].copy()),
        ):
            self.wait_key("recording… press Enter to stop ")
        return Audio(np.concatenate(chunks) if chunks else np.zeros(0, np.float32), self.rate_hz)
