"""Ask back instead of guessing: whether an understood request is clear enough for a policy step.

`decide` is pure. It reads three kinds of evidence and returns the one short question worth
asking (`Question`: a kind of `CLARIFY_KINDS` and its words), or None:

1. the ASR's own doubt about the words (faster-whisper's `avg_logprob`, `no_speech_prob`,
   `compression_ratio` in `Heard.meta`): the words themselves may be wrong, so whatever was read
   from them is asked for again ("repeat"). A key the recogniser did not give (typed text, an
   older recogniser) is no evidence either way. The ASR's re-prompt (`Heard.ok=False`: no speech
   *and* a low log-probability) comes first and is not repeated here: only audio that was heard
   reaches this, so these thresholds catch the doubtful-but-heard cases, one measure at a time;
2. the interpreter's own `clarify` (it knows what it could not tell apart);
3. the interpreter's `confidence` below `min_confidence`: asked about what is missing from the
   interpretation, or again when nothing is.

A contradiction between the words and the IMU (a request "on the stairs" while the pelvis pitch
says level ground) is not a trigger: the relative pitch is already an input of every interpreter,
which is the one place that weighs words against it, and the locomotion task is the protocol's
(the session knows which task is walked), so asking the participant which task they are on would
spend their attention on something no policy step depends on; none of `CLARIFY_KINDS` asks it.

`combine` folds an answer into what was understood before it (a "direction" answer gives the
direction of the parameter already understood, a "parameter" answer the parameter of the
direction already understood, a "repeat" answer replaces the request); `decide` then judges the
combined request as it judged the first.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from exorun.interpret.base import CLARIFY_KINDS, InterpreterOutput
from exorun.interpret.schema import DIRECTIONS, PARAMETERS, Interpretation
from exorun.settings import Settings, boolean, integer, number, probability

# The ASR measures a question may rest on, as `Heard.meta` names them.
ASR_KEYS = ("avg_logprob", "no_speech_prob", "compression_ratio")
# Why a question was asked (recorded with it).
TRIGGERS = ("asr_avg_logprob", "asr_no_speech_prob", "asr_compression_ratio", "not_heard", "interpreter", "confidence")

_DIRECTION_QUESTIONS = {
    "scale": "Stronger or weaker?",
    "delay": "Earlier or later in the step?",
    "both": "Stronger and later, or weaker and earlier?",
}
_PARAMETER_QUESTION = "The strength of the push, or its timing?"
_REPEAT_QUESTION = "Sorry, could you say that again?"


@dataclass(frozen=True, kw_only=True)
class ClarifySettings(Settings):
    """`session.clarify`: when the session asks back (see conf/config.yaml for the defaults)."""

    SECTION = "session.clarify"

    enabled: bool = boolean()
    max_questions: int = integer(1, 10)  # per iteration; then no change, and the episode goes on
    min_confidence: float = probability()  # the interpreter's confidence below this is asked about
    min_avg_logprob: float = number(-20.0, 0.0)  # the ASR's mean token log-probability below this: "repeat"
    max_no_speech_prob: float = probability()  # the ASR's no-speech probability above this: "repeat"
    max_compression_ratio: float = number(1.0, 100.0)  # a transcript this repetitive is a hallucination: "repeat"
    tts: bool = boolean()  # a person at the console also hears the question (espeak-ng)

    @classmethod
    def disabled(cls) -> ClarifySettings:
        """Never asks: a run whose config predates `session.clarify` resumes exactly as it ran."""
        return cls(
            enabled=False,
            max_questions=1,
            min_confidence=0.0,
            min_avg_logprob=-20.0,
            max_no_speech_prob=1.0,
            max_compression_ratio=100.0,
            tts=False,
        )


@dataclass(frozen=True)
class Question:
    kind: str  # one of CLARIFY_KINDS
    text: str  # the words said to the participant
    trigger: str  # one of TRIGGERS: why it is asked


def question(kind: str, interpretation: Interpretation | None, trigger: str) -> Question:
    """The short question of `kind`, worded for what was understood so far."""
    if kind == "direction":
        parameter = "scale" if interpretation is None else interpretation.parameters_to_change
        return Question(kind, _DIRECTION_QUESTIONS.get(parameter, _DIRECTION_QUESTIONS["scale"]), trigger)
    if kind == "parameter":
        return Question(kind, _PARAMETER_QUESTION, trigger)
    return Question("repeat", _REPEAT_QUESTION, trigger)


def asr_summary(meta: Mapping[str, Any]) -> dict[str, float]:
    """The ASR measures a question may rest on, those the recogniser gave as finite numbers."""
    return {k: float(meta[k]) for k in ASR_KEYS if _finite(meta.get(k))}


def asr_doubt(meta: Mapping[str, Any], s: ClarifySettings) -> str | None:
    """The trigger of the first ASR measure past its threshold, or None (a missing one: no evidence)."""
    seen = asr_summary(meta)
    if "avg_logprob" in seen and seen["avg_logprob"] < s.min_avg_logprob:
        return "asr_avg_logprob"
    if "no_speech_prob" in seen and seen["no_speech_prob"] > s.max_no_speech_prob:
        return "asr_no_speech_prob"
    if "compression_ratio" in seen and seen["compression_ratio"] > s.max_compression_ratio:
        return "asr_compression_ratio"
    return None


def missing(interpretation: Interpretation) -> str:
    """What a request lacks for a policy step: its parameter, its direction, or nothing ("repeat")."""
    if interpretation.parameters_to_change == "none":
        return "parameter"
    if interpretation.direction == "none":
        return "direction"
    return "repeat"


def understood_part(out: InterpreterOutput) -> Interpretation:
    """What an unclear reply did understand: an interpreter that withholds an unsure reading (it says
    "none") may name the part it was sure of in `meta["understood"]` (e.g. the timing, without a
    direction), so the question asks for the rest and a reply like "more" completes that part."""
    part = out.meta.get("understood") if isinstance(out.meta, Mapping) else None
    i = out.interpretation
    if not isinstance(part, Mapping) or (i.parameters_to_change, i.direction) != ("none", "none"):
        return i
    parameter, direction = part.get("parameters_to_change"), part.get("direction")
    return dataclasses.replace(
        i,
        parameters_to_change=parameter if parameter in PARAMETERS else "none",
        direction=direction if direction in DIRECTIONS else "none",
    )


def decide(out: InterpreterOutput, asr: Mapping[str, Any], s: ClarifySettings) -> Question | None:
    """The question to ask before a policy step is spent on `out`, or None: clear enough."""
    if not s.enabled or out.no_change:  # the guard's fallback is the operator's notice, not the participant's
        return None
    doubt = asr_doubt(asr, s)
    if doubt is not None:
        return question("repeat", out.interpretation, doubt)
    seen = understood_part(out)
    if out.clarify is not None:
        # An interpreter naming no known kind still doubted its reading: the request is asked again.
        kind = out.clarify if out.clarify in CLARIFY_KINDS else "repeat"
        if kind == "direction" and seen.parameters_to_change == "none":
            kind = "parameter"  # "stronger or weaker?" presumes the strength: ask which part first
        return question(kind, seen, "interpreter")
    if out.confidence < s.min_confidence:
        return question(missing(seen), seen, "confidence")
    return None


def combine(kind: str, before: InterpreterOutput, answer: InterpreterOutput) -> InterpreterOutput:
    """What is understood once `answer` replied to a question of `kind` about `before`.

    "repeat": the answer is the request. Otherwise the answer supplies what it names — a parameter
    it says (not one its interpreter only assumed: a bare "more" answering "earlier or later?" is
    about the timing, though alone it would be read as strength, `meta["parameter_said"] = False`),
    its direction — and the rest (task context, absolute values it does not give) stays as
    understood before. The answer's doubt about
    a part `before` had settled is dropped; a part neither utterance gave is still asked about.
    The two utterances agree by construction, so their confidences combine as independent
    evidence: 1 − (1 − c_before)(1 − c_answer)."""
    if kind == "repeat":
        return answer
    b, a = understood_part(before), understood_part(answer)
    assumed = isinstance(answer.meta, Mapping) and answer.meta.get("parameter_said") is False
    if kind == "direction" and b.parameters_to_change != "none" and (assumed or a.parameters_to_change == "none"):
        parameter = b.parameters_to_change
    else:
        parameter = a.parameters_to_change if a.parameters_to_change != "none" else b.parameters_to_change
    merged = dataclasses.replace(
        b,
        parameters_to_change=parameter,
        direction=a.direction if a.direction != "none" else b.direction,
        scale_pct=a.scale_pct if a.scale_pct is not None else b.scale_pct,
        delay_s=a.delay_s if a.delay_s is not None else b.delay_s,
    )
    doubt = answer.clarify
    settled = {"parameter": b.parameters_to_change != "none", "direction": b.direction != "none"}
    if doubt is not None and (settled.get(doubt, False) or missing(merged) == "repeat"):
        doubt = None
    if doubt is None and missing(merged) != "repeat":
        doubt = missing(merged)
    confidence = 1.0 - (1.0 - _unit(before.confidence)) * (1.0 - _unit(answer.confidence))
    return dataclasses.replace(answer, interpretation=merged, clarify=doubt, confidence=round(confidence, 4))


def _unit(value: float) -> float:
    return min(max(float(value), 0.0), 1.0) if math.isfinite(value) else 0.0


def _finite(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
