"""The one catalogue of metric names: the key a summary stores, the short header a console
table prints, the longer label a report or figure prints, and whether it is a rate (shown in
per cent). Tables, reports, figures, the study table and the sweep summary all read it, so a
metric is named the same way everywhere."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Metric:
    key: str
    short: str  # a console table's column header
    long: str  # a report row, a figure's axis
    rate: bool = False  # a fraction in [0, 1], shown in %
    definition: str = ""


GAIN = "last − first over loop-engaged episodes"
METRICS: dict[str, Metric] = {
    m.key: m
    for m in (
        Metric("episodes", "episodes", "episodes"),
        Metric("one_shot_rate", "one-shot", "one-shot", True, "first rating ≥ 5"),
        Metric("no_improvement_rate", "no-improve", "no improvement", True, "not one-shot and last ≤ first"),
        Metric("mean_terminal_likert", "end Likert", "terminal Likert", definition="the episode's last rating"),
        Metric(
            "mean_within_episode_gain",
            "gain",
            "within-episode gain",
            definition="last − first over loop-engaged episodes",
        ),
        Metric("mean_iterations", "iters/ep", "iterations per episode"),
        Metric("satisfied_rate", "satisfied", "satisfied rate", True, "episodes whose last rating is ≥ 5"),
        Metric(
            "iterations_to_satisfaction",
            "iters to ≥5",
            "iterations to satisfaction (satisfied episodes only)",
            definition="mean iterations of the episodes that reached ≥ 5: read beside the satisfied rate",
        ),
        Metric(
            "freeze_rate", "freeze", "freeze rate", True, "the interpreter names a change but proposes no new values"
        ),
        Metric("exploration_breadth", "breadth", "exploration breadth"),
        Metric("regret", "regret", "regret (simulator)", definition="Likert points lost against the hidden optimum"),
    )
}


def short(key: str) -> str:
    return METRICS[key].short


def long(key: str) -> str:
    return METRICS[key].long


def caption(*keys: str) -> str:
    """`short: definition` for each key that has one, as a table's caption."""
    return " · ".join(f"{METRICS[k].short}: {METRICS[k].definition}" for k in keys if METRICS[k].definition)
