"""What every file exorun reads back must satisfy, as checks for the strict readers in `jsonl`.

Each check returns the problems of one parsed object (empty when it is valid). Validators
are compiled once, at import: a sweep job reads a history in every job, so reading must
stay cheap. The ranges are the documented ones (docs/records.md).
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import jsonschema

from exorun.interpret.base import CLARIFY_KINDS
from exorun.interpret.schema import TASKS
from exorun.records.interaction import PARAMS_SCHEMA, RECORD_SCHEMA, Interaction, record_id
from exorun.records.jsonl import Check, Problem, read_jsonl
from exorun.safety import HARD_TORQUE_LIMIT_NM, MAX_RATE_HZ

MAX_BASELINE_PITCH_DEG = 45.0  # a resting pelvis tilt beyond this is a mis-mounted IMU, not a posture
TLX_SCALES = ("mental_demand", "physical_demand", "temporal_demand", "performance", "effort", "frustration")
MANIFEST_STATUSES = ("RUNNING", "FINISHED", "FAILED", "KILLED")
# A simulated device clock beyond a day is no lab session; its gait would take hours to replay.
MAX_DEVICE_CLOCK_S = 86_400.0
MAX_TORQUE_NM = HARD_TORQUE_LIMIT_NM  # no CAN frame carries more
SHA256_HEX = re.compile(r"[0-9a-f]{64}")

# Files other than records allow keys beyond the documented ones, so a newer exorun's
# extra fields never make an older reader refuse the file.
# A pre-empting policy (F4) set the task's assistance at its start: what it read, what it set.
PREEMPT_SCHEMA: dict[str, Any] = {
    "type": ["object", "null"],
    "required": ["scene_task", "params", "detail"],
    "properties": {"scene_task": {"type": "string"}, "params": PARAMS_SCHEMA, "detail": {"type": "object"}},
}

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
        "preempt": PREEMPT_SCHEMA,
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
        # SHA-256 of the run's config.yaml when the run began (null: none was written, an
        # in-process session); a resume refuses a config.yaml that no longer matches it.
        "config_sha256": {"type": ["string", "null"], "pattern": "^[0-9a-f]{64}$"},
    },
}

_SCALE = PARAMS_SCHEMA["properties"]["scale_pct"]
_DELAY = PARAMS_SCHEMA["properties"]["delay_s"]
_CLOCK = {"type": "number", "minimum": 0, "maximum": MAX_DEVICE_CLOCK_S}
# (scale_pct, delay_s) as the ramp stores them: the same envelope as the parameters.
_RAMP_POINT = {"type": "array", "prefixItems": [_SCALE, _DELAY], "minItems": 2, "maxItems": 2}
_MAX_TICKS = int(MAX_DEVICE_CLOCK_S * MAX_RATE_HZ)
_COUNT = {"type": "integer", "minimum": 0, "maximum": _MAX_TICKS}
# What `exorun.device.exo` refuses within its envelope: its clamp's rounding, no more.
_ENVELOPE_SLACK = 1e-6

# One line of device.jsonl. A resume writes these values into the device directly, so they
# are held to the parameter envelope here, before anything reads them. hardware=sim stores
# only the parameters; hardware=mock also the clock, the ramp and the gait (all or none).
DEVICE_CHECKPOINT_SCHEMA: dict[str, Any] = {
    "type": "object",
    "required": ["at", "device"],
    "properties": {
        "at": {"type": "string", "pattern": "^(start|L[1-9][0-9]*/T[0-9]+/(I[1-9][0-9]*|end))$"},
        "device": {
            "type": "object",
            "required": ["params"],
            "properties": {
                "params": PARAMS_SCHEMA,
                "t_s": _CLOCK,
                "ramp": {
                    "type": "object",
                    "required": ["start", "target", "t0_s"],
                    "properties": {"start": _RAMP_POINT, "target": _RAMP_POINT, "t0_s": _CLOCK},
                },
                "walked": {
                    "type": "array",
                    "items": {
                        "type": "array",
                        "prefixItems": [
                            {"enum": list(TASKS)},
                            {"type": "integer", "minimum": 0, "maximum": _MAX_TICKS},
                        ],
                        "minItems": 2,
                        "maxItems": 2,
                    },
                },
                # The control loop's counters so far (hardware=mock; optional: older runs lack them),
                # added into the resumed process's so the summary counts the whole run.
                "stats": {
                    "type": "object",
                    "required": ["ticks", "missed_deadlines", "max_abs_torque_nm", "faults"],
                    "properties": {
                        "ticks": _COUNT,
                        "missed_deadlines": _COUNT,
                        "max_abs_torque_nm": {"type": "number", "minimum": 0, "maximum": MAX_TORQUE_NM},
                        "faults": {"type": "array", "items": {"type": "string"}},
                    },
                },
            },
            "dependentRequired": {
                "t_s": ["ramp", "walked"],
                "ramp": ["t_s", "walked"],
                "walked": ["t_s", "ramp"],
            },
        },
    },
}

# One line of episodes.jsonl. A resumed episode opens `frame`, so it must name a PNG the
# session wrote under the run's frames/ (the session still checks where it resolves to).
EPISODE_SCHEMA: dict[str, Any] = {
    "type": "object",
    "required": ["lap", "task_index", "episode", "pitch_rel_deg", "frame", "frame_source", "recaptured"],
    "properties": {
        "lap": {"type": "integer", "minimum": 1},
        "task_index": {"type": "integer", "minimum": 0},
        "task": {"enum": list(TASKS)},
        "episode": {"type": "integer", "minimum": 1},
        "pitch_rel_deg": {"type": "number", "minimum": -180, "maximum": 180},
        "frame": {"type": ["string", "null"], "pattern": "^frames/[A-Za-z0-9_-]+[.]png$"},
        "frame_source": {"type": ["string", "null"]},
        "recaptured": {"type": "boolean"},
        "device_t_s": {"type": ["number", "null"], "minimum": 0, "maximum": MAX_DEVICE_CLOCK_S},
        "timestamp": {"type": "string"},
        "preempt": PREEMPT_SCHEMA,  # what was set at the task's start, carried to its progress line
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
_DEVICE_CHECKPOINT = jsonschema.Draft202012Validator(DEVICE_CHECKPOINT_SCHEMA)
_EPISODE = jsonschema.Draft202012Validator(EPISODE_SCHEMA)


def _schema_problems(validator: jsonschema.Draft202012Validator, value: Any) -> list[Problem]:
    errors = sorted(validator.iter_errors(value), key=lambda e: [str(p) for p in e.absolute_path])
    return [Problem("/".join(map(str, e.absolute_path)), e.message) for e in errors]


def _schema_check(validator: jsonschema.Draft202012Validator) -> Check:
    """A check that is the schema alone."""
    return lambda value: _schema_problems(validator, value)


check_progress = _schema_check(_PROGRESS)
check_calibration = _schema_check(_CALIBRATION)
check_session = _schema_check(_SESSION)
check_questionnaire = _schema_check(_QUESTIONNAIRE)
check_manifest = _schema_check(_MANIFEST)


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
    if record["decision"].get("clarify") == "unresolved" and not (
        record.get("clarifications") and record["decision"].get("no_change") is True
    ):
        # A policy rebuilt from the history skips exactly the no_change records: one that says it
        # was left unclear but not no_change would be learnt from on resume, never in the live run.
        problems.append(
            Problem("decision/clarify", "is 'unresolved' but the record asked nothing or is not no_change: true")
        )
    return problems


def check_study(meta: dict[str, Any]) -> list[Problem]:
    """`study.json`: the overrides a study was started with (a resume runs exactly those)."""
    overrides = meta.get("overrides")
    if not isinstance(overrides, list) or not all(isinstance(o, str) for o in overrides):
        return [Problem("overrides", f"{overrides!r} is not a list of override strings")]
    # SHA-256 of the study's config.yaml when it began (absent: a study from before the hash).
    digest = meta.get("config_sha256")
    if digest is not None and not (isinstance(digest, str) and SHA256_HEX.fullmatch(digest)):
        return [Problem("config_sha256", f"{digest!r} is not 64 hex digits")]
    return []


def check_device_checkpoint(
    line: dict[str, Any],
    rate_hz: float = MAX_RATE_HZ,
    scale_max_pct: float = _SCALE["maximum"],
    delay_max_s: float = _DELAY["maximum"],
) -> list[Problem]:
    """A device checkpoint (`device.jsonl`): the schema, then what it cannot say about the numbers.

    The defaults are the widest any run allows; exorun-doctor passes the run's own
    `hardware.rate_hz`, `scale_max_pct` and `delay_max_s`, so it flags exactly the lines that
    run's device refuses (`ExoDevice.restore`), which a session cannot resume from."""
    problems = _schema_problems(_DEVICE_CHECKPOINT, line)
    if problems:
        return problems
    device = line["device"]
    stats = device.get("stats")
    if stats is not None:
        for key in ("ticks", "missed_deadlines"):
            if not isinstance(stats[key], int):  # JSON Schema counts 2.0 as an integer; a count is not
                problems.append(Problem(f"device/stats/{key}", f"{stats[key]!r} is not a whole number"))
        if not problems and stats["missed_deadlines"] > stats["ticks"]:
            problems.append(Problem("device/stats/missed_deadlines", f"is more than the {stats['ticks']} ticks"))
    points = {"device/params": (device["params"]["scale_pct"], device["params"]["delay_s"])}
    if "ramp" in device:
        points |= {f"device/ramp/{k}": tuple(device["ramp"][k]) for k in ("start", "target")}
    for at, (scale, delay) in points.items():
        for key, value, most in (("scale_pct", scale, scale_max_pct), ("delay_s", delay, delay_max_s)):
            if value > most + _ENVELOPE_SLACK:
                problems.append(Problem(at, f"{key} {value} is beyond the run's limit {most}"))
    if problems or "t_s" not in device:
        return problems
    t_s = device["t_s"]
    if device["ramp"]["t0_s"] > t_s:
        problems.append(Problem("device/ramp/t0_s", f"{device['ramp']['t0_s']} is after the clock t_s = {t_s}"))
    for i, (_, ticks) in enumerate(device["walked"]):
        if not isinstance(ticks, int):  # JSON Schema counts 2.0 as an integer; a tick count is not
            problems.append(Problem(f"device/walked/{i}/1", f"{ticks!r} is not a whole number of ticks"))
    if problems:
        return problems
    # Each walked tick advanced the clock by 1 / rate_hz: more ticks than the clock allows at that
    # rate is a gait the device never walked (and replaying it could take hours). The same
    # expression as the device's, so the two agree to the last tick.
    walked = sum(ticks for _, ticks in device["walked"])
    allowed = t_s * rate_hz + len(device["walked"])
    if walked > allowed:
        problems.append(
            Problem("device/walked", f"{walked} ticks walked is more than t_s = {t_s} s allows at {rate_hz:g} Hz")
        )
    if stats is not None and stats["ticks"] > allowed:
        problems.append(
            Problem("device/stats/ticks", f"{stats['ticks']} ticks is more than t_s = {t_s} s allows at {rate_hz:g} Hz")
        )
    return problems


