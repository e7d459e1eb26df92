"""One iteration of an episode: hear (with re-prompts) → interpret → ask back → propose → apply →
walk → rate.

`IterationStep.run` returns the iteration's `Interaction` (or `Unintelligible` when nothing
could be heard) and writes nothing: the session makes it durable, then lets the policy learn.
A recording of the participant's audio goes to the `AudioSink` it is given.

An unclear request (`exorun.interpret.clarify.decide`) is asked about before a policy step is
spent on it, up to `session.clarify.max_questions` times; each answer is folded into what was
understood. Still unclear after that: no policy step (the record's decision says `no_change`,
the policy does not learn from it), the participant walks and rates the unchanged setting, and
the episode goes on. A re-prompt (nothing heard at all) is the ASR's, before any of this.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from exorun.device.base import Device
from exorun.frameworks.base import Decision, Policy, likert_reward
from exorun.interpret.base import Interpreter, InterpreterInput, InterpreterOutput
from exorun.interpret.clarify import (
    ClarifySettings,
    Question,
    asr_summary,
    combine,
    decide,
    question,
    understood_part,
)
from exorun.metrics.episodes import SATISFIED
from exorun.perception.asr import Heard, TextSpeech
from exorun.perception.audio import Audio
from exorun.records.interaction import Clarification, Interaction, record_id
from exorun.session.clock import now
from exorun.session.ports import Participant, Speech
from exorun.types import Frame, Params

# Keeps one recording (its label, e.g. "L1/T0/I2/R1") and returns where it is, for the record.
AudioSink = Callable[[str, Audio], str]


@dataclass(frozen=True)
class Stamp:
    """Whose session a record belongs to."""

    session_id: str
    participant: str
    framework: str
    seed: int


@dataclass(frozen=True)
class Position:
    """Where in the session the iteration happens, and the episode's context."""

    lap: int
    task: str
    task_index: int
    episode: int
    iteration: int
    params: Params  # the setting the participant walks before this iteration
    pitch_rel_deg: float
    frame: Frame | None

    @property
    def label(self) -> str:
        return f"L{self.lap}/T{self.task_index}/I{self.iteration}"


@dataclass(frozen=True)
class Stepped:
    """A completed iteration."""

    interaction: Interaction
    applied: Params  # what the device applied: the next iteration starts from it
    no_change: bool  # the interpreter's guard kept the parameters: nothing for the policy to learn
    notice: str | None  # for the operator: the interpreter fell back or refused an unsafe value


@dataclass(frozen=True)
class Unintelligible:
    """Nothing intelligible after every re-prompt: no policy step; the episode ends."""

    reprompts: int

    @property
    def notice(self) -> str:
        return f"no intelligible feedback after {self.reprompts} re-prompts; episode ended"


StepResult = Stepped | Unintelligible


@dataclass(frozen=True)
class Understood:
    """What the step acts on once any questions were asked: the (combined) interpretation, the
    exchange, and whether it is still unclear (then no policy step)."""

    out: InterpreterOutput
    exchange: tuple[Clarification, ...]
    unclear: bool
    latency_s: float  # asking, hearing and interpreting the answers


