"""The offline language interpreter (`model=nlp`): the meaning of the request from its words, the
context fields as the rules interpreter reads them (`exorun.interpret.rules.read_context`)."""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import TYPE_CHECKING

import exorun.interpret.nlp.lexicon as lx
from exorun.interpret.base import InterpreterInput, InterpreterOutput
from exorun.interpret.nlp.fusion import Probabilities, consults, fuse
from exorun.interpret.nlp.head import load_head
from exorun.interpret.nlp.lexicon import load_lexicon
from exorun.interpret.nlp.meaning import read_clause
from exorun.interpret.nlp.numbers import amounts
from exorun.interpret.nlp.reading import Reading, combine
from exorun.interpret.nlp.text import clauses, load_pipeline, tokenise
from exorun.interpret.rules import PitchThresholds, exertion_for, read_context
from exorun.interpret.schema import validate_interpretation
from exorun.interpret.values import propose_values

if TYPE_CHECKING:
    from exorun.interpret.nlp.embedding import SentenceEncoder
    from exorun.interpret.nlp.head import IntentHead


class NlpInterpreter:
    """Built once per session: loading spaCy and its lemma tables takes a second or two, each
    interpretation then a fraction of a millisecond. With `embedding`, the sentence-embedding model
    is loaded here too (seconds, once per process), never lazily at a first unsure sentence, so no
    interpretation's latency or outcome depends on when the model happened to load."""

    name = "nlp"

    def __init__(
        self,
        thresholds: PitchThresholds | None = None,
        *,
        min_confidence: float = 0.4,
        use_wordnet: bool = True,
        embedding: bool = False,
        embedding_gate: float = 0.4,
    ):
        t0 = time.perf_counter()
        self.th = thresholds or PitchThresholds()
        self.min_confidence = min_confidence
        self.embedding_gate = embedding_gate
        self.lexicon = load_lexicon(use_wordnet)
        self.nlp = load_pipeline()
        self.known = {*self.lexicon.descriptors, *lx.QUANTITIES}
        self.encoder: SentenceEncoder | None = None
        self.head: IntentHead | None = None
        if embedding:
            from exorun.interpret.nlp.embedding import load_encoder  # torch/transformers only when asked for

            self.head = load_head()
            self.encoder = load_encoder()
        self.load_s = time.perf_counter() - t0

    def check(self) -> None:
        """Offline: nothing to reach."""

    def structured(self, transcript: str, min_confidence: float) -> Reading:
        """The structured reader's intent of a transcript alone."""
        tokens = tokenise(self.nlp, transcript, self.known)
        parts = clauses(tokens)
        readings = [read_clause(c, self.lexicon) for c in parts]
        return combine(parts, readings, tokens, amounts(transcript), min_confidence)

    def second_opinion(self, transcript: str) -> Probabilities:
        """The embedding head's probabilities of the seven classes (needs `embedding`)."""
        if self.encoder is None or self.head is None:
            raise RuntimeError("second_opinion needs NlpInterpreter(embedding=True)")
        return self.head.probabilities(self.encoder.encode(transcript))

    def read(self, transcript: str) -> Reading:
        """The intent of a transcript alone: the structured reading, fused with the head's when unsure."""
        if self.encoder is None or not transcript.strip():
            return self.structured(transcript, self.min_confidence)
        # Without its threshold, an unsure reading keeps its candidate for the fusion to weigh.
        candidate = self.structured(transcript, 0.0)
        if not consults(candidate, self.embedding_gate):
            # The cut only changes readings below min_confidence; spare the second pass otherwise.
            if candidate.confidence >= self.min_confidence:
                return candidate
            return self.structured(transcript, self.min_confidence)
        return fuse(candidate, self.second_opinion(transcript), self.min_confidence)

    def context(self, request: InterpreterInput, notes: list[str]) -> dict[str, str]:
        """The rules' context fields; a non-finite pitch (a sensor fault that should have been refused
        upstream) gives an unknown task rather than the rules' reading of NaN as a descent."""
        if math.isfinite(request.pelvis_pitch_deg):
            return read_context(request, self.th, notes)
        notes.append(f"pelvis pitch {request.pelvis_pitch_deg!r} is not finite: task unknown")
        fields = read_context(replace(request, pelvis_pitch_deg=0.0, frame=None), self.th, [])
        return {
            **fields,
            "locomotion_task": "unknown",
            "terrain_grade": "none",
            "exertion_demand": exertion_for("unknown", request.transcript),
        }

    def interpret(self, request: InterpreterInput) -> InterpreterOutput:
        t0 = time.perf_counter()
        transcript, notes = _readable(request.transcript)
        reading = self.read(transcript)
        notes += reading.notes
        reply: dict[str, object] = {
            "parameters_to_change": reading.parameters,
            "direction": reading.direction,
            **self.context(request, notes),
        }
        if request.ask_values:
            proposed = propose_values(
                reading.parameters,
                reading.direction,
                request.transcript,
                request.current,
                request.exemplar,
                size=reading.size,
                amounts=reading.amounts,
            )
            reply["scale_pct"], reply["delay_s"] = proposed.scale_pct, proposed.delay_s
        interpretation = validate_interpretation(reply)
        meta: dict[str, object] = {"name": self.name, "lexicon": self.lexicon.source}
        if reading.defaulted:  # a bare "more": the parameter was assumed, not said (an answer keeps the asked one)
            meta["parameter_said"] = False
        if reading.understood != ("none", "none"):  # the part of an unclear request that was understood
            meta["understood"] = dict(zip(("parameters_to_change", "direction"), reading.understood, strict=True))
        if self.encoder is not None:
            meta["embedding"] = self.encoder.source
        return InterpreterOutput(
            interpretation,
            time.perf_counter() - t0,
            tuple(notes),
            meta=meta,
            confidence=reading.confidence,
            clarify=reading.clarify,
        )


# Longer than anyone says between two walks: a pasted document or a runaway transcript is cut here,
# so one interpretation stays milliseconds (the reader is linear in tokens, but not cheap per token).
MAX_TRANSCRIPT_CHARS = 600


def _readable(transcript: str) -> tuple[str, list[str]]:
    """The transcript as the reader takes it: characters UTF-8 cannot carry (a lone surrogate from a
    garbled console line) replaced, and cut to `MAX_TRANSCRIPT_CHARS`; notes say what was done."""
    notes = []
    clean = transcript.encode("utf-8", "replace").decode("utf-8")
    if clean != transcript:
        notes.append("characters that are not text were replaced")
    if len(clean) > MAX_TRANSCRIPT_CHARS:
        notes.append(f"transcript cut to its first {MAX_TRANSCRIPT_CHARS} of {len(clean)} characters")
        clean = clean[:MAX_TRANSCRIPT_CHARS]
    return clean, notes
