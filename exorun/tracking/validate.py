"""What every file exorun reads back must satisfy, as checks for the strict readers in `jsonl`.

Each check returns the problems of one parsed object (empty when it is valid). Validators
are compiled once, at import: a sweep job reads a history in every job, so reading must
stay cheap. The ranges are the documented ones (docs/records.md).
"""

from __future__ import annotations

from typing import Any

import jsonschema

from exorun.tracking.jsonl import Check, Problem
from exorun.tracking.records import PARAMS_SCHEMA, RECORD_SCHEMA, record_id

MAX_BASELINE_PITCH_DEG = 45.0  # a resting pelvis tilt beyond this is a mis-mounted IMU, not a posture
TLX_SCALES = ("mental_demand", "physical_demand", "temporal_demand", "performance", "effort", "frustration")
MANIFEST_STATUSES = ("RUNNING", "FINISHED", "FAILED", "KILLED")

# Files other than records allow keys beyond the documented ones, so a newer exorun's
# extra fields never make an older reader refuse the file.
PROGRESS_SCHEMA: dict[str, Any] = {
    "type": "object",
    "required": ["lap", "task_index", "params", "episode"],
    "properties": {
        "lap": {"type": "integer", "minimum": 1},
        "task_index": {"type": "integer", "minimum": 0},
        "task": {"type": ["string", "null"]},
        "params": PARAMS_SCHEMA,
        "episode": {"type": "integer", "minimum": 0},
        "timestamp": {"type": "string"},
    },
}

CALIBRATION_SCHEMA: dict[str, Any] = {
    "type": "object",
    "required": ["baseline_pitch_deg", "samples", "duration_s"],
    "properties": {
        "baseline_pitch_deg": {
            "type": "number",
            "minimum": -MAX_BASELINE_PITCH_DEG,
            "maximum": MAX_BASELINE_PITCH_DEG,
        },
        "samples": {"type": "integer", "minimum": 1},
        "duration_s": {"type": "number", "exclusiveMinimum": 0},
        "session_id": {"type": "string"},
        "timestamp": {"type": "string"},
    },
}

SESSION_SCHEMA: dict[str, Any] = {
    "type": "object",
    "required": ["session_id", "participant", "framework", "seed"],
    "properties": {
        "session_id": {"type": "string", "minLength": 1},
        "participant": {"type": "string", "minLength": 1},
        "framework": {"type": "string", "minLength": 1},
        "seed": {"type": "integer"},
        "created": {"type": "string"},
    },
}

_TLX_SCORE = {"type": "number", "minimum": 0, "maximum": 100}
QUESTIONNAIRE_SCHEMA: dict[str, Any] = {
    "type": "object",
    "required": [*TLX_SCALES, "raw_tlx"],
    "properties": {**{k: _TLX_SCORE for k in TLX_SCALES}, "raw_tlx": _TLX_SCORE},
}

MANIFEST_SCHEMA: dict[str, Any] = {
    "type": "object",
    "required": ["uri", "experiment", "run_name", "tags", "launch_dir", "status"],
    "properties": {
        "uri": {"type": "string"},
        "experiment": {"type": "string"},
        "run_name": {"type": "string"},
        "tags": {"type": "object"},
        "launch_dir": {"type": "string"},
        "status": {"enum": list(MANIFEST_STATUSES)},
    },
}

_RECORD = jsonschema.Draft202012Validator(RECORD_SCHEMA)
_PROGRESS = jsonschema.Draft202012Validator(PROGRESS_SCHEMA)
_CALIBRATION = jsonschema.Draft202012Validator(CALIBRATION_SCHEMA)
_SESSION = jsonschema.Draft202012Validator(SESSION_SCHEMA)
_QUESTIONNAIRE = jsonschema.Draft202012Validator(QUESTIONNAIRE_SCHEMA)
_MANIFEST = jsonschema.Draft202012Validator(MANIFEST_SCHEMA)


def _schema_problems(validator: jsonschema.Draft202012Validator, value: Any) -> list[Problem]:
    errors = sorted(validator.iter_errors(value), key=lambda e: [str(p) for p in e.absolute_path])
    return [Problem("/".join(map(str, e.absolute_path)), e.message) for e in errors]


def check_record(record: dict[str, Any]) -> list[Problem]:
    """An interaction record (`interactions.jsonl`, `history.jsonl`): the schema, then what it cannot say."""
    problems = _schema_problems(_RECORD, record)
    if problems:
        return problems
    expected_id = record_id(record["session_id"], record["lap"], record["task_index"], record["iteration"])
    if record["record_id"] != expected_id:
        # Deduplication on resume trusts the id, so an id that lies would drop or double records.
        problems.append(Problem("record_id", f"{record['record_id']!r} does not match its fields ({expected_id!r})"))
    expected_reward = (record["likert"] - 4) / 3.0  # exorun.frameworks.base.likert_reward
    if abs(record["reward"] - expected_reward) > 1e-9:
        problems.append(Problem("reward", f"{record['reward']} is not (likert − 4) / 3 = {expected_reward:.6g}"))
    return problems


def check_progress(entry: dict[str, Any]) -> list[Problem]:
    return _schema_problems(_PROGRESS, entry)


def check_calibration(calibration: dict[str, Any]) -> list[Problem]:
    return _schema_problems(_CALIBRATION, calibration)


def check_session(meta: dict[str, Any]) -> list[Problem]:
    return _schema_problems(_SESSION, meta)


def check_questionnaire(answers: dict[str, Any]) -> list[Problem]:
    return _schema_problems(_QUESTIONNAIRE, answers)


def check_manifest(manifest: dict[str, Any]) -> list[Problem]:
    return _schema_problems(_MANIFEST, manifest)


# Every file exorun writes and may read back, by name, with its check (None: any JSON object).
JSONL_CHECKS: dict[str, Check | None] = {
    "interactions.jsonl": check_record,
    "history.jsonl": check_record,
    "progress.jsonl": check_progress,
    "events.jsonl": None,
    "episodes.jsonl": None,  # parsed (JSON objects, no NaN); read back only by a resume
    "device.jsonl": None,
    "questionnaires.jsonl": check_questionnaire,
}
JSON_CHECKS: dict[str, Check | None] = {
    "calibration.json": check_calibration,
    "session.json": check_session,
    "summary.json": None,
    "mlflow.json": check_manifest,
    "questionnaire.json": check_questionnaire,
}
