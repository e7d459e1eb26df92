"""The vectorised participant bootstrap (`counts @ sums`) against the per-resample loops it
replaced: the same resample draws, so the same CIs — bit for bit where the sums are whole
numbers (every rate, Likert, gain, count), to rounding for the float-valued regret."""

from __future__ import annotations

import math
import random
from typing import Any

import pytest

from exorun.metrics.stats import (
    SumsStatistic,
    _reference_cluster_bootstrap_ci,
    _reference_paired_difference_ci,
    _reference_paired_sign_flip_test,
    _vector_sums,
    cluster_bootstrap_ci,
    item_ratio,
    paired_difference_ci,
    paired_sign_flip_test,
)
from exorun.reports.study_summary import STATISTICS, EpisodeRow, _reference_summarize, summarize

FRAMEWORKS = ("f1", "f2", "f3")
FLOAT_SUMS = {"regret"}  # its per-participant sums are floats: equal to rounding, not bit for bit
TOLERANCE = 1e-12


def synthetic_rows(seed: int, people: int, laps: int = 2, regret: bool = True) -> list[EpisodeRow]:
    """Random episodes with the awkward cases: a participant without a framework or a lap,
    unknown freezes, missing regret, episodes that never reach satisfaction."""
    rnd = random.Random(seed)
    rows = []
    for k in range(people):
        for fw in FRAMEWORKS:
            if rnd.random() < 0.1:
                continue  # this participant never ran this framework
            for lap in range(1, laps + 1):
                for task in range(rnd.choice([0, 1, 2, 3, 5])):  # 0: no episode in this lap
                    n = rnd.randint(1, 5)
                    ratings = tuple(rnd.randint(1, 7) for _ in range(n))
                    params = tuple((rnd.choice([10.0, 12.5, 20.0]), rnd.choice([0.1, 0.25])) for _ in range(n))
                    rows.append(
                        EpisodeRow(
                            participant=f"c{k:03d}",
                            framework=fw,
                            lap=lap,
                            task=f"t{task}",
                            ratings=ratings,
                            freezes=rnd.randint(0, n),
                            freeze_known=rnd.random() < 0.7,
                            params=params,
                            terminal_params=params[-1],
                            terminal_regret=rnd.random() * 3 if regret and rnd.random() < 0.8 else None,
                        )
                    )
    rnd.shuffle(rows)  # the pooled sums add in the rows' order: any order must give the same numbers
    return rows


def clusters_of(rows: list[EpisodeRow], framework: str, lap: int | None) -> list[list[EpisodeRow]]:
    people = sorted({r.participant for r in rows})
    return [
        [r for r in rows if r.participant == p and r.framework == framework and lap in (None, r.lap)] for p in people
    ]


def assert_same(fast: Any, reference: Any, tolerance: float = 0.0, path: str = "") -> float:
    """Equal structure and values (floats within `tolerance`); the largest difference seen."""
    if isinstance(reference, dict):
        assert fast.keys() == reference.keys(), path
        return max(
            [
                assert_same(fast[k], v, TOLERANCE if k in FLOAT_SUMS else tolerance, f"{path}/{k}")
                for k, v in reference.items()
            ]
            or [0.0]
        )
    if isinstance(reference, (list, tuple)):
        assert len(fast) == len(reference), path
        return max([assert_same(f, r, tolerance, path) for f, r in zip(fast, reference, strict=True)] or [0.0])
    if isinstance(reference, float) and isinstance(fast, float):
        if math.isnan(reference):
            assert math.isnan(fast), path
            return 0.0
        assert abs(fast - reference) <= tolerance, (path, fast, reference)
        return abs(fast - reference)
    assert type(fast) is type(reference) and fast == reference, (path, fast, reference)
    return 0.0


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("name", list(STATISTICS))
def test_every_statistic_takes_the_fast_path_and_gives_the_loops_numbers(name, seed):
    rows = synthetic_rows(seed, people=[1, 2, 3, 6][seed % 4])
    stat = STATISTICS[name]
    tolerance = TOLERANCE if name in FLOAT_SUMS else 0.0
    for fw in FRAMEWORKS:
        for lap in (1, 2, None):
            clusters = clusters_of(rows, fw, lap)
            assert _vector_sums(stat, clusters) is not None  # vectorised, not the fallback
            for level in (0.95, 0.8) if lap is None else (0.95,):
                fast = cluster_bootstrap_ci(clusters, stat, 150, seed, level)
                assert_same(fast, _reference_cluster_bootstrap_ci(clusters, stat, 150, seed, level), tolerance)
        pairs = list(zip(clusters_of(rows, fw, 1), clusters_of(rows, fw, 2), strict=True))
        fast = paired_difference_ci(pairs, stat, 150, seed)
        assert_same(fast, _reference_paired_difference_ci(pairs, stat, 150, seed), tolerance)


