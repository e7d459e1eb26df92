"""The interpreter's structured reply (thesis §3.6.7): one JSON schema for every interpreter.

The offline rules interpreter and the later VLM clients all return an `Interpretation`,
and every reply passes `validate_interpretation` before a policy may read it.
"""

from __future__ import annotations

import functools
from dataclasses import asdict, dataclass
from typing import Any

PARAMETERS = ("scale", "delay", "both", "none")
DIRECTIONS = ("increase", "decrease", "none")
TASKS = (
    "level_ground_walking",
    "ramp_ascent",
    "ramp_descent",
    "stair_ascent",
    "stair_descent",
    "unknown",
)
GRADES = ("none", "gentle", "moderate", "steep")
EXERTIONS = ("minimal", "low", "moderate", "high", "very_high")
ENVIRONMENTS = ("indoor", "outdoor", "transitional")

INTERPRETATION_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "exorun interpretation",
    "type": "object",
    "additionalProperties": False,
    "required": [
        "parameters_to_change",
        "direction",
        "locomotion_task",
        "terrain_grade",
        "exertion_demand",
        "environment",
    ],
    "properties": {
        "parameters_to_change": {"type": "string", "enum": list(PARAMETERS)},
        "direction": {"type": "string", "enum": list(DIRECTIONS)},
        "locomotion_task": {"type": "string", "enum": list(TASKS)},
        "terrain_grade": {"type": "string", "enum": list(GRADES)},
        "exertion_demand": {"type": "string", "enum": list(EXERTIONS)},
        "environment": {"type": "string", "enum": list(ENVIRONMENTS)},
        # F1/F2 ask the interpreter for absolute values as well (issue 3); optional here.
        "scale_pct": {"type": ["number", "null"]},
        "delay_s": {"type": ["number", "null"]},
    },
}


@functools.cache
def _validator() -> Any:
    """Made on first use: jsonschema costs ≈ 0.1 s to import, which the front door's check of a
    config (it imports the framework settings, which name this schema's fields) should not pay."""
    import jsonschema

    return jsonschema.Draft202012Validator(INTERPRETATION_SCHEMA)


@dataclass(frozen=True)
class Interpretation:
    parameters_to_change: str
    direction: str
    locomotion_task: str
    terrain_grade: str
    exertion_demand: str
    environment: str
    scale_pct: float | None = None
    delay_s: float | None = None

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        return {k: v for k, v in d.items() if v is not None or k not in ("scale_pct", "delay_s")}


def schema_errors(reply: Any) -> list[str]:
    """Human-readable schema violations of a raw reply (empty when valid)."""
    return [
        f"{'/'.join(map(str, e.absolute_path)) or '<root>'}: {e.message}"
        for e in sorted(_validator().iter_errors(reply), key=lambda e: list(e.absolute_path))
    ]


def validate_interpretation(reply: Any) -> Interpretation:
    """Turn a raw reply into an `Interpretation`, or raise ValueError listing every violation."""
    errors = schema_errors(reply)
    if errors:
        raise ValueError("interpretation violates the schema: " + "; ".join(errors))
    return Interpretation(**reply)
