"""The policy interface every framework (F1, F2, F3 and ablations) implements."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

from exorun.interpret.base import Exemplar
from exorun.interpret.schema import Interpretation
from exorun.records.interaction import Interaction
from exorun.settings import Option, boolean, choice, integer, matching
from exorun.types import Params


@dataclass(frozen=True)
class Decision:
    params: Params
    detail: dict[str, Any] = field(default_factory=dict)


class Policy(Protocol):
    name: str
    loop: bool  # iterate while the rating is below threshold
    max_iterations: int
    asks_values: bool  # the interpreter is asked for absolute values (F1/F2)

    def rebuild(self, history: Sequence[Interaction]) -> None:
        """Retrain from a participant's full persisted history (validated on read)."""

    def exemplar(self, task: str) -> Exemplar | None:
        """A prior interaction to show the interpreter (F2), or None."""

    def propose(self, interpretation: Interpretation, current: Params, label: str) -> Decision: ...

    def learn(self, record: Interaction) -> None:
        """One rated interaction, exactly as recorded."""


class Preempting(Protocol):
    """A policy that sets a task's assistance at the task's start, before anyone asks (F4).

    The session reads the scene (frame + pelvis pitch, through the interpreter with no words)
    and asks for the setting to walk the task with; None keeps the setting carried over."""

    def preempt(self, scene: Interpretation, current: Params, label: str) -> Decision | None: ...


class Scoring(Protocol):
    """A policy that can say how likely it was to propose a setting (off-policy evaluation).

    Every decision of such a policy records `detail["propensity"]`: the probability with which
    the proposed setting was chosen, given what the policy knew then."""

    def action_probability(
        self, interpretation: Interpretation, current: Params, label: str, proposed: Params
    ) -> float:
        """P(this policy, in its current state, proposes `proposed` for this request), in [0, 1]."""
        ...


def is_freeze(interpretation: Interpretation, current: Params) -> bool:
    """The interpreter names a change but proposes the values already in force (thesis §6.1)."""
    if interpretation.parameters_to_change == "none":
        return False
    scale = current.scale_pct if interpretation.scale_pct is None else interpretation.scale_pct
    delay = current.delay_s if interpretation.delay_s is None else interpretation.delay_s
    return abs(scale - current.scale_pct) < 1e-9 and abs(delay - current.delay_s) < 1e-9


def likert_reward(likert: int) -> float:
    """Likert 1..7 mapped linearly to [−1, 1] (thesis §3.6.8)."""
    if not 1 <= int(likert) <= 7:
        raise ValueError(f"Likert rating must be 1..7, got {likert!r}")
    return (int(likert) - 4) / 3.0


@dataclass(frozen=True, kw_only=True)
class FrameworkSettings(Option):
    """The keys every `framework=` option has; subclasses build their policy."""

    SECTION = "framework"

    name: str = matching(r"[A-Za-z0-9_-]{1,32}", "use 1–32 letters, digits, - or _ (it names runs and records).")
    loop: bool = boolean()  # iterate while the rating is below threshold
    max_iterations: int = integer(1, 100)
    learn_from: str = choice("own", "all")  # the session's history filter (see `session_spec`)
