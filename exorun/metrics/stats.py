"""Participant-level (cluster) bootstrap confidence intervals and an exact paired test."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Generic, TypeVar

import numpy as np
from numpy.typing import NDArray

T = TypeVar("T")


@dataclass(frozen=True)
class ClusterSums:
    """Per-cluster sufficient statistics: over any multiset of clusters the statistic equals
    Σ numerator / Σ denominator (None where Σ denominator is 0), or the plain Σ numerator (never
    None) when `denominator` is None. `distinct`: a cluster drawn k times counts once (statistics
    over the set of participants in the pool, such as distinct settings per participant)."""

    numerator: NDArray[np.float64]
    denominator: NDArray[np.float64] | None = None
    distinct: bool = False


@dataclass(frozen=True)
class SumsStatistic(Generic[T]):
    """A statistic whose bootstrap is one matrix product: `definition` gives the estimate (and the
    numbers of any input `sums` declines), `sums` the per-cluster sums, or None where this input
    cannot be written that way. Called, it is `definition`."""

    definition: Callable[[list[T]], float | None]
    sums: Callable[[Sequence[Sequence[T]]], ClusterSums | None]

    def __call__(self, items: list[T]) -> float | None:
        return self.definition(items)


def item_ratio(
    definition: Callable[[list[T]], float | None], term: Callable[[T], tuple[float, float]]
) -> SumsStatistic[T]:
    """`definition` = Σ term(item)[0] / Σ term(item)[1] over the pooled items (None at Σ of 0)."""

    def sums(clusters: Sequence[Sequence[T]]) -> ClusterSums:
        terms = [[term(x) for x in c] for c in clusters]
        return ClusterSums(
            np.array([float(sum(t[0] for t in ts)) for ts in terms]),
            np.array([float(sum(t[1] for t in ts)) for ts in terms]),
        )

    return SumsStatistic(definition, sums)


def _resampled(sums: ClusterSums, counts: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """The statistic of every resample (rows of `counts`: how often each cluster was drawn) and
    which are defined. Integer-valued sums stay exact in float64, so these are the definition's
    numbers bit for bit; float-valued ones (regret) differ by rounding only (≈ 1e-16 relative)."""
    weights = (counts > 0).astype(float) if sums.distinct else counts
    numerator = weights @ sums.numerator
    if sums.denominator is None:
        return numerator, np.ones(len(numerator), dtype=bool)
    denominator = weights @ sums.denominator
    defined = denominator != 0
    return np.divide(numerator, denominator, out=np.zeros_like(numerator), where=defined), defined


def _vector_sums(statistic: Callable[[list[T]], float | None], clusters: Sequence[Sequence[T]]) -> ClusterSums | None:
    if not isinstance(statistic, SumsStatistic):
        return None
    sums = statistic.sums(clusters)
    if sums is None:
        return None
    parts = [sums.numerator] if sums.denominator is None else [sums.numerator, sums.denominator]
    # 0 × inf or 0 × NaN is NaN: a cluster not drawn would still poison the product, so such
    # inputs take the per-resample path (which keeps NaN only where the definition sees it).
    return sums if all(np.all(np.isfinite(x)) for x in parts) else None


@lru_cache(maxsize=8)
def _resample_picks(n: int, resamples: int, seed: int) -> NDArray[np.int64]:
    """(resamples × n) cluster indices, drawn exactly as the per-resample loop always drew them
    (one `integers(0, n, n)` per resample from `default_rng(seed)`), so every CI is the same
    number. The same (n, resamples, seed) recurs for every statistic and lap of a summary."""
    rng = np.random.default_rng(seed)
    picks = np.array([rng.integers(0, n, n) for _ in range(resamples)], dtype=np.int64).reshape(-1, n)
    picks.setflags(write=False)
    return picks


@lru_cache(maxsize=8)
def _resample_counts(n: int, resamples: int, seed: int) -> NDArray[np.float64]:
    """How often each cluster is drawn in each resample of `_resample_picks`."""
    picks = _resample_picks(n, resamples, seed)
    rows = len(picks)
    flat = (np.arange(rows)[:, None] * n + picks).ravel()
    counts = np.bincount(flat, minlength=rows * n).reshape(rows, n).astype(float)
    counts.setflags(write=False)
    return counts


def cluster_bootstrap_ci(
    clusters: Sequence[Sequence[T]],
    statistic: Callable[[list[T]], float | None],
    resamples: int = 2000,
    seed: int = 0,
    level: float = 0.95,
) -> tuple[float | None, float | None, float | None]:
    """(estimate, low, high): resample whole participants with replacement, recompute the
    pooled statistic, take percentiles. Episodes of one person are not independent.

    A `SumsStatistic` is resampled as `counts @ sums`; any other statistic (or input its `sums`
    declines) is recomputed on each resample's pooled items, as `_reference_cluster_bootstrap_ci`."""
    pooled = [item for c in clusters for item in c]
    estimate = statistic(pooled)
    if estimate is None or len(clusters) < 2:
        return estimate, None, None
    n = len(clusters)
    sums = _vector_sums(statistic, clusters)
    if sums is not None:
        resampled, defined = _resampled(sums, _resample_counts(n, resamples, seed))
        values = resampled[defined]
    else:
        picked = _resample_picks(n, resamples, seed)
        drawn = (statistic([item for i in picks for item in clusters[i]]) for picks in picked)
        values = [v for v in drawn if v is not None]  # a list, as ever: np.percentile sees the same input
    if not len(values):
        return estimate, None, None
    lo, hi = np.percentile(values, [100 * (1 - level) / 2, 100 * (1 + level) / 2])
    return estimate, float(lo), float(hi)


