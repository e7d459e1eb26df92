"""The offline step rule F1/F2 use to turn intent into absolute values.

A VLM asked for absolute values answers with numbers; offline, exorun proposes them by
this documented rule so F1 and F2 run without a model:

1. Each named parameter moves by a step in the spoken direction: scale 3 / 6 / 10 %,
   delay 0.03 / 0.05 / 0.08 s for "a bit" / plain / "a lot" phrasings.
2. Anchoring (F2): when an exemplar exists and its value for that parameter lies on the
   requested side of the current value, the proposal is the exemplar's value instead;
   with no usable direction the exemplar's value is proposed as is.
3. Parameters not named keep their current value (with an exemplar and `none`, both
   take the exemplar's values). Results are clamped to 0–30 % and 0–0.3 s.
"""

from __future__ import annotations

import re
from collections.abc import Mapping

from exorun.interpret.base import Exemplar
from exorun.safety import DELAY_MAX_S, SCALE_MAX_PCT
from exorun.types import Params

STEPS = {"scale": (3.0, 6.0, 10.0), "delay": (0.03, 0.05, 0.08)}
LIMITS = {"scale": SCALE_MAX_PCT, "delay": DELAY_MAX_S}
_SMALL = r"\b(a bit|a little|slightly|a tad|just a)\b"
_LARGE = r"\b(a lot|much|way|really|far|lots)\b"


def step_size(transcript: str) -> int:
    """0 small, 1 plain, 2 large — from the modifiers in the phrasing."""
    text = transcript.lower()
    if re.search(_SMALL, text):
        return 0
    if re.search(_LARGE, text):
        return 2
    return 1


def propose_values(
    parameters: str,
    direction: str,
    transcript: str,
    current: Params,
    exemplar: Exemplar | None,
    *,
    size: int | None = None,
    amounts: Mapping[str, float] | None = None,
) -> Params:
    """`size` (0/1/2) replaces the transcript's modifiers and `amounts` (a step per parameter the
    speaker said: percent of scale, seconds of delay) replace the step table, when an interpreter
    has read them itself (`model=nlp`); the rules interpreter passes neither."""
    values = {"scale": current.scale_pct, "delay": current.delay_s}
    anchor = None
    if exemplar is not None:
        anchor = {"scale": exemplar.params.scale_pct, "delay": exemplar.params.delay_s}
    named = ("scale", "delay") if parameters in ("both", "none") else (parameters,)
    if parameters == "none" and anchor is None:
        named = ()
    size = step_size(transcript) if size is None else size
    for p in named:
        sign = {"increase": 1.0, "decrease": -1.0}.get(direction, 0.0)
        step = amounts[p] if amounts and p in amounts else STEPS[p][size]
        target = values[p] + sign * step
        if anchor is not None and (sign == 0.0 or (anchor[p] - values[p]) * sign > 0):
            target = anchor[p]
        values[p] = min(LIMITS[p], max(0.0, target))
    return Params(round(values["scale"], 6), round(values["delay"], 6))
