"""The offline interpreter (`model=rules`): keyword rules for intent, IMU pitch for the
task's gradient, a synthetic-frame classifier for stairs and environment.

With `ask_values` (F1/F2) it also proposes absolute values by the step rule in
`exorun.interpret.values`.

What it understands: direct and common indirect phrasings of more/less assistance and
earlier/later timing (see `_CUES`), explicit "scale"/"delay" words, effort words that
raise exertion. What it cannot: negations ("not too strong"), comparisons with earlier
settings, sarcasm, numbers, anything outside the cue list (→ parameters "none"), and
frames that are not exorun's synthetic renders (it then falls back to the IMU alone).
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from exorun.errors import ConfigError
from exorun.interpret.base import InterpreterInput, InterpreterOutput
from exorun.interpret.schema import EXERTIONS, validate_interpretation
from exorun.interpret.values import propose_values
from exorun.settings import Option, Wiring, number
from exorun.types import Frame

# (parameter, direction, pattern); the first delay cue and the first scale cue found win.
_CUES: list[tuple[str, str, str]] = [
    ("delay", "increase", r"\b(increase|more|longer|add)\b.{0,12}\b(delay|offset)\b"),
    ("delay", "decrease", r"\b(decrease|reduce|less|shorter|cut)\b.{0,12}\b(delay|offset)\b"),
    ("delay", "increase", r"too (early|soon)|\blater\b|before i'?m ready|wait (a|longer|until)|hold off"),
    ("delay", "decrease", r"too late|\blate\b|\blags?\b|lagging|delayed|sooner|earlier|behind|quicker"),
    (
        "scale",
        "increase",
        r"\b(increase|more|raise)\b.{0,12}\b(scale|assist\w*|help|support|push|power|force|torque)\b",
    ),
    (
        "scale",
        "decrease",
        r"\b(decrease|reduce|less|lower)\b.{0,12}\b(scale|assist\w*|help|support|push|power|force|torque)\b",
    ),
    ("scale", "increase", r"stronger|too weak|not enough|barely|turn it up|crank|harder|more help|boost"),
    (
        "scale",
        "decrease",
        r"too (strong|much|hard|forceful)|tone it down|weaker|softer|gentler|overpower"
        r"|turn it down|ease off|back off",
    ),
]
_EFFORT_UP = r"exhaust|tired|hard work|working (really |so )?hard|struggl|out of breath|burn|heavy|effort"
_EFFORT_DOWN = r"\beasy\b|relaxed|effortless"

_BASE_EXERTION = {
    "level_ground_walking": "low",
    "ramp_ascent": "high",
    "ramp_descent": "moderate",
    "stair_ascent": "very_high",
    "stair_descent": "moderate",
    "unknown": "moderate",
}


@dataclass(frozen=True)
class PitchThresholds:
    slope_deg: float = 2.5  # |pitch| above this is not level ground
    gentle_deg: float = 2.5
    moderate_deg: float = 5.0
    steep_deg: float = 8.0


def parse_intent(transcript: str) -> tuple[str, str]:
    """(parameters_to_change, direction) from the transcript alone."""
    text = transcript.lower()
    found: dict[str, str] = {}
    for parameter, direction, pattern in _CUES:
        if parameter not in found and re.search(pattern, text):
            found[parameter] = direction
    if not found:
        return "none", "none"
    if len(found) == 2:
        # Both named: one direction field only, so report it when they agree.
        agree = found["scale"] == found["delay"]
        return "both", found["scale"] if agree else "none"
    ((parameter, direction),) = found.items()
    return parameter, direction


def frame_features(frame: Frame) -> tuple[bool, str]:
    """(stairs visible, environment) from a synthetic frame."""
    img = frame.rgb.astype(np.float64)
    h = img.shape[0]
    horizon = h // 3
    top = img[: max(1, horizon - 2)]
    blue = (top[..., 2] - top[..., 0]) > 40  # sky is distinctly blue, ceiling is grey
    left, right = blue[:, : blue.shape[1] // 2].mean(), blue[:, blue.shape[1] // 2 :].mean()
    if left > 0.5 and right > 0.5:
        environment = "outdoor"
    elif left > 0.5 or right > 0.5:
        environment = "transitional"
    else:
        environment = "indoor"
    profile = img[horizon + 1 :].mean(axis=(1, 2))
    jumps = np.abs(np.diff(profile)) > 20  # tread/riser edges; smooth floors have none
    return int(jumps.sum()) >= 4, environment


class RulesInterpreter:
    name = "rules"

    def __init__(self, thresholds: PitchThresholds | None = None):
        self.th = thresholds or PitchThresholds()

    def check(self) -> None:
        """Offline: nothing to reach."""

    def interpret(self, request: InterpreterInput) -> InterpreterOutput:
        t0 = time.perf_counter()
        notes: list[str] = []
        parameters, direction = parse_intent(request.transcript)
        if parameters == "none":
            notes.append("no intent cue recognised")
        reply: dict[str, object] = {
            "parameters_to_change": parameters,
            "direction": direction,
            **read_context(request, self.th, notes),
        }
        if request.ask_values:
            proposed = propose_values(parameters, direction, request.transcript, request.current, request.exemplar)
            reply["scale_pct"], reply["delay_s"] = proposed.scale_pct, proposed.delay_s
        interpretation = validate_interpretation(reply)
        return InterpreterOutput(interpretation, time.perf_counter() - t0, tuple(notes))


def read_context(request: InterpreterInput, th: PitchThresholds, notes: list[str]) -> dict[str, str]:
    """The context fields (task, grade, exertion, environment) from the IMU pitch, the frame and
    the effort words; every offline interpreter shares them. Appends what it assumed to `notes`."""
    pitch = request.pelvis_pitch_deg
    if request.frame is not None:
        stairs, environment = frame_features(request.frame)
    else:
        stairs, environment = False, "indoor"
        notes.append("no frame: task from IMU only, environment assumed indoor")
    # Thesis §3.6.5: trust the IMU sign for ascent vs descent and ramp vs level.
    if stairs:
        task = "stair_ascent" if pitch >= 0 else "stair_descent"
    elif abs(pitch) < th.slope_deg:
        task = "level_ground_walking"
    else:
        task = "ramp_ascent" if pitch > 0 else "ramp_descent"
    grade = _grade(abs(pitch), th) if task != "level_ground_walking" else "none"
    return {
        "locomotion_task": task,
        "terrain_grade": grade,
        "exertion_demand": exertion_for(task, request.transcript),
        "environment": environment,
    }


def _degrees() -> Any:
    """An angle threshold, in degrees."""
    return number(0.0, 45.0, open_lo=True)


@dataclass(frozen=True, kw_only=True)
class RulesSettings(Option):
    """`model=rules`; every other interpreter extends it (the VLMs fall back on the rules)."""

    SECTION = "model"
    KIND = "rules"

    slope_deg: float = _degrees()  # |relative pitch| above this is not level ground
    gentle_deg: float = _degrees()
    moderate_deg: float = _degrees()
    steep_deg: float = _degrees()

    def check(self) -> None:
        if not self.gentle_deg < self.moderate_deg < self.steep_deg:
            raise ConfigError(
                f"the grade thresholds must rise: `model.gentle_deg` ({self.gentle_deg}) < `model.moderate_deg` "
                f"({self.moderate_deg}) < `model.steep_deg` ({self.steep_deg})."
            )

    def rules(self) -> RulesInterpreter:
        return RulesInterpreter(PitchThresholds(self.slope_deg, self.gentle_deg, self.moderate_deg, self.steep_deg))

    def build(self, wiring: Wiring) -> RulesInterpreter:
        return self.rules()


def _grade(abs_pitch_deg: float, th: PitchThresholds) -> str:
    if abs_pitch_deg >= th.steep_deg:
        return "steep"
    if abs_pitch_deg >= th.moderate_deg:
        return "moderate"
    if abs_pitch_deg >= th.gentle_deg:
        return "gentle"
    return "none"


def exertion_for(task: str, transcript: str) -> str:
    """The task's usual exertion, a level up or down for the effort words of the transcript."""
    level = EXERTIONS.index(_BASE_EXERTION[task])
    text = transcript.lower()
    if re.search(_EFFORT_UP, text):
        level += 1
    elif re.search(_EFFORT_DOWN, text):
        level -= 1
    return EXERTIONS[min(len(EXERTIONS) - 1, max(0, level))]
