"""The simulated participant's voice: Debian's `espeak-ng` synthesises each utterance to a
WAV, which then goes through the real ASR — so recognition errors reach the interpreter
as they would in a study.

A voice is one of espeak-ng's English accents (or a list the participant's accent is drawn
from), a speaking rate and a pitch (fixed, or a [min, max] range drawn per utterance), and room
noise at a signal-to-noise ratio relative to the speech's own active level. A participant's
accent is drawn by (seed, participant id), so two participants of one seed need not sound alike.
Every draw for an utterance comes from a generator keyed by (seed, participant id, accent, key,
words), where `key` is the utterance's label as the session names it (`…/R1` for a re-prompt,
`…/Q1` for an answer to a question asked back): the same words said again on a re-prompt sound
different, while an utterance in a session — a resumed one included — is heard as exactly the
same audio. The voices are synthetic: espeak-ng's formant synthesis, not recordings of people."""

from __future__ import annotations

import functools
import hashlib
import shutil
import subprocess
import tempfile
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Self

import numpy as np

from exorun.errors import ConfigError
from exorun.perception.audio import Audio, active_level_dbfs, read_wav
from exorun.settings import Settings, Wiring, check_integer, check_number, check_text, number, setting

# The accents the ablation and the speech tests cover (`espeak-ng --voices=en`).
ACCENTS = ("en-us", "en-gb", "en-gb-scotland", "en-gb-x-rp", "en-029", "en-us-nyc")
SPEED_WPM = (80, 450)  # espeak-ng's useful range of words per minute
PITCH = (0, 99)  # espeak-ng's pitch scale
ESPEAK_LEVEL_DBFS = -20.0  # espeak-ng's active speech level, measured (docs/speech.md)
SNR_DB = (-10.0, 80.0)  # below -10 dB nothing is intelligible; above 80 dB noise is irrelevant

Span = tuple[int, int]


def keyed_rng(*parts: object) -> np.random.Generator:
    """A generator that depends only on `parts`: not on call order, so a resumed session
    (a new voice object) draws the same audio for the same utterance."""
    digest = hashlib.sha256("\x1f".join(map(str, parts)).encode()).digest()
    return np.random.default_rng(int.from_bytes(digest[:8], "little"))


def pink_noise(n: int, rng: np.random.Generator) -> np.ndarray:
    """Unit-RMS 1/f noise: a stand-in for room noise (ventilation, treadmill, motors), which
    has most of its energy at low frequencies — white noise would mask consonants unrealistically."""
    spectrum = np.fft.rfft(rng.standard_normal(n))
    f = np.arange(len(spectrum), dtype=np.float64)
    spectrum /= np.sqrt(np.maximum(f, 1.0))
    noise = np.fft.irfft(spectrum, n)
    return (noise / max(float(np.sqrt(np.mean(noise**2))), 1e-12)).astype(np.float32)


def add_noise(audio: Audio, snr_db: float, rng: np.random.Generator) -> Audio:
    """Room noise `snr_db` below the speech's active level (its silences do not count)."""
    speech_rms = 10 ** (active_level_dbfs(audio) / 20)
    noise = pink_noise(len(audio.samples), rng) * np.float32(speech_rms * 10 ** (-snr_db / 20))
    return Audio(audio.samples + noise, audio.rate_hz)


def _span(value: int | Sequence[int]) -> Span:
    return (value, value) if isinstance(value, int) else (int(value[0]), int(value[1]))


@dataclass(frozen=True)
class Spoken:
    """How one utterance was said (simulation only)."""

    accent: str
    speed_wpm: int
    pitch: int
    snr_db: float | None


