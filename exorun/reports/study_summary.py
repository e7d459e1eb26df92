"""A study's numbers: per framework × lap metrics with participant-bootstrap 95 % CIs,
recomputed from the sessions' interactions.jsonl (and, in simulation, the oracle file)."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from exorun.metrics.episodes import SATISFIED, Episode, episode_metrics
from exorun.metrics.stats import (
    ClusterSums,
    SumsStatistic,
    _reference_cluster_bootstrap_ci,
    _reference_paired_difference_ci,
    _reference_paired_sign_flip_test,
    cluster_bootstrap_ci,
    distinct_bootstrap_resamples,
    item_ratio,
    paired_difference_ci,
    paired_sign_flip_test,
)
from exorun.records.interaction import Interaction

# Thesis ch. 5 (F3, lap 1 → lap 2, n = 3) and §6.1 (F1 freeze rate). Reported, not simulated.
THESIS_REPORTED: dict[str, dict[str, dict[str, float]]] = {
    "f3": {
        "lap_1": {
            "one_shot_rate": 0.15,
            "no_improvement_rate": 0.31,
            "mean_terminal_likert": 5.15,
            "mean_within_episode_gain": 3.71,
        },
        "lap_2": {
            "one_shot_rate": 0.56,
            "no_improvement_rate": 0.0,
            "mean_terminal_likert": 5.67,
            "mean_within_episode_gain": 2.75,
        },
    },
    "f1": {"all": {"freeze_rate": 0.138}},
}


@dataclass(frozen=True)
class EpisodeRow:
    participant: str
    framework: str
    lap: int
    task: str
    ratings: tuple[int, ...]
    freezes: int
    freeze_known: bool
    params: tuple[tuple[float, float], ...]
    terminal_params: tuple[float, float]
    terminal_regret: float | None

    @property
    def episode(self) -> Episode:
        return Episode(self.lap, self.task, self.ratings)


def episode_rows(records: Iterable[Interaction], regret: dict[str, float] | None = None) -> list[EpisodeRow]:
    grouped: dict[tuple, list[Interaction]] = {}
    for r in records:
        grouped.setdefault((r.session_id, r.lap, r.task_index, r.episode), []).append(r)
    rows = []
    for key in sorted(grouped):
        recs = sorted(grouped[key], key=lambda r: r.iteration)
        last = recs[-1]
        freeze_flags = [r.decision.get("freeze") for r in recs]
        rows.append(
            EpisodeRow(
                participant=last.participant,
                framework=last.framework,
                lap=last.lap,
                task=last.task,
                ratings=tuple(r.likert for r in recs),
                freezes=sum(bool(f) for f in freeze_flags),
                freeze_known=any(f is not None for f in freeze_flags),
                params=tuple((r.params_after.scale_pct, r.params_after.delay_s) for r in recs),
                terminal_params=(last.params_after.scale_pct, last.params_after.delay_s),
                terminal_regret=None if regret is None else regret.get(last.record_id),
            )
        )
    return rows


def _mean(values: Sequence[float]) -> float | None:
    return sum(values) / len(values) if values else None


def _iterations_to_satisfaction(rows: list[EpisodeRow]) -> float | None:
    return _mean([len(r.ratings) for r in rows if r.ratings[-1] >= SATISFIED])


def _satisfied_rate(rows: list[EpisodeRow]) -> float | None:
    """Episodes that ended at ≥ 5 (iterations to satisfaction counts only these: shown beside it)."""
    return _mean([1.0 if r.ratings[-1] >= SATISFIED else 0.0 for r in rows])


def _freeze_rate(rows: list[EpisodeRow]) -> float | None:
    known = [r for r in rows if r.freeze_known]
    n = sum(len(r.ratings) for r in known)
    return sum(r.freezes for r in known) / n if n else None


def _exploration_breadth(rows: list[EpisodeRow]) -> float | None:
    """Distinct (scale, delay) settings proposed per participant (low = anchoring)."""
    people = {r.participant for r in rows}
    distinct = {(r.participant, p) for r in rows for p in r.params}
    return len(distinct) / len(people) if people else None


def _regret(rows: list[EpisodeRow]) -> float | None:
    return _mean([r.terminal_regret for r in rows if r.terminal_regret is not None])


def _metric(name: str) -> Callable[[list[EpisodeRow]], float | None]:
    return lambda rows: episode_metrics([r.episode for r in rows])[name]  # type: ignore[return-value]


def _per_episode(name: str, term: Callable[[Episode], tuple[float, float]]) -> SumsStatistic[EpisodeRow]:
    """An `episode_metrics` mean as Σ numerator / Σ denominator over episodes (its bootstrap's sums);
    the flags come from `Episode`, so the definition stays the one in exorun.metrics.episodes."""
    return item_ratio(_metric(name), lambda r: term(r.episode))


def _episode_count_sums(clusters: Sequence[Sequence[EpisodeRow]]) -> ClusterSums:
    return ClusterSums(np.array([float(len(c)) for c in clusters]))


def _exploration_breadth_sums(clusters: Sequence[Sequence[EpisodeRow]]) -> ClusterSums | None:
    """Distinct settings and 1 per participant present, each counted once however often drawn;
    only where each cluster is one participant (else the per-resample path)."""
    owners = [{r.participant for r in c} for c in clusters]
    if any(len(o) > 1 for o in owners) or len(set().union(*owners)) != sum(map(len, owners)):
        return None
    settings = [float(len({p for r in c for p in r.params})) for c in clusters]
    return ClusterSums(np.array(settings), np.array([float(bool(c)) for c in clusters]), distinct=True)


def _if(flag: bool, value: float) -> tuple[float, float]:
    return (value, 1.0) if flag else (0.0, 0.0)


# Every statistic has per-participant sums (a ratio of them; exploration breadth counts a
# participant drawn twice once), so its bootstrap is one matrix product
# (exorun.metrics.stats.SumsStatistic); calling one is calling its definition.
STATISTICS: dict[str, Callable[[list[EpisodeRow]], float | None]] = {
    "episodes": SumsStatistic(lambda rows: float(len(rows)), _episode_count_sums),
    "one_shot_rate": _per_episode("one_shot_rate", lambda e: (float(e.one_shot), 1.0)),
    "no_improvement_rate": _per_episode("no_improvement_rate", lambda e: (float(e.no_improvement), 1.0)),
    "mean_terminal_likert": _per_episode("mean_terminal_likert", lambda e: (float(e.ratings[-1]), 1.0)),
    "mean_within_episode_gain": _per_episode("mean_within_episode_gain", lambda e: _if(e.loop_engaged, e.gain)),
    "satisfied_rate": item_ratio(_satisfied_rate, lambda r: (float(r.ratings[-1] >= SATISFIED), 1.0)),
    "iterations_to_satisfaction": item_ratio(
        _iterations_to_satisfaction, lambda r: _if(r.ratings[-1] >= SATISFIED, len(r.ratings))
    ),
    "freeze_rate": item_ratio(
        _freeze_rate, lambda r: (float(r.freezes), float(len(r.ratings))) if r.freeze_known else (0.0, 0.0)
    ),
    "exploration_breadth": SumsStatistic(_exploration_breadth, _exploration_breadth_sums),
    # float sums: its CIs match the per-resample loop to rounding (≈ 1e-16 relative), not bit for bit
    "regret": item_ratio(_regret, lambda r: _if(r.terminal_regret is not None, r.terminal_regret or 0.0)),
}

COMPARED = ("one_shot_rate", "mean_terminal_likert", "no_improvement_rate")


def summarize(
    rows: list[EpisodeRow], frameworks: Sequence[str], laps: int, resamples: int = 2000, seed: int = 0
) -> dict[str, Any]:
    out: dict[str, Any] = {"frameworks": {}, "comparisons": {}}
    people = sorted({r.participant for r in rows})
    # One pass: each (framework, lap) cell's rows per participant, in the rows' order (the order
    # the pooled sums add in); lap None is all of a framework's laps.
    seat = {p: i for i, p in enumerate(people)}
    cells: dict[tuple[str, int | None], list[list[EpisodeRow]]] = {}
    for r in rows:
        for lap in (r.lap, None):
            cells.setdefault((r.framework, lap), [[] for _ in people])[seat[r.participant]].append(r)

    def clusters_of(fw: str, lap: int | None) -> list[list[EpisodeRow]]:
        return cells.get((fw, lap)) or [[] for _ in people]

    for fw in frameworks:
        per_lap: dict[str, Any] = {}
        for lap in [*range(1, laps + 1), None]:
            clusters = clusters_of(fw, lap)
            values, cis = {}, {}
            for name, stat in STATISTICS.items():
                est, lo, hi = cluster_bootstrap_ci(clusters, stat, resamples, seed)
                values[name] = est
                cis[name] = None if lo is None else [lo, hi]
            values["episodes"] = sum(map(len, clusters))
            per_lap["all" if lap is None else f"lap_{lap}"] = {**values, "ci95": cis}
        out["frameworks"][fw] = per_lap
        if laps >= 2:
            pairs = list(zip(clusters_of(fw, 1), clusters_of(fw, laps), strict=True))
            out["comparisons"][f"{fw}_lap{laps}_minus_lap1"] = _compare(pairs, resamples, seed)
    out["participants"] = people
    out["thesis_reported"] = THESIS_REPORTED
    return out


def _compare(pairs: list[tuple[list[EpisodeRow], list[EpisodeRow]]], resamples: int, seed: int) -> dict[str, Any]:
    comp = {}
    for name in COMPARED:
        stat = STATISTICS[name]
        est, lo, hi = paired_difference_ci(pairs, stat, resamples, seed)
        test = paired_sign_flip_test(_per_participant_differences(pairs, stat), seed=seed)
        comp[name] = {
            "difference": est,  # pooled over episodes, last lap − lap 1
            "ci95": None if lo is None else [lo, hi],  # paired participant bootstrap of it
            "participants": test.n,
            "mean_participant_difference": test.mean_difference,
            "p_value": test.p_value,  # exact sign-flip test of the per-participant differences
            "min_attainable_p": test.min_attainable_p,
            "effect_size_dz": test.effect_size_dz,
            "distinct_bootstrap_resamples": distinct_bootstrap_resamples(len(pairs)),
            # From the test, never from a bootstrap CI: with 3 people that CI has 10 distinct
            # resamples and excludes 0 whenever all three move the same way.
            "significant": test.p_value is not None and test.p_value < 0.05,
        }
    return comp


def _reference_summarize(
    rows: list[EpisodeRow], frameworks: Sequence[str], laps: int, resamples: int = 2000, seed: int = 0
) -> dict[str, Any]:
    """`summarize` as it was before its bootstrap was vectorised (per-resample loops, rows filtered
    per participant, sign matrices rebuilt per test): the oracle of tests/test_fast_bootstrap.py
    and bench/bench_analysis.py."""
    out: dict[str, Any] = {"frameworks": {}, "comparisons": {}}
    people = sorted({r.participant for r in rows})
    for fw in frameworks:
        per_lap: dict[str, Any] = {}
        for lap in [*range(1, laps + 1), None]:
            subset = [r for r in rows if r.framework == fw and (lap is None or r.lap == lap)]
            clusters = [[r for r in subset if r.participant == p] for p in people]
            values, cis = {}, {}
            for name, stat in STATISTICS.items():
                est, lo, hi = _reference_cluster_bootstrap_ci(clusters, stat, resamples, seed)
                values[name] = est
                cis[name] = None if lo is None else [lo, hi]
            values["episodes"] = len(subset)
            per_lap["all" if lap is None else f"lap_{lap}"] = {**values, "ci95": cis}
        out["frameworks"][fw] = per_lap
        if laps >= 2:
            pairs = [
                (
                    [r for r in rows if r.framework == fw and r.participant == p and r.lap == 1],
                    [r for r in rows if r.framework == fw and r.participant == p and r.lap == laps],
                )
                for p in people
            ]
            comp = {}
            for name in COMPARED:
                stat = STATISTICS[name]
                est, lo, hi = _reference_paired_difference_ci(pairs, stat, resamples, seed)
                test = _reference_paired_sign_flip_test(_per_participant_differences(pairs, stat), seed=seed)
                comp[name] = {
                    "difference": est,
                    "ci95": None if lo is None else [lo, hi],
                    "participants": test.n,
                    "mean_participant_difference": test.mean_difference,
                    "p_value": test.p_value,
                    "min_attainable_p": test.min_attainable_p,
                    "effect_size_dz": test.effect_size_dz,
                    "distinct_bootstrap_resamples": distinct_bootstrap_resamples(len(pairs)),
                    "significant": test.p_value is not None and test.p_value < 0.05,
                }
            out["comparisons"][f"{fw}_lap{laps}_minus_lap1"] = comp
    out["participants"] = people
    out["thesis_reported"] = THESIS_REPORTED
    return out


def _per_participant_differences(
    pairs: Sequence[tuple[list[EpisodeRow], list[EpisodeRow]]], stat: Callable[[list[EpisodeRow]], float | None]
) -> list[float]:
    """statistic(last lap) − statistic(lap 1) for each participant with both (the test's units)."""
    out = []
    for first, last in pairs:
        a, b = stat(first), stat(last)
        if a is not None and b is not None:
            out.append(b - a)
    return out


def settled_params(rows: list[EpisodeRow], framework: str) -> dict[tuple[str, str], tuple[float, float]]:
    """Last terminal (scale, delay) per participant and task — thesis Fig 5.3."""
    out: dict[tuple[str, str], tuple[float, float]] = {}
    for r in rows:
        if r.framework == framework:
            out[(r.participant, r.task)] = r.terminal_params
    return out
