"""F4's model of where a person's preferred setting lies, as pure functions.

The unknown is the ideal setting θ = (scale %, delay s) of one person for one task. Its belief is
a log-density over a grid of candidate ideals (`Axes`), the sum of a Gaussian prior and the
log-likelihoods of everything the person said and rated:

- a **stated direction** at the setting c ("too weak" = increase): the person says so when the
  ideal lies beyond c by more than they can feel, except for a stated-wrong rate ε (misattributed
  or reversed requests): P(increase | θ) = ε + (1 − 2ε) Φ((θ − c − tolerance) / softness);
- a **stated amount** ("a bit", "a lot", "five percent more", read by the interpreter as the step
  it proposes): the ideal sits about that far beyond c, a wide Gaussian of the amount's own size;
- a **rating** r of a walked setting x: an ordered probit with lapses on the latent comfort
  7 − loss(|x − θ|) with a dead zone of `tolerance` around the ideal (`RaterModel`);
- the **start of an episode** at a setting: it was rated below satisfaction, P(r < 5 | θ).

Scale and delay share one 2-D grid because a rating depends on both at once.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from exorun.safety import DELAY_MAX_S, SCALE_MAX_PCT

Array = NDArray[np.float64]
LIKERT_MAX = 7
SATISFIED = 5  # the session's threshold (exorun.metrics.episodes.SATISFIED): a rating ≥ 5 ends an episode
_EDGES = np.arange(1, LIKERT_MAX) + 0.5  # rating k covers latent + noise in [k − ½, k + ½)
# The normal CDF by linear interpolation of a table, indexed directly: ≈ 5× faster than scipy's
# ndtr on a belief grid and within 5e-7 of it (steps of 1/256 SD); constant beyond ±8 SD.
_STEPS_PER_SD = 256.0


@functools.cache
def _cdf_table() -> tuple[Array, Array]:
    """The table and its steps, made on first use: scipy costs ≈ 0.3 s to import, which checking a
    config (`framework=f4 framework.…=` at the front door) should not wait for."""
    from scipy.special import ndtr

    phi = ndtr(np.linspace(-8.0, 8.0, 4097))
    return phi, np.diff(phi)


def normal_cdf(z: Array) -> Array:
    phi, dphi = _cdf_table()
    x = np.asarray(z, dtype=float) + 8.0  # a new array: the rest works in place
    x *= _STEPS_PER_SD
    np.clip(x, 0.0, len(dphi) - 1e-9, out=x)
    i = x.astype(np.intp)
    x -= i  # the fraction of a step
    out = dphi[i]
    out *= x
    out += phi[i]
    return out


@dataclass(frozen=True)
class Axes:
    """The candidate ideals: `scale_pct` × `delay_s`, both ends of the safe range included."""

    scale_pct: Array
    delay_s: Array

    @classmethod
    def over(cls, scale_points: int, delay_points: int) -> Axes:
        return cls(np.linspace(0.0, SCALE_MAX_PCT, scale_points), np.linspace(0.0, DELAY_MAX_S, delay_points))

    @property
    def shape(self) -> tuple[int, int]:
        return (len(self.scale_pct), len(self.delay_s))

    def axis(self, parameter: str) -> Array:
        return self.scale_pct if parameter == "scale" else self.delay_s

    def nearest(self, parameter: str, value: float) -> int:
        return int(np.argmin(np.abs(self.axis(parameter) - value)))


@dataclass(frozen=True)
class RaterModel:
    """How a rating falls with the distance from the ideal (the policy's assumption, not the
    simulator's): Likert points lost per unit beyond a tolerance, rater noise, lapses."""

    loss_per_pct: float
    tolerance_pct: float
    loss_per_s: float
    tolerance_s: float
    noise_sd: float
    lapse: float


@dataclass(frozen=True)
class StatementModel:
    """How a stated direction and amount relate to the ideal, per parameter."""

    wrong_scale: float  # P(a stated scale direction points away from the ideal)
    wrong_delay: float
    softness_pct: float  # how sharply "too weak" separates ideals above c + tolerance from below
    softness_s: float
    amount_floor_pct: float  # the least spread of an amount's Gaussian
    amount_floor_s: float

    def wrong(self, parameter: str) -> float:
        return self.wrong_scale if parameter == "scale" else self.wrong_delay

    def softness(self, parameter: str) -> float:
        return self.softness_pct if parameter == "scale" else self.softness_s

    def amount_floor(self, parameter: str) -> float:
        return self.amount_floor_pct if parameter == "scale" else self.amount_floor_s


def gaussian_logprior(values: Array, mean: float, sd: float) -> Array:
    return -0.5 * ((values - mean) / sd) ** 2


def direction_loglik(
    values: Array, current: float, sign: float, tolerance: float, softness: float, wrong: float
) -> Array:
    """log P(the person asks for `sign` (+1 more, −1 less) at `current` | ideal = values)."""
    beyond = normal_cdf((sign * (values - current) - tolerance) / softness)
    return np.log(wrong + (1.0 - 2.0 * wrong) * beyond)


def amount_loglik(values: Array, current: float, sign: float, amount: float, floor: float) -> Array:
    """log-likelihood (up to a constant) that the ideal lies `amount` beyond `current`."""
    spread = max(abs(amount), floor)
    return -0.5 * ((sign * (values - current) - abs(amount)) / spread) ** 2


def latent_rating(axes: Axes, scale_pct: float, delay_s: float, rater: RaterModel) -> Array:
    """The noiseless rating of the setting (scale_pct, delay_s) for every candidate ideal, (n, m)."""
    ds = np.maximum(0.0, np.abs(axes.scale_pct - scale_pct) - rater.tolerance_pct) * rater.loss_per_pct
    dd = np.maximum(0.0, np.abs(axes.delay_s - delay_s) - rater.tolerance_s) * rater.loss_per_s
    return LIKERT_MAX - ds[:, None] - dd[None, :]


def rating_logprob(latent: Array, likert: int, rater: RaterModel) -> Array:
    """log P(rating = likert | latent): ordered probit, ratings 1 and 7 open-ended, with lapses."""
    k = int(likert)
    sd = rater.noise_sd
    if k == LIKERT_MAX:
        p = 1.0 - normal_cdf((_EDGES[k - 2] - latent) / sd)
    elif k == 1:
        p = normal_cdf((_EDGES[0] - latent) / sd)
    else:  # the tabulated CDF is monotone, so the difference is never negative
        p = normal_cdf((_EDGES[k - 1] - latent) / sd)
        p -= normal_cdf((_EDGES[k - 2] - latent) / sd)
    p *= 1.0 - rater.lapse
    p += rater.lapse / LIKERT_MAX
    np.maximum(p, 1e-300, out=p)  # without lapses a far cell is 0: finite, so discounting never makes NaN
    return np.log(p, out=p)


def satisfied_prob(latent: Array, rater: RaterModel) -> Array:
    """P(rating ≥ 5 | latent)."""
    p = 1.0 - normal_cdf((SATISFIED - 0.5 - latent) / rater.noise_sd)
    return (1.0 - rater.lapse) * p + rater.lapse * (LIKERT_MAX - SATISFIED + 1) / LIKERT_MAX


def unsatisfied_logprob(latent: Array, rater: RaterModel) -> Array:
    """log P(rating < 5 | latent): an episode was started at this setting."""
    return np.log(np.maximum(1.0 - satisfied_prob(latent, rater), 1e-300))


def normalise(logp: Array) -> Array:
    p = np.exp(logp - logp.max())
    return p / p.sum()


def tempered(p: Array, temperature: float) -> Array:
    """p^(1/temperature), normalised: 1 is Thompson sampling, towards 0 the most probable cell."""
    logp = np.log(np.maximum(p, 1e-300)) / temperature
    return normalise(logp)


@dataclass(frozen=True)
class Moments:
    scale_mean: float
    scale_var: float
    delay_mean: float
    delay_var: float


def moments(p: Array, axes: Axes) -> Moments:
    """Means and variances of the two marginals of a normalised grid density."""
    ps, pd = p.sum(axis=1), p.sum(axis=0)
    ms, md = float(ps @ axes.scale_pct), float(pd @ axes.delay_s)
    vs = float(ps @ (axes.scale_pct - ms) ** 2)
    vd = float(pd @ (axes.delay_s - md) ** 2)
    return Moments(ms, vs, md, vd)


def pooled_offset(locations: list[tuple[float, float]], person_sd: float, task_sd: float) -> tuple[float, float]:
    """The person's offset from the population, from other tasks' evidence: (mean, variance).

    A Gaussian hierarchy, per parameter: a task's ideal = population mean of the task + the
    person's offset u + a task residual e; u ~ N(0, person_sd²), e ~ N(0, task_sd²). Each
    `locations` entry is (what that task's evidence says the ideal minus its population mean is,
    the variance of that reading); the offset's posterior is their precision-weighted mean."""
    precision = 1.0 / person_sd**2
    weighted = 0.0
    for deviation, var in locations:
        w = 1.0 / (var + task_sd**2)
        precision += w
        weighted += w * deviation
    return weighted / precision, 1.0 / precision