def test_no_resamples_one_participant_and_no_data_give_no_interval():
    rows = synthetic_rows(3, people=4)
    for name, stat in STATISTICS.items():
        clusters = clusters_of(rows, "f1", 1)
        assert cluster_bootstrap_ci(clusters, stat, 0) == _reference_cluster_bootstrap_ci(clusters, stat, 0)
        assert cluster_bootstrap_ci(clusters[:1], stat) == _reference_cluster_bootstrap_ci(clusters[:1], stat)
        empty: list[list[EpisodeRow]] = [[], []]
        assert cluster_bootstrap_ci(empty, stat) == _reference_cluster_bootstrap_ci(empty, stat), name


def test_statistics_that_are_no_sums_fall_back_to_the_loop_with_the_same_draws():
    rows = synthetic_rows(5, people=6)
    clusters = clusters_of(rows, "f2", None)

    def median_likert(items: list[EpisodeRow]) -> float | None:  # no sufficient sums: the general path
        return sorted(r.ratings[-1] for r in items)[len(items) // 2] if items else None

    assert cluster_bootstrap_ci(clusters, median_likert, 400, 2) == _reference_cluster_bootstrap_ci(
        clusters, median_likert, 400, 2
    )
    pairs = list(zip(clusters_of(rows, "f2", 1), clusters_of(rows, "f2", 2), strict=True))
    assert paired_difference_ci(pairs, median_likert, 400, 2) == _reference_paired_difference_ci(
        pairs, median_likert, 400, 2
    )
    # Exploration breadth counts a participant once: split over two clusters, its sums decline.
    breadth = STATISTICS["exploration_breadth"]
    split = [clusters[0][:1], clusters[0][1:], *clusters[1:]]
    assert _vector_sums(breadth, split) is None
    assert cluster_bootstrap_ci(split, breadth, 400) == _reference_cluster_bootstrap_ci(split, breadth, 400)


def test_non_finite_sums_fall_back_so_an_undrawn_nan_cannot_leak():
    def mean(items: list[float]) -> float | None:
        return sum(items) / len(items) if items else None

    stat = item_ratio(mean, lambda x: (x, 1.0))
    clusters = [[1.0, 2.0], [math.nan], [3.0], [math.inf, 4.0], [0.5]]
    assert _vector_sums(stat, clusters) is None
    assert_same(cluster_bootstrap_ci(clusters, stat, 500), _reference_cluster_bootstrap_ci(clusters, stat, 500))
    finite = [[0.1, 0.7], [0.2], [], [0.3, 0.9, 1.1]]  # float sums: to rounding
    assert isinstance(stat, SumsStatistic) and _vector_sums(stat, finite) is not None
    assert_same(cluster_bootstrap_ci(finite, stat, 500), _reference_cluster_bootstrap_ci(finite, stat, 500), TOLERANCE)


@pytest.mark.parametrize("n", [1, 2, 3, 9, 16, 17, 40])
def test_the_cached_sign_flips_give_the_same_test(n):
    rnd = random.Random(n)
    for seed in (0, 1):
        diffs = [round(rnd.uniform(-1, 1), rnd.choice([1, 3])) for _ in range(n)]
        for _ in range(2):  # the second call reads the cache
            assert paired_sign_flip_test(diffs, 5000, seed) == _reference_paired_sign_flip_test(diffs, 5000, seed)


@pytest.mark.parametrize(("seed", "people", "laps"), [(0, 3, 2), (1, 1, 2), (2, 5, 3), (3, 4, 1), (4, 10, 2)])
def test_summarize_equals_the_reference_summary(seed, people, laps):
    rows = synthetic_rows(seed, people, laps)
    fast = summarize(rows, list(FRAMEWORKS), laps, 100, seed)
    assert_same(fast, _reference_summarize(rows, list(FRAMEWORKS), laps, 100, seed))
    assert fast["frameworks"]["f1"]["all"]["ci95"]["regret"] is not None or people == 1
    # Without regret every number is a ratio of whole-number sums: the dicts are equal outright.
    rows = synthetic_rows(seed, people, laps, regret=False)
    assert summarize(rows, list(FRAMEWORKS), laps, 100, seed) == _reference_summarize(
        rows, list(FRAMEWORKS), laps, 100, seed
    )


def test_summarize_of_no_rows_and_of_an_absent_framework():
    assert summarize([], ["f1"], 2, 100) == _reference_summarize([], ["f1"], 2, 100)
    rows = [r for r in synthetic_rows(6, 4) if r.framework != "f3"]
    assert_same(summarize(rows, ["f3", "f1"], 2, 100), _reference_summarize(rows, ["f3", "f1"], 2, 100))
