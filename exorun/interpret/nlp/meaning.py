"""What a request means: signed cues per clause, then one reading for the whole utterance.

Each clause yields cues — (parameter, sign, weight) — from five constructions:

- a describing word at a pole ("weak", "late", "it lags", "it's yanking my leg"), whose sense depends
  on its frame: a state complains ("it's weak" → increase), "too X"/"so X" is an excess ("too early" →
  later), "not X enough" asks toward X, "not too X" asks nothing, a comparative or a request asks
  toward X ("stronger", "make it gentle"), and a negation flips a plain state or a request;
- a quantity ("more push", "less of a lag", "a bit much", "not enough");
- a change verb or phrasal verb ("increase the delay", "soften it", "turn it up", "dial it down",
  "push it back", "bring it forward", "hold off");
- the speaker's perception or effort ("I barely feel it", "my legs are doing all the work");
- a temporal relation, when nothing else in the clause speaks of timing ("before I'm ready" → later,
  "after my foot is off the ground" → earlier).

A cue with no parameter of its own ("turn it up", "more") takes the one the rest of the utterance
speaks of, else the scale (strength is what "more" means unless timing is named). The reading
sums the cues per parameter; opposite cues cancel, and the confidence falls with their conflict.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import exorun.interpret.nlp.lexicon as lx
from exorun.interpret.nlp.lexicon import Lexicon, words
from exorun.interpret.nlp.text import Clause, Token

TERRAIN = words("stair stairs step steps ramp slope hill incline decline staircase flight path street road")
_BE = words("is was are were 's be feels feel")
_DETERMINERS = words("the a an any some more less no of my that this")
_SKIP_BETWEEN = words("a the it its this that them of bit little touch tad hair smidge fraction notch")
_ACTIVITY = words("walk test practice practise")
# Verbs that show the timing ("it fires late") but are never the object a change applies to.
_EVENTS = words("fire trigger start begin arrive react respond engage activate hit come kick")
_HELPING = words("help assist assistance support boost power oomph juice strength force torque gas welly thrust lift")
_SPEAKER_ACTS = {("i", "decide"), ("we", "decide"), ("i", "say"), ("i", "answer"), ("i", "know")}
_MODALS = words("can could would should will please")
_OBJECT_LEADS = words("it that them the a by everything this")
_WAIT_FOLLOWERS = words("for a until till longer half before bit little more it so too")
TEMPORAL_WEIGHT = 0.6
EFFORT_WEIGHT = 0.5
PERCEPTION_WEIGHT = 0.8


@dataclass(frozen=True)
class Cue:
    # "scale", "delay", "both"; None: a change that names no parameter; "unclear": its clause names both
    parameter: str | None
    sign: int  # +1 increase, -1 decrease
    weight: float
    kind: str  # "state", "request", "temporal", "effort", "perception"
    word: str


@dataclass
class ClauseReading:
    cues: list[Cue] = field(default_factory=list)
    mentions: set[str] = field(default_factory=set)  # parameters named without a direction
    content: bool = False  # "that's good", "keep it", "not too strong"
    vague: bool = False  # "it feels weird", "not quite right"


def _sense(form: str, negated: bool, excess: str | None) -> int:
    """+1 toward the word's pole, -1 against it, 0 no request."""
    if form == "enough":
        return 1 if negated else 0  # "not strong enough" asks for more; "strong enough" is fine
    if excess == "too":
        return 0 if negated else -1  # "not too strong" is fine; "too strong" asks for less
    if excess is not None:
        return -1  # "so strong", and the request "not so strong" / "not as much"
    if form == "toward":
        return -1 if negated else 1  # "stronger"; "don't make it stronger"
    return 1 if negated else -1  # a state: "it's weak" asks for more; "it's not strong" too


