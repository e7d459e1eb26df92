"""The concepts the `nlp` interpreter reasons with, by lemma.

A small set of hand-written seeds (what English says about strength and timing, written from
general knowledge of the language, not from any test phrasing), widened by a table derived from
WordNet 3.0 at development time (`wordnet_concepts.json`, built by `scripts/build_nlp_lexicon.py`).
A seed always wins over a derived word; derived words weigh less (`DERIVED_WEIGHT`), so a rare
WordNet sense can never outvote a plain seed.

Poles: +1 is "strong" for the scale and "late" for the delay (so +1 always means "increase").
"""

from __future__ import annotations

import functools
import json
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources


def words(text: str) -> frozenset[str]:
    """The words of a space-separated list: the lexicon is written as prose-like lines."""
    return frozenset(text.split())


def word_list(text: str) -> tuple[str, ...]:
    return tuple(text.split())


SEED_WEIGHT = 1.0
DERIVED_WEIGHT = 0.7

# Describing words (adjectives, adverbs, verbs, nouns) that place the assistance at a pole.
# Said as a state ("it's weak", "it lags") they complain, so the request goes against the pole;
# as a comparative or a request ("weaker", "make it gentle") they go toward it.
DESCRIPTORS: dict[str, tuple[str, int]] = {
    **{
        w: ("scale", +1)
        for w in words(
            "strong powerful hard forceful intense aggressive firm big heavy heavyhanded harsh rough violent "
            "vigorous overpowering overwhelming pushy extreme brutal fierce potent punchy large huge massive tough "
            "yank shove fling launch whip haul jerk throw overpower overwhelm knock propel catapult hurl toss jolt "
            "wrench tug slam ram overdo overkill excessive overbearing"
        )
    },
    **{
        w: ("scale", -1)
        for w in words(
            "weak soft gentle light feeble wimpy faint mild subtle puny limp lame flimsy timid delicate small tiny "
            "meek weedy pathetic tame lacklustre lackluster underpowered halfhearted meagre meager insufficient "
            "inadequate ineffective underwhelming"
        )
    },
    **{
        w: ("delay", +1)
        for w in words(
            "late slow sluggish tardy delayed laggy belated overdue lazy hesitant behind lag trail drag hesitate "
            "dawdle linger stall dither long"
        )
    },
    **{
        w: ("delay", -1)
        for w in words(
            "early soon fast quick premature hasty eager ahead rapid speedy rush hurry anticipate preempt hasten race "
            "impatient triggerhappy jumpy "
            "jump"
        )
    },
}

# Quantity words: the sign they give whatever they modify ("more delay", "less push", bare "more").
QUANTITIES: dict[str, int] = {"more": +1, "less": -1, "fewer": -1, "much": +1, "little": -1}

# Verbs that change a quantity by themselves ("increase the delay", "soften it", "double it").
CHANGE_VERBS: dict[str, int] = {
    **{
        w: +1
        for w in words(
            "increase raise boost bump crank amp add double enhance strengthen intensify heighten pump jack augment "
            "maximise maximize magnify escalate elevate beef"
        )
    },
    **{
        w: -1
        for w in words(
            "decrease reduce lower cut drop lessen soften weaken halve ease tone pare trim lighten minimise minimize "
            "shrink diminish relax chill calm dampen moderate temper curb slash mellow quieten rein"
        )
    },
}
# Verbs that move the timing by themselves ("delay it", "hold off", "wait a bit").
TIMING_VERBS: dict[str, int] = {"delay": +1, "postpone": +1, "defer": +1, "wait": +1, "retard": +1, "advance": -1}

# Particles after a neutral carrier verb ("turn it up", "dial it down", "scale it back").
PARTICLES: dict[str, int] = {"up": +1, "down": -1, "back": -1, "off": -1, "out": -1, "away": -1}
# Carriers whose "back"/"forward"/"off" move the timing ("push it back", "bring it forward", "hold off").
TIMING_CARRIERS = words("push hold move shift set put bring")
CARRIERS = words(
    "turn dial ramp step go bring take move shift set put push hold pull scale wind kick knock notch get back lay let"
)

