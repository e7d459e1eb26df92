"""Questionnaires after a block: the YAML declaration and its errors, what an operator may type,
scoring, the simulated respondent, and a questionnaire answered at the console over a pty."""

from __future__ import annotations

import json
import os
import pty
import re
import select
import subprocess
import sys
import time
from typing import Any

import pytest

from exorun.app.console import NASA_TLX as CONSOLE_TLX
from exorun.protocol.errors import ProtocolError
from exorun.protocol.questionnaires import (
    BUILTIN,
    NASA_TLX,
    Item,
    Questionnaire,
    answer_record,
    parse_questionnaires,
)
from exorun.records.interaction import Clarification
from exorun.records.validate import TLX_SCALES, check_questionnaire
from exorun.sim.questionnaire import SIMULATED_COMMENT, experience_of, simulated_answers

from .records import make_record

COMFORT: dict[str, Any] = {
    "title": "Comfort",
    "instructions": "About the last block.",
    "score": "mean",
    "score_name": "comfort",
    "items": [
        {"id": "comfortable", "text": "The assistance felt comfortable.", "kind": "likert", "anchors": ["no", "yes"]},
        {"id": "annoying", "text": "The assistance was annoying.", "kind": "likert", "reverse": True},
        {"id": "trust", "text": "Trust in the device", "kind": "scale", "low": 0, "high": 10, "step": 1},
        {"id": "best_task", "text": "Which felt best?", "kind": "choice", "choices": ["ramps", "stairs", "level"]},
        {"id": "comment", "text": "Anything else?", "kind": "text", "required": False},
    ],
}


def _declared(**changes: Any) -> dict[str, Any]:
    """COMFORT with items[2] (the scale item) changed; a value None removes the key."""
    items = [dict(i) for i in COMFORT["items"]]
    for key, value in changes.items():
        if value is None:
            items[2].pop(key, None)
        else:
            items[2][key] = value
    return {"comfort": {**COMFORT, "items": items}}


def _refused(data: object, path: str, *words: str) -> str:
    with pytest.raises(ProtocolError) as info:
        parse_questionnaires(data)
    assert info.value.path == path, str(info.value)
    message = str(info.value)
    assert f"`{path}`" in message
    for w in words:
        assert w in message, message
    return message


# -- the YAML declaration ----------------------------------------------------------------------
def test_a_declared_questionnaire_is_merged_with_the_builtins():
    found = parse_questionnaires({"comfort": COMFORT})
    assert set(found) == {"nasa_tlx", "comfort"} and found["nasa_tlx"] is NASA_TLX
    q = found["comfort"]
    assert [i.id for i in q.items] == ["comfortable", "annoying", "trust", "best_task", "comment"]
    assert q.items[0].anchors == ("no", "yes") and (q.items[0].low, q.items[0].high) == (1, 7)
    assert q.items[1].reverse and q.items[3].choices == ("ramps", "stairs", "level")
    assert not q.items[4].required and q.score_name == "comfort" and q.title == "Comfort"
    assert parse_questionnaires(None) == BUILTIN
    scale = parse_questionnaires({"vas": {"items": [{"id": "pain", "text": "Pain", "kind": "scale"}]}})["vas"]
    assert (scale.items[0].low, scale.items[0].high, scale.items[0].step) == (0, 100, 5)
    assert scale.score_name == "vas_mean" and scale.title == "vas"


