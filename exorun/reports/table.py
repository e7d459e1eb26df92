"""Readable tables of per-lap metrics."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from rich.table import Table

from exorun.metrics.labels import caption, short

COLUMNS = tuple(
    (key, short(key), pattern)
    for key, pattern in (
        ("episodes", "{:d}"),
        ("one_shot_rate", "{:.0%}"),
        ("no_improvement_rate", "{:.0%}"),
        ("mean_terminal_likert", "{:.2f}"),
        ("mean_within_episode_gain", "{:+.2f}"),
        ("mean_iterations", "{:.2f}"),
    )
)


def fmt(value: Any, pattern: str) -> str:
    return "—" if value is None else pattern.format(value)


def lap_table(summary: Mapping[str, Any], title: str) -> Table:
    table = Table(title=title, title_justify="left")
    table.add_column("lap", justify="right")
    for _, header, _ in COLUMNS:
        table.add_column(header, justify="right")
    for lap, metrics in summary["laps"].items():
        table.add_row(lap.removeprefix("lap_"), *(fmt(metrics[k], p) for k, _, p in COLUMNS))
    table.caption = caption(*(key for key, _, _ in COLUMNS))
    return table
