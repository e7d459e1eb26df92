"""Episode and per-lap metrics as the thesis reports them (pilot results, ch. 5): one definition, used everywhere."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from exorun.records.interaction import Interaction

SATISFIED = 5


@dataclass(frozen=True)
class Episode:
    lap: int
    task: str
    ratings: tuple[int, ...]

    @property
    def one_shot(self) -> bool:
        return self.ratings[0] >= SATISFIED

    @property
    def loop_engaged(self) -> bool:
        return self.ratings[0] < SATISFIED and self.ratings[-1] >= SATISFIED

    @property
    def no_improvement(self) -> bool:
        return not self.one_shot and self.ratings[-1] <= self.ratings[0]

    @property
    def gain(self) -> int:
        return self.ratings[-1] - self.ratings[0]


def episodes_from_records(records: Iterable[Interaction]) -> list[Episode]:
    grouped: dict[tuple, list[Interaction]] = {}
    for r in records:
        grouped.setdefault((r.session_id, r.lap, r.task_index, r.episode), []).append(r)
    out = []
    for (_, lap, _, _), recs in sorted(grouped.items(), key=lambda kv: kv[0]):
        recs.sort(key=lambda r: r.iteration)
        out.append(Episode(lap, recs[0].task, tuple(r.likert for r in recs)))
    return out


def _mean(values: Sequence[float]) -> float | None:
    return sum(values) / len(values) if values else None


def episode_metrics(episodes: Sequence[Episode]) -> dict[str, float | int | None]:
    n = len(episodes)
    engaged = [e.gain for e in episodes if e.loop_engaged]
    return {
        "episodes": n,
        "one_shot_rate": _mean([float(e.one_shot) for e in episodes]),
        "no_improvement_rate": _mean([float(e.no_improvement) for e in episodes]),
        "mean_terminal_likert": _mean([float(e.ratings[-1]) for e in episodes]),
        "mean_within_episode_gain": _mean([float(g) for g in engaged]),
        "loop_engaged_episodes": len(engaged),
        "mean_iterations": _mean([float(len(e.ratings)) for e in episodes]),
    }


def per_lap_metrics(records: Iterable[Interaction], laps: int) -> dict[str, dict[str, Any]]:
    episodes = episodes_from_records(records)
    return {f"lap_{lap}": episode_metrics([e for e in episodes if e.lap == lap]) for lap in range(1, laps + 1)}