@pytest.mark.parametrize(
    ("changes", "path", "words"),
    [
        ({"kind": "slider"}, "items[2].kind", ("'slider'", "likert, scale, text, choice")),
        ({"colour": "red"}, "items[2].colour", ("Allowed: id, text, kind",)),
        ({"low": 10}, "items[2].high", ("not above low",)),
        ({"step": 3}, "items[2].step", ("does not divide",)),
        ({"step": 0}, "items[2].step", ("positive",)),
        ({"high": float("nan")}, "items[2].high", ("NaN/inf",)),
        ({"high": float("inf")}, "items[2].high", ("NaN/inf",)),
        ({"low": True}, "items[2].low", ("True", "whole number")),
        ({"high": 10.0}, "items[2].high", ("whole number",)),
        ({"id": "comfortable"}, "items[2].id", ("already",)),
        ({"id": "Trust"}, "items[2].id", ("item id",)),
        ({"text": ""}, "items[2].text", ("non-empty",)),
        ({"kind": None}, "items[2].kind", ("missing",)),
        ({"choices": ["a", "b"]}, "items[2].choices", ("not for a scale item",)),
        ({"anchors": ["low"]}, "items[2].anchors", ("2 strings",)),
        ({"reverse": "yes"}, "items[2].reverse", ("true or false",)),
        ({"kind": "choice", "low": None, "high": None, "step": None}, "items[2].choices", ("missing",)),
        ({"kind": "text", "low": None, "high": None}, "items[2].step", ("not for a text item",)),
    ],
)
def test_a_bad_item_is_refused_naming_its_key_path(changes, path, words):
    _refused(_declared(**changes), f"study.questionnaires.comfort.{path}", *words)


def test_a_bad_questionnaire_is_refused_naming_its_key_path():
    base = "study.questionnaires"
    _refused({"nasa_tlx": COMFORT}, f"{base}.nasa_tlx", "shadows the built-in")
    _refused({"comfort": {**COMFORT, "scoring": "mean"}}, f"{base}.comfort.scoring", "Allowed: title, instructions")
    _refused({"comfort": {**COMFORT, "items": []}}, f"{base}.comfort.items", "non-empty list")
    _refused({"comfort": {"title": "x"}}, f"{base}.comfort.items", "non-empty list")
    _refused({"comfort": {**COMFORT, "score": "median"}}, f"{base}.comfort.score", "mean, sum, none")
    _refused({"comfort": {**COMFORT, "score": "none"}}, f"{base}.comfort.score_name", "score is none")
    _refused({"Comfort": COMFORT}, f"{base}.Comfort", "questionnaire name")
    _refused(["comfort"], base, "mapping")
    _refused({"comfort": {**COMFORT, "items": ["x"]}}, f"{base}.comfort.items[0]", "mapping")
    words = {"items": [{"id": "why", "text": "Why?", "kind": "text"}]}
    _refused({"notes": words}, f"{base}.notes.score", "needs a likert or scale item", "score: none")
    assert parse_questionnaires({"notes": {**words, "score": "none"}})["notes"].score_name is None
    choices = _declared(kind="choice", low=None, high=None, step=None, choices=["a", "2"])
    _refused(choices, f"{base}.comfort.items[2].choices[1]", "is a number")
    choices = _declared(kind="choice", low=None, high=None, step=None, choices=["Yes", "yes"])
    _refused(choices, f"{base}.comfort.items[2].choices[1]", "listed twice")


# -- what an operator may type -----------------------------------------------------------------
def test_item_parse_accepts_what_is_allowed_and_says_what_is_when_not():
    tlx = NASA_TLX.items[0]
    assert tlx.parse(" 35 ") == 35 and tlx.parse("0") == 0 and tlx.parse("100") == 100
    for bad in ("fifty", "nan", "NaN", "inf", "-inf", "52", "105", "-5", "35.0", "3e1", "", "٣٥", "1_0"):
        with pytest.raises(ValueError, match=r"type a whole number from 0 to 100 in steps of 5") as info:
            tlx.parse(bad)
        assert "\n" not in str(info.value)
    likert = Item("ok", "OK?", "likert", anchors=("no", "yes"))
    assert likert.parse("7") == 7
    with pytest.raises(ValueError, match=r"from 1 to 7 \(1 = no, 7 = yes\)$"):
        likert.parse("8")
    choice = Item("pick", "Pick", "choice", choices=("ramps", "stairs"))
    assert choice.parse("2") == "stairs" and choice.parse(" Ramps ") == "ramps"
    for bad in ("3", "0", "level", ""):
        with pytest.raises(ValueError, match="1 ramps, 2 stairs"):
            choice.parse(bad)
    text = Item("why", "Why?", "text")
    assert text.parse("  too late  ") == "too late" and text.parse("x" * 500) == "x" * 500
    for bad in ("", "   ", "x" * 501):
        with pytest.raises(ValueError, match="one line of at most 500"):
            text.parse(bad)
    assert Item("why", "Why?", "text", required=False).parse("") == ""
    assert Item("n", "N", "scale", 0, 10, 2, required=False).parse(" ") == ""


