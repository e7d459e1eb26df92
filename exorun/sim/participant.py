"""The simulated participant: hidden preferences, a perceptual rating model,
natural varied speech. Everything it knows stays inside; the runner gets text and ratings.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from exorun.perception.asr import Utterance
from exorun.session.ports import BaseParticipant
from exorun.sim.world import SimWorld
from exorun.types import Params, keyed_rng


@dataclass(frozen=True)
class Perception:
    """Likert points lost per unit of error; delay is harder to feel than scale."""

    scale_weight_per_pct: float
    delay_weight_per_s: float
    noise_sd: float


@dataclass(frozen=True)
class SpeechStyle:
    scale_salience: float  # how much more readily scale errors are talked about
    p_both: float
    p_ambiguous: float
    p_wrong_delay_direction: float
    small_error_points: float = 1.2  # below this perceived error, the person says "a bit"


@dataclass(frozen=True)
class PhraseBank:
    """Utterance templates: phrases[topic][direction] and modifiers for small/large errors."""

    phrases: Mapping[str, Mapping[str, Sequence[str]]]
    ambiguous: Sequence[str]
    small: Sequence[str]
    large: Sequence[str]


class SimulatedParticipant(BaseParticipant):
    """Stands in for a person. `preferences` never leave this object."""

    kind = "simulated"

    def __init__(
        self,
        participant_id: str,
        preferences: Mapping[str, Params],
        perception: Perception,
        speech: SpeechStyle,
        phrases: PhraseBank,
        world: SimWorld,
        patience_iterations: int,
        satisfied_likert: int = 5,
        voice: Any = None,
    ):
        self.id = participant_id
        self._preferences = dict(preferences)
        self._perception = perception
        self._speech = speech
        self._phrases = phrases
        self._world = world
        self.patience_iterations = patience_iterations
        self._satisfied = satisfied_likert
        self._task = "level_ground_walking"
        self.voice = voice  # an EspeakVoice: utterances become audio for the real ASR

    # -- what the operator does -------------------------------------------------------
    def begin_task(self, task: str, environment: str) -> None:
        self._task = task
        self._world.enter(task, environment)

    # -- what the person gives ----------------------------------------------------------
    def wants_episode(self, current: Params, label: str) -> bool:
        """Starts an episode when the carried-over setting does not feel satisfying."""
        return self._feel(current, keyed_rng(self._world.seed, "initiate", label)) < self._satisfied

    def rate(self, current: Params, label: str) -> int:
        return self._feel(current, keyed_rng(self._world.seed, "rate", label))

    def utter(self, current: Params, label: str) -> Utterance:
        """What the person says, as audio when they have a voice (the system hears only that)."""
        text = self.speak(current, label)
        if self.voice is None:
            return Utterance(text=text)
        return Utterance(audio=self.voice.synthesize(text), intended_text=text)

    def speak(self, current: Params, label: str) -> str:
        rng = keyed_rng(self._world.seed, "speak", label)
        pref = self._preferences[self._task]
        ds = pref.scale_pct - current.scale_pct
        dd = pref.delay_s - current.delay_s
        es = self._perception.scale_weight_per_pct * abs(ds)
        ed = self._perception.delay_weight_per_s * abs(dd)
        style = self._speech
        if rng.random() < style.p_ambiguous:
            return str(rng.choice(self._phrases.ambiguous))
        delay_dir = "increase" if dd > 0 else "decrease"
        if rng.random() < style.p_wrong_delay_direction:
            delay_dir = "decrease" if delay_dir == "increase" else "increase"
        scale_dir = "increase" if ds > 0 else "decrease"
        if es > 1.0 and ed > 1.0 and scale_dir == delay_dir and rng.random() < style.p_both:
            return self._phrase(rng, "both", scale_dir, max(es, ed))
        w_scale = style.scale_salience * es + 1e-3
        w_delay = ed + 1e-3
        if rng.random() < w_scale / (w_scale + w_delay):
            return self._phrase(rng, "scale", scale_dir, es)
        return self._phrase(rng, "delay", delay_dir, ed)

    # -- hidden model ---------------------------------------------------------------------
    def _feel(self, current: Params, rng: np.random.Generator) -> int:
        pref = self._preferences[self._task]
        p = self._perception
        loss = p.scale_weight_per_pct * abs(pref.scale_pct - current.scale_pct)
        loss += p.delay_weight_per_s * abs(pref.delay_s - current.delay_s)
        raw = 7.0 - loss + rng.normal(0.0, p.noise_sd)
        return int(min(7, max(1, math.floor(raw + 0.5))))

    def _phrase(self, rng: np.random.Generator, topic: str, direction: str, error: float) -> str:
        text = str(rng.choice(self._phrases.phrases[topic][direction]))
        amount = self._phrases.small if error < self._speech.small_error_points else self._phrases.large
        return text.replace("{amount}", str(rng.choice(amount))).replace("  ", " ").strip()

    def regret(self, task: str, params: Params) -> float:
        """Simulation-only, after the fact: Likert points lost against the hidden optimum."""
        pref = self._preferences[task]
        p = self._perception
        return p.scale_weight_per_pct * abs(pref.scale_pct - params.scale_pct) + (
            p.delay_weight_per_s * abs(pref.delay_s - params.delay_s)
        )
