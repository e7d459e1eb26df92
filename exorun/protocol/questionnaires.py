"""Questionnaires asked after a block: the built-in raw NASA-TLX and any Likert, scale, choice or
free-text questionnaire a protocol declares under `study.questionnaires`.

Pure values and checks: the operator console asks them (`exorun.app.console.ask_questionnaire`),
the simulator answers them for a simulated participant (`exorun.sim.questionnaire`), and the
answers are saved per participant and block (`answer_record`).

An answer is an int (likert, scale), a str (text, the chosen text of a choice item), or "" for an
item that is not required and was left empty.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any, Literal

from exorun.protocol.errors import ProtocolError

ITEM_KINDS = ("likert", "scale", "text", "choice")
NUMERIC_KINDS = ("likert", "scale")
SCORES = ("mean", "sum", "none")
RESPONDENTS = ("simulated", "operator")
MAX_TEXT_CHARS = 500
# Item ids and questionnaire names become keys of saved answers and column names in reports.
_NAME = re.compile(r"[a-z][a-z0-9_]{0,39}")
_INTEGER = re.compile(r"[+-]?[0-9]{1,9}")  # ASCII digits only: int() would also take "٥" or "５"
# Defaults when a declared item leaves its range out: a 7-point Likert item, a 0–100 visual scale.
_DEFAULT_RANGE = {"likert": (1, 7, 1), "scale": (0, 100, 5)}

Answer = int | str


@dataclass(frozen=True)
class Item:
    """One question. `low`/`high`/`step` bound a likert or scale answer; `anchors` name its two
    ends; `reverse` marks a negatively worded item, mirrored within [low, high] when scored."""

    id: str
    text: str
    kind: Literal["likert", "scale", "text", "choice"] = "likert"
    low: int = 1
    high: int = 7
    step: int = 1
    anchors: tuple[str, str] | None = None
    choices: tuple[str, ...] | None = None
    reverse: bool = False
    required: bool = True

    def __post_init__(self) -> None:
        # A safety net for items built in code; parse_questionnaires checks each key first, by path.
        if not _NAME.fullmatch(self.id):
            raise ValueError(f"item id {self.id!r} must match {_NAME.pattern}")
        if self.kind not in ITEM_KINDS:
            raise ValueError(f"item {self.id}: kind {self.kind!r} is not one of {', '.join(ITEM_KINDS)}")
        if self.numeric and (self.step < 1 or self.low >= self.high or (self.high - self.low) % self.step):
            raise ValueError(f"item {self.id}: {self.low}..{self.high} step {self.step} is not a range")
        if self.kind == "choice" and not self.choices:
            raise ValueError(f"item {self.id}: a choice item needs choices")

    @property
    def numeric(self) -> bool:
        return self.kind in NUMERIC_KINDS

    def accepted(self) -> str:
        """What an operator may type, in words (the end of every refusal)."""
        if self.numeric:
            text = f"a whole number from {self.low} to {self.high}"
            if self.step > 1:
                text += f" in steps of {self.step}"
            if self.anchors:
                text += f" ({self.low} = {self.anchors[0]}, {self.high} = {self.anchors[1]})"
        elif self.kind == "choice":
            listed = ", ".join(f"{n} {c}" for n, c in enumerate(self.choices or (), start=1))
            text = f"one of the choices or its number ({listed})"
        else:
            text = f"one line of at most {MAX_TEXT_CHARS} characters"
        return text if self.required else text + ", or nothing to skip it"

    def parse(self, text: str) -> Answer:
        """What the operator typed → the answer, or ValueError with one line saying what is accepted."""
        t = text.strip()
        if not t and not self.required:
            return ""
        if self.kind == "text":
            if t and len(t) <= MAX_TEXT_CHARS and "\n" not in t:
                return t
        elif self.kind == "choice":
            choices = self.choices or ()
            if _INTEGER.fullmatch(t) and 1 <= int(t) <= len(choices):
                return choices[int(t) - 1]
            for c in choices:
                if t.casefold() == c.casefold():
                    return c
        elif _INTEGER.fullmatch(t) and self.fits(int(t)):
            return int(t)
        shown = t if len(t) <= 40 else t[:37] + "..."
        raise ValueError(f"{shown!r} is not an answer to {self.id}: type {self.accepted()}")

    def fits(self, value: int) -> bool:
        return self.low <= value <= self.high and (value - self.low) % self.step == 0

    def problem(self, answer: object) -> str | None:
        """Why `answer` is not a valid answer to this item, or None when it is."""
        if answer == "" and isinstance(answer, str) and not self.required:
            return None
        if self.numeric:
            # bool is an int in Python, and a float (even 5.0) is not what the console records.
            if isinstance(answer, bool) or not isinstance(answer, int):
                return f"{answer!r} is not a whole number"
            return None if self.fits(answer) else f"{answer} is not {self.accepted()}"
        if not isinstance(answer, str):
            return f"{answer!r} is not text"
        if self.kind == "choice":
            return None if answer in (self.choices or ()) else f"{answer!r} is not one of the choices"
        if not answer.strip():
            return "is empty"
        return None if len(answer) <= MAX_TEXT_CHARS else f"is longer than {MAX_TEXT_CHARS} characters"

    def scored(self, value: int) -> int:
        """The value as it counts in the score: a reverse item mirrored within [low, high]."""
        return self.low + self.high - value if self.reverse else value


@dataclass(frozen=True)
class Questionnaire:
    name: str
    title: str
    items: tuple[Item, ...]
    score: Literal["mean", "sum", "none"] = "mean"
    score_name: str | None = None
    instructions: str = ""

    def __post_init__(self) -> None:
        ids = [i.id for i in self.items]
        if not ids or len(set(ids)) != len(ids):
            raise ValueError(f"questionnaire {self.name}: items must be present and their ids distinct")
        if self.score not in SCORES:
            raise ValueError(f"questionnaire {self.name}: score {self.score!r} is not one of {', '.join(SCORES)}")

    def item(self, item_id: str) -> Item:
        for i in self.items:
            if i.id == item_id:
                return i
        raise KeyError(item_id)

    def check(self, answers: Mapping[str, Answer]) -> None:
        """ValueError naming the first item whose answer is missing, unknown or invalid."""
        known = {i.id for i in self.items}
        for key in answers:
            if key not in known:
                raise ValueError(f"{self.name}: {key!r} is not an item of this questionnaire")
        for i in self.items:
            if i.id not in answers:
                if i.required:
                    raise ValueError(f"{self.name}.{i.id}: no answer")
                continue
            problem = i.problem(answers[i.id])
            if problem:
                raise ValueError(f"{self.name}.{i.id}: {problem}")

    def score_of(self, answers: Mapping[str, Answer]) -> float | None:
        """The mean or sum over the answered likert and scale items (reverse items mirrored);
        None for score "none" or when no numeric item was answered."""
        values = [
            i.scored(a)
            for i in self.items
            if i.numeric and isinstance(a := answers.get(i.id), int) and not isinstance(a, bool)
        ]
        if self.score == "none" or not values:
            return None
        total = float(sum(values))
        return total / len(values) if self.score == "mean" else total


_TLX_ENDS = ("very low", "very high")
# The raw NASA-TLX (Hart & Staveland 1988; "raw": the unweighted mean of the six subscales). Its
# ids are the keys exorun.records.validate.TLX_SCALES checks in questionnaire.json.
NASA_TLX = Questionnaire(
    name="nasa_tlx",
    title="NASA-TLX (raw)",
    instructions="0 = very low … 100 = very high, steps of 5; for performance 0 = perfect, 100 = failure",
    score="mean",
    score_name="raw_tlx",
    items=tuple(
        Item(id=key, text=text, kind="scale", low=0, high=100, step=5, anchors=ends)
        for key, text, ends in (
            ("mental_demand", "How mentally demanding was the task?", _TLX_ENDS),
            ("physical_demand", "How physically demanding was the task?", _TLX_ENDS),
            ("temporal_demand", "How hurried or rushed was the pace of the task?", _TLX_ENDS),
            (
                "performance",
                "How successful were you in accomplishing what you were asked to do?",
                ("perfect", "failure"),
            ),
            ("effort", "How hard did you have to work to accomplish your level of performance?", _TLX_ENDS),
            ("frustration", "How insecure, discouraged, irritated, stressed and annoyed were you?", _TLX_ENDS),
        )
    ),
)
BUILTIN: dict[str, Questionnaire] = {"nasa_tlx": NASA_TLX}

# -- the YAML form ---------------------------------------------------------------------------
_Q_KEYS = ("title", "instructions", "score", "score_name", "items")
_ITEM_KEYS = ("id", "text", "kind", "low", "high", "step", "anchors", "choices", "reverse", "required")
_ONLY_FOR = {
    "low": NUMERIC_KINDS,
    "high": NUMERIC_KINDS,
    "step": NUMERIC_KINDS,
    "anchors": NUMERIC_KINDS,
    "reverse": NUMERIC_KINDS,
    "choices": ("choice",),
}


def _keys(data: Mapping[str, Any], allowed: Sequence[str], path: str) -> None:
    for key in data:
        if key not in allowed:
            raise ProtocolError(f"{path}.{key}", "is not a key here", f"Allowed: {', '.join(allowed)}.")


def _mapping(value: object, path: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise ProtocolError(path, f"must be a mapping, not {type(value).__name__}")
    return value


def _name(value: object, path: str, what: str) -> str:
    if not isinstance(value, str) or not _NAME.fullmatch(value):
        raise ProtocolError(path, f"{value!r} is not a valid {what}", f"Use {_NAME.pattern}.")
    return value


def _text(value: object, path: str, allow_empty: bool = False) -> str:
    if not isinstance(value, str) or not (value.strip() or allow_empty):
        raise ProtocolError(path, f"{value!r} must be a non-empty string" if not allow_empty else "must be a string")
    return value.strip()


def _int(value: object, path: str) -> int:
    # YAML reads `yes` as a bool and `5.0`, `.nan`, `.inf` as floats: none of them is a bound.
    if isinstance(value, bool) or not isinstance(value, int):
        shown = "NaN/inf" if isinstance(value, float) and not math.isfinite(value) else repr(value)
        raise ProtocolError(path, f"{shown} is not a whole number")
    return value


def _bool(value: object, path: str) -> bool:
    if not isinstance(value, bool):
        raise ProtocolError(path, f"{value!r} is not true or false")
    return value


def _strings(value: object, path: str, count: int | None = None) -> tuple[str, ...]:
    if not isinstance(value, list | tuple) or (count is not None and len(value) != count):
        raise ProtocolError(path, "must be a list" + (f" of {count} strings" if count else " of strings"))
    return tuple(_text(v, f"{path}[{n}]") for n, v in enumerate(value))


def _item(data: object, path: str) -> Item:
    d = _mapping(data, path)
    _keys(d, _ITEM_KEYS, path)
    for key in ("id", "text", "kind"):
        if key not in d:
            raise ProtocolError(f"{path}.{key}", "is missing")
    item_id = _name(d["id"], f"{path}.id", "item id")
    text = _text(d["text"], f"{path}.text")
    kind = d["kind"]
    if kind not in ITEM_KINDS:
        raise ProtocolError(f"{path}.kind", f"{kind!r} is not an item kind", f"Allowed: {', '.join(ITEM_KINDS)}.")
    for key, kinds in _ONLY_FOR.items():
        if key in d and kind not in kinds:
            raise ProtocolError(f"{path}.{key}", f"is not for a {kind} item", f"Only for: {', '.join(kinds)}.")
    required = _bool(d.get("required", True), f"{path}.required")
    if kind == "text":
        return Item(item_id, text, "text", required=required)
    if kind == "choice":
        if "choices" not in d:
            raise ProtocolError(f"{path}.choices", "is missing", "A choice item lists at least two choices.")
        choices = _strings(d["choices"], f"{path}.choices")
        if len(choices) < 2:
            raise ProtocolError(f"{path}.choices", "must list at least two choices")
        folded = [c.casefold() for c in choices]
        for n, c in enumerate(choices):
            if _INTEGER.fullmatch(c):  # the operator may type a choice's number: a numeric text would be ambiguous
                raise ProtocolError(f"{path}.choices[{n}]", f"{c!r} is a number", "Choices are words.")
            if folded.index(c.casefold()) != n:
                raise ProtocolError(f"{path}.choices[{n}]", f"{c!r} is listed twice")
        return Item(item_id, text, "choice", choices=choices, required=required)
    low0, high0, step0 = _DEFAULT_RANGE[kind]
    low = _int(d.get("low", low0), f"{path}.low")
    high = _int(d.get("high", high0), f"{path}.high")
    step = _int(d.get("step", step0), f"{path}.step")
    if low >= high:
        raise ProtocolError(f"{path}.high", f"{high} is not above low ({low})")
    if step < 1:
        raise ProtocolError(f"{path}.step", f"{step} is not a positive whole number")
    if (high - low) % step:
        raise ProtocolError(f"{path}.step", f"{step} does not divide the range {low}..{high}")
    anchors = None
    if "anchors" in d:
        a = _strings(d["anchors"], f"{path}.anchors", count=2)
        anchors = (a[0], a[1])
    reverse = _bool(d.get("reverse", False), f"{path}.reverse")
    return Item(item_id, text, kind, low, high, step, anchors=anchors, reverse=reverse, required=required)


def _questionnaire(name: str, data: object, path: str) -> Questionnaire:
    d = _mapping(data, path)
    _keys(d, _Q_KEYS, path)
    raw_items = d.get("items")
    if not isinstance(raw_items, list) or not raw_items:
        raise ProtocolError(f"{path}.items", "must be a non-empty list of items")
    items: list[Item] = []
    for n, raw in enumerate(raw_items):
        item = _item(raw, f"{path}.items[{n}]")
        if any(i.id == item.id for i in items):
            raise ProtocolError(f"{path}.items[{n}].id", f"{item.id!r} is already an item of {name}")
        items.append(item)
    score = d.get("score", "mean")
    if score not in SCORES:
        raise ProtocolError(f"{path}.score", f"{score!r} is not a score", f"Allowed: {', '.join(SCORES)}.")
    if score != "none" and not any(i.numeric for i in items):
        raise ProtocolError(f"{path}.score", f"{score} needs a likert or scale item", "Use score: none.")
    score_name: str | None = None
    if "score_name" in d:
        if score == "none":
            raise ProtocolError(f"{path}.score_name", "names no score when score is none")
        score_name = _name(d["score_name"], f"{path}.score_name", "score name")
    elif score != "none":
        score_name = f"{name}_{score}"
    title = _text(d["title"], f"{path}.title") if "title" in d else name
    instructions = _text(d.get("instructions", ""), f"{path}.instructions", allow_empty=True)
    return Questionnaire(name, title, tuple(items), score, score_name, instructions)


def parse_questionnaires(data: object, path: str = "study.questionnaires") -> dict[str, Questionnaire]:
    """The declared questionnaires (YAML mapping name → declaration) merged with BUILTIN; raises
    ProtocolError naming the key path of the first thing wrong. None (nothing declared): BUILTIN."""
    found = dict(BUILTIN)
    if data is None:
        return found
    for name, decl in _mapping(data, path).items():
        where = f"{path}.{name}"
        _name(name, where, "questionnaire name")
        if name in BUILTIN:
            raise ProtocolError(where, f"shadows the built-in {name}", "Name it differently, or use the built-in.")
        found[name] = _questionnaire(name, decl, where)
    return found


def answer_record(
    q: Questionnaire,
    answers: Mapping[str, Answer],
    *,
    participant: str,
    session: str,
    block: str | int,
    conditions: Mapping[str, Any] | Sequence[str],
    respondent: Literal["simulated", "operator"],
    synthetic: bool,
    timestamp: str | None = None,
) -> dict[str, Any]:
    """The dict saved per participant and block (checked first: only valid answers are saved)."""
    if respondent not in RESPONDENTS:
        raise ValueError(f"respondent {respondent!r} is not one of {', '.join(RESPONDENTS)}")
    q.check(answers)
    return {
        "questionnaire": q.name,
        "participant": participant,
        "session": session,
        "block": block,
        "conditions": dict(conditions) if isinstance(conditions, Mapping) else list(conditions),
        "answers": {i.id: answers[i.id] for i in q.items if i.id in answers},  # in item order
        "score": q.score_of(answers),
        "score_name": q.score_name,
        "respondent": respondent,
        "synthetic": synthetic,
        "timestamp": timestamp or datetime.now(UTC).isoformat(timespec="seconds"),
    }
