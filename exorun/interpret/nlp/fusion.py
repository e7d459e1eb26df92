"""Fusing the structured reading with the embedding head's second opinion.

The structured reader is precise where its constructions apply (negation scope, numbers,
comparatives) and silent or unsure elsewhere; the head has read every sentence shape of its training
data but knows no grammar. So:

1. A confident structured reading (confidence >= `gate`) is final; the head is not even run, which
   also keeps the median latency at the structured reader's fraction of a millisecond.
2. Otherwise the reading is turned into a distribution over the seven classes — its own class gets
   its confidence, the rest share the remainder — and pooled with the head's probabilities by a
   weighted geometric mean (log-linear pooling). A reading that found nothing (confidence 0.1) is
   nearly uniform, so the head decides; an unsure one (a defaulted parameter, a WordNet word, a hedge)
   is overruled only when the head is clearly of another mind.
3. The pooled probability of the winner is the new confidence: agreement raises it, disagreement
   lowers it. Below `min_confidence` the answer is "none" with a question, as in the structured reader.
"""

from __future__ import annotations

import math
from dataclasses import replace

from exorun.interpret.nlp.head import CLASSES
from exorun.interpret.nlp.reading import Reading

HEAD_WEIGHT = 0.5  # equal say: the geometric mean of the two distributions
_FLOOR = 1e-4  # no class is impossible to either opinion; keeps the logarithms finite

Probabilities = dict[tuple[str, str], float]


def consults(reading: Reading, gate: float) -> bool:
    """Whether the head is asked: an unsure reading of one of the seven classes. "Stronger but
    earlier" (both, none) is a reading the schema cannot state and the head cannot help with."""
    return reading.confidence < gate and (reading.parameters, reading.direction) in CLASSES


def structured_distribution(reading: Reading) -> Probabilities:
    own = (reading.parameters, reading.direction)
    rest = (1.0 - reading.confidence) / (len(CLASSES) - 1)
    return {c: reading.confidence if c == own else rest for c in CLASSES}


def pool(structured: Probabilities, head: Probabilities) -> Probabilities:
    logs = {
        c: (1 - HEAD_WEIGHT) * math.log(max(structured[c], _FLOOR)) + HEAD_WEIGHT * math.log(max(head[c], _FLOOR))
        for c in CLASSES
    }
    top = max(logs.values())
    total = sum(math.exp(v - top) for v in logs.values())
    return {c: math.exp(logs[c] - top) / total for c in CLASSES}


def fuse(reading: Reading, head: Probabilities, min_confidence: float) -> Reading:
    """The fused reading of an unsure structured `reading` (computed without its own threshold)."""
    pooled = pool(structured_distribution(reading), head)
    # Ties go to the order of CLASSES, so the same probabilities always give the same answer.
    winner = max(CLASSES, key=lambda c: (pooled[c], -CLASSES.index(c)))
    confidence = round(pooled[winner], 3)
    best = max(CLASSES, key=lambda c: (head[c], -CLASSES.index(c)))
    note = f"embedding: {':'.join(best)} {head[best]:.2f}, fused {':'.join(winner)} {confidence:.2f}"
    parameters, direction = winner
    if parameters == "none":
        # The head cannot tell content from vague: keep the structured reader's question, or, when it
        # had read a change the head disputes, ask which way.
        if reading.parameters == "none":
            clarify, understood = reading.clarify, reading.understood
        else:
            clarify, understood = "direction", (reading.parameters, "none")
        return Reading("none", "none", confidence, clarify, 1, {}, (*reading.notes, note), understood)
    if confidence < min_confidence:
        # As the structured reader withholds an unsure reading: the parameter read travels for the question.
        kind = "parameter" if parameters == "both" else "direction"
        unsure = (*reading.notes, note, f"unsure ({confidence:.2f})")
        return Reading("none", "none", confidence, kind, 1, {}, unsure, (parameters, "none"))
    moved = ("scale", "delay") if parameters == "both" else (parameters,)
    amounts = {p: v for p, v in reading.amounts.items() if p in moved}
    return replace(
        reading,
        parameters=parameters,
        direction=direction,
        confidence=confidence,
        clarify=None,
        amounts=amounts,
        notes=(*reading.notes, note),
    )
