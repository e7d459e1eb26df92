"""From a transcript to clauses of lemmatised tokens: spaCy's English tokenizer with its lookup
lemmatizer (`spacy-lookups-data`; no trained pipeline is needed, none is downloaded), after the
repairs speech-to-text and casual typing call for ("its to late", "kickin", "cant", "plz")."""

from __future__ import annotations

import re
from dataclasses import dataclass

import spacy
from spacy.language import Language

from exorun.interpret.nlp.lexicon import FILLERS, words

# Casual spellings → what spaCy's tokenizer and lemma tables know.
_REPAIRS: tuple[tuple[str, str], ...] = (
    (r"[’‘`]", "'"),
    (r"[—–]+|\s-\s|\.\.\.", ", "),
    (r"\b(can|don|doesn|isn|won|didn|wasn|aren|couldn|wouldn|shouldn|haven)t\b", r"\1't"),
    (r"\bcant\b", "can't"),
    (r"\bive\b", "i've"),
    (r"\bim\b", "i'm"),
    (r"\bplz\b|\bpls\b", "please"),
    (r"\bkinda\b", "kind of"),
    (r"\bsorta\b", "sort of"),
    (r"\bwanna\b", "want to"),
    (r"\bstrenth\b|\bstrengh\b", "strength"),
    (r"(\w)-(\w)", r"\1\2"),  # heavy-handed, pre-empt, push-off: one word each
    (r"(\d)\s*%", r"\1 percent"),
    (r"(\d)\s*ms\b", r"\1 millisecond"),
    (r"\bper cent\b", "percent"),
)
# Closed-class words the lemma tables would bend ("as" → "a", "'s" → "have"): kept as spoken.
_FUNCTION_WORDS = words("as its us was is has does 's 're 'm 've lower hardly barely scarcely only bit most")
_BOUNDARY_WORDS = words("but and then though although also plus")
_BOUNDARY_PUNCT = frozenset(",;.!?:")


@dataclass(frozen=True)
class Token:
    text: str  # lower-cased surface form
    lemma: str
    comparative: bool  # "stronger", "later", "more", "less"


@dataclass(frozen=True)
class Clause:
    tokens: tuple[Token, ...]
    after: str  # the word or mark that opened it ("", ",", "and", "but", ...)

    @property
    def lemmas(self) -> tuple[str, ...]:
        return tuple(t.lemma for t in self.tokens)


def load_pipeline() -> Language:
    """spaCy's blank English with the lookup lemmatizer: tables from `spacy-lookups-data`."""
    nlp = spacy.blank("en")
    nlp.add_pipe("lemmatizer", config={"mode": "lookup"})
    nlp.initialize()
    return nlp


def normalise(transcript: str) -> str:
    text = transcript.lower()
    for pattern, repl in _REPAIRS:
        text = re.sub(pattern, repl, text)
    return text


def _token(text: str, lemma: str, known: set[str]) -> Token:
    lemma = text if text in _FUNCTION_WORDS else lemma.lower()
    if lemma == "nt":
        lemma = "not"
    comparative = text in ("more", "less", "fewer") or (
        lemma != text and (text.endswith("er") or text.endswith("ier")) and len(lemma) > 2
    )
    if text in ("more", "less", "much", "little", "fewer"):
        lemma = text  # spaCy maps "more" to "much": the quantity words keep their own sense
    if (
        text not in _FUNCTION_WORDS and lemma not in known and lemma.endswith("ly")
    ):  # adverbs: "strongly", "gently", "hastily"
        for stem in (lemma[:-2], lemma[:-1] + "e", lemma[:-3] + "y"):
            if stem in known:
                lemma = stem
                break
    return Token(text, lemma, comparative)


def tokenise(nlp: Language, transcript: str, known: set[str]) -> list[Token]:
    """Tokens of the transcript, fillers dropped; `known` are the lexicon's lemmas (to repair
    "kickin" → "kicking" and "to late" → "too late")."""
    doc = nlp(normalise(transcript))
    out: list[Token] = []
    for i, t in enumerate(doc):
        text, lemma = t.text, t.lemma_
        if text in FILLERS or t.is_space:
            continue
        if text.endswith("in") and len(text) > 4 and text == lemma:  # "kickin" → "kicking"
            fixed = nlp.get_pipe("lemmatizer").lookups.get_table("lemma_lookup").get(text + "g")
            if fixed:
                text, lemma = text + "g", fixed
        if text == "to" and i + 1 < len(doc) and doc[i + 1].lemma_.lower() in known:
            text = lemma = "too"  # "its to strong": "to" before a describing word is "too"
        out.append(_token(text, lemma, known))
    return out


def clauses(tokens: list[Token]) -> list[Clause]:
    """Split at punctuation and coordinating words: negation and "too" reach no further."""
    out: list[Clause] = []
    current: list[Token] = []
    opener = ""
    for t in tokens:
        if t.text in _BOUNDARY_PUNCT or t.text in _BOUNDARY_WORDS:
            if current:
                out.append(Clause(tuple(current), opener))
                current = []
                opener = t.text
            elif t.text in _BOUNDARY_WORDS:
                opener = t.text
            continue
        current.append(t)
    if current:
        out.append(Clause(tuple(current), opener))
    return _drop_restarts(out)


def _drop_restarts(parts: list[Clause]) -> list[Clause]:
    """ "it's much— it's much too gentle", "I think it's hard— it's hard to describe": the words a
    speaker starts over are a false start, dropped from the clause before."""
    kept = []
    for k, c in enumerate(parts):
        nxt = parts[k + 1].lemmas if k + 1 < len(parts) else ()
        lemmas = c.lemmas
        cut = next(
            (
                m
                for m in range(len(lemmas), 0, -1)
                if (m > 1 or m == len(lemmas)) and len(nxt) > m and lemmas[-m:] == nxt[:m]
            ),
            0,
        )
        if cut == len(lemmas):
            continue
        kept.append(Clause(c.tokens[: len(lemmas) - cut], c.after) if cut else c)
    return kept
