"""What a simulated participant means to say about a setting: which parameter, which way, how
much — before any words are chosen (`exorun.sim.speech` turns the intent into words).

People do not report their error exactly. Here the person perceives each part of the loss with
noise, weighs the two felt losses by a salience when choosing what to talk about, names both only now and
then, sometimes says something vague, sometimes blames the wrong parameter (the thesis's user 3
asked for later timing when the problem lay elsewhere, and then rated the change 1), and gets
timing's direction wrong more often than strength's (a push that is late for one step is early
for the next). The intent, the real errors and how the two relate go to the simulator's oracle
file, never to the system under test.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from exorun.errors import ConfigError
from exorun.settings import Settings, number, probability
from exorun.sim.rating import Felt
from exorun.sim.speech import Intent, StyleRates
from exorun.types import Params

Attribution = Literal["faithful", "vague", "misattributed", "wrong_direction"]


@dataclass(frozen=True, kw_only=True)
class SpeechSettings(Settings):
    """`user.speech`: how this participant turns what they feel into a request (hidden)."""

    SECTION = "user.speech"

    scale_salience: float = number(0.0, 10.0, open_lo=True)  # scale's felt loss weighed against timing's
    perceive_sd: float = number(0.0, 5.0)  # noise (Likert points) on each felt loss when deciding what to say
    p_both: float = probability()  # name both parameters when both are felt and want the same direction
    p_vague: float = probability()  # a request naming no parameter ("it just feels off")
    p_misattribution: float = probability()  # blame the parameter that is not the problem
    p_wrong_delay_direction: float = probability()  # ask for later timing when earlier is wanted, or the reverse
    small_loss: float = number(0.0, 7.0)  # a felt loss below this is "a bit"
    large_loss: float = number(0.0, 7.0)  # a felt loss above this is "a lot"
    # How it is said (exorun.sim.speech.StyleRates): per-utterance probabilities.
    p_filler: float = probability()
    p_hedge: float = probability()
    p_disfluency: float = probability()
    p_negation: float = probability()
    p_comparison: float = probability()
    p_task_mention: float = probability()
    p_number: float = probability()

    def check(self) -> None:
        if self.small_loss > self.large_loss:
            raise ConfigError(
                f"`user.speech.small_loss` = {self.small_loss} is above `user.speech.large_loss` = "
                f"{self.large_loss}: a small felt loss must not exceed a large one."
            )

    def style(self) -> StyleRates:
        return StyleRates(
            p_filler=self.p_filler,
            p_hedge=self.p_hedge,
            p_disfluency=self.p_disfluency,
            p_negation=self.p_negation,
            p_comparison=self.p_comparison,
            p_task_mention=self.p_task_mention,
            p_number=self.p_number,
        )


@dataclass(frozen=True)
class Meant:
    """The intent, and how it relates to the person's real errors (oracle only)."""

    intent: Intent
    attribution: Attribution
    perceived_scale_loss: float
    perceived_delay_loss: float


def _flip(direction: str) -> str:
    return "decrease" if direction == "increase" else "increase"


def _intensity(loss: float, s: SpeechSettings) -> Literal["small", "medium", "large"]:
    if loss < s.small_loss:
        return "small"
    return "large" if loss > s.large_loss else "medium"


def choose_intent(felt: Felt, walked: Params, preferred: Params, rng: np.random.Generator, s: SpeechSettings) -> Meant:
    """The request a person makes about the setting `walked` they feel as `felt`."""
    ps = max(0.0, felt.scale_loss + rng.normal(0.0, s.perceive_sd))
    pd = max(0.0, felt.delay_loss + rng.normal(0.0, s.perceive_sd))
    if rng.random() < s.p_vague:
        return Meant(Intent("none", "none", "none"), "vague", ps, pd)
    scale_dir = "increase" if preferred.scale_pct > walked.scale_pct else "decrease"
    delay_dir = "increase" if preferred.delay_s > walked.delay_s else "decrease"
    # Salience: which error comes to mind first, weighted by how much each is felt.
    w_scale, w_delay = s.scale_salience * ps + 1e-3, pd + 1e-3
    topic = "scale" if rng.random() < w_scale / (w_scale + w_delay) else "delay"
    if min(ps, pd) >= s.small_loss and scale_dir == delay_dir and rng.random() < s.p_both:
        return Meant(Intent("both", scale_dir, _intensity(max(ps, pd), s)), "faithful", ps, pd)
    attribution: Attribution = "faithful"
    if rng.random() < s.p_misattribution:
        # The other parameter gets the blame; with no real error there to go by, either way is as likely.
        topic = "delay" if topic == "scale" else "scale"
        direction = "increase" if rng.random() < 0.5 else "decrease"
        return Meant(Intent(topic, direction, _intensity(max(ps, pd), s)), "misattributed", ps, pd)
    if topic == "scale":
        return Meant(Intent("scale", scale_dir, _intensity(ps, s)), attribution, ps, pd)
    if rng.random() < s.p_wrong_delay_direction:
        delay_dir, attribution = _flip(delay_dir), "wrong_direction"
    return Meant(Intent("delay", delay_dir, _intensity(pd, s)), attribution, ps, pd)
