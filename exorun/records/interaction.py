"""The interaction record: one per iteration, the source of truth for every analysis.

`Interaction` is the one definition: its fields carry their JSON Schema, and `RECORD_SCHEMA`
(the documented contract, docs/records.md) is generated from them. Tests validate every record
a session writes against it, and every reader (`exorun.records.validate`) checks each record
it reads back against it before a policy may learn from it.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

from exorun.interpret.base import CLARIFY_KINDS
from exorun.interpret.clarify import ASR_KEYS, TRIGGERS
from exorun.interpret.schema import INTERPRETATION_SCHEMA, Interpretation
from exorun.safety import DELAY_MAX_S, SCALE_MAX_PCT
from exorun.types import Params

RECORD_VERSION = 1

EPISODE_ENDS = ("satisfied", "iteration_cap", "gave_up", "single_shot")
PARAMS_SCHEMA = {
    "type": "object",
    "additionalProperties": False,
    "required": ["scale_pct", "delay_s"],
    "properties": {
        "scale_pct": {"type": "number", "minimum": 0, "maximum": SCALE_MAX_PCT},
        "delay_s": {"type": "number", "minimum": 0, "maximum": DELAY_MAX_S},
    },
}
INTERPRETER_SCHEMA = {
    "type": "object",
    "required": ["name", "notes"],
    "properties": {
        "name": {"type": "string"},
        "notes": {"type": "array", "items": {"type": "string"}},
        "prompt_version": {"type": "string"},
        "attempts": {"type": "integer", "minimum": 0},
        "fallback": {"enum": [None, "rules", "no_change"]},
        "unsafe": {"type": "array", "items": {"type": "string"}},
    },
}
SPEECH_SCHEMA = {
    "type": "object",
    "required": ["source", "reprompts"],
    "properties": {
        "source": {"type": "string"},
        "reprompts": {"type": "integer", "minimum": 0},
        "audio": {"type": "array", "items": {"type": "string"}},
        "intended_text": {"type": "string"},
        "asr": {"type": "object"},
    },
}
CONTEXT_SCHEMA = {
    "type": "object",
    "additionalProperties": False,
    "required": ["recaptured"],
    "properties": {"recaptured": {"const": True}},
}
# The interpretation schema without its own "$schema" (the same dialect): a nested one makes each
# validation set up a separate resource, about a quarter of the time a reader spends.
_INTERPRETATION = {k: v for k, v in INTERPRETATION_SCHEMA.items() if k != "$schema"}
# One question the session asked back before a policy step (exorun.interpret.clarify) and its answer.
CLARIFICATION_SCHEMA = {
    "type": "object",
    "additionalProperties": False,
    "required": ["kind", "trigger", "question", "transcript", "heard", "asr", "interpretation", "confidence"],
    "properties": {
        "kind": {"enum": list(CLARIFY_KINDS)},
        "trigger": {"enum": list(TRIGGERS)},
        "question": {"type": "string", "minLength": 1},
        "transcript": {"type": "string"},  # the answer as heard
        "heard": {"type": "boolean"},  # false: the ASR heard nothing usable (no interpretation)
        "asr": {
            "type": "object",
            "additionalProperties": False,
            "properties": {k: {"type": "number"} for k in ASR_KEYS},
        },
        "interpretation": {"oneOf": [{"type": "null"}, _INTERPRETATION]},  # the answer's own reading
        "confidence": {"type": ["number", "null"], "minimum": 0, "maximum": 1},
        "audio": {"type": "string"},  # the answer's recording, when kept
    },
}
CLARIFICATIONS_SCHEMA = {"type": "array", "minItems": 1, "items": CLARIFICATION_SCHEMA}


@dataclass(frozen=True)
class Clarification:
    """One question asked back and its answer, in the order asked."""

    kind: str  # what was asked: one of CLARIFY_KINDS
    trigger: str  # why: one of exorun.interpret.clarify.TRIGGERS
    question: str
    transcript: str
    heard: bool
    asr: dict[str, float]  # the answer's ASR measures, those the recogniser gave
    interpretation: Interpretation | None
    confidence: float | None
    audio: str | None = None

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {f.name: getattr(self, f.name) for f in fields(self)}
        d["asr"] = dict(self.asr)
        d["interpretation"] = None if self.interpretation is None else self.interpretation.to_dict()
        if self.audio is None:
            del d["audio"]
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Clarification:
        interpretation = d["interpretation"]
        return cls(
            kind=d["kind"],
            trigger=d["trigger"],
            question=d["question"],
            transcript=d["transcript"],
            heard=d["heard"],
            asr=dict(d["asr"]),
            interpretation=None if interpretation is None else Interpretation(**interpretation),
            confidence=d["confidence"],
            audio=d.get("audio"),
        )


def _schema_of(schema: dict[str, Any], optional: bool = False) -> dict[str, Any]:
    """A record field's metadata: its JSON Schema (`RECORD_SCHEMA` is generated from these);
    `optional`: a record read back may lack it."""
    return {"schema": schema, "optional": optional}


@dataclass(frozen=True)
class Interaction:
    """One iteration of one episode, as recorded. The order of the fields is the order of the
    keys in `interactions.jsonl`; each field carries its JSON Schema (`RECORD_SCHEMA`)."""

    # The consistency of record_id with session_id/lap/task_index/iteration, and of reward
    # with likert, is checked in exorun.records.validate (JSON Schema cannot express it).
    record_id: str = field(metadata=_schema_of({"type": "string", "pattern": "^.+/L[0-9]+/T[0-9]+/I[0-9]+$"}))
    session_id: str = field(metadata=_schema_of({"type": "string", "minLength": 1}))
    participant: str = field(metadata=_schema_of({"type": "string", "minLength": 1}))
    framework: str = field(metadata=_schema_of({"type": "string", "minLength": 1}))
    seed: int = field(metadata=_schema_of({"type": "integer"}))
    lap: int = field(metadata=_schema_of({"type": "integer", "minimum": 1}))
    task: str = field(metadata=_schema_of({"type": "string"}))
    task_index: int = field(metadata=_schema_of({"type": "integer", "minimum": 0}))
    episode: int = field(metadata=_schema_of({"type": "integer", "minimum": 1}))
    iteration: int = field(metadata=_schema_of({"type": "integer", "minimum": 1}))
    transcript: str = field(metadata=_schema_of({"type": "string"}))
    pelvis_pitch_deg: float = field(metadata=_schema_of({"type": "number"}))
    # After any questions asked back: what the policy step (if any) was taken on.
    interpretation: Interpretation = field(metadata=_schema_of(_INTERPRETATION))
    params_before: Params = field(metadata=_schema_of(PARAMS_SCHEMA))
    params_after: Params = field(metadata=_schema_of(PARAMS_SCHEMA))
    decision: dict[str, Any] = field(metadata=_schema_of({"type": "object"}))
    # Every session writes both; None only for a record read back from the first runs, which had
    # neither (written back without them, exactly as they were).
    interpreter: dict[str, Any] | None = field(metadata=_schema_of(INTERPRETER_SCHEMA, optional=True))
    speech: dict[str, Any] | None = field(metadata=_schema_of(SPEECH_SCHEMA, optional=True))
    likert: int = field(metadata=_schema_of({"type": "integer", "minimum": 1, "maximum": 7}))
    reward: float = field(metadata=_schema_of({"type": "number", "minimum": -1, "maximum": 1}))
    episode_end: str | None = field(metadata=_schema_of({"enum": [None, *EPISODE_ENDS]}))
    latency_s: dict[str, float] = field(
        metadata=_schema_of({"type": "object", "additionalProperties": {"type": "number"}})
    )
    timestamp: str = field(metadata=_schema_of({"type": "string", "format": "date-time"}))
    record_version: int = field(default=RECORD_VERSION, metadata=_schema_of({"const": RECORD_VERSION}))
    # Only on a real participant's resumed episode, whose frame and pitch were captured anew.
    context: dict[str, Any] | None = field(default=None, metadata=_schema_of(CONTEXT_SCHEMA, optional=True))
    # Only when the session asked back before the policy step (absent from records that asked
    # nothing, and from every record written before questions existed).
    clarifications: tuple[Clarification, ...] | None = field(
        default=None, metadata=_schema_of(CLARIFICATIONS_SCHEMA, optional=True)
    )

    def to_dict(self) -> dict[str, Any]:
        """The record as one line of `interactions.jsonl` holds it (keys in field order)."""
        d: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, Interpretation | Params):
                value = value.to_dict()
            elif isinstance(value, tuple):
                value = [c.to_dict() for c in value]
            elif isinstance(value, dict):
                value = copy.deepcopy(value)  # the caller may change its dict; the record stays
            if value is not None or not f.metadata["optional"]:  # an optional field: absent, never null
                d[f.name] = value
        return d

    @classmethod
    def from_dict(cls, record: Mapping[str, Any]) -> Interaction:
        """A record read back. Check it first (`exorun.records.validate.check_record`, which every
        reader applies): this only builds the typed object from a valid record."""
        kw = {f.name: record[f.name] for f in fields(cls) if f.name in record}
        kw["interpretation"] = Interpretation(**record["interpretation"])
        kw["params_before"] = Params.from_dict(record["params_before"])
        kw["params_after"] = Params.from_dict(record["params_after"])
        for name in ("interpreter", "speech"):  # absent from the earliest records
            kw.setdefault(name, None)
        if "clarifications" in record:
            kw["clarifications"] = tuple(Clarification.from_dict(c) for c in record["clarifications"])
        return cls(**copy.deepcopy(kw))

    def with_context(self, **context: Any) -> Interaction:
        return dataclasses.replace(self, context=dict(context))


def _schema() -> dict[str, Any]:
    required = [f.name for f in fields(Interaction) if not f.metadata.get("optional")]
    # record_version first, as the hand-written schema had it (the order only affects messages).
    required.insert(0, required.pop(required.index("record_version")))
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "exorun interaction record",
        "type": "object",
        "additionalProperties": False,
        "required": required,
        "properties": {f.name: f.metadata["schema"] for f in fields(Interaction)},
    }


RECORD_SCHEMA: dict[str, Any] = _schema()


def record_id(session_id: str, lap: int, task_index: int, iteration: int) -> str:
    return f"{session_id}/L{lap}/T{task_index}/I{iteration}"
