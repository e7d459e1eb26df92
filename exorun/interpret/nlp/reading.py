"""One reading of a whole utterance from its clauses' cues: which parameter, which way, how sure,
and — when unsure — the question worth asking (`exorun.interpret.base.CLARIFY_KINDS`).

Confidence: per parameter, with net = the signed sum of its cues' weights and mass = their unsigned
sum, c = net/(net + 0.35) · net/mass — one plain cue gives 0.74, two agreeing 0.85, a derived
(WordNet) word 0.67, two against one 0.25. The reading's confidence is the lowest of the parameters
it changes, times 0.9 when hedged ("I think", "maybe") and 0.85 when the parameter was only the
default for a bare "more"/"turn it up". Below `min_confidence` the reading is "none" with a question.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

from exorun.interpret.nlp.lexicon import HEDGES
from exorun.interpret.nlp.meaning import ClauseReading, Cue, size_of
from exorun.interpret.nlp.numbers import Amount
from exorun.interpret.nlp.text import Clause, Token

CONTENT_CONFIDENCE = 0.85  # "that's perfect": sure that no change is wanted
CONFLICT_CONFIDENCE = 0.3  # the parameter is named, its direction contradicts itself or is missing
VAGUE_CONFIDENCE = 0.15  # "it feels weird": a complaint with nothing to act on
NOTHING_CONFIDENCE = 0.1  # nothing about the assistance understood
_SATURATION = 0.35
_HEDGE_FACTOR = 0.9
_DEFAULT_FACTOR = 0.85


@dataclass(frozen=True)
class Reading:
    parameters: str  # parameters_to_change
    direction: str
    confidence: float
    clarify: str | None
    size: int  # 0 small, 1 plain, 2 large
    amounts: dict[str, float]  # step sizes the speaker said: "scale" in percent, "delay" in seconds
    notes: tuple[str, ...]
    # Unresolved readings only: the part that *was* understood — (parameter, direction), "none" where
    # not — so the clarifying question asks for the rest and an answer such as "more" completes it.
    understood: tuple[str, str] = ("none", "none")
    # The parameter was not said but assumed (a bare "more" is taken as strength).
    defaulted: bool = False


def _inherit(clauses: Sequence[Clause], readings: list[ClauseReading]) -> None:
    """ "Increase the scale and the delay": a clause naming only a parameter takes the request before it."""
    for k in range(1, len(readings)):
        here, before = readings[k], readings[k - 1]
        requests = [c for c in before.cues if c.kind == "request"]
        if here.cues or not here.mentions or here.content or here.vague or not requests:
            continue
        if clauses[k].after not in ("and", ","):
            continue
        for parameter in sorted(here.mentions):
            here.cues.append(Cue(parameter, requests[-1].sign, requests[-1].weight, "request", "(and the same)"))


def _bind(cue: Cue, amounts: list[Amount]) -> tuple[str | None, bool]:
    """The parameter of a cue that names none: (parameter or None when unclear, defaulted)."""
    if cue.parameter == "unclear":
        return None, False  # the timing and the strength both named, the change for neither
    if cue.parameter is not None:
        return cue.parameter, False
    units = {a.parameter for a in amounts}
    if len(units) == 1:
        return next(iter(units)), False  # "add 20 milliseconds", "reduce it by five percent"
    return "scale", True  # "more", "turn it up": strength unless timing is named


def _score(cues: list[tuple[str, Cue]]) -> tuple[float, float]:
    net = sum(c.sign * c.weight for _, c in cues)
    mass = sum(c.weight for _, c in cues)
    return net, mass


def _confidence(net: float, mass: float) -> float:
    a = abs(net)
    return 0.0 if mass == 0 else a / (a + _SATURATION) * a / mass


def _unresolved(
    readings: list[ClauseReading], scores: dict[str, tuple[float, float]], unclear: bool, direction: str
) -> Reading:
    """No parameter moves: why not, what was understood, and what to ask."""
    named = {p for p, (_, mass) in scores.items() if mass > 0}
    mentions = set().union(*(r.mentions for r in readings)) if readings else set()
    vague = any(r.vague for r in readings)
    content = any(r.content for r in readings)
    if unclear:
        note = "a change asked, but of which parameter is unclear"
        return _none(CONFLICT_CONFIDENCE, "parameter", note, ("none", direction))
    if named:
        only = next(iter(named)) if len(named) == 1 else "both"
        note = f"contradicting cues for {', '.join(sorted(named))}"
        return _none(CONFLICT_CONFIDENCE, "direction", note, (only, "none"))
    if content and not vague:
        return _none(CONTENT_CONFIDENCE, None, "content: no change wanted")
    if len(mentions) == 1 and not content:
        (mention,) = mentions
        return _none(CONFLICT_CONFIDENCE, "direction", f"{mention} named without a direction", (mention, "none"))
    if vague:
        # "It feels off": something should change, unsaid what; asking which part gets a reply that
        # names it, where "say that again" would only get the same complaint again.
        return _none(VAGUE_CONFIDENCE, "parameter", "a complaint with nothing to act on")
    return _none(NOTHING_CONFIDENCE, "repeat", "nothing about the assistance understood")


def _none(confidence: float, clarify: str | None, note: str, understood: tuple[str, str] = ("none", "none")) -> Reading:
    return Reading("none", "none", confidence, clarify, 1, {}, (note,), understood)


def _sign_of(cues: Sequence[Cue]) -> str:
    """The direction the cues agree on, or "none"."""
    net = sum(c.sign for c in cues)
    return "increase" if net > 0 else "decrease" if net < 0 else "none"


def combine(
    clauses: Sequence[Clause],
    readings: list[ClauseReading],
    tokens: Sequence[Token],
    amounts: list[Amount],
    min_confidence: float,
) -> Reading:
    _inherit(clauses, readings)
    cues = [c for r in readings for c in r.cues]
    bound: list[tuple[str, Cue]] = []
    defaulted = unclear = False
    # "either the strength or the timing, it needs to go up": a change for one of the two, unsaid which.
    pairs = zip(clauses, readings, strict=True)
    alternatives = any(r.mentions == {"scale", "delay"} and "or" in c.lemmas for c, r in pairs)
    for cue in cues:
        if alternatives and cue.parameter is None:
            cue = replace(cue, parameter="unclear")
        parameter, by_default = _bind(cue, amounts)
        if parameter is None:
            unclear = True
            continue
        defaulted |= by_default
        for p in ("scale", "delay") if parameter == "both" else (parameter,):
            bound.append((p, cue))
    scores = {p: _score([pc for pc in bound if pc[0] == p]) for p in ("scale", "delay")}
    moving = {p: (net, mass) for p, (net, mass) in scores.items() if abs(net) >= 0.3}
    notes = tuple(f"{c.word}→{p}{'+' if c.sign > 0 else '-'}({c.kind})" for p, c in bound)
    if not moving:
        return _unresolved(readings, scores, unclear and not bound, _sign_of(cues))
    confidence = min(_confidence(net, mass) for net, mass in moving.values())
    if any(t.lemma in HEDGES for t in tokens):
        confidence *= _HEDGE_FACTOR
    assumed = defaulted and len({p for p, _ in bound}) == 1
    if assumed:
        confidence *= _DEFAULT_FACTOR
    signs = {p: 1 if net > 0 else -1 for p, (net, _) in moving.items()}
    if len(moving) == 2:
        parameters = "both"
        agree = signs["scale"] == signs["delay"]
        direction = ("increase" if signs["scale"] > 0 else "decrease") if agree else "none"
        if not agree:
            # One direction field only: stronger-and-earlier cannot be said in the schema, so the
            # question is which of the two to change now (its answer names one, and its direction).
            return Reading("both", "none", 0.5, "parameter", size_of(tokens), {}, (*notes, "directions differ"))
    else:
        ((parameters, sign),) = signs.items()
        direction = "increase" if sign > 0 else "decrease"
    if confidence < min_confidence:
        kind = "direction" if len(moving) == 1 else "parameter"
        unsure = (*notes, f"unsure ({confidence:.2f})")
        return Reading("none", "none", confidence, kind, 1, {}, unsure, (parameters, "none"))
    said = {a.parameter: a.value for a in reversed(amounts)}
    return Reading(parameters, direction, round(confidence, 3), None, size_of(tokens), said, notes, defaulted=assumed)
