"""Participant-level (cluster) bootstrap confidence intervals and an exact paired test."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

T = TypeVar("T")


def cluster_bootstrap_ci(
    clusters: Sequence[Sequence[T]],
    statistic: Callable[[list[T]], float | None],
    resamples: int = 2000,
    seed: int = 0,
    level: float = 0.95,
) -> tuple[float | None, float | None, float | None]:
    """(estimate, low, high): resample whole participants with replacement, recompute the
    pooled statistic, take percentiles. Episodes of one person are not independent."""
    pooled = [item for c in clusters for item in c]
    estimate = statistic(pooled)
    if estimate is None or len(clusters) < 2:
        return estimate, None, None
    rng = np.random.default_rng(seed)
    values = []
    n = len(clusters)
    for _ in range(resamples):
        picks = rng.integers(0, n, n)
        value = statistic([item for i in picks for item in clusters[i]])
        if value is not None:
            values.append(value)
    if not values:
        return estimate, None, None
    lo, hi = np.percentile(values, [100 * (1 - level) / 2, 100 * (1 + level) / 2])
    return estimate, float(lo), float(hi)


def paired_difference_ci(
    pairs: Sequence[tuple[Sequence[T], Sequence[T]]],
    statistic: Callable[[list[T]], float | None],
    resamples: int = 2000,
    seed: int = 0,
) -> tuple[float | None, float | None, float | None]:
    """Difference statistic(B) − statistic(A) with participants resampled as pairs."""

    def diff(idx: Sequence[int]) -> float | None:
        a = statistic([x for i in idx for x in pairs[i][0]])
        b = statistic([x for i in idx for x in pairs[i][1]])
        return None if a is None or b is None else b - a

    estimate = diff(range(len(pairs)))
    if estimate is None or len(pairs) < 2:
        return estimate, None, None
    rng = np.random.default_rng(seed)
    values = [v for _ in range(resamples) if (v := diff(rng.integers(0, len(pairs), len(pairs)))) is not None]
    lo, hi = np.percentile(values, [2.5, 97.5])
    return estimate, float(lo), float(hi)


def bootstrap_mean_ci(
    values: Sequence[float], seed: int = 0, resamples: int = 2000
) -> tuple[float, float | None, float | None]:
    """(mean, low, high) of the 95 % percentile bootstrap of independent values (e.g. one
    summary per seed of a sweep); no interval from fewer than two."""
    arr = np.asarray(values, dtype=float)
    mean = float(arr.mean())
    if len(arr) < 2:
        return mean, None, None
    rng = np.random.default_rng(seed)
    boots = arr[rng.integers(0, len(arr), (resamples, len(arr)))].mean(axis=1)
    lo, hi = np.percentile(boots, [2.5, 97.5])
    return mean, float(lo), float(hi)


@dataclass(frozen=True)
class PairedTest:
    """A two-sided exact sign-flip (permutation) test of the mean per-participant difference.

    Under "no difference" each participant's difference is as likely to have the other sign, so
    the 2ⁿ sign flips are the null distribution (exact up to `EXACT_MAX_N` participants, else a
    seeded Monte Carlo of them). With n participants p can never fall below 2 / 2ⁿ: 0.25 at
    n = 3, so no pilot of three people can show p < 0.05, whatever its effect."""

    n: int
    mean_difference: float | None
    p_value: float | None
    min_attainable_p: float | None
    effect_size_dz: float | None  # mean / SD of the differences (Cohen's d_z); None if SD = 0 or n < 2


EXACT_MAX_N = 16


def paired_sign_flip_test(differences: Sequence[float], resamples: int = 20_000, seed: int = 0) -> PairedTest:
    d = np.asarray([x for x in differences if x is not None], dtype=float)
    n = len(d)
    if n == 0:
        return PairedTest(0, None, None, None, None)
    observed = abs(d.mean())
    tie = 1e-12 * max(1.0, observed)  # flips equal to the observed up to rounding count as ties
    if n <= EXACT_MAX_N:
        signs = ((np.arange(2**n)[:, None] >> np.arange(n)) & 1) * 2 - 1
        p = float(np.mean(np.abs((signs * d).mean(axis=1)) >= observed - tie))  # the observed flip is one
        min_p = min(1.0, 2 / 2**n)
    else:  # the observed data counts as one draw: p is never 0
        signs = np.random.default_rng(seed).choice([-1, 1], size=(resamples, n))
        hits = int(np.sum(np.abs((signs * d).mean(axis=1)) >= observed - tie))
        p, min_p = (hits + 1) / (resamples + 1), 1 / (resamples + 1)
    sd = float(d.std(ddof=1)) if n >= 2 else 0.0
    dz = float(d.mean()) / sd if sd > tie else None
    return PairedTest(n, float(d.mean()), p, min_p, dz)


def distinct_bootstrap_resamples(n: int) -> int:
    """How many different multisets a participant bootstrap of n can draw: C(2n − 1, n) (10 at n = 3)."""
    return math.comb(2 * n - 1, n) if n > 0 else 0
