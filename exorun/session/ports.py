"""What the session needs of the parts it drives, as typing Protocols.

The session calls every method below unconditionally. The optional parts of a participant
(re-prompts, answering a question asked back, showing a record, a closing questionnaire, a
patience limit) have do-nothing
defaults in `BaseParticipant`, so a participant implements only what it does. Trackers
(`exorun.tracking`: `NullTracker` is the do-nothing one) and speech front-ends
(`exorun.perception.asr`, whose `Speech` protocol this re-uses) satisfy theirs structurally:
neither package imports the session.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Protocol, runtime_checkable

from exorun.perception.asr import Heard, Speech, Utterance
from exorun.records.interaction import Interaction
from exorun.types import Params

__all__ = [
    "BaseParticipant",
    "Heard",
    "Participant",
    "RecordListener",
    "Speech",
    "Tracker",
    "Utterance",
]


@runtime_checkable
class Participant(Protocol):
    """The person (or the simulation of one) the session asks and the operator guides."""

    # "human": a person's session is never replayed exactly on resume (their context is recaptured).
    kind: str
    # Iterations after which the participant gives up on an episode; None: no limit of their own.
    patience_iterations: int | None

    def begin_task(self, task: str, environment: str) -> None: ...

    def wants_episode(self, current: Params, label: str) -> bool: ...

    def utter(self, current: Params, label: str) -> Utterance: ...

    def rate(self, current: Params, label: str) -> int: ...

    def reprompt(self, reason: str) -> None:
        """Nothing intelligible was heard (`reason` says why): ask again."""

    def clarify(self, question: str, current: Params, label: str) -> Utterance:
        """The request was unclear: ask `question` ("Stronger or weaker?") about the setting
        `current` just walked, and return the answer (`label`: "L1/T0/I2/Q1", the first question
        of that iteration)."""

    def observe(self, record: Interaction, device: dict[str, Any]) -> None:
        """An iteration's record is durable (the operator console shows it)."""

    def finish(self, session_id: str) -> dict[str, Any] | None:
        """After the last lap: the questionnaire's answers, or None for none."""


class BaseParticipant:
    """Do-nothing defaults for a `Participant`'s optional parts; subclasses implement
    `begin_task`, `wants_episode`, `utter` and `rate`."""

    kind: str = "simulated"
    patience_iterations: int | None = None

    def reprompt(self, reason: str) -> None:
        return None

    def clarify(self, question: str, current: Params, label: str) -> Utterance:
        """No answer (a participant that cannot be asked back): the request stays unclear, so
        no policy step is taken on it."""
        return Utterance(text="")

    def observe(self, record: Interaction, device: dict[str, Any]) -> None:
        return None

    def finish(self, session_id: str) -> dict[str, Any] | None:
        return None


@runtime_checkable
class Tracker(Protocol):
    """Where a session's progress is mirrored (MLflow); the run's files stay the record."""

    def start(self, session_id: str, resumed: bool = False) -> None: ...

    def catch_up(self, records: Sequence[Interaction]) -> None: ...

    def log_iteration(self, record: Interaction, step: int) -> None: ...

    def log_lap(self, lap: int, metrics: Mapping[str, Any]) -> None: ...

    def finish(self, status: str, summary: dict[str, Any] | None = None) -> None: ...

    def describe(self) -> str | None:
        """One line for the operator: where the run is being logged (None: nowhere)."""


class RecordListener(Protocol):
    """Told after each record is durable in the run's interactions.jsonl, before the participant's
    history has it; `count` is how many records the run file then holds (a resume's included)."""

    def __call__(self, record: Interaction, count: int) -> None: ...
