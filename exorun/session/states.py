"""Session states, the allowed transitions between them, and the event each change emits."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from enum import StrEnum
from typing import Any


class State(StrEnum):
    SETUP = "setup"
    CALIBRATE = "calibrate"
    LAP_START = "lap_start"
    TASK_START = "task_start"
    EPISODE_START = "episode_start"
    ITERATION = "iteration"
    TASK_END = "task_end"
    LAP_END = "lap_end"
    DONE = "done"
    ABORTED = "aborted"


S = State
TRANSITIONS: dict[State, frozenset[State]] = {
    S.SETUP: frozenset({S.CALIBRATE, S.LAP_START, S.DONE}),  # DONE: resuming a finished run
    S.CALIBRATE: frozenset({S.LAP_START}),
    S.LAP_START: frozenset({S.TASK_START}),
    # ITERATION straight from TASK_START only when resuming inside an episode.
    S.TASK_START: frozenset({S.EPISODE_START, S.ITERATION, S.TASK_END}),
    S.EPISODE_START: frozenset({S.ITERATION}),
    S.ITERATION: frozenset({S.ITERATION, S.TASK_END}),
    S.TASK_END: frozenset({S.TASK_START, S.LAP_END}),
    S.LAP_END: frozenset({S.LAP_START, S.DONE}),
    S.DONE: frozenset(),
    S.ABORTED: frozenset(),
}
TERMINAL = frozenset({S.DONE, S.ABORTED})


class TransitionError(RuntimeError):
    pass


def check_transition(src: State, dst: State) -> None:
    if dst is not S.ABORTED and dst not in TRANSITIONS[src]:
        raise TransitionError(f"illegal transition {src.value} → {dst.value}")


@dataclass(frozen=True)
class Event:
    seq: int
    src: str
    dst: str
    lap: int
    task_index: int
    task: str | None
    episode: int
    iteration: int
    wall_time: float
    info: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def make_event(seq: int, src: State, dst: State, cursor: Any, info: dict[str, Any]) -> Event:
    return Event(
        seq=seq,
        src=src.value,
        dst=dst.value,
        lap=cursor.lap,
        task_index=cursor.task_index,
        task=cursor.task_name,
        episode=cursor.episode,
        iteration=cursor.iteration,
        wall_time=time.time(),
        info=info,
    )
