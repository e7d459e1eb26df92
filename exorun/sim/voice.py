"""The simulated participant's voice: Debian's `espeak-ng` synthesises each utterance to a
WAV, which then goes through the real ASR — so recognition errors reach the interpreter
as they would in a study."""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from exorun.errors import ConfigError
from exorun.perception.audio import Audio, read_wav
from exorun.settings import Settings, Wiring, integer, number, text


class EspeakVoice:
    def __init__(
        self,
        *,
        voice: str = "en-us",
        speed_wpm: int = 160,
        pitch: int = 50,
        noise_dbfs: float | None = -45.0,
        seed: int = 0,
    ):
        self.exe = shutil.which("espeak-ng")
        if self.exe is None:
            raise ConfigError(
                "participant.voice=espeak needs Debian's espeak-ng: apt-get install -y espeak-ng "
                "(scripts/test.sh installs it for the tests)."
            )
        self.voice, self.speed_wpm, self.pitch, self.noise_dbfs = voice, speed_wpm, pitch, noise_dbfs
        self.rng = np.random.default_rng(seed)

    def synthesize(self, text: str) -> Audio:
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "u.wav"
            subprocess.run(
                [
                    self.exe,
                    "-v",
                    self.voice,
                    "-s",
                    str(self.speed_wpm),
                    "-p",
                    str(self.pitch),
                    "-w",
                    str(out),
                    "--",
                    text,
                ],
                check=True,
                capture_output=True,
                timeout=30,
            )
            audio = read_wav(out)
        if self.noise_dbfs is not None:  # a little room noise, as a microphone would hear
            noise = self.rng.normal(0, 10 ** (self.noise_dbfs / 20), audio.samples.shape).astype(np.float32)
            audio = Audio(audio.samples + noise, audio.rate_hz)
        return audio


@dataclass(frozen=True, kw_only=True)
class EspeakSettings(Settings):
    """`participant.espeak`: the voice of a simulated participant with `participant.voice=espeak`."""

    SECTION = "participant.espeak"

    voice: str = text()  # an espeak-ng voice name
    speed_wpm: int = integer(80, 450)
    pitch: int = integer(0, 99)
    noise_dbfs: float | None = number(-120.0, 0.0, nullable=True)  # room noise added; null: none

    def build(self, wiring: Wiring) -> EspeakVoice:
        return EspeakVoice(
            voice=self.voice, speed_wpm=self.speed_wpm, pitch=self.pitch, noise_dbfs=self.noise_dbfs, seed=wiring.seed
        )