def check_episode(entry: dict[str, Any]) -> list[Problem]:
    """An episode's captured context (`episodes.jsonl`)."""
    problems = _schema_problems(_EPISODE, entry)
    if not problems and entry["frame"] is not None and entry["frame_source"] is None:
        problems.append(Problem("frame_source", "is null, but a frame is named"))
    return problems


def check_oracle(line: dict[str, Any]) -> list[Problem]:
    """A line of an `oracle.jsonl` (simulation only): a study's, scoring a record with the Likert
    points it lost (>= 0); or a session's, one per utterance with what the simulated person meant,
    one per rating, and one per answer to a question asked back."""
    if "record_id" not in line and line.get("event") == "rated":
        return _check_rating_oracle(line)
    if "record_id" not in line and line.get("event") == "clarify":
        return _check_answer_oracle(line)
    if "record_id" not in line and "label" in line:
        return _check_utterance_oracle(line)
    problems = []
    if not isinstance(line.get("record_id"), str) or not line["record_id"]:
        problems.append(Problem("record_id", f"{line.get('record_id')!r} is not a record id (a non-empty string)"))
    regret = line.get("regret")
    if isinstance(regret, bool) or not isinstance(regret, int | float) or regret < 0:
        problems.append(Problem("regret", f"{regret!r} is not a number >= 0"))
    return problems