def test_items_and_questionnaires_built_in_code_are_checked():
    for kwargs in ({"low": 5, "high": 5}, {"step": 4}, {"kind": "slider"}, {"id": "Bad id"}, {"kind": "choice"}):
        with pytest.raises(ValueError):
            Item(**{"id": "x", "text": "X", **kwargs})
    with pytest.raises(ValueError, match="distinct"):
        Questionnaire("q", "Q", (Item("a", "A"), Item("a", "A")))


def test_check_names_the_item_and_refuses_bools_floats_and_out_of_range():
    q = parse_questionnaires({"comfort": COMFORT})["comfort"]
    good = {"comfortable": 6, "annoying": 2, "trust": 8, "best_task": "stairs", "comment": ""}
    q.check(good)
    q.check({k: v for k, v in good.items() if k != "comment"})  # not required: may be absent
    for item, value, words in [
        ("comfortable", True, "not a whole number"),
        ("comfortable", 6.0, "not a whole number"),
        ("comfortable", float("nan"), "not a whole number"),
        ("trust", 11, "not a whole number from 0 to 10"),
        ("annoying", "2", "not a whole number"),
        ("best_task", "escalator", "not one of the choices"),
        ("comment", 3, "not text"),
    ]:
        with pytest.raises(ValueError, match=rf"comfort\.{item}: .*{words}"):
            q.check({**good, item: value})
    with pytest.raises(ValueError, match=r"comfort.trust: no answer"):
        q.check({k: v for k, v in good.items() if k != "trust"})
    with pytest.raises(ValueError, match="'extra' is not an item"):
        q.check({**good, "extra": 1})


def test_scores_mirror_reverse_items_and_skip_what_is_not_numeric():
    q = parse_questionnaires({"comfort": COMFORT})["comfort"]
    answers = {"comfortable": 6, "annoying": 2, "trust": 8, "best_task": "stairs", "comment": "fine"}
    assert q.score_of(answers) == pytest.approx((6 + (1 + 7 - 2) + 8) / 3)
    summed = Questionnaire("s", "S", q.items, score="sum", score_name="s_sum")
    assert summed.score_of(answers) == 6 + 6 + 8
    assert Questionnaire("n", "N", q.items, score="none").score_of(answers) is None
    tlx = dict(zip(TLX_SCALES, (40, 55, 35, 60, 20, 10), strict=True))
    assert NASA_TLX.score_of(tlx) == pytest.approx(220 / 6) and NASA_TLX.score_name == "raw_tlx"


def test_the_console_and_the_records_check_share_the_nasa_tlx():
    assert tuple(i.id for i in NASA_TLX.items) == TLX_SCALES
    assert tuple((i.id, i.text) for i in NASA_TLX.items) == CONSOLE_TLX
    assert all((i.kind, i.low, i.high, i.step, i.reverse) == ("scale", 0, 100, 5, False) for i in NASA_TLX.items)
    assert NASA_TLX.item("performance").anchors == ("perfect", "failure")


