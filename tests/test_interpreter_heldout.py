"""The offline interpreter (`model=nlp`) judged on language it was not developed on.

Two sets, neither used to build or tune it (docs/interpreter.md):
- the simulated participant's grammar, held-out split (frames and words of their own);
- `tests/data/everyday_phrasings.jsonl`, 129 hand-written, labelled phrasings, frozen by hash.

The floors are the issue's target where it is met and the measured level where it is not; the
closing note and bench/README.md give the measured figures (`python bench/intent_accuracy.py
--model nlp --split heldout` and `--phrases tests/data/everyday_phrasings.jsonl`). The `rules`
baseline runs beside it, so a regression of either shows as a changed contrast.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import exorun.app.cli  # noqa: F401  (registers the resolvers the config uses)
from exorun.app.config import compose_config
from exorun.app.factory import build_interpreter
from exorun.interpret.base import Interpreter, InterpreterInput
from exorun.sim.speech import composed_corpus
from exorun.types import Params

PHRASES = Path(__file__).resolve().parent / "data" / "everyday_phrasings.jsonl"
CURRENT = Params(scale_pct=15.0, delay_s=0.15)
HELDOUT_N = 600
TARGET = 0.95
# The held-out split does not meet the target: its floor is the level measured when it was set
# (84.5 % of these 600; 86.1 % of 1,000 in the bench), so a regression fails; raise it, never lower it.
HELDOUT_FLOOR = 0.84
PHRASES_FLOOR = TARGET  # met: 123 of 129 (95.3 %)


def _interpreter(model: str) -> Interpreter:
    return build_interpreter(compose_config([f"model={model}", "tracking=none"]))


@pytest.fixture(scope="module")
def nlp() -> Interpreter:
    return _interpreter("nlp")


def _pair(interpreter: Interpreter, text: str, key: str) -> tuple[str, str]:
    got = interpreter.interpret(InterpreterInput(text, 0.0, None, CURRENT, key=key)).interpretation
    return str(got.parameters_to_change), str(got.direction)


def _accuracy(interpreter: Interpreter, labelled: list[tuple[str, tuple[str, str]]]) -> float:
    hits = sum(_pair(interpreter, text, f"h{i}") == want for i, (text, want) in enumerate(labelled))
    return hits / len(labelled)


def _heldout() -> list[tuple[str, tuple[str, str]]]:
    return [(u.text, (u.intent.parameter, u.intent.direction)) for u in composed_corpus("heldout", HELDOUT_N, seed=0)]


def _phrases() -> list[tuple[str, tuple[str, str]]]:
    rows = [json.loads(line) for line in PHRASES.read_text(encoding="utf-8").splitlines()]
    return [(r["text"], (r["parameter"], r["direction"])) for r in rows]


def test_heldout_grammar_split_meets_its_floor_and_beats_the_rules_baseline(nlp):
    labelled = _heldout()
    ours, baseline = _accuracy(nlp, labelled), _accuracy(_interpreter("rules"), labelled)
    assert ours >= HELDOUT_FLOOR, f"nlp {ours:.3f} on the held-out split (rules {baseline:.3f})"
    assert ours > baseline + 0.2


def test_hand_written_everyday_phrasings_meet_their_floor_and_beat_the_rules_baseline(nlp):
    labelled = _phrases()
    ours, baseline = _accuracy(nlp, labelled), _accuracy(_interpreter("rules"), labelled)
    assert ours >= PHRASES_FLOOR, f"nlp {ours:.3f} on the hand-written set (rules {baseline:.3f})"
    assert ours > baseline + 0.1


def test_truly_unclear_requests_get_none_or_a_question_rather_than_a_guess(nlp):
    """Of the hand-written set's `none` lines, the interpreter acts on few: it says none, or asks."""
    unclear = [text for text, want in _phrases() if want == ("none", "none")]
    acted = 0
    for i, text in enumerate(unclear):
        out = nlp.interpret(InterpreterInput(text, 0.0, None, CURRENT, key=f"u{i}"))
        if out.interpretation.parameters_to_change != "none" and out.clarify is None:
            acted += 1
    assert acted / len(unclear) <= 0.1, f"acted on {acted} of {len(unclear)} unclear requests"
