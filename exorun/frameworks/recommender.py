"""F1 (single-shot interpreter) and F2 (few-shot recommender): the interpreter proposes
absolute values; the policy applies them, detects freezes, and (F2) keeps the exemplars.

One class covers both: F1 is `exemplars=False, loop=False`; F2 is `exemplars=True` with one
correction (`max_iterations=2`); the "F2 with the full loop" ablation only raises the cap.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from exorun.errors import ConfigError
from exorun.frameworks.base import Decision, FrameworkSettings, is_freeze
from exorun.interpret.base import Exemplar
from exorun.interpret.schema import Interpretation
from exorun.records.interaction import Interaction
from exorun.settings import Wiring, boolean
from exorun.types import Params

VALUE_TOLERANCE = 1e-9  # a proposal equals another within this (settings round-trip exactly through JSON)


def best_exemplar(history: Sequence[Interaction], task: str) -> Interaction | None:
    """The best-rated prior interaction for `task`; among equals the most recent."""
    best = None
    for rec in history:
        if rec.task == task and (best is None or rec.likert >= best.likert):
            best = rec
    return best


class ValueProposalPolicy:
    def __init__(self, name: str, *, exemplars: bool, loop: bool, max_iterations: int):
        self.name = name
        self.use_exemplars = exemplars
        self.loop = loop
        self.max_iterations = max_iterations
        self.asks_values = True
        self._history: list[Interaction] = []

    def rebuild(self, history: Sequence[Interaction]) -> None:
        self._history = [r for r in history if not r.decision.get("no_change")]

    def exemplar(self, task: str) -> Exemplar | None:
        if not self.use_exemplars:
            return None
        ex = best_exemplar(self._history, task)
        if ex is None:
            return None
        return Exemplar(ex.task, ex.transcript, ex.interpretation, ex.params_after, ex.likert)

    def propose(self, interpretation: Interpretation, current: Params, label: str) -> Decision:
        scale = current.scale_pct if interpretation.scale_pct is None else interpretation.scale_pct
        delay = current.delay_s if interpretation.delay_s is None else interpretation.delay_s
        return Decision(
            Params(float(scale), float(delay)),
            # deterministic: the interpreter's values are the proposal (propensity 1)
            {"freeze": is_freeze(interpretation, current), "exemplar_used": self.use_exemplars, "propensity": 1.0},
        )

    def action_probability(
        self, interpretation: Interpretation, current: Params, label: str, proposed: Params
    ) -> float:
        """1 if `propose` returns `proposed` (within 1e-9 per parameter), else 0: it is deterministic."""
        mine = self.propose(interpretation, current, label).params
        same = (
            abs(mine.scale_pct - proposed.scale_pct) <= VALUE_TOLERANCE
            and abs(mine.delay_s - proposed.delay_s) <= VALUE_TOLERANCE
        )
        return 1.0 if same else 0.0

    def learn(self, record: Interaction) -> None:
        self._history.append(record)


@dataclass(frozen=True, kw_only=True)
class ValuesSettings(FrameworkSettings):
    """`framework=f1|f2|f2_loop`: the interpreter proposes absolute values."""

    KIND = "values"

    exemplars: bool = boolean()  # show the best-rated prior interaction for the task (F2)

    def check(self) -> None:
        if not self.loop and self.max_iterations != 1:
            raise ConfigError(f"`{self.key('max_iterations')}` must be 1 when `{self.key('loop')}` is false.")

    def build(self, wiring: Wiring) -> ValueProposalPolicy:
        return ValueProposalPolicy(
            self.name, exemplars=self.exemplars, loop=self.loop, max_iterations=self.max_iterations
        )
