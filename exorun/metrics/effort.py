"""What personalisation costs the person, per lap: episodes started, iterations walked, and
iterations to satisfaction with an unsatisfied episode counted at the cap.

The thesis's episode metrics (`exorun.metrics.episodes`) look only at the episodes that were
started. A policy that sets a task's assistance before anyone asks (F4's pre-emption) starts
fewer; these metrics count per task walked, so a task that needed no episode counts as
satisfied at zero iterations, and policies with and without pre-emption compare on one scale.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from exorun.metrics.episodes import SATISFIED, Episode

# An episode that never reached ≥ 5 costs this many iterations, whatever the framework's own
# cap (F1 stops after one, the person may give up after three): F3's cap, one scale for all.
UNSATISFIED_COST = 6


def capped_iterations(episode: Episode, cap: int = UNSATISFIED_COST) -> int:
    """Iterations to satisfaction: the episode's length if it ended at ≥ 5, else `cap`."""
    return len(episode.ratings) if episode.ratings[-1] >= SATISFIED else cap


def lap_effort(episodes: Sequence[Episode], tasks: int, cap: int = UNSATISFIED_COST) -> dict[str, Any]:
    """One participant's lap: `episodes` are the lap's episodes, `tasks` the tasks walked in it."""
    if tasks <= 0 or len(episodes) > tasks:
        raise ValueError(f"a lap of {tasks} task(s) cannot hold {len(episodes)} episode(s)")
    one_try = sum(1 for e in episodes if e.ratings[0] >= SATISFIED)
    return {
        "tasks": tasks,
        "episodes_started": len(episodes),
        "iterations": sum(len(e.ratings) for e in episodes),
        "capped_iterations": sum(capped_iterations(e, cap) for e in episodes),
        # per task: no episode needed, or the first change satisfied
        "task_one_shot_rate": (tasks - len(episodes) + one_try) / tasks,
        "episode_one_shot_rate": one_try / len(episodes) if episodes else None,
        "capped_iterations_per_episode": (
            sum(capped_iterations(e, cap) for e in episodes) / len(episodes) if episodes else None
        ),
    }
