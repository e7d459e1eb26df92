"""Participant-level (cluster) bootstrap confidence intervals."""

from __future__ import annotations

from collections.abc import Callable, Sequence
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
