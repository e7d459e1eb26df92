"""What every interpreter receives and returns: rules (offline), Ollama and OpenAI-compatible."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

from exorun.interpret.schema import Interpretation
from exorun.types import Frame, Params

# What an unclear request is missing: "direction" (stronger or weaker? earlier or later?),
# "parameter" (the strength or the timing?), "repeat" (nothing usable was understood).
CLARIFY_KINDS = ("direction", "parameter", "repeat")


@dataclass(frozen=True)
class Exemplar:
    """F2's best-rated prior interaction for the task, as the interpreter is shown it."""

    task: str
    transcript: str
    interpretation: Interpretation
    params: Params  # what it applied
    likert: int


@dataclass(frozen=True)
class InterpreterInput:
    transcript: str
    pelvis_pitch_deg: float  # relative to the participant's calibrated baseline
    frame: Frame | None
    current: Params
    ask_values: bool = False  # F1/F2 ask for absolute values too
    exemplar: Exemplar | None = None  # F2's best-rated prior interaction
    key: str = ""  # protocol position; seeds the failure injection of `noisy_rules` only


@dataclass(frozen=True)
class InterpreterOutput:
    interpretation: Interpretation
    latency_s: float
    notes: tuple[str, ...] = ()
    meta: dict[str, Any] = field(default_factory=dict)  # name, prompt version, attempts, fallback, …
    no_change: bool = False  # the guard's "no change" fallback: the policy must not act
    # How sure the interpreter is of parameters_to_change + direction, in [0, 1] (1.0: it does
    # not say). A VLM reply carries none of its own, so remote interpreters leave 1.0.
    confidence: float = 1.0
    # The question worth asking before a policy step is spent, or None: one of CLARIFY_KINDS.
    clarify: str | None = None


class Interpreter(Protocol):
    name: str

    def check(self) -> None:
        """Before a session starts: a server that is down or lacks the model fails here (an
        offline interpreter has nothing to check)."""

    def interpret(self, request: InterpreterInput) -> InterpreterOutput: ...
