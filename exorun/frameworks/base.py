"""The policy interface every framework (F1, F2, F3 and ablations) implements."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

from exorun.interpret.schema import Interpretation
from exorun.types import Params


@dataclass(frozen=True)
class Decision:
    params: Params
    detail: dict[str, Any] = field(default_factory=dict)


class Policy(Protocol):
    name: str
    loop: bool  # iterate while the rating is below threshold
    max_iterations: int

    def rebuild(self, history: Sequence[dict[str, Any]]) -> None:
        """Retrain from a participant's full persisted history (records as dicts)."""

    def propose(self, interpretation: Interpretation, current: Params, label: str) -> Decision: ...

    def learn(self, interpretation: Interpretation, decision: Decision, reward: float) -> None: ...


def likert_reward(likert: int) -> float:
    """Likert 1..7 mapped linearly to [−1, 1] (thesis §3.6.8)."""
    if not 1 <= int(likert) <= 7:
        raise ValueError(f"Likert rating must be 1..7, got {likert!r}")
    return (int(likert) - 4) / 3.0
