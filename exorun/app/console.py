"""The operator console (`participant=human`): the operator runs the study from a terminal.

It shows the lap, task, parameters, the last transcript, the interpretation, the change
and the device state; keys start an episode when the participant asks, capture speech or
take typed feedback, skip a task, pause and resume, and abort safely (the device fades to
zero torque; the session stays resumable). Likert ratings are validated; after the
session the NASA-TLX questionnaire is captured into the records, and `ask_questionnaire` asks any
questionnaire a protocol declares after a block (exorun.protocol.questionnaires).
"""

from __future__ import annotations

import re
import shutil
import subprocess
from collections.abc import Callable
from datetime import UTC, datetime
from typing import Any

from rich.console import Console
from rich.markup import escape
from rich.panel import Panel
from rich.table import Table

from exorun.errors import ExorunError
from exorun.perception.asr import Utterance
from exorun.protocol.questionnaires import NASA_TLX as NASA_TLX_QUESTIONNAIRE
from exorun.protocol.questionnaires import Answer, Item, Questionnaire
from exorun.records.interaction import Interaction
from exorun.session.ports import BaseParticipant
from exorun.types import Params

# The questions live with the other questionnaires (exorun.protocol.questionnaires); these
# (key, question) pairs are the NASA-TLX as the records' check knows it (TLX_SCALES).
NASA_TLX = tuple((item.id, item.text) for item in NASA_TLX_QUESTIONNAIRE.items)
_WORDS = {"one": 1, "two": 2, "three": 3, "four": 4, "five": 5, "six": 6, "seven": 7}


class OperatorAbort(ExorunError):
    """The operator aborted: the device fades to zero torque; resume the session later."""


def parse_likert(text: str) -> int:
    """A 1–7 rating from what the operator typed, or ValueError saying what is accepted."""
    t = text.strip().lower()
    if t in _WORDS:
        return _WORDS[t]
    if re.fullmatch(r"[1-7]", t):
        return int(t)
    raise ValueError(
        f"{text.strip()!r} is not a rating: type a whole number from 1 (strongly dislike) to 7 (strongly like)"
    )


def parse_tlx(text: str) -> int:
    """A NASA-TLX answer (0–100 in steps of 5), or ValueError saying what is accepted."""
    return int(NASA_TLX_QUESTIONNAIRE.items[0].parse(text))


def _prompt(item: Item) -> str:
    if item.numeric:
        ends = f"{item.low} = {item.anchors[0]} … {item.high} = {item.anchors[1]}" if item.anchors else ""
        hint = ends or f"{item.low}–{item.high}"
    elif item.kind == "choice":
        hint = "a number or the choice"
    else:
        hint = ""
    if not item.required:
        hint = f"{hint}, optional" if hint else "optional"
    return f"{item.text} ({hint}) > " if hint else f"{item.text} > "


def ask_questionnaire(
    ask: Callable[[str], str], console: Console, q: Questionnaire, intro: str = ""
) -> dict[str, Answer]:
    """Ask every item of `q` through `ask` (one typed line each), re-asking an invalid answer with
    the reason in red; returns the checked answers. An abort is `ask`'s to raise."""
    console.rule(escape(q.title))
    for line in (intro, q.instructions):
        if line:
            console.print(escape(line))
    answers: dict[str, Answer] = {}
    for item in q.items:
        if item.kind == "choice":
            console.print("  ".join(f"[bold]{n}[/] {escape(c)}" for n, c in enumerate(item.choices or (), 1)))
        while True:
            try:
                answers[item.id] = item.parse(ask(_prompt(item)))
                break
            except ValueError as exc:
                console.print(f"[red]{escape(str(exc))}[/]")
    q.check(answers)
    return answers


