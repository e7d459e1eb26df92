"""Checks of the held-out file `tests/data/everyday_phrasings.jsonl` (the file only, no interpreter).

Provenance: written on 2026-12-15 by a helper that did not look at the interpreter or the participant
grammar; labelled by the writer. Each line is one everyday phrasing a participant might say while
walking in the hip exoskeleton (level ground, ramps, stairs), labelled with the parameter it asks to
change (scale, delay, both or none) and the direction (increase, decrease or none; for delay,
"increase" means the push should come later). The set is for measurement only: the interpreter's
developers must never tune on it.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections import Counter
from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parent / "data" / "everyday_phrasings.jsonl"

# Written before any interpreter was tuned on it and kept fixed: changing it needs a new file, not an edit.
FROZEN_SHA256 = "87e7f3d11abe53be6877a231631ce723ea47a869e2fb02605789835a537e2489"

KEYS = {"id", "text", "parameter", "direction"}
PARAMETERS = {"scale", "delay", "both", "none"}
DIRECTIONS = {"increase", "decrease", "none"}
MINIMUM_PER_PARAMETER = {"scale": 40, "delay": 35, "both": 12, "none": 15}


def _lines() -> list[str]:
    return DATA.read_text(encoding="utf-8").splitlines()


def _rows() -> list[dict]:
    return [json.loads(line) for line in _lines()]


def _normalised(text: str) -> str:
    return " ".join(re.sub(r"[^a-z0-9 ]+", " ", text.lower()).split())


def test_the_file_is_frozen():
    assert hashlib.sha256(DATA.read_bytes()).hexdigest() == FROZEN_SHA256


def test_every_line_is_a_json_object_with_exactly_the_four_keys():
    for number, line in enumerate(_lines(), 1):
        try:
            row = json.loads(line)
        except json.JSONDecodeError as error:
            pytest.fail(f"line {number} is not JSON: {error}")
        assert isinstance(row, dict), f"line {number} is not an object"
        assert set(row) == KEYS, f"line {number} has keys {sorted(row)}"
        assert all(isinstance(row[key], str) for key in KEYS), f"line {number} has a non-string value"
        assert row["text"].strip(), f"line {number} has an empty text"


def test_ids_are_unique_and_sequential():
    ids = [row["id"] for row in _rows()]
    assert len(set(ids)) == len(ids)
    assert ids == [f"ep{k:03d}" for k in range(1, len(ids) + 1)]


def test_labels_are_valid_and_none_goes_with_none():
    for row in _rows():
        assert row["parameter"] in PARAMETERS, row
        assert row["direction"] in DIRECTIONS, row
        assert (row["parameter"] == "none") == (row["direction"] == "none"), row


def test_there_are_enough_lines_and_enough_of_each_parameter():
    rows = _rows()
    assert len(rows) >= 120
    counts = Counter(row["parameter"] for row in rows)
    for parameter, minimum in MINIMUM_PER_PARAMETER.items():
        assert counts[parameter] >= minimum, f"{parameter}: {counts[parameter]} < {minimum}"


def test_both_directions_appear_for_every_changed_parameter():
    pairs = Counter((row["parameter"], row["direction"]) for row in _rows())
    for parameter in ("scale", "delay", "both"):
        for direction in ("increase", "decrease"):
            assert pairs[parameter, direction] > 0, (parameter, direction)


def test_texts_are_unique_ignoring_case_and_punctuation():
    seen: dict[str, str] = {}
    for row in _rows():
        key = _normalised(row["text"])
        assert key not in seen, f"{row['id']} repeats {seen.get(key)}"
        seen[key] = row["id"]
