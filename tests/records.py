"""Typed records for tests: `make_record(likert=6, task="ramp_ascent")` is a valid `Interaction`
with every other field filled in plausibly (and `record_id` consistent with its position)."""

from __future__ import annotations

from typing import Any

from exorun.frameworks.base import likert_reward
from exorun.interpret.schema import Interpretation
from exorun.records.interaction import Interaction, record_id
from exorun.types import Params

INTERPRETATION = Interpretation("scale", "increase", "ramp_ascent", "gentle", "high", "indoor")


def make_record(**fields: Any) -> Interaction:
    base: dict[str, Any] = {
        "session_id": "s",
        "participant": "p1",
        "framework": "f3",
        "seed": 0,
        "lap": 1,
        "task": "ramp_ascent",
        "task_index": 0,
        "episode": 1,
        "iteration": 1,
        "transcript": "more help please",
        "pelvis_pitch_deg": 5.0,
        "interpretation": INTERPRETATION,
        "params_before": Params(15.0, 0.15),
        "params_after": Params(20.0, 0.15),
        "decision": {},
        "interpreter": {"name": "rules", "notes": []},
        "speech": {"source": "text", "reprompts": 0},
        "likert": 4,
        "episode_end": None,
        "latency_s": {"interpreter": 0.0},
        "timestamp": "2026-12-14T00:00:00.000000+00:00",
    }
    base.update(fields)
    if isinstance(base["params_after"], dict):
        base["params_after"] = Params.from_dict(base["params_after"])
    base.setdefault("reward", likert_reward(base["likert"]))
    rid = record_id(base["session_id"], base["lap"], base["task_index"], base["iteration"])
    base.setdefault("record_id", rid)
    return Interaction(**base)