def paired_difference_ci(
    pairs: Sequence[tuple[Sequence[T], Sequence[T]]],
    statistic: Callable[[list[T]], float | None],
    resamples: int = 2000,
    seed: int = 0,
) -> tuple[float | None, float | None, float | None]:
    """Difference statistic(B) − statistic(A) with participants resampled as pairs (vectorised
    for a `SumsStatistic`, as in `cluster_bootstrap_ci`)."""

    def diff(idx: Sequence[int]) -> float | None:
        a = statistic([x for i in idx for x in pairs[i][0]])
        b = statistic([x for i in idx for x in pairs[i][1]])
        return None if a is None or b is None else b - a

    estimate = diff(range(len(pairs)))
    if estimate is None or len(pairs) < 2:
        return estimate, None, None
    n = len(pairs)
    first = _vector_sums(statistic, [a for a, _ in pairs])
    last = _vector_sums(statistic, [b for _, b in pairs])
    if first is not None and last is not None:
        counts = _resample_counts(n, resamples, seed)
        (a, a_defined), (b, b_defined) = _resampled(first, counts), _resampled(last, counts)
        defined = a_defined & b_defined
        values = b[defined] - a[defined]
    else:
        values = [v for picks in _resample_picks(n, resamples, seed) if (v := diff(picks)) is not None]
    lo, hi = np.percentile(values, [2.5, 97.5])
    return estimate, float(lo), float(hi)


def _reference_cluster_bootstrap_ci(
    clusters: Sequence[Sequence[T]],
    statistic: Callable[[list[T]], float | None],
    resamples: int = 2000,
    seed: int = 0,
    level: float = 0.95,
) -> tuple[float | None, float | None, float | None]:
    """The per-resample loop the fast path replaced, kept verbatim as the oracle of
    tests/test_fast_bootstrap.py and bench/bench_analysis.py."""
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


def _reference_paired_difference_ci(
    pairs: Sequence[tuple[Sequence[T], Sequence[T]]],
    statistic: Callable[[list[T]], float | None],
    resamples: int = 2000,
    seed: int = 0,
) -> tuple[float | None, float | None, float | None]:
    """The per-resample loop `paired_difference_ci` replaced (the oracle, as above)."""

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


@lru_cache(maxsize=4)
def _all_sign_flips(n: int) -> NDArray[np.int8]:
    """The 2ⁿ sign patterns. Cached: every compared statistic of a summary has the same n. int8
    (±1 times a float is exact), so the flipped means are the same numbers as from int64."""
    signs = (((np.arange(2**n)[:, None] >> np.arange(n)) & 1) * 2 - 1).astype(np.int8)
    signs.setflags(write=False)
    return signs


@lru_cache(maxsize=4)
def _random_sign_flips(n: int, resamples: int, seed: int) -> NDArray[np.int8]:
    """The seeded Monte Carlo sign patterns (drawn as ever; cached as above)."""
    signs = np.random.default_rng(seed).choice([-1, 1], size=(resamples, n)).astype(np.int8)
    signs.setflags(write=False)
    return signs


def paired_sign_flip_test(differences: Sequence[float], resamples: int = 20_000, seed: int = 0) -> PairedTest:
    d = np.asarray([x for x in differences if x is not None], dtype=float)
    n = len(d)
    if n == 0:
        return PairedTest(0, None, None, None, None)
    observed = abs(d.mean())
    tie = 1e-12 * max(1.0, observed)  # flips equal to the observed up to rounding count as ties
    if n <= EXACT_MAX_N:
        signs = _all_sign_flips(n)
        p = float(np.mean(np.abs((signs * d).mean(axis=1)) >= observed - tie))  # the observed flip is one
        min_p = min(1.0, 2 / 2**n)
    else:  # the observed data counts as one draw: p is never 0
        signs = _random_sign_flips(n, resamples, seed)
        hits = int(np.sum(np.abs((signs * d).mean(axis=1)) >= observed - tie))
        p, min_p = (hits + 1) / (resamples + 1), 1 / (resamples + 1)
    sd = float(d.std(ddof=1)) if n >= 2 else 0.0
    dz = float(d.mean()) / sd if sd > tie else None
    return PairedTest(n, float(d.mean()), p, min_p, dz)


def _reference_paired_sign_flip_test(
    differences: Sequence[float], resamples: int = 20_000, seed: int = 0
) -> PairedTest:
    """`paired_sign_flip_test` before its sign matrices were cached (the oracle, as above)."""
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