# What each parameter is called, or the events that show it, without a direction of their own.
PARAMETER_WORDS: dict[str, str] = {
    **{
        w: "scale"
        for w in words(
            "strength assistance assist help support push power force torque boost oomph juice gas welly intensity "
            "scale amplitude thrust lift magnitude"
        )
    },
    **{
        w: "delay"
        for w in words(
            "timing time delay offset onset fire trigger start begin arrive react respond engage activate sync hit "
            "come kick"
        )
    },
}
# Perception by the speaker: "I barely feel it" is a weak assistance.
PERCEPTION = words("feel notice sense tell")
# The speaker's own effort: "my legs are doing all the work".
EFFORT = words("work tire tired struggle exhaust exhausted effort carry strain")
BOTH = words("both everything each")

NEGATORS = words("not n't nt never no without hardly barely scarcely nothing none neither nor nowhere lack")
EXCESS = words("too so overly excessively as")  # "as" only reads as excess under a negation
SUFFICIENT = "enough"
SMALL = words(
    "bit touch hair smidge tad fraction slightly little wee notch marginally somewhat tiny smidgen teeny skosh"
)
LARGE = words(
    "way lot lots far really totally massively loads heaps very extremely hugely seriously much tons "
    "significantly considerably dramatically substantially"
)
HEDGES = words("maybe perhaps guess think kinda kind sort probably possibly suppose")
FILLERS = words("um uh er erm hmm ah oh mm")

# No change wanted: the speaker is content (asked nothing, so no question is worth asking).
CONTENT = words(
    "perfect good great fine right nice comfortable happy lovely excellent grand sweet spot ideal okay ok alright "
    "like love keep leave stay same better brilliant fantastic awesome wonderful superb works"
)
# A complaint with nothing to act on: worth asking the speaker to say more.
VAGUE = words(
    "weird odd strange off funny awkward wrong uncomfortable different unnatural change else peculiar unusual "
    "bizarre wonky clunky janky annoying irritating unpleasant meh confusing unsure"
)


@dataclass(frozen=True)
class Lexicon:
    descriptors: Mapping[str, tuple[str, int, float]]  # lemma -> (parameter, pole, weight)
    change_verbs: Mapping[str, tuple[int, float]]  # lemma -> (sign, weight)
    source: str  # "seeds" or "seeds+wordnet"


def _derived() -> dict[str, dict[str, list[str]]]:
    text = resources.files("exorun.interpret.nlp").joinpath("wordnet_concepts.json").read_text()
    return json.loads(text)["concepts"]


def reserved_words() -> set[str]:
    """Words with a hand-written role: a derived sense never overrides them."""
    reserved = {*DESCRIPTORS, *CHANGE_VERBS, *PARAMETER_WORDS, *QUANTITIES, *TIMING_VERBS, *CONTENT, *VAGUE}
    return reserved | SMALL | LARGE | HEDGES | FILLERS | NEGATORS | EXCESS | PERCEPTION | EFFORT | BOTH


@functools.cache
def load_lexicon(use_wordnet: bool = True) -> Lexicon:
    """The seeds, widened by the WordNet-derived table when `use_wordnet`."""
    descriptors = {w: (p, pole, SEED_WEIGHT) for w, (p, pole) in DESCRIPTORS.items()}
    verbs = {w: (s, SEED_WEIGHT) for w, s in CHANGE_VERBS.items()}
    if not use_wordnet:
        return Lexicon(descriptors, verbs, "seeds")
    reserved = reserved_words()
    for concept, words in _derived().items():
        kind, _, rest = concept.partition(":")
        for w in words["words"]:
            if w in reserved:
                continue  # a seed (or a word with another role) keeps its hand-written meaning
            if kind == "verb":
                verbs[w] = (int(rest), DERIVED_WEIGHT)
            else:
                parameter, _, pole = rest.partition(":")
                descriptors[w] = (parameter, int(pole), DERIVED_WEIGHT)
    return Lexicon(descriptors, verbs, "seeds+wordnet")