def test_answer_record_is_checked_and_holds_what_is_saved_per_block():
    answers = dict(zip(TLX_SCALES, (40, 55, 35, 60, 20, 10), strict=True))
    rec = answer_record(
        NASA_TLX,
        answers,
        participant="P07",
        session="day1",
        block="run-f3",
        conditions={"framework": "f3"},
        respondent="operator",
        synthetic=False,
        timestamp="2026-01-01T00:00:00+00:00",
    )
    assert rec == {
        "questionnaire": "nasa_tlx",
        "participant": "P07",
        "session": "day1",
        "block": "run-f3",
        "conditions": {"framework": "f3"},
        "answers": answers,
        "score": pytest.approx(220 / 6),
        "score_name": "raw_tlx",
        "respondent": "operator",
        "synthetic": False,
        "timestamp": "2026-01-01T00:00:00+00:00",
    }
    json.dumps(rec)
    common: dict[str, Any] = {"participant": "P", "session": "s", "block": 0, "conditions": (), "synthetic": True}
    with pytest.raises(ValueError, match=r"nasa_tlx\.effort: 52 is not .* steps of 5"):
        answer_record(NASA_TLX, {**answers, "effort": 52}, respondent="simulated", **common)
    with pytest.raises(ValueError, match=r"nasa_tlx\.mental_demand: no answer"):
        answer_record(NASA_TLX, {}, respondent="simulated", **common)
    with pytest.raises(ValueError, match="respondent"):
        answer_record(NASA_TLX, answers, respondent="robot", **common)  # type: ignore[arg-type]


# -- the simulated respondent ------------------------------------------------------------------
def _block(ratings_per_task: list[list[int]], regret_per_trial: float, clarify: bool = False):
    records, regret = [], {}
    for task_index, ratings in enumerate(ratings_per_task):
        for iteration, likert in enumerate(ratings, start=1):
            last = iteration == len(ratings)
            end = ("satisfied" if likert >= 5 else "iteration_cap") if last else None
            extra: dict[str, Any] = {}
            if clarify:
                extra["clarifications"] = (
                    Clarification("which", "vague", "Stronger or weaker?", "stronger", True, {}, None, None),
                )
            r = make_record(task_index=task_index, iteration=iteration, likert=likert, episode_end=end, **extra)
            records.append(r)
            regret[r.record_id] = regret_per_trial
    return records, regret


GOOD = _block([[6], [6], [5], [7]], 0.2)
BAD = _block([[2, 2, 3, 3], [1, 2, 2, 3], [3, 2, 4, 4], [2, 3, 3, 2]], 2.5, clarify=True)


def test_the_experience_of_a_block_is_read_from_its_records():
    e = experience_of(*BAD)
    assert (e.requests, e.tasks, e.episodes, e.clarifications) == (16, 4, 4, 16)
    assert e.requests_per_task == 4 and e.iterations_per_episode == 4
    assert e.mean_terminal_rating == pytest.approx(3.0) and e.unsatisfied_share == 1.0
    assert e.mean_regret == pytest.approx(2.5)
    good = experience_of(GOOD[0], None)
    assert good.mean_regret is None and good.unsatisfied_share == 0.0 and good.low_rating_share == 0.0
    empty = experience_of([], None)
    assert empty.requests == 0 and empty.mean_rating is None
    assert NASA_TLX.score_of(simulated_answers(NASA_TLX, empty, 0, ("P1",))) is not None


def test_simulated_answers_are_deterministic_in_range_and_pass_the_check():
    q = parse_questionnaires({"comfort": COMFORT})["comfort"]
    e = experience_of(*GOOD)
    for questionnaire in (NASA_TLX, q):
        a = simulated_answers(questionnaire, e, 7, ("P01", "day1", 2))
        assert a == simulated_answers(questionnaire, e, 7, ("P01", "day1", 2))
        assert a != simulated_answers(questionnaire, e, 8, ("P01", "day1", 2))
        questionnaire.check(a)
    tlx = simulated_answers(NASA_TLX, e, 7, ("P01", "day1", 2))
    assert all(0 <= v <= 100 and v % 5 == 0 for v in tlx.values())  # type: ignore[operator]
    assert check_questionnaire({**tlx, "raw_tlx": NASA_TLX.score_of(tlx)}) == []
    assert simulated_answers(q, e, 7, ("P01",))["comment"] == SIMULATED_COMMENT


