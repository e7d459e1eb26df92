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

# Words a small speech recogniser (Whisper tiny.en) hears in place of the domain's own: homophones and
# near-misses ("too week", "a cyst", "let's assistance"), split or merged words ("assist and"). Each is
# rewritten only where the word as heard makes no sense in feedback on walking assistance: after a word
# that calls for a describing word ("too", "so", "is", "feels", "a bit"), before an amount of waiting,
# after a quantity or determiner, or (for words with no sense here at all) anywhere. Written from general
# knowledge of recognition errors; "moves", "win(d)" and "last" were added after reading the errors of the
# development part of dev-split speech (docs/interpreter.md, which has the measurement).
_SLOT = (
    r"(too|to|two|so|very|really|way|bit|little|pretty|quite|be this|be that|is|'s|was|are|feels?|"
    r"felt|seems?|be|been|getting|not|more|less|overly|of)"
)
_AMOUNT = r"(more|less|enough|much|little|the|some|of|a|no)"
_END = r"\s*(?:[,.!?]|$|please)"
_ALONE = rf"(?:boost|push|help|moves?){_END}"
_NOUN_ONLY = r"(assistance|strength|torque|power|force|support|oomph|intensity)"
_HEARD_AS: tuple[tuple[frozenset[str], str, str], ...] = (  # (words heard, where, what meant)
    # parameter nouns
    (words("cyst sist syst"), r"\ba (?:cyst|sist|syst)\b", "assist"),
    (
        words("assist"),
        r"\bassist (?:and|ants|hands?)(?=\s*(?:[,.!?]|$|please|is|was|feels|seems|needs|could|should))",
        "assistance",
    ),
    (words("assistant assistants"), r"\bassistants?\b", "assistance"),
    (words("tork torc"), r"\bt(?:ork|orc)\b", "torque"),
    (words("talk torch turk"), rf"\b{_AMOUNT} (?:talk|torch|turk)\b", r"\1 torque"),
    (words("pushed"), rf"\b{_AMOUNT} pushed\b", r"\1 push"),
    # "boost" as "moves" (b and m are both made at the lips), "boots", "booze", "boast"
    (words("move moves boots booze boast"), rf"\b{_AMOUNT} (?:moves?|boots|booze|boast)\b", r"\1 boost"),
    (words("relay"), r"\brelay\b", "delay"),
    # "less" heard as "let's"/"let us"/"last" before a parameter noun said alone ("let's assistance",
    # "last boost, please"); "les" is not English
    (
        words("let's lets let last"),
        rf"\b(?:let's|lets|let us|(?<!the )(?<!that )last) (?={_NOUN_ONLY}\b|{_ALONE})",
        "less ",
    ),
    (words("move moves"), rf"\bless moves?(?={_END})", "less boost"),
    (words("les"), r"\bles\b", "less"),
    # describing words where one is called for
    (words("week weeks wheat"), rf"\b{_SLOT} (?:weeks?|wheat)\b", r"\1 weak"),
    (words("lay lait layed layte"), rf"\b{_SLOT} (?:lay|lait|layed|layte)\b", r"\1 late"),
    (words("fest fist"), rf"\b{_SLOT} (?:fest|fist)\b", r"\1 fast"),
    (words("strung strang"), rf"\b{_SLOT} (?:strung|strang)\b", r"\1 strong"),
    (words("sun"), rf"\b{_SLOT} sun\b", r"\1 soon"),
    (
        words("win wind whimpy wimpey wimpie"),
        r"\b(too|to|two|so|be this|be that) (?:win|wind|whimpy|wimpey|wimpie)\b",
        r"\1 wimpy",
    ),
    (words("wicker weeker weeka"), r"\b(?:wicker|weeker|weeka)\b", "weaker"),
    (words("latter layter lader"), r"\b(?<!the )(?:latter|layter|lader)\b", "later"),
    (words("barley bearly"), r"\b(?:barley|bearly)\b", "barely"),
    (words("knot"), r"\bknot\b", "not"),
    (words("lite"), r"\blite\b", "light"),
    (words("slo"), r"\bslo\b", "slow"),
    # "wait" heard as "weight" before an amount of waiting
    (words("weight"), r"\bweight(?= (?:a bit|a little|a moment|a sec|a second|for|until|till|longer))", "wait"),
)
_REPAIR_RULES = tuple((re.compile(p), r) for p, r in _REPAIRS)
_HEARD_RULES = tuple((heard, re.compile(p), r) for heard, p, r in _HEARD_AS)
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
    for pattern, repl in _REPAIR_RULES:
        text = pattern.sub(repl, text)
    present = set(re.findall(r"[a-z']+", text))
    for heard, pattern, repl in _HEARD_RULES:  # a rule is tried only if a word it repairs was heard
        if heard & present:
            text = pattern.sub(repl, text)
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
        if text in ("to", "two") and i + 1 < len(doc) and doc[i + 1].lemma_.lower() in known:
            text = lemma = "too"  # "its to strong", "two early": before a describing word it is "too"
        if text == "into" and i + 1 < len(doc) and doc[i + 1].lemma_.lower() in known:
            out.append(_token("in", "in", known))  # "it kicks into early": "in too", merged
            text = lemma = "too"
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
