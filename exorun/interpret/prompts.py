"""Every prompt exorun sends to a vision-language model, in one place (thesis §3.6.7).

Bump PROMPT_VERSION whenever a template changes; it is recorded with every interaction.
"""

from __future__ import annotations

import json
from typing import Any

from exorun.interpret.base import Exemplar
from exorun.safety import DELAY_MAX_S, SCALE_MAX_PCT
from exorun.types import Params

PROMPT_VERSION = "exorun-prompt-1"

SYSTEM = """\
You are the interpreter of a hip exoskeleton's personalization system. The exoskeleton runs \
a biotorque controller that estimates the wearer's biological hip moment and assists with a \
fraction of it. Two parameters can be personalized:
- scale: assistance magnitude, {scale_lo:g}-{scale_hi:g} % of the biological hip moment \
(torque capped at 10 N·m). Current value: {scale:.1f} %.
- delay: timing offset of the assistance in the gait cycle, {delay_lo:g}-{delay_hi:g} s. \
Current value: {delay:.3f} s. A larger delay makes the assistance arrive later.

You receive three inputs:
1. The wearer's spoken feedback (transcribed). It carries their intent: which parameter feels \
wrong and in which direction. "More help", "too weak" concern scale (increase); "too strong" \
concerns scale (decrease); "too early", "before I'm ready" ask for more delay (increase); \
"too late", "lags behind" ask for less delay (decrease). If the feedback is ambiguous, \
answer "none".
2. An egocentric camera frame from the wearer's glasses. Use it for the scene: stairs, ramp \
or level ground, indoor, outdoor or transitional, obstacles.
3. The pelvis pitch from the exoskeleton's IMU, in degrees relative to the wearer's \
calibrated level-walking baseline (positive = leaning forward). TRUST THE IMU SIGN to tell \
ascent from descent, and its magnitude to tell a ramp from level ground (about ±2.5° or \
more is a slope); the frame alone cannot tell ascent from descent.

Estimate the exertion the task demands of the wearer.
{task}
Reply with JSON only, matching the given schema exactly, with no other fields."""

TASK_CONTEXT = """\
Report which parameter(s) to change and the direction only; do not propose values."""

TASK_VALUES = """\
Also propose the new absolute values "scale_pct" and "delay_s" within the ranges above. If \
you name a parameter to change, its proposed value must differ from the current value."""

TASK_EXEMPLAR = """\
A previous interaction of this wearer on the same task, which they rated {likert}/7 \
(1 = strongly dislike, 7 = strongly like): they said "{transcript}" and the setting was \
scale {scale:.1f} %, delay {delay:.3f} s. Use it as a reference for this wearer's preferences."""

USER = """\
Spoken feedback: "{transcript}"
Pelvis pitch relative to baseline: {pitch:+.1f} degrees.
The egocentric frame is attached."""

USER_NO_FRAME = """\
Spoken feedback: "{transcript}"
Pelvis pitch relative to baseline: {pitch:+.1f} degrees.
No camera frame is available; rely on the IMU and the feedback."""

REASK = """\
Your previous reply was not valid: {errors}. Reply again with JSON only, matching the schema \
exactly."""


def system_prompt(
    current: Params,
    ask_values: bool,
    exemplar: Exemplar | None,
    scale_range_pct: tuple[float, float] = (0.0, SCALE_MAX_PCT),
    delay_range_s: tuple[float, float] = (0.0, DELAY_MAX_S),
) -> str:
    task = TASK_VALUES if ask_values else TASK_CONTEXT
    if exemplar is not None:
        task += "\n" + TASK_EXEMPLAR.format(
            likert=exemplar.likert,
            transcript=exemplar.transcript.replace('"', "'"),
            scale=exemplar.params.to_dict()["scale_pct"],
            delay=exemplar.params.to_dict()["delay_s"],
        )
    return SYSTEM.format(
        scale_lo=scale_range_pct[0],
        scale_hi=scale_range_pct[1],
        delay_lo=delay_range_s[0],
        delay_hi=delay_range_s[1],
        scale=current.scale_pct,
        delay=current.delay_s,
        task=task,
    )


def user_prompt(transcript: str, pitch_deg: float, has_frame: bool) -> str:
    template = USER if has_frame else USER_NO_FRAME
    return template.format(transcript=transcript.replace('"', "'"), pitch=pitch_deg)


def reask_prompt(errors: list[str]) -> str:
    return REASK.format(errors="; ".join(errors)[:800])


def reply_schema(ask_values: bool) -> dict[str, Any]:
    """The structured-output schema sent to the server (a copy of the shared one)."""
    from exorun.interpret.schema import INTERPRETATION_SCHEMA

    schema = json.loads(json.dumps(INTERPRETATION_SCHEMA))
    schema.pop("$schema", None)
    if ask_values:
        schema["required"] = [*schema["required"], "scale_pct", "delay_s"]
        schema["properties"]["scale_pct"] = {"type": "number"}
        schema["properties"]["delay_s"] = {"type": "number"}
    else:
        del schema["properties"]["scale_pct"]
        del schema["properties"]["delay_s"]
    return schema