class EspeakVoice:
    def __init__(
        self,
        *,
        voice: str | Sequence[str] = "en-us",
        speed_wpm: int | Sequence[int] = 160,
        pitch: int | Sequence[int] = 50,
        snr_db: float | None = 30.0,
        pad_s: float = 0.0,
        seed: int = 0,
        speaker: str = "",
    ):
        """`speaker`: the participant id, part of every draw ("": the seed alone)."""
        self.exe = shutil.which("espeak-ng")
        if self.exe is None:
            raise ConfigError(
                "participant.voice=espeak needs Debian's espeak-ng: apt-get install -y espeak-ng "
                "(scripts/test.sh installs it for the tests)."
            )
        accents = (voice,) if isinstance(voice, str) else tuple(voice)
        self.speaker = speaker
        # A person has one accent: drawn once from the list, by the session's seed and who they are.
        self.voice = accents[int(keyed_rng(seed, *self._who(), "accent").integers(len(accents)))]
        self.speed_wpm, self.pitch = _span(speed_wpm), _span(pitch)
        self.snr_db, self.pad_s, self.seed = snr_db, pad_s, seed

    def _who(self) -> tuple[str, ...]:
        return (self.speaker,) if self.speaker else ()

    def spoken(self, text: str, key: str = "") -> tuple[Spoken, np.random.Generator]:
        """The rate, pitch and noise of `text`, and the generator its noise comes from. `key`
        (the utterance's label, `…/R1` for a re-prompt) lets the same words said again sound
        different, as a person's would, while staying the same on a resume."""
        rng = keyed_rng(self.seed, *self._who(), self.voice, *([key] if key else []), text)
        speed = int(rng.integers(self.speed_wpm[0], self.speed_wpm[1] + 1))
        pitch = int(rng.integers(self.pitch[0], self.pitch[1] + 1))
        return Spoken(self.voice, speed, pitch, self.snr_db), rng

    def synthesize(self, text: str, key: str = "") -> Audio:
        how, rng = self.spoken(text, key)
        audio = self._espeak(text, how)
        if self.pad_s > 0:  # the microphone is open a moment before and after the words
            pad = np.zeros(round(self.pad_s * audio.rate_hz), np.float32)
            audio = Audio(np.concatenate([pad, audio.samples, pad]), audio.rate_hz)
        if how.snr_db is not None:
            audio = add_noise(audio, how.snr_db, rng)
        return audio

    def _espeak(self, text: str, how: Spoken) -> Audio:
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "u.wav"
            args = ["-v", how.accent, "-s", str(how.speed_wpm), "-p", str(how.pitch), "-w", str(out)]
            subprocess.run([str(self.exe), *args, "--", text], check=True, capture_output=True, timeout=30)
            return read_wav(out)


# -- `participant.espeak` ----------------------------------------------------------------------------


def _espeak_rows(exe: str, listing: str) -> list[list[str]]:
    """The rows of `espeak-ng --voices[=variant]`; a broken espeak-ng is a ConfigError saying so."""
    try:
        out = subprocess.run([exe, listing], check=True, capture_output=True, text=True, timeout=30).stdout
    except (subprocess.CalledProcessError, subprocess.TimeoutExpired, OSError) as exc:
        why = f"exit status {exc.returncode}" if isinstance(exc, subprocess.CalledProcessError) else type(exc).__name__
        raise ConfigError(
            f"participant.voice=espeak: `espeak-ng {listing}` failed ({why}), so its voices cannot be checked: "
            "reinstall espeak-ng (apt-get install --reinstall espeak-ng espeak-ng-data), "
            "or pass participant.voice=null for text feedback."
        ) from None
    return [row for row in (line.split() for line in out.splitlines()[1:]) if len(row) > 4]


@functools.cache  # one listing per process, however often the config is checked
def installed_voices() -> tuple[frozenset[str], frozenset[str]] | None:
    """espeak-ng's voices — language, name and file name (`gmw/en-US`) — and its variants (`f3`,
    the file names `espeak-ng --voices=variant` lists under `!v/`); None when espeak-ng is not
    installed (refused when the voice is built)."""
    exe = shutil.which("espeak-ng")
    if exe is None:
        return None
    voices = frozenset(name for row in _espeak_rows(exe, "--voices") for name in (row[1], row[3], row[4]))
    variants = frozenset(row[4].removeprefix("!v/") for row in _espeak_rows(exe, "--voices=variant"))
    return voices, variants