class IterationStep:
    def __init__(
        self,
        participant: Participant,
        interpreter: Interpreter,
        policy: Policy,
        device: Device,
        speech: Speech | None = None,
        *,
        trial_walk_s: float,
        max_reprompts: int = 3,
        keep_audio: AudioSink | None = None,
        clarify: ClarifySettings | None = None,
    ):
        self.participant = participant
        self.interpreter = interpreter
        self.policy = policy
        self.device = device
        self.speech: Speech = speech or TextSpeech()
        self.trial_walk_s = trial_walk_s
        self.max_reprompts = max_reprompts
        self.keep_audio = keep_audio
        self.clarify = clarify or ClarifySettings.disabled()

    def run(self, at: Position, stamp: Stamp) -> StepResult:
        label = at.label
        t0 = time.perf_counter()
        heard, speech_meta = self.hear(at.params, label)
        t_speech = time.perf_counter()
        if not heard.ok:
            return Unintelligible(self.max_reprompts)
        policy = self.policy
        exemplar = policy.exemplar(at.task)
        request = InterpreterInput(
            heard.text,
            at.pitch_rel_deg,
            at.frame,
            at.params,
            ask_values=policy.asks_values,
            exemplar=exemplar,
            key=label,
        )
        first = self.interpreter.interpret(request)
        understood = self.ask_back(first, heard.meta, request, label)
        out = understood.out
        if out.no_change:  # the guard's fallback: keep the parameters, tell the operator
            decision = Decision(at.params, {"no_change": True})
        elif understood.unclear:  # still unclear after every question: no policy step
            decision = Decision(at.params, {"no_change": True, "clarify": "unresolved"})
        else:
            decision = policy.propose(out.interpretation, at.params, label)
        detail = dict(decision.detail)
        if policy.asks_values:
            detail["exemplar"] = None if exemplar is None else {"likert": exemplar.likert, **exemplar.params.to_dict()}
        t_policy = time.perf_counter()
        applied = self.device.apply(decision.params)
        self.device.walk(self.trial_walk_s, label)  # the participant tries the new setting
        likert = int(self.participant.rate(applied, label))
        interaction = Interaction(
            record_id=record_id(stamp.session_id, at.lap, at.task_index, at.iteration),
            session_id=stamp.session_id,
            participant=stamp.participant,
            framework=stamp.framework,
            seed=stamp.seed,
            lap=at.lap,
            task=at.task,
            task_index=at.task_index,
            episode=at.episode,
            iteration=at.iteration,
            transcript=heard.text,
            pelvis_pitch_deg=round(at.pitch_rel_deg, 4),
            interpretation=out.interpretation,
            params_before=at.params,
            params_after=applied,
            decision=detail,
            interpreter={**(out.meta or {"name": self.interpreter.name}), "notes": _notes(first, out)},
            speech=speech_meta,
            likert=likert,
            reward=likert_reward(likert),
            episode_end=self.episode_end(likert, at.iteration),
            latency_s=_latency(t_speech - t0, speech_meta, first, t_policy - t_speech, understood),
            timestamp=now(),
            clarifications=understood.exchange or None,
        )
        notice = "; ".join(out.notes) if out.meta.get("fallback") or out.meta.get("unsafe") else None
        if understood.unclear and not out.no_change:
            notice = f"still unclear after {len(understood.exchange)} question(s): no change, the episode goes on"
        return Stepped(interaction, applied, out.no_change or understood.unclear, notice)

    def ask_back(
        self, out: InterpreterOutput, asr: dict[str, Any], request: InterpreterInput, label: str
    ) -> Understood:
        """Ask about an unclear request until it is clear or `max_questions` were asked."""
        t0 = time.perf_counter()
        exchange: list[Clarification] = []
        due = decide(out, asr, self.clarify)
        while due is not None and len(exchange) < self.clarify.max_questions:
            lab = f"{label}/Q{len(exchange) + 1}"
            heard, audio = self.hear_answer(due, request.current, lab)
            if not heard.ok:  # nothing usable came back: the same question again (its answer, not the request)
                exchange.append(_exchange(due, heard, audio, None))
                due = question(due.kind, understood_part(out), "not_heard")
                continue
            answer = self.interpreter.interpret(dataclasses.replace(request, transcript=heard.text, key=lab))
            exchange.append(_exchange(due, heard, audio, answer))
            out = combine(due.kind, out, answer)
            due = decide(out, heard.meta, self.clarify)
        return Understood(out, tuple(exchange), due is not None, time.perf_counter() - t0)

    def hear_answer(self, due: Question, current: Params, label: str) -> tuple[Heard, str | None]:
        """One answer to one question, heard once: a silence is answered by the next question."""
        utterance = self.participant.clarify(due.text, current, label)
        heard = self.speech.listen(utterance)
        audio = None
        if utterance.audio is not None and self.keep_audio is not None:
            audio = self.keep_audio(label, utterance.audio)
        return heard, audio

    def hear(self, current: Params, label: str) -> tuple[Heard, dict[str, Any]]:
        """The participant's feedback as text; silence or mumbling is re-prompted."""
        meta: dict[str, Any] = {"source": self.speech.name, "reprompts": 0, "audio": []}
        heard = None
        for attempt in range(self.max_reprompts + 1):
            lab = label if attempt == 0 else f"{label}/R{attempt}"
            utterance = self.participant.utter(current, lab)
            heard = self.speech.listen(utterance)
            if utterance.audio is not None and self.keep_audio is not None:
                meta["audio"].append(self.keep_audio(lab, utterance.audio))
            if utterance.intended_text is not None:
                meta["intended_text"] = utterance.intended_text  # simulation only, for analysis
            meta["asr"] = heard.meta
            if heard.ok:
                break
            meta["reprompts"] = attempt + 1
            if attempt < self.max_reprompts:
                self.participant.reprompt(heard.reason)
        assert heard is not None
        return heard, meta

    def episode_end(self, likert: int, iteration: int) -> str | None:
        """Why the episode ends after this rating, or None when it goes on."""
        policy, patience = self.policy, self.participant.patience_iterations
        if likert >= SATISFIED:
            return "satisfied"
        if not policy.loop:
            return "single_shot"
        if iteration >= policy.max_iterations:
            return "iteration_cap"
        if patience is not None and iteration >= patience:
            return "gave_up"
        return None


def _exchange(due: Question, heard: Heard, audio: str | None, answer: InterpreterOutput | None) -> Clarification:
    return Clarification(
        kind=due.kind,
        trigger=due.trigger,
        question=due.text,
        transcript=heard.text,
        heard=heard.ok,
        asr=asr_summary(heard.meta),
        interpretation=None if answer is None else answer.interpretation,
        confidence=None if answer is None else round(float(answer.confidence), 6),
        audio=audio,
    )


def _notes(first: InterpreterOutput, last: InterpreterOutput) -> list[str]:
    """The interpreter's notes on the request, then on the answer it read last (once each)."""
    if last is first:
        return list(first.notes)
    return [*first.notes, *(n for n in last.notes if n not in first.notes)]


def _latency(
    speech_s: float, speech_meta: dict[str, Any], first: InterpreterOutput, after_speech_s: float, u: Understood
) -> dict[str, float]:
    latency = {
        "speech": round(speech_s, 6),
        "asr": round(float(speech_meta.get("asr", {}).get("latency_s", 0.0)), 6),
        "interpreter": round(first.latency_s, 6),
        "policy": round(after_speech_s - first.latency_s - u.latency_s, 6),
    }
    if u.exchange:  # only when something was asked: a record that asked nothing is as before
        latency["clarify"] = round(u.latency_s, 6)
    return latency
