"""Amounts said in words or digits: "five percent", "twenty milliseconds", "a tenth of a second".

Percent is of the scale (the assistance is set in percent), time units are of the delay; the
amount is a step size, never a setpoint (the direction comes from the words around it)."""

from __future__ import annotations

import re
from dataclasses import dataclass

from exorun.interpret.nlp.lexicon import word_list
from exorun.interpret.nlp.text import normalise

_UNITS = {
    "ones": word_list(
        "zero one two three four five six seven eight nine ten eleven twelve thirteen fourteen fifteen "
        "sixteen seventeen eighteen nineteen"
    ),
    "tens": word_list("twenty thirty forty fifty sixty seventy eighty ninety"),
}
_WORD_VALUE = {w: float(i) for i, w in enumerate(_UNITS["ones"])} | {
    w: float(20 + 10 * i) for i, w in enumerate(_UNITS["tens"])
}
_WORD_VALUE |= {"a couple of": 2.0, "a couple": 2.0, "couple of": 2.0, "a few": 3.0, "few": 3.0}
_WORD_VALUE |= {"a": 1.0, "an": 1.0, "a hundred": 100.0, "hundred": 100.0, "half": 0.5, "a half": 0.5}
_FRACTIONS = {"tenth": 0.1, "fifth": 0.2, "quarter": 0.25, "half": 0.5, "third": 1.0 / 3.0}
_DIGITS = r"(?:one|two|three|four|five|six|seven|eight|nine)"
_NUMBER = (
    r"\b(\d+(?:\.\d+)?|(?:" + "|".join(sorted(_WORD_VALUE, key=len, reverse=True)) + r")(?:[ -]" + _DIGITS + r")?)"
)
_AMOUNT = re.compile(_NUMBER + r"\s*(percent|per cent|%|milliseconds?|ms|seconds?|secs?)\b|\b(\d+(?:\.\d+)?)(s)\b")
_FRACTION = re.compile(r"\b(?:a )?(tenth|fifth|quarter|half|third) (?:of )?a second\b")


@dataclass(frozen=True)
class Amount:
    parameter: str  # "scale" (percentage points) or "delay" (seconds)
    value: float


def _value(words: str) -> float:
    try:
        return float(words)
    except ValueError:
        pass
    parts = re.split(r"[ -]", words)
    if len(parts) == 2 and parts[0] in _WORD_VALUE and parts[1] in _WORD_VALUE and parts[0] not in ("a", "an"):
        return _WORD_VALUE[parts[0]] + _WORD_VALUE[parts[1]]
    return _WORD_VALUE.get(words, 0.0)


def amounts(transcript: str) -> list[Amount]:
    """Every amount with a unit in the transcript."""
    text = normalise(transcript)
    out = [Amount("delay", _FRACTIONS[m.group(1)]) for m in _FRACTION.finditer(text)]
    for m in _AMOUNT.finditer(_FRACTION.sub(" ", text)):  # "a tenth of a second" is not also "a second"
        value, unit = _value(m.group(1) or m.group(3)), m.group(2) or m.group(4)
        if value <= 0:
            continue
        if unit.startswith("per") or unit == "%":
            out.append(Amount("scale", value))
        elif unit.startswith("m"):
            out.append(Amount("delay", value / 1000.0))
        else:
            out.append(Amount("delay", value))
    return out