def is_installed(name: str, voices: frozenset[str], variants: frozenset[str]) -> bool:
    """An espeak-ng voice spec: a voice, or `voice+variant` (`en-us+f3`)."""
    voice, plus, variant = name.partition("+")
    return voice in voices and (not plus or variant in variants)


def check_accents(key: str, value: Any) -> str | tuple[str, ...]:
    """One espeak-ng voice name, or a non-empty list of them (installed: `EspeakSettings.check_installed`)."""
    names = (value,) if isinstance(value, str) else value
    if not isinstance(names, Sequence) or not names:
        raise ConfigError(f"`{key}` must be an espeak-ng voice name or a list of them, got {value!r}")
    names = tuple(check_text(key, n) for n in names)
    return value if isinstance(value, str) else names


def int_or_range(lo: int, hi: int) -> Any:
    """A number, or a [min, max] range drawn from per utterance (both inside lo..hi)."""

    def check(key: str, value: Any) -> int | tuple[int, int]:
        if isinstance(value, Sequence) and not isinstance(value, str):
            if len(value) != 2:
                raise ConfigError(f"`{key}` must be a number or a [min, max] pair, got {value!r}")
            a, b = (check_integer(key, v, lo, hi) for v in value)
            if a > b:
                raise ConfigError(f"`{key}` = [{a}, {b}]: min must not exceed max.")
            return a, b
        return check_integer(key, value, lo, hi)

    return setting(check)


def snr() -> Any:
    return setting(lambda k, v: None if v is None else check_number(k, v, *SNR_DB))


@dataclass(frozen=True, kw_only=True)
class EspeakSettings(Settings):
    """`participant.espeak`: the voice of a simulated participant with `participant.voice=espeak`."""

    SECTION = "participant.espeak"

    voice: str | tuple[str, ...] = setting(check_accents)  # an espeak-ng voice, or a list: one drawn by seed
    speed_wpm: int | tuple[int, int] = int_or_range(*SPEED_WPM)  # or [min, max]: drawn per utterance
    pitch: int | tuple[int, int] = int_or_range(*PITCH)  # or [min, max]: drawn per utterance
    snr_db: float | None = snr()  # room noise this far below the speech level; null: none
    pad_s: float = number(0.0, 5.0)  # room noise before and after the words (the microphone is open)

    @classmethod
    def load(cls, values: Mapping[str, Any], unset: Iterable[str] = ()) -> Self:
        """A run directory from before issue 14 has `noise_dbfs` (absolute) and no `snr_db`: it
        resumes with the same noise level relative to espeak-ng's speech (about -20 dBFS)."""
        values = dict(values)
        if "noise_dbfs" in values and "snr_db" not in values:
            legacy = values.pop("noise_dbfs")
            if legacy is not None:
                legacy = ESPEAK_LEVEL_DBFS - check_number(cls.key("noise_dbfs"), legacy, -120.0, 0.0)
            values["snr_db"] = None if legacy is None else min(max(legacy, SNR_DB[0]), SNR_DB[1])
            values.setdefault("pad_s", 0.0)
        return super().load(values, unset)

    def check_installed(self) -> Self:
        """Every accent is an installed espeak-ng voice: asked only where the voice is used
        (`participant.voice=espeak`), so a text-only run never runs espeak-ng."""
        known = installed_voices()
        names = (self.voice,) if isinstance(self.voice, str) else self.voice
        unknown = [n for n in names if known is not None and not is_installed(n, *known)]
        if unknown:
            raise ConfigError(
                f"`{self.key('voice')}`: espeak-ng has no voice {', '.join(unknown)} "
                "(see `espeak-ng --voices=en`; a variant: `espeak-ng --voices=variant`)."
            )
        return self

    def build(self, wiring: Wiring) -> EspeakVoice:
        self.check_installed()
        return EspeakVoice(
            voice=self.voice,
            speed_wpm=self.speed_wpm,
            pitch=self.pitch,
            snr_db=self.snr_db,
            pad_s=self.pad_s,
            seed=wiring.seed,
            speaker=wiring.participant,
        )