class _ClauseParser:
    """Reads one clause; `used` marks tokens another construction already took."""

    def __init__(self, clause: Clause, lex: Lexicon):
        self.toks: Sequence[Token] = clause.tokens
        self.lem = clause.lemmas
        self.lex = lex
        self.used: set[int] = set()
        self.out = ClauseReading()
        # "wait longer", "it takes too long to kick in" — but not "how long have we been walking"
        self.timing_verb = any(m in lx.TIMING_VERBS or m in ("hold", "take", "kick", "come", "start") for m in self.lem)

    # -- helpers ----------------------------------------------------------------------------------

    def negated(self, i: int) -> bool:
        return any(self.lem[j] in lx.NEGATORS or self.toks[j].text == "no" for j in range(i))

    def excess(self, i: int) -> str | None:
        """The excess marker in front of token i ("too", "way too", "so", "not as"), if any."""
        for j in range(i - 1, max(-1, i - 4), -1):
            w = self.lem[j]
            if w in ("too", "so", "overly", "excessively"):
                return "too" if w in ("too", "overly", "excessively") else "so"
            if w in ("as", "that", "this") and self.negated(j):
                return "so"
            if w not in lx.LARGE and w not in lx.SMALL and w not in ("a", "fair", "rather", "bit", "even", "all"):
                return None
        return None

    def enough_after(self, i: int) -> int | None:
        for j in range(i + 1, min(len(self.lem), i + 4)):
            if self.lem[j] == lx.SUFFICIENT:
                return j
        return None

    def target(self, i: int, stop: int | None = None) -> tuple[str | None, int, int | None]:
        """What a quantity or change at token i applies to: (parameter, pole, index) or (None, +1, None)."""
        end = min(len(self.lem), (stop if stop is not None else i + 5) + 1)
        for j in range(i + 1, end):
            w = self.lem[j]
            if w in lx.BOTH:
                return "both", 1, j
            if w in self.lex.descriptors and j not in self.used and w not in lx.SMALL:
                parameter, pole, _ = self.lex.descriptors[w]
                return parameter, pole, j
            if w in lx.PARAMETER_WORDS and w not in _EVENTS:
                return lx.PARAMETER_WORDS[w], 1, j
        return None, 1, None

    def add(self, parameter: str | None, sign: int, weight: float, kind: str, word: str) -> None:
        if sign != 0:
            self.out.cues.append(Cue(parameter, sign, weight, kind, word))

    def request_frame(self, i: int) -> bool:
        """A describing word asked for rather than complained of: "make it gentle", "hurry it up"."""
        before = self.lem[max(0, i - 3) : i]
        if any(w in ("make", "want", "need", "prefer", "should") for w in before):
            return True
        after = self.lem[i + 1 : i + 2]
        first = all(w in ("please", "can", "could", "you", "do", "not", "just") for w in self.lem[:i])
        return first and after in (("it",), ("please",))

    # -- constructions ----------------------------------------------------------------------------

    def read(self) -> ClauseReading:
        for i in range(len(self.toks)):
            if i not in self.used:
                self.token(i)
        # "It shouldn't help so strongly": a shortfall of help reads only when nothing else does.
        if any(c.parameter == "scale" and c.kind != "deficiency" for c in self.out.cues):
            self.out.cues = [c for c in self.out.cues if c.kind != "deficiency"]
        # A temporal relation speaks only when nothing else in the clause says how the timing is off.
        if any(c.parameter == "delay" and c.kind != "temporal" for c in self.out.cues):
            self.out.cues = [c for c in self.out.cues if c.kind != "temporal"]
        # A change that names no parameter takes the clause's own ("the timing, push it up"); with
        # both named it stays unbound (the reading then asks which).
        if len(self.out.mentions) == 1:
            (named,) = self.out.mentions
            self.out.cues = [replace(c, parameter=named) if c.parameter is None else c for c in self.out.cues]
        elif len(self.out.mentions) == 2:
            self.out.cues = [replace(c, parameter="unclear") if c.parameter is None else c for c in self.out.cues]
        return self.out

    def token(self, i: int) -> None:
        w, t = self.lem[i], self.toks[i]
        if w in lx.BOTH:
            self.out.mentions.update(("scale", "delay"))
        if t.text == "delayed":
            self.descriptor(i, "delay", 1, lx.SEED_WEIGHT)
        elif w in lx.TIMING_VERBS:
            self.timing_verb_at(i)
        elif w in ("half", "halve", "double") and self.lem[i + 1 : i + 2] in (("the",), ("it",), ("that",)):
            self.change(i, -1 if w != "double" else 1, lx.SEED_WEIGHT)
        elif w == "speed" and "up" in self.lem[i + 1 : i + 4]:
            self.used.add(i + 1 + self.lem[i + 1 : i + 4].index("up"))
            self.add("delay", -1, lx.SEED_WEIGHT, "request", "speed up")  # "speed it up": sooner
        elif w == "easy" and (self.lem[i + 1 : i + 2] == ("on",) or self.lem[i - 1 : i] == ("go",)):
            self.change(i, -1, lx.SEED_WEIGHT)
        elif w in lx.QUANTITIES or w == "another":
            self.quantity(i)
        elif w == lx.SUFFICIENT:
            self.bare_enough(i)
        elif w in self.lex.change_verbs or t.text in self.lex.change_verbs:
            sign, weight = self.lex.change_verbs.get(t.text) or self.lex.change_verbs[w]
            self.change(i, sign, weight)
        elif (w in lx.CARRIERS and self.carrier(i)) or (w in ("up", "down") and self.bare_particle(i)):
            pass
        elif w in self.lex.descriptors:
            parameter, pole, weight = self.lex.descriptors[w]
            self.descriptor(i, parameter, pole, weight)
        elif w in lx.PERCEPTION:
            self.perception(i)
        elif w in lx.EFFORT:
            self.effort(i)
        elif w == "anything" and self.negated(i) and self.toks[i - 1].text in ("do", "does", "doing", "did"):
            self.add("scale", 1, lx.SEED_WEIGHT, "deficiency", "anything")  # "it barely does anything"
        elif w in ("before", "after", "already", "end", "ready", "time", "miss", "over", "done", "still", "need"):
            self.temporal(i)
        if w in lx.PARAMETER_WORDS and i not in self.used:
            self.mention(i)
        self.evaluative(i)

    def descriptor(self, i: int, parameter: str, pole: int, weight: float) -> None:
        w, t = self.lem[i], self.toks[i]
        nxt = self.lem[i + 1] if i + 1 < len(self.lem) else ""
        if nxt in _BE or nxt == "bit" or (nxt == "off" and parameter == "scale"):
            return  # a noun ("the light is ..."), "a tiny bit", "throw off my rhythm"
        if w == "hard" and (nxt in ("to", "part", "work") or "work" in self.lem[max(0, i - 3) : i]):
            return  # "hard to tell", "the hard part", "working hard" (the speaker's effort)
        if w == "long" and not self.timing_verb:
            return  # "how long", unless waiting or holding: "wait longer"
        enough = self.enough_after(i)
        negated = self.negated(i)
        if enough is not None:
            self.used.add(enough)
            direction = pole * _sense("enough", negated, None)
        else:
            even = self.lem[i - 1 : i] == ("even",)
            form = "toward" if (t.comparative and not even) or self.request_frame(i) else "state"
            # No excess reads on a comparative: the "so" of "okay so weaker" is a filler.
            direction = pole * _sense(form, negated, None if t.comparative else self.excess(i))
            if direction == 0 and negated:
                self.out.content = True  # "not too strong": this part is fine
        self.add(parameter, direction, weight, "state", t.text)

    def quantity(self, i: int) -> None:
        w = self.lem[i]
        nxt = self.lem[i + 1] if i + 1 < len(self.lem) else ""
        prev = self.lem[i - 1] if i else ""
        if w == "much" and (
            nxt in ("too", "more", "less") or (i + 1 < len(self.toks) and self.toks[i + 1].comparative)
        ):
            return  # "much too strong", "much stronger": an intensifier
        if w == "little" and prev not in ("too", "so", "very"):
            return  # "a little": an intensifier
        if w in ("much", "little") and self._after_descriptor(i):
            return  # "it's anticipating too much": the degree of the verb before
        if any(self.lem[j] in _ACTIVITY for j in range(max(0, i - 4), i)):
            return  # "let me walk a bit more": more of something else
        if prev in ("any", "no") and i + 1 == len(self.lem):
            return  # "not too weak any more": no longer
        sign = 1 if w in ("more", "much", "another") else -1
        parameter, pole, j = self.target(i)
        if j is not None:
            self.used.add(j)
        enough = self.enough_after(i)
        negated = self.negated(i)
        if w in ("more", "less", "fewer", "another"):
            direction = sign * pole * _sense("toward", negated, None)
        else:  # "much"/"little" state a level: "a bit much", "too little", "not helping much"
            direction = sign * pole * _sense("state", negated, self.excess(i))
        if enough is not None:
            self.used.add(enough)
        self.add(parameter, direction, lx.SEED_WEIGHT, "request", self.toks[i].text)

    def _after_descriptor(self, i: int) -> bool:
        for j in range(i - 1, max(-1, i - 3), -1):
            if self.lem[j] in self.lex.descriptors and self.lem[j] not in lx.SMALL:
                return True
            if self.lem[j] not in ("too", "so", "way", "a", "bit", "far"):
                return False
        return False

    def bare_enough(self, i: int) -> None:
        """ "not enough push", "it isn't doing enough": a shortfall of the named (or default) amount."""
        parameter, pole, j = self.target(i)
        if j is not None:
            self.used.add(j)
        self.add(parameter, pole * _sense("enough", self.negated(i), None), lx.SEED_WEIGHT, "state", "enough")

    def noun(self, i: int) -> bool:
        """ "the boost is too wimpy", "a push": a change verb or carrier used as a noun."""
        prev = self.lem[i - 1] if i else ""
        nxt = self.lem[i + 1] if i + 1 < len(self.lem) else ""
        return prev in _DETERMINERS or nxt in _BE

    def change(self, i: int, sign: int, weight: float) -> None:
        if self.noun(i):
            self.mention(i)
            return
        for j in range(i + 1, min(len(self.lem), i + 4)):  # "cut it back", "ease up": the verb's own sign
            if self.lem[j] in lx.PARTICLES or self.lem[j] == "forward":
                self.used.add(j)
                break
        parameter, pole, j = self.target(i, stop=i + 7)
        if j is not None:
            self.used.add(j)
        negated = self.negated(i)
        self.add(parameter, sign * pole * (-1 if negated else 1), weight, "request", self.toks[i].text)

    def timing_verb_at(self, i: int) -> None:
        w = self.lem[i]
        nxt = self.lem[i + 1] if i + 1 < len(self.lem) else ""
        if w == "delay" and nxt not in _OBJECT_LEADS:
            self.mention(i)  # the noun: "add some delay", "reduce the delay"
            return
        if w == "wait" and nxt not in _WAIT_FOLLOWERS:
            return  # "wait what", "wait, ..."
        sign = lx.TIMING_VERBS[w]
        negated = self.negated(i)
        before = self.lem[:i]
        if w == "wait" and "i" in before:
            sign = -sign  # "I'm waiting for it": the speaker waits, so it comes late
        elif w == "wait" and "it" in before and not any(x in _MODALS for x in before):
            # "it waits too long", "it doesn't wait for me": a state of the device, read as one
            sign = sign * _sense("state", negated, self.excess(i + 2) if "long" in self.lem[i:] else None)
            self.add("delay", sign, lx.SEED_WEIGHT, "state", self.toks[i].text)
            return
        self.add("delay", sign * (-1 if negated else 1), lx.SEED_WEIGHT, "request", self.toks[i].text)

    def carrier(self, i: int) -> bool:
        """A phrasal verb: carrier + particle, with the object between or after."""
        w = self.lem[i]
        for j in range(i + 1, min(len(self.lem), i + 5)):
            p = self.lem[j]
            if p == "back" and w == "go":
                self.used.add(j)
                continue  # "go back up": a return, the next particle says where
            if p == "around" and w in ("push", "pull", "throw", "shove"):
                self.used.update((i, j))  # "it's pushing me around": too strong
                self.add("scale", -1, lx.SEED_WEIGHT, "state", f"{w} {p}")
                return True
            if p not in lx.PARTICLES and p not in ("forward", "in"):
                if p in lx.CARRIERS or p in self.lex.change_verbs:
                    return False
                continue
            if p == "in" or self._terrain_after(j) or (w in ("push", "kick", "go", "set") and p == "off"):
                return False  # "kick in", "going up the ramp", "pushed off": no change asked
            self.used.update((i, j))
            negated = self.negated(i)
            if w == "let" and p == "up":
                self.add(None, -1 * (-1 if negated else 1), lx.SEED_WEIGHT, "request", "let up")  # ease off
                return True
            if p == "forward" and w in lx.TIMING_CARRIERS:
                self.add("delay", -1 * (-1 if negated else 1), lx.SEED_WEIGHT, "request", f"{w} {p}")
                return True
            if (p == "back" and w in lx.TIMING_CARRIERS and w != "bring") or (p == "off" and w == "hold"):
                self.add("delay", 1 * (-1 if negated else 1), lx.SEED_WEIGHT, "request", f"{w} {p}")
                return True
            if p == "forward":
                return False
            parameter, pole, k = self.target(i, stop=j + 6)
            if k is not None:
                self.used.add(k)
            self.add(parameter, lx.PARTICLES[p] * pole * (-1 if negated else 1), lx.SEED_WEIGHT, "request", f"{w} {p}")
            return True
        return False

    def _terrain_after(self, j: int) -> bool:
        return any(w in TERRAIN for w in self.lem[j + 1 : j + 4]) or self.lem[j - 1 : j] == ("way",)

    def bare_particle(self, i: int) -> bool:
        """ "both up please", "up the strength": a particle with no verb before it."""
        if self._terrain_after(i):
            return False
        prev = self.lem[i - 1] if i else ""
        if i == 0 or prev in lx.BOTH or prev in lx.PARAMETER_WORDS or prev in ("them", "of"):
            parameter, pole, k = self.target(i)
            if prev in lx.BOTH or prev in ("them", "of"):
                parameter, pole, k = "both", 1, None
            if k is not None:
                self.used.add(k)
            self.add(parameter, lx.PARTICLES[self.lem[i]] * pole, 0.8, "request", self.toks[i].text)
            return True
        return False

    def perception(self, i: int) -> None:
        if "i" not in self.lem[:i] or not self.negated(i):
            return
        after = self.lem[i + 1 : i + 4]
        if any(w in ("like", "difference", "change", "what", "if", "whether", "how") for w in after):
            return
        if any(w in ("it", "anything", "any", "much") or w in lx.PARAMETER_WORDS for w in after):
            self.add("scale", 1, PERCEPTION_WEIGHT, "perception", self.toks[i].text)

    def effort(self, i: int) -> None:
        if self.negated(i) or not any(w in ("i", "my", "me") for w in self.lem):
            return
        self.add("scale", 1, EFFORT_WEIGHT, "effort", self.toks[i].text)

    def temporal(self, i: int) -> None:
        w = self.lem[i]
        prev = self.lem[i - 1] if i else ""
        if w == "before":
            if prev in ("than", "from", "as") or (
                i + 1 == len(self.lem) and any(x in ("was", "were") for x in self.lem)
            ):
                return  # "than before": the setting walked before
            if self.lem[i + 1 : i + 3] in _SPEAKER_ACTS:
                return  # "before I decide": the speaker's time, not the assistance's
            self.add("delay", 1, TEMPORAL_WEIGHT, "temporal", w)  # it comes before the speaker: too early
        elif w in ("after", "already") or (w == "end" and prev in ("the", "very")):
            self.add("delay", -1, TEMPORAL_WEIGHT, "temporal", w)  # it comes after: too late
        elif w == "miss" or (w in ("over", "done") and prev in _BE | {"basically", "already", "nearly", "almost"}):
            self.add("delay", -1, TEMPORAL_WEIGHT, "temporal", w)  # it misses the moment, the step is over
        elif w == "still" and any(x in ("while", "when") for x in self.lem[:i]):
            self.add("delay", 1, TEMPORAL_WEIGHT, "temporal", w)  # it comes while the foot is still down
        elif w == "need" and self.negated(i) and "when" in self.lem[:i]:
            self.add("delay", -1, TEMPORAL_WEIGHT, "temporal", w)  # "it's never there when I need it"
        elif w == "ready" and self.negated(i):
            self.add("delay", 1, TEMPORAL_WEIGHT, "temporal", w)  # "I'm not ready for it"
        elif w == "time" and self.negated(i) and "give" in self.lem[:i]:
            self.add("delay", 1, TEMPORAL_WEIGHT, "temporal", w)  # "it doesn't give me time"

    def mention(self, i: int) -> None:
        w = self.lem[i]
        parameter = lx.PARAMETER_WORDS.get(w, "delay")
        if w in ("kick", "come"):  # "it kicks in", "it comes in": the timing; "it comes too late" names nothing more
            parameter = "delay" if self.lem[i + 1 : i + 2] in (("in",), ("off",)) else ""
        if parameter:
            self.out.mentions.add(parameter)
        if w in _HELPING and self.negated(i) and i not in self.used:
            self.add("scale", 1, lx.SEED_WEIGHT, "deficiency", self.toks[i].text)  # "nothing is helping"

    def evaluative(self, i: int) -> None:
        w = self.lem[i]
        could_be = w == "better" and any(
            x in ("could", "would", "should", "might") for x in self.lem[max(0, i - 3) : i]
        )
        if could_be:
            self.out.vague = True  # "it could be better": a complaint, not content
        elif w in lx.CONTENT and (w != "like" or self.lem[i - 1 : i] in (("i",), ("we",), ("really",), ("do",))):
            if self.negated(i):
                self.out.vague = True  # "not quite right"
            else:
                self.out.content = True
        elif w in lx.VAGUE or w == "something":
            if self.negated(i) and w == "change":
                self.out.content = True  # "don't change anything", "no change"
            else:
                self.out.vague = True


def read_clause(clause: Clause, lex: Lexicon) -> ClauseReading:
    return _ClauseParser(clause, lex).read()


def size_of(tokens: Sequence[Token]) -> int:
    """0 small, 1 plain, 2 large: how much the speaker asks for ("a touch", "way too")."""
    words = [t.lemma for t in tokens]
    if any(w in lx.SMALL and w != "little" for w in words) or "a little" in " ".join(words):
        return 0
    if any(w in lx.LARGE for w in words):
        return 2
    return 1
