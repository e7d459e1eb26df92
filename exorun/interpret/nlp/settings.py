"""`model=nlp`'s settings, apart from the interpreter: checking a config (the front door judges
`model.min_confidence=2` before anything is composed) must not import spaCy (about 2 s)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from exorun.interpret.rules import RulesSettings
from exorun.settings import Wiring, boolean, number

if TYPE_CHECKING:
    from exorun.interpret.nlp.interpreter import NlpInterpreter


@dataclass(frozen=True, kw_only=True)
class NlpSettings(RulesSettings):
    """`model=nlp`: the rules' pitch thresholds, and how sure a reading must be to act on."""

    KIND = "nlp"

    min_confidence: float = number(0.0, 1.0)  # below this the reading is "none", with a question to ask
    wordnet: bool = boolean()  # widen the seed concepts with the WordNet-derived table
    embedding: bool = boolean()  # a sentence-embedding head's second opinion on unsure readings
    embedding_gate: float = number(0.0, 1.0)  # readings at least this confident never consult the head

    def build(self, wiring: Wiring) -> NlpInterpreter:  # type: ignore[override]
        from exorun.interpret.nlp.interpreter import NlpInterpreter
        from exorun.interpret.rules import PitchThresholds

        return NlpInterpreter(
            PitchThresholds(self.slope_deg, self.gentle_deg, self.moderate_deg, self.steep_deg),
            min_confidence=self.min_confidence,
            use_wordnet=self.wordnet,
            embedding=self.embedding,
            embedding_gate=self.embedding_gate,
        )