_INTENDED = {
    "parameter": ("scale", "delay", "both", "none"),
    "direction": ("increase", "decrease", "none"),
    "intensity": ("small", "medium", "large", "none"),
}


def _check_rating_oracle(line: dict[str, Any]) -> list[Problem]:
    """A rating's line: the walk as the simulated person felt it and the rating given."""
    problems = []
    if not isinstance(line.get("label"), str) or not line["label"]:
        problems.append(Problem("label", f"{line.get('label')!r} is not a protocol position"))
    likert = line.get("likert")
    if isinstance(likert, bool) or not isinstance(likert, int) or not 1 <= likert <= 7:
        problems.append(Problem("likert", f"{likert!r} is not a rating 1–7"))
    felt = line.get("felt")
    if not isinstance(felt, dict) or not all(
        isinstance(felt.get(k), int | float) and not isinstance(felt.get(k), bool) for k in ("scale_pct", "delay_s")
    ):
        problems.append(Problem("felt", f"{felt!r} is not a setting {{scale_pct, delay_s}}"))
    return problems


def _check_answer_oracle(line: dict[str, Any]) -> list[Problem]:
    """An answer's line: the question as heard, what it was taken to ask, what was answered."""
    problems = []
    if not isinstance(line.get("label"), str) or not re.fullmatch(r"L\d+/T\d+/I\d+/Q\d+", line["label"]):
        problems.append(Problem("label", f"{line.get('label')!r} is not a question's position (L1/T0/I2/Q1)"))
    for key in ("question", "text"):
        if not isinstance(line.get(key), str):
            problems.append(Problem(key, f"{line.get(key)!r} is not a string"))
    if line.get("kind") not in CLARIFY_KINDS:
        problems.append(Problem("kind", f"{line.get('kind')!r} is not one of {', '.join(CLARIFY_KINDS)}"))
    return [*problems, *_intent_problems(line, "answered")]


