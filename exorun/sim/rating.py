"""How a simulated participant feels a setting and rates it: pure functions of the hidden
preference, the setting felt and the one felt before it.

The model, per setting walked (scale %, delay s), against the preferred setting of the task:
- **just-noticeable differences**: an error smaller than the JND is not felt; beyond it, the
  loss grows linearly. Delay's JND is wide and its weight small — the thesis (*User
  Intent-Driven and Context-Aware Personalization for Assistive Exoskeletons*, ch. 5–6) found
  timing far harder to perceive and describe than strength;
- **asymmetric dislike**: too strong and too weak (too late and too early) cost differently;
- **fatigue**: comfort falls a little with every trial walked in a session;
- **contrast**: a setting is rated partly against the one walked just before it (an improvement
  feels better than the same setting met cold);
- **rater noise and lapses**: Gaussian noise on the latent rating, and now and then a rating
  that has nothing to do with the setting (distraction, a misread scale).

The preference itself may move (the drift scenario, off by default, synthetic): a change point
between days (`shift_day`, `shift_scale_pct`, `shift_delay_s`: `stable_preference`) and a drift
of the preferred scale within a session with the trials walked
(`fatigue_shift_scale_pct_per_trial`: `preference_after`). The day-to-day jitter
(`session_preference`) comes on top of the day's stable preference.

`latent_rating` and `rating_probabilities` are the same model, sampled and as a likelihood: the
digital twin (`exorun.sim.twin`) fits it to a study's records by maximum likelihood.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from exorun.safety import DELAY_MAX_S, SCALE_MAX_PCT
from exorun.settings import Settings, integer, number, probability
from exorun.types import Params

LIKERT_MIN, LIKERT_MAX = 1, 7
# Per trial: ten trials at the bound move the preferred scale across its whole range.
MAX_FATIGUE_SHIFT_PCT = SCALE_MAX_PCT / 10


@dataclass(frozen=True, kw_only=True)
class PerceptionSettings(Settings):
    """`user.perception`: how this participant feels and rates assistance (hidden)."""

    SECTION = "user.perception"

    scale_weight_per_pct: float = number(0.0, 10.0, open_lo=True)  # Likert lost per % beyond the JND
    delay_weight_per_s: float = number(0.0, 1000.0, open_lo=True)  # Likert lost per s beyond the JND
    scale_jnd_pct: float = number(0.0, 30.0)  # scale errors below this are not felt
    delay_jnd_s: float = number(0.0, 0.3)  # delay errors below this are not felt
    too_strong_factor: float = number(0.1, 10.0)  # loss multiplier when scale is above the preference
    too_late_factor: float = number(0.1, 10.0)  # loss multiplier when delay is above the preference
    contrast_gain: float = number(0.0, 2.0)  # Likert per point of comfort gained over the previous setting
    noise_sd: float = number(0.0, 5.0)  # rater noise on the latent rating (Likert points)
    lapse_rate: float = probability()  # a rating unrelated to the setting (uniform 1–7)
    fatigue_per_trial: float = number(0.0, 1.0)  # comfort lost per trial walked this session
    drift_scale_sd_pct: float = number(0.0, 10.0)  # session-to-session variation of preferred scale
    drift_delay_sd_s: float = number(0.0, 0.1)  # session-to-session variation of preferred delay
    # The drift scenario (synthetic; all off by default, and optional so that runs recorded before
    # these keys existed resume unchanged): a change point between days, and a drift within a session.
    shift_day: int = integer(0, default=0)  # first day (`user.day`) the shift applies on; 0: never
    shift_scale_pct: float = number(-SCALE_MAX_PCT, SCALE_MAX_PCT, default=0.0)  # added to every preferred scale
    shift_delay_s: float = number(-DELAY_MAX_S, DELAY_MAX_S, default=0.0)  # added to every preferred delay
    # The preferred scale moves by this much per trial walked in the session (signed; fatigue).
    fatigue_shift_scale_pct_per_trial: float = number(-MAX_FATIGUE_SHIFT_PCT, MAX_FATIGUE_SHIFT_PCT, default=0.0)


# The drift scenario's keys: they move the preference, they are not part of the rating model the
# digital twin fits (`exorun.sim.twin` leaves them out of a fit and of the profile it writes).
SCENARIO_KEYS = ("shift_day", "shift_scale_pct", "shift_delay_s", "fatigue_shift_scale_pct_per_trial")


@dataclass(frozen=True)
class Felt:
    """What one setting costs, in Likert points, split by where it is felt."""

    scale_loss: float
    delay_loss: float

    @property
    def total(self) -> float:
        return self.scale_loss + self.delay_loss


def felt_loss(felt: Params, preferred: Params, p: PerceptionSettings) -> Felt:
    """Likert points lost against the preference, beyond the JNDs, with the asymmetry."""
    ds = felt.scale_pct - preferred.scale_pct
    dd = felt.delay_s - preferred.delay_s
    scale = p.scale_weight_per_pct * max(0.0, abs(ds) - p.scale_jnd_pct) * (p.too_strong_factor if ds > 0 else 1.0)
    delay = p.delay_weight_per_s * max(0.0, abs(dd) - p.delay_jnd_s) * (p.too_late_factor if dd > 0 else 1.0)
    return Felt(scale, delay)


def comfort(loss: float, trials_walked: int, p: PerceptionSettings) -> float:
    """The comfort a setting gives (7 = perfect), before contrast and noise."""
    return LIKERT_MAX - loss - p.fatigue_per_trial * trials_walked


def latent_rating(comfort_now: float, comfort_before: float | None, p: PerceptionSettings) -> float:
    """The noiseless rating: comfort, shifted by the contrast with the previous setting."""
    if comfort_before is None:
        return comfort_now
    return comfort_now + p.contrast_gain * (comfort_now - comfort_before)


def sample_rating(latent: float, rng: np.random.Generator, p: PerceptionSettings) -> int:
    """One Likert rating: the latent plus rater noise, rounded and bounded; or a lapse."""
    if rng.random() < p.lapse_rate:
        return int(rng.integers(LIKERT_MIN, LIKERT_MAX + 1))
    raw = latent + rng.normal(0.0, p.noise_sd)
    return int(min(LIKERT_MAX, max(LIKERT_MIN, math.floor(raw + 0.5))))


def rating_probabilities(latent: np.ndarray, noise_sd: float | np.ndarray, lapse_rate: float) -> np.ndarray:
    """P(rating = 1..7) for each latent rating (shape (..., 7)): `sample_rating` as a likelihood.

    Rounding a Gaussian makes an ordered-probit: rating k covers latent + noise in
    [k − ½, k + ½), with 1 and 7 open-ended."""
    latent = np.asarray(latent, dtype=float)[..., None]
    sd = np.maximum(np.asarray(noise_sd, dtype=float), 1e-6)
    if np.ndim(sd):
        sd = sd[..., None]
    from scipy.special import ndtr  # here: scipy.special costs 0.2 s to import, a session never needs it

    edges = np.arange(LIKERT_MIN, LIKERT_MAX) + 0.5  # 1.5 … 6.5
    cdf = ndtr((edges - latent) / sd)
    upper = np.concatenate([cdf, np.ones_like(cdf[..., :1])], axis=-1)
    lower = np.concatenate([np.zeros_like(cdf[..., :1]), cdf], axis=-1)
    probs = upper - lower
    n = LIKERT_MAX - LIKERT_MIN + 1
    return (1.0 - lapse_rate) * probs + lapse_rate / n


def session_preference(base: Params, rng: np.random.Generator, p: PerceptionSettings) -> Params:
    """The preference on the day of one session: the stable one plus day-to-day variation.

    Independent per session (not a random walk), so a framework run later in a study meets a
    person no further from their stable preference than one run first: drift adds noise, not an
    order effect that would favour or penalise a framework by its position."""
    scale = base.scale_pct + rng.normal(0.0, p.drift_scale_sd_pct) if p.drift_scale_sd_pct else base.scale_pct
    delay = base.delay_s + rng.normal(0.0, p.drift_delay_sd_s) if p.drift_delay_sd_s else base.delay_s
    return Params(float(np.clip(scale, 0.0, SCALE_MAX_PCT)), float(np.clip(delay, 0.0, DELAY_MAX_S)))


def stable_preference(base: Params, day: int, p: PerceptionSettings) -> Params:
    """The stable preference on `day` (`user.day`, from 1): the profile's, moved by the shift from
    `shift_day` on (clipped to the envelope); the profile's itself before it or with `shift_day` 0."""
    if not p.shift_day or day < p.shift_day:
        return base
    return Params(
        float(np.clip(base.scale_pct + p.shift_scale_pct, 0.0, SCALE_MAX_PCT)),
        float(np.clip(base.delay_s + p.shift_delay_s, 0.0, DELAY_MAX_S)),
    )


def preference_after(today: Params, trials_walked: int, p: PerceptionSettings) -> Params:
    """The preference after `trials_walked` trials of the session (the count `comfort`'s fatigue
    uses): today's, its scale moved by `fatigue_shift_scale_pct_per_trial` per trial, clipped."""
    if not p.fatigue_shift_scale_pct_per_trial:
        return today
    scale = today.scale_pct + p.fatigue_shift_scale_pct_per_trial * trials_walked
    return Params(float(np.clip(scale, 0.0, SCALE_MAX_PCT)), today.delay_s)