def test_a_worse_block_costs_more_workload_and_less_comfort_on_average():
    q = parse_questionnaires({"comfort": COMFORT})["comfort"]
    good, bad = experience_of(*GOOD), experience_of(*BAD)
    keys = [(f"P{n:03d}", "day1", 1) for n in range(200)]

    def mean(e, questionnaire, item: str | None = None) -> float:
        answers = [simulated_answers(questionnaire, e, 3, k) for k in keys]
        values = [a[item] if item else questionnaire.score_of(a) for a in answers]
        return sum(values) / len(values)  # type: ignore[arg-type]

    assert mean(bad, NASA_TLX) > mean(good, NASA_TLX) + 20
    for scale in TLX_SCALES:
        assert mean(bad, NASA_TLX, scale) > mean(good, NASA_TLX, scale) + 5, scale
    assert mean(good, q, "comfortable") > mean(bad, q, "comfortable") + 2
    assert mean(good, q, "annoying") < mean(bad, q, "annoying") - 2  # a reverse item: mirrored
    assert mean(good, q) > mean(bad, q)
    picks = {simulated_answers(q, good, 3, k)["best_task"] for k in keys[:50]}
    assert picks <= {"stairs", "level"}  # a satisfied person picks from the good end


# -- at the console, over a pseudo-terminal --------------------------------------------------------
ANSI = re.compile(r"\x1b\[[0-9;?]*[a-zA-Z]")
SCRIPT = """
import json
from rich.console import Console
from exorun.app.console import ask_questionnaire
from exorun.protocol.questionnaires import NASA_TLX
answers = ask_questionnaire(input, Console(force_terminal=True, width=120, highlight=False), NASA_TLX)
print("ANSWERS " + json.dumps(answers))
"""


class _Pty:
    def __init__(self, args: list[str]) -> None:
        self.master, slave = pty.openpty()
        env = {**os.environ, "COLUMNS": "120", "TERM": "xterm"}
        self.proc = subprocess.Popen(args, stdin=slave, stdout=slave, stderr=slave, env=env, close_fds=True)
        os.close(slave)
        self.screen = ""  # everything read, ANSI codes removed
        self.seen = 0  # where the next expect starts looking

    def expect(self, pattern: str, timeout_s: float = 20.0) -> re.Match[str]:
        deadline = time.monotonic() + timeout_s
        while True:
            m = re.compile(pattern).search(self.screen, self.seen)
            if m:
                self.seen = m.end()
                return m
            left_s = deadline - time.monotonic()
            if left_s <= 0:
                raise AssertionError(f"timed out waiting for {pattern!r}; screen:\n{self.screen[-2000:]}")
            ready, _, _ = select.select([self.master], [], [], min(left_s, 0.5))
            if ready:
                try:
                    data = os.read(self.master, 65536)
                except OSError:  # the child closed the pty
                    data = b""
                if not data and self.proc.poll() is not None:
                    raise AssertionError(f"exited before {pattern!r}; screen:\n{self.screen[-2000:]}")
                self.screen = ANSI.sub("", self.screen + data.decode(errors="replace").replace("\r", ""))

    def send(self, line: str) -> None:
        os.write(self.master, (line + "\n").encode())

    def close(self) -> int:
        try:
            return self.proc.wait(timeout=10)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
            os.close(self.master)


def test_a_questionnaire_answered_at_the_console_re_asks_a_bad_answer():
    t = _Pty([sys.executable, "-c", SCRIPT])
    try:
        t.expect(r"NASA-TLX \(raw\)")
        for answer in ("40", "fifty", "55", "52", "35", "60", "20", "10"):
            t.expect(r"> ")
            t.send(answer)
            if answer == "fifty":
                t.expect(r"'fifty' is not an answer to physical_demand: type a whole number from 0 to 100")
            if answer == "52":
                t.expect(r"'52' is not an answer to temporal_demand: type .* in steps of 5")
        line = t.expect(r"ANSWERS (\{.*\})\n").group(1)
    finally:
        rc = t.close()
    assert rc == 0
    assert json.loads(line) == dict(zip(TLX_SCALES, (40, 55, 35, 60, 20, 10), strict=True))
    assert "How mentally demanding was the task? (0 = very low … 100 = very high) > " in t.screen
    assert "(0 = perfect … 100 = failure) > " in t.screen
