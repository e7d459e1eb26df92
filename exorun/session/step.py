"""One iteration of an episode: hear (with re-prompts) → interpret → propose → apply → walk → rate.

`IterationStep.run` returns the iteration's `Interaction` (or `Unintelligible` when nothing
could be heard) and writes nothing: the session makes it durable, then lets the policy learn.
A recording of the participant's audio goes to the `AudioSink` it is given.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from exorun.device.base import Device
from exorun.frameworks.base import Decision, Policy, likert_reward
from exorun.interpret.base import Interpreter, InterpreterInput
from exorun.metrics.episodes import SATISFIED
from exorun.perception.asr import Heard, TextSpeech
from exorun.perception.audio import Audio
from exorun.records.interaction import Interaction, record_id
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
    ):
        self.participant = participant
        self.interpreter = interpreter
        self.policy = policy
        self.device = device
        self.speech: Speech = speech or TextSpeech()
        self.trial_walk_s = trial_walk_s
        self.max_reprompts = max_reprompts
        self.keep_audio = keep_audio

    def run(self, at: Position, stamp: Stamp) -> StepResult:
        label = at.label
        t0 = time.perf_counter()
        heard, speech_meta = self.hear(at.params, label)
        t_speech = time.perf_counter()
        if not heard.ok:
            return Unintelligible(self.max_reprompts)
        policy = self.policy
        exemplar = policy.exemplar(at.task)
        out = self.interpreter.interpret(
            InterpreterInput(
                heard.text,
                at.pitch_rel_deg,
                at.frame,
                at.params,
                ask_values=policy.asks_values,
                exemplar=exemplar,
                key=label,
            )
        )
        if out.no_change:  # the guard's fallback: keep the parameters, tell the operator
            decision = Decision(at.params, {"no_change": True})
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
            interpreter={**(out.meta or {"name": self.interpreter.name}), "notes": list(out.notes)},
            speech=speech_meta,
            likert=likert,
            reward=likert_reward(likert),
            episode_end=self.episode_end(likert, at.iteration),
            latency_s={
                "speech": round(t_speech - t0, 6),
                "asr": round(float(speech_meta.get("asr", {}).get("latency_s", 0.0)), 6),
                "interpreter": round(out.latency_s, 6),
                "policy": round(t_policy - t_speech - out.latency_s, 6),
            },
            timestamp=now(),
        )
        notice = "; ".join(out.notes) if out.meta.get("fallback") or out.meta.get("unsafe") else None
        return Stepped(interaction, applied, out.no_change, notice)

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