def _intent_problems(line: dict[str, Any], name: str) -> list[Problem]:
    intent = line.get(name)
    if not isinstance(intent, dict):
        return [Problem(name, f"{intent!r} is not an object")]
    return [
        Problem(f"{name}.{key}", f"{intent.get(key)!r} is not one of {', '.join(allowed)}")
        for key, allowed in _INTENDED.items()
        if intent.get(key) not in allowed
    ]


def _check_utterance_oracle(line: dict[str, Any]) -> list[Problem]:
    problems = []
    if not isinstance(line.get("label"), str) or not line["label"]:
        problems.append(Problem("label", f"{line.get('label')!r} is not a protocol position"))
    for key in ("lap", "task_index", "iteration", "episode"):
        value = line.get(key)
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            problems.append(Problem(key, f"{value!r} is not a whole number >= 0"))
    if not isinstance(line.get("task"), str):
        problems.append(Problem("task", f"{line.get('task')!r} is not a task name"))
    return [*problems, *_intent_problems(line, "intended")]


def _index(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def check_step(line: dict[str, Any]) -> list[Problem]:
    """A study's steps.jsonl line: a finished break or questionnaire step of its schedule."""
    problems = []
    if not _index(line.get("index")):
        problems.append(Problem("index", f"{line.get('index')!r} is not a schedule position (a whole number >= 0)"))
    if line.get("kind") not in ("break", "questionnaire"):
        problems.append(Problem("kind", f"{line.get('kind')!r} is not break or questionnaire"))
    if not isinstance(line.get("participant"), str) or not line.get("participant"):
        problems.append(Problem("participant", f"{line.get('participant')!r} is not a participant id"))
    return problems


def check_answer(line: dict[str, Any]) -> list[Problem]:
    """A study's answers.jsonl line: one questionnaire answered after a block."""
    problems = []
    if not _index(line.get("step")):
        problems.append(Problem("step", f"{line.get('step')!r} is not a schedule position (a whole number >= 0)"))
    for key in ("questionnaire", "participant"):
        if not isinstance(line.get(key), str) or not line.get(key):
            problems.append(Problem(key, f"{line.get(key)!r} is not a name"))
    answers = line.get("answers")
    if not isinstance(answers, dict):
        problems.append(Problem("answers", "is not a mapping of item → answer"))
    else:
        for item, value in answers.items():
            numeric = isinstance(value, int | float) and not isinstance(value, bool)
            if not (isinstance(value, str) or (numeric and math.isfinite(value))):
                problems.append(Problem(f"answers/{item}", f"{value!r} is not an answer (a number or text)"))
    score = line.get("score")
    finite = isinstance(score, int | float) and not isinstance(score, bool) and math.isfinite(score)
    if score is not None and not finite:
        problems.append(Problem("score", f"{score!r} is not a finite number or null"))
    return problems


# Every file exorun writes and may read back, by name, with its check (None: any JSON object).
JSONL_CHECKS: dict[str, Check | None] = {
    "interactions.jsonl": check_record,
    "history.jsonl": check_record,
    "progress.jsonl": check_progress,
    "events.jsonl": None,
    "episodes.jsonl": check_episode,
    "device.jsonl": check_device_checkpoint,
    "questionnaires.jsonl": check_questionnaire,
    "oracle.jsonl": check_oracle,
    "steps.jsonl": check_step,  # a protocol study's finished breaks and questionnaires
    "answers.jsonl": check_answer,  # a protocol study's questionnaire answers
}
JSON_CHECKS: dict[str, Check | None] = {
    "calibration.json": check_calibration,
    "session.json": check_session,
    "study.json": check_study,
    "summary.json": None,
    "mlflow.json": check_manifest,
    "questionnaire.json": check_questionnaire,
}


def validate_record(record: Interaction | dict[str, Any]) -> None:
    """ValueError listing what is wrong with a record (the schema and its consistency rules),
    checked as it is written to (or read from) a file."""
    problems = check_record(record.to_dict() if isinstance(record, Interaction) else record)
    if problems:
        raise ValueError("record violates the schema: " + "; ".join(map(str, problems)))


def read_interactions(path: Path) -> list[Interaction]:
    """An `interactions.jsonl` or `history.jsonl`, every line checked (`check_record`) and then
    typed: a damaged line is a `CorruptFileError` naming the file and line, never a record."""
    return [Interaction.from_dict(r) for r in read_jsonl(path, check=check_record)]
