"""The simulated participant: a person with hidden preferences who feels the assistance, rates
it and talks about it. Everything it knows stays inside; the runner gets words and ratings.

Three models make it up, each in its own module and configured under `user`:
- feeling and rating (`exorun.sim.rating`, `user.perception`): JNDs, asymmetric dislike,
  contrast with the previous setting, rater noise and lapses, fatigue, day-to-day drift, and the
  drift scenario (a change point from `shift_day` on, a preferred scale that moves with the trials
  walked);
- meaning (`exorun.sim.intent`, `user.speech`): which parameter it talks about and which way,
  with salience, vagueness, misattribution and wrong timing direction;
- words (`exorun.sim.speech`): a compositional grammar with its own lexicon.

On `hardware=mock` the person feels the torque the simulated motors actually delivered
(`exorun.sim.felt`, read off the simulated world), so a clamp or a ramp changes the rating; on
`hardware=sim` (no torque) they feel the applied setting.

It keeps its memory in `<run dir>/oracle.jsonl` (simulation only, never read by the system
under test): one line per utterance with what it meant and its hidden state, one per rating, and
one per answer to a question the session asked back. A resumed session's participant reads it
back, so it speaks, answers and rates exactly as an uninterrupted one.

Asked back ("Stronger or weaker?"), it answers from what it meant, in its own words: a question
about the direction or the parameter gets its request said plainly (a vague one thinks again,
and may still be vague at its own `p_vague`), "could you say that again?" gets its request in
new words. It hears only the question's words, as a person would.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from exorun.perception.asr import Utterance
from exorun.records.jsonl import JsonlWriter, read_jsonl
from exorun.records.validate import check_oracle
from exorun.session.ports import BaseParticipant
from exorun.sim.intent import SpeechSettings, choose_intent
from exorun.sim.rating import (
    PerceptionSettings,
    comfort,
    felt_loss,
    latent_rating,
    preference_after,
    sample_rating,
    session_preference,
    stable_preference,
)
from exorun.sim.speech import Grammar, Intent
from exorun.sim.world import SimWorld
from exorun.types import Params, keyed_rng

LABEL = re.compile(r"L(\d+)/T(\d+)(?:/I(\d+))?")
# A comfort change smaller than this is "about the same" when the person compares settings.
SAME_COMFORT = 0.5


class SimulatedParticipant(BaseParticipant):
    """Stands in for a person. `preferences` never leave this object."""

    kind = "simulated"

    def __init__(
        self,
        participant_id: str,
        preferences: Mapping[str, Params],
        perception: PerceptionSettings,
        speech: SpeechSettings,
        grammar: Grammar,
        world: SimWorld,
        patience_iterations: int,
        *,
        session_key: str = "",
        day: int = 1,
        tasks_per_lap: int = 5,
        satisfied_likert: int = 5,
        voice: Any = None,
        oracle_path: Path | None = None,
    ):
        self.id = participant_id
        self._preferences = dict(preferences)
        self._perception = perception
        self._speech = speech
        self._grammar = grammar
        self._world = world
        self.patience_iterations = patience_iterations
        self._satisfied = satisfied_likert
        self._tasks_per_lap = tasks_per_lap
        self._task = "level_ground_walking"
        self.voice = voice  # an EspeakVoice: utterances become audio for the real ASR
        # Which day of a study this session is (`user.day`): day 1 draws exactly as a one-day
        # study; a later day's rating, speech and answer draws are keyed by the day too, so the
        # same seed and protocol position do not replay day 1's noise and lapses.
        self._day_key: tuple[str, ...] = () if day == 1 else (f"day{day}",)
        # Today's preferences: the stable ones (moved by a change point from `shift_day` on),
        # shifted by one draw for this session (drift).
        self._today = {
            task: session_preference(
                stable_preference(pref, day, perception), keyed_rng(world.seed, "drift", session_key), perception
            )
            for task, pref in self._preferences.items()
        }
        self._oracle_path = oracle_path
        self._memory: dict[str, dict[str, Any]] = {}  # label → the utterance line written for it
        self._rated: dict[str, dict[str, Any]] = {}  # label → the rating line written for it
        self._answers: dict[str, dict[str, Any]] = {}  # label (…/Q1) → the answer line written for it
        if oracle_path is not None and oracle_path.exists():
            kept = {"rated": self._rated, "clarify": self._answers}
            for line in read_jsonl(oracle_path, check=check_oracle):
                kept.get(line.get("event", ""), self._memory)[line["label"]] = line
        self._oracle: JsonlWriter | None = None  # opened at the first utterance: a refused session writes nothing
        self._felt_mark = -math.inf  # the rig's clock when the walk being felt began

    # -- what the operator does -------------------------------------------------------
    def begin_task(self, task: str, environment: str) -> None:
        self._task = task
        self._world.enter(task, environment)
        self._felt_mark = self._felt_clock()  # the task's first walk is felt from here on

    # -- what the person gives ----------------------------------------------------------
    def wants_episode(self, current: Params, label: str) -> bool:
        """Starts an episode when the carried-over setting does not feel satisfying."""
        rng = self._rng("initiate", label)
        felt = self._felt(current)
        latent = latent_rating(self._comfort(felt, label), None, self._perception)
        return sample_rating(latent, rng, self._perception) < self._satisfied

    def rate(self, current: Params, label: str) -> int:
        """The setting just walked, against the one walked before it (contrast)."""
        felt = self._felt(current)
        before = self._memory.get(label, {}).get("felt")
        comfort_before = None if before is None else self._comfort(Params.from_dict(before), label)
        latent = latent_rating(self._comfort(felt, label), comfort_before, self._perception)
        likert = sample_rating(latent, self._rng("rate", label), self._perception)
        self._remember_rating(label, {"label": label, "event": "rated", "felt": felt.to_dict(), "likert": likert})
        return likert

    def utter(self, current: Params, label: str) -> Utterance:
        """What the person says, as audio when they have a voice (the system hears only that)."""
        text = self.speak(current, label)
        if self.voice is None:
            return Utterance(text=text)
        return Utterance(audio=self.voice.synthesize(text, key=label), intended_text=text)

    def speak(self, current: Params, label: str) -> str:
        """The words for the setting `current` just walked; the meaning goes to the oracle.

        A re-prompt (`…/R1`) is about the same walk: it keeps the first attempt's felt setting,
        and the trial walk that follows is felt from the first attempt on. A label already in the
        oracle (a resumed session repeating the utterance the kill interrupted) says it again."""
        felt = self._felt_before(current, label)
        if "/R" not in label:
            self._felt_mark = self._felt_clock()  # the trial walk that follows is felt from here on
        if label in self._memory:
            return str(self._memory[label]["text"])
        rng = self._rng("speak", label)
        preferred = self._preferred(self._task, label)
        loss = felt_loss(felt, preferred, self._perception)
        meant = choose_intent(loss, felt, preferred, rng, self._speech)
        comparison = self._comparison(felt, label)
        style = self._speech.style()
        mention = self._task if rng.random() < style.p_task_mention else None
        text = self._grammar.say(meant.intent, rng, style=style, task=mention, comparison=comparison)
        self._remember(
            label,
            {
                "label": label,
                "event": "utterance",
                **_position(label),
                "task": self._task,
                "episode": self._episode_of(label),
                "intended": meant.intent.to_dict(),
                "attribution": meant.attribution,
                "text": text,
                "walked": current.to_dict(),
                "felt": felt.to_dict(),
                "hidden": {
                    "preferred": preferred.to_dict(),
                    "scale_loss": round(loss.scale_loss, 4),
                    "delay_loss": round(loss.delay_loss, 4),
                    "perceived_scale_loss": round(meant.perceived_scale_loss, 4),
                    "perceived_delay_loss": round(meant.perceived_delay_loss, 4),
                    "comparison": comparison,
                },
            },
        )
        return text

    def clarify(self, question: str, current: Params, label: str) -> Utterance:
        """The answer to a question asked back about the request just made (`label`: …/Q1)."""
        text = self.answer(question, label)
        if self.voice is None:
            return Utterance(text=text)
        return Utterance(audio=self.voice.synthesize(text, key=label), intended_text=text)

    def answer(self, question: str, label: str) -> str:
        """The words of the answer; what it answered goes to the oracle. An answer already in the
        oracle (a resumed session asking again what the kill interrupted) is given again."""
        if label in self._answers:
            return str(self._answers[label]["text"])
        kind = question_kind(question)
        said = self._request_of(label)
        rng = self._rng("clarify", label)
        meant = Intent(**said["intended"]) if said is not None else Intent("none", "none", "none")
        if kind != "repeat" and meant.parameter == "none" and said is not None:
            meant = self._think_again(said, rng)
        # An answer is short: no comparison with the walk before, no task named.
        text = self._grammar.say(meant, rng, style=self._speech.style())
        self._remember_answer(
            label,
            {
                "label": label,
                "event": "clarify",
                "question": question,
                "kind": kind,
                "answered": meant.to_dict(),
                "text": text,
            },
        )
        return text

    def finish(self, session_id: str) -> dict[str, Any] | None:
        if self._oracle is not None:
            self._oracle.close()
        return None

    # -- hidden model ---------------------------------------------------------------------
    def _rng(self, stream: str, label: str) -> Any:
        return keyed_rng(self._world.seed, stream, *self._day_key, label)

    def _preferred(self, task: str, label: str) -> Params:
        """The preference at `label`: today's, moved by the trials walked this session before it
        (`fatigue_shift_scale_pct_per_trial`; today's itself when that is 0)."""
        return preference_after(self._today[task], self._walked(label), self._perception)

    def _comfort(self, felt: Params, label: str) -> float:
        return comfort(
            felt_loss(felt, self._preferred(self._task, label), self._perception).total,
            self._walked(label),
            self._perception,
        )

    def _walked(self, label: str) -> int:
        """Trials walked this session before `label`: tasks so far, plus this episode's iterations."""
        lap, task_index, iteration = _parse(label)
        return (lap - 1) * self._tasks_per_lap + task_index + max(0, iteration - 1)

    def _comparison(self, felt: Params, label: str) -> str | None:
        """How the setting just walked (as felt) compared with the one before it in this episode."""
        lap, task_index, iteration = _parse(label)
        previous = self._memory.get(f"L{lap}/T{task_index}/I{iteration - 1}") if iteration > 1 else None
        if previous is None:
            return None
        delta = self._comfort(felt, label) - self._comfort(Params.from_dict(previous["felt"]), label)
        if abs(delta) < SAME_COMFORT:
            return "same"
        return "better" if delta > 0 else "worse"

    def _episode_of(self, label: str) -> int:
        """Episodes so far, this one included: one per (lap, task) the person spoke in."""
        lap, task_index, _ = _parse(label)
        tasks = {(line["lap"], line["task_index"]) for line in self._memory.values()} | {(lap, task_index)}
        return sum(1 for t in tasks if t <= (lap, task_index))

    def _remember(self, label: str, line: dict[str, Any]) -> None:
        """Written before the words are returned (the oracle is the person's memory)."""
        self._write(line)
        self._memory[label] = line

    def _request_of(self, label: str) -> dict[str, Any] | None:
        """The utterance line of the request a question is about: the iteration's last attempt
        (a re-prompt's, `…/R2`, when the first ones were not heard)."""
        base = label.split("/Q")[0]
        attempts = [k for k in self._memory if k == base or k.startswith(base + "/R")]
        if not attempts:
            return None
        return self._memory[max(attempts, key=lambda k: int(k.rsplit("/R", 1)[1]) if "/R" in k else 0)]

    def _think_again(self, said: dict[str, Any], rng: Any) -> Intent:
        """Asked what it meant by a vague request, the person weighs the walk's errors again, and
        at its own `p_vague` still cannot say."""
        felt = Params.from_dict(said["felt"])
        preferred = Params.from_dict(said["hidden"]["preferred"])
        loss = felt_loss(felt, preferred, self._perception)
        return choose_intent(loss, felt, preferred, rng, self._speech).intent

    def _remember_answer(self, label: str, line: dict[str, Any]) -> None:
        self._write(line)
        self._answers[label] = line

    def _remember_rating(self, label: str, line: dict[str, Any]) -> None:
        """What the rated walk felt like: after a resume, the next utterance is about it. A rating
        already written (the kill came after it) is the same line again, so it is not written twice."""
        if label not in self._rated:
            self._write(line)
        self._rated[label] = line

    def _write(self, line: dict[str, Any]) -> None:
        if self._oracle_path is None:
            return
        if self._oracle is None:
            self._oracle = JsonlWriter(self._oracle_path)
        self._oracle.append(line)

    # -- the assistance actually delivered ------------------------------------------------
    def _felt_clock(self) -> float:
        board = self._world.felt
        return -math.inf if board is None else board.clock_s()

    def _felt_before(self, current: Params, label: str) -> Params:
        """The setting `current` as the walk just done delivered it. A re-prompt keeps its first
        attempt's; after a resume (no stride measured in this process yet) the rating of that walk
        recorded it; else it is measured now."""
        base = label.split("/R")[0]
        if base in self._memory:
            return Params.from_dict(self._memory[base]["felt"])
        board = self._world.felt
        measured = None if board is None else board.walked_since(self._felt_mark)
        if measured is not None:
            return Params(measured.scale_pct, measured.delay_s)
        lap, task_index, iteration = _parse(label)
        rated = self._rated.get(f"L{lap}/T{task_index}/I{iteration - 1}") if iteration > 1 else None
        return current if rated is None or board is None else Params.from_dict(rated["felt"])

    def _felt(self, applied: Params) -> Params:
        """The setting as felt: what the simulated motors delivered since the last utterance, or
        the applied setting where nothing measured it (`hardware=sim`)."""
        board = self._world.felt
        if board is None:
            return applied
        delivered = board.walked_since(self._felt_mark)
        return applied if delivered is None else Params(delivered.scale_pct, delivered.delay_s)

    def regret(self, task: str, params: Params, label: str | None = None) -> float:
        """Simulation-only, after the fact: Likert points lost against the session's hidden optimum;
        at protocol position `label` (`L1/T2/I3`: the trial that rated it) the optimum as it was
        then (it moves with the trials walked under `fatigue_shift_scale_pct_per_trial`), without
        one the session's start."""
        preferred = self._today[task] if label is None else self._preferred(task, label)
        return felt_loss(params, preferred, self._perception).total


def question_kind(question: str) -> str:
    """What a question asked back asks, from its words, as the person hears them."""
    words = question.lower()
    if "again" in words or "repeat" in words:
        return "repeat"
    if "timing" in words or "strength" in words:
        return "parameter"
    return "direction"


def _parse(label: str) -> tuple[int, int, int]:
    m = LABEL.match(label)
    if m is None:
        raise ValueError(f"not a protocol position: {label!r}")
    return int(m[1]), int(m[2]), int(m[3] or 0)


def _position(label: str) -> dict[str, int]:
    lap, task_index, iteration = _parse(label)
    return {"lap": lap, "task_index": task_index, "iteration": iteration}
