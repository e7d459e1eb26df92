"""The interaction record: one per iteration, the source of truth for every analysis.

The schema below is the documented contract (docs/records.md); tests validate every
record a session writes against it, and every reader (`exorun.records.validate`) checks
each record it reads back against it before a policy may learn from it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from exorun.interpret.schema import INTERPRETATION_SCHEMA
from exorun.safety import DELAY_MAX_S, SCALE_MAX_PCT

RECORD_VERSION = 1

PARAMS_SCHEMA = {
    "type": "object",
    "additionalProperties": False,
    "required": ["scale_pct", "delay_s"],
    "properties": {
        "scale_pct": {"type": "number", "minimum": 0, "maximum": SCALE_MAX_PCT},
        "delay_s": {"type": "number", "minimum": 0, "maximum": DELAY_MAX_S},
    },
}

RECORD_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "exorun interaction record",
    "type": "object",
    "additionalProperties": False,
    "required": [
        "record_version",
        "record_id",
        "session_id",
        "participant",
        "framework",
        "seed",
        "lap",
        "task",
        "task_index",
        "episode",
        "iteration",
        "transcript",
        "pelvis_pitch_deg",
        "interpretation",
        "params_before",
        "params_after",
        "decision",
        "likert",
        "reward",
        "episode_end",
        "latency_s",
        "timestamp",
    ],
    "properties": {
        "record_version": {"const": RECORD_VERSION},
        # The consistency of record_id with session_id/lap/task_index/iteration, and of reward
        # with likert, is checked in exorun.records.validate (JSON Schema cannot express it).
        "record_id": {"type": "string", "pattern": "^.+/L[0-9]+/T[0-9]+/I[0-9]+$"},
        "session_id": {"type": "string", "minLength": 1},
        "participant": {"type": "string", "minLength": 1},
        "framework": {"type": "string", "minLength": 1},
        "seed": {"type": "integer"},
        "lap": {"type": "integer", "minimum": 1},
        "task": {"type": "string"},
        "task_index": {"type": "integer", "minimum": 0},
        "episode": {"type": "integer", "minimum": 1},
        "iteration": {"type": "integer", "minimum": 1},
        "transcript": {"type": "string"},
        "pelvis_pitch_deg": {"type": "number"},
        # Embedded without its own "$schema" (the same dialect): a nested one makes each
        # validation set up a separate resource, about a quarter of the time a reader spends.
        "interpretation": {k: v for k, v in INTERPRETATION_SCHEMA.items() if k != "$schema"},
        "params_before": PARAMS_SCHEMA,
        "params_after": PARAMS_SCHEMA,
        "decision": {"type": "object"},
        "interpreter": {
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
        },
        "speech": {
            "type": "object",
            "required": ["source", "reprompts"],
            "properties": {
                "source": {"type": "string"},
                "reprompts": {"type": "integer", "minimum": 0},
                "audio": {"type": "array", "items": {"type": "string"}},
                "intended_text": {"type": "string"},
                "asr": {"type": "object"},
            },
        },
        "likert": {"type": "integer", "minimum": 1, "maximum": 7},
        "reward": {"type": "number", "minimum": -1, "maximum": 1},
        "episode_end": {"enum": [None, "satisfied", "iteration_cap", "gave_up", "single_shot"]},
        "latency_s": {"type": "object", "additionalProperties": {"type": "number"}},
        "timestamp": {"type": "string", "format": "date-time"},
        "context": {
            "type": "object",
            "additionalProperties": False,
            "required": ["recaptured"],
            "properties": {"recaptured": {"const": True}},
        },
    },
}


@dataclass(frozen=True)
class Interaction:
    record_id: str
    session_id: str
    participant: str
    framework: str
    seed: int
    lap: int
    task: str
    task_index: int
    episode: int
    iteration: int
    transcript: str
    pelvis_pitch_deg: float
    interpretation: dict[str, Any]
    params_before: dict[str, float]
    params_after: dict[str, float]
    decision: dict[str, Any]
    interpreter: dict[str, Any]
    speech: dict[str, Any]
    likert: int
    reward: float
    episode_end: str | None
    latency_s: dict[str, float]
    timestamp: str
    record_version: int = RECORD_VERSION

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def validate_record(record: dict[str, Any]) -> None:
    """ValueError listing what is wrong with a record (the schema and its consistency rules)."""
    from exorun.records.validate import check_record  # validate builds on this module's schema

    problems = check_record(record)
    if problems:
        raise ValueError("record violates the schema: " + "; ".join(map(str, problems)))


def record_id(session_id: str, lap: int, task_index: int, iteration: int) -> str:
    return f"{session_id}/L{lap}/T{task_index}/I{iteration}"