class HumanParticipant(BaseParticipant):
    kind = "human"
    patience_iterations = None  # the participant and operator decide; framework.max_iterations caps

    def __init__(
        self,
        participant_id: str,
        console: Console | None = None,
        ask: Callable[[str], str] | None = None,
        audio_source: Any = None,
        tts: bool = False,
        questionnaire: bool = True,
        world: Any = None,
        speak_questions: bool = False,
    ):
        self.id = participant_id
        self.world = world  # with simulated hardware only: what the simulated IMU and camera see
        self.console = console or Console(highlight=False)
        self._ask = ask or (lambda prompt: self.console.input(escape(prompt)))
        self.audio_source = audio_source
        self.tts = tts and shutil.which("espeak-ng") is not None
        self.questionnaire = questionnaire
        # session.clarify.tts: checked for espeak-ng when the console was built (exorun.app.factory)
        self.speak_questions = speak_questions
        self.lap, self.task, self.environment = 1, "", ""

    # -- session listener: keep the header current ---------------------------------------
    def __call__(self, event: Any) -> None:
        self.lap = event.lap
        if event.dst == "calibrate":
            self._say("Calibration: please walk on level ground for ten seconds.")
            self.console.print("[bold]Calibration[/]: the participant walks on level ground (10 s).")

    # -- what the operator does -------------------------------------------------------------
    def begin_task(self, task: str, environment: str) -> None:
        self.task, self.environment = task, environment
        if self.world is not None:
            self.world.enter(task, environment)
        self.console.rule(f"lap {self.lap} · {task.replace('_', ' ')} · {environment}")
        self._say(f"Next task: {task.replace('_', ' ')}.")

    def wants_episode(self, current: Params, label: str) -> bool:
        self.console.print(f"current setting: scale {current.scale_pct:.1f} %, delay {current.delay_s:.3f} s")
        while True:
            key = self._key("[e] start an episode (the participant asked)  [n] next task  [p] pause  [a] abort > ")
            if key == "e":
                return True
            if key in ("n", "s"):
                return False
            if key == "p":
                self._pause()
            elif key == "a":
                raise OperatorAbort("aborted by the operator; torque faded to zero")
            else:
                self.console.print("[yellow]Type e, n, p or a.[/]")

    def utter(self, current: Params, label: str) -> Utterance:
        self._say("How does the assistance feel?")
        return self._feedback("participant's feedback (typed) > ")

    def clarify(self, question: str, current: Params, label: str) -> Utterance:
        """The session asks back: the operator reads the question out (the participant hears it
        too with session.clarify.tts), and the answer is captured like feedback."""
        self.console.print(f"[bold cyan]Ask the participant:[/] {escape(question)}")
        if self.speak_questions:
            self._speak(question)
        else:
            self._say(question)
        return self._feedback("participant's answer (typed) > ")

    def _feedback(self, prompt: str) -> Utterance:
        """Speech captured from the audio source, or typed text."""
        if self.audio_source is not None:
            while True:
                key = self._key("[s] capture speech  [t] type it instead  [a] abort > ")
                if key == "s":
                    return Utterance(audio=self.audio_source.capture())
                if key == "t":
                    break
                if key == "a":
                    raise OperatorAbort("aborted by the operator; torque faded to zero")
        text = self.ask(prompt)
        if text.strip().lower() == ":abort":
            raise OperatorAbort("aborted by the operator; torque faded to zero")
        return Utterance(text=text)

    def reprompt(self, reason: str) -> None:
        self.console.print(f"[yellow]Didn't catch that ({reason}) — ask the participant to say it again.[/]")
        self._say("Sorry, could you say that again?")

    def rate(self, current: Params, label: str) -> int:
        self._say("Please rate the new setting from one to seven.")
        while True:
            text = self.ask("Likert rating 1–7 (1 strongly dislike … 7 strongly like) > ")
            if text.strip().lower() in ("a", ":abort"):
                raise OperatorAbort("aborted by the operator; torque faded to zero")
            try:
                return parse_likert(text)
            except ValueError as exc:
                self.console.print(f"[red]{exc}[/]")

    def observe(self, record: Interaction, device: dict[str, Any]) -> None:
        i = record.interpretation
        table = Table.grid(padding=(0, 2))
        table.add_row("heard", escape(f"“{record.transcript}”"))
        for c in record.clarifications or ():
            table.add_row(
                "asked back",
                escape(f"{c.question} → “{c.transcript}”" if c.heard else f"{c.question} → (nothing heard)"),
            )
        table.add_row(
            "interpretation",
            f"{i.parameters_to_change} · {i.direction} · {i.locomotion_task} · "
            f"{i.terrain_grade} · {i.exertion_demand} · {i.environment}",
        )
        b, a = record.params_before, record.params_after
        table.add_row(
            "change",
            f"scale {b.scale_pct:.1f} → {a.scale_pct:.1f} %, delay {b.delay_s:.3f} → {a.delay_s:.3f} s",
        )
        table.add_row("rating", f"{record.likert}  ({record.episode_end or 'iterating'})")
        if record.decision.get("clarify") == "unresolved":
            table.add_row("[yellow]notice[/]", "still unclear after the questions: setting unchanged, nothing learnt")
        table.add_row("device", ", ".join(f"{k} {v}" for k, v in device.items()))
        for note in (record.interpreter or {}).get("notes", []):
            table.add_row("[yellow]notice[/]", note)
        self.console.print(Panel(table, title=f"episode {record.episode} · iteration {record.iteration}"))

    def finish(self, session_id: str) -> dict[str, Any] | None:
        if not self.questionnaire:
            return None
        answers: dict[str, Any] = {
            "instrument": "NASA-TLX (raw)",
            "session_id": session_id,
            "participant": self.id,
            "timestamp": datetime.now(UTC).isoformat(timespec="seconds"),
        }
        tlx = ask_questionnaire(self.ask, self.console, NASA_TLX_QUESTIONNAIRE)
        answers.update(tlx)
        answers["raw_tlx"] = NASA_TLX_QUESTIONNAIRE.score_of(tlx)
        return answers

    # -- helpers --------------------------------------------------------------------------
    def ask(self, prompt: str) -> str:
        """One line from the operator; a closed input (ctrl-D, end of a piped script) stops the
        session like an abort, so nothing half-typed is ever recorded."""
        try:
            return self._ask(prompt)
        except EOFError:
            raise OperatorAbort(
                "the operator console's input was closed (ctrl-D or end of input); session stopped, "
                "torque faded to zero"
            ) from None

    def _key(self, prompt: str) -> str:
        return self.ask(prompt).strip().lower()[:1]

    def _pause(self) -> None:
        self.console.print("[bold]paused[/] — the participant can rest.")
        while self._key("[r] resume  [a] abort > ") != "r":
            if self._key("really abort? [y/n] > ") == "y":
                raise OperatorAbort("aborted by the operator during a pause")

    def _say(self, text: str) -> None:
        if self.tts:
            self._speak(text)

    def _speak(self, text: str) -> None:
        subprocess.Popen(["espeak-ng", text], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
