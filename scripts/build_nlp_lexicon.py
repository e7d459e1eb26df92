"""Derive `exorun/interpret/nlp/wordnet_concepts.json` from WordNet 3.0 (development time only).

The `nlp` interpreter's hand-written concept seeds (exorun/interpret/nlp/lexicon.py) are widened by
WordNet: for each seed, the lemmas of its most frequent senses of the right part of speech (the
first `SENSES`), and for adjectives the satellites similar to them ("weak" → "feeble", "puny").
Seeds and words with another hand-written role are left out; a word that lands in two concepts
is dropped (it would contradict itself), as are multi-word lemmas, words of one or two letters and
the STOP list (senses far from walking assistance). The interpreter reads the table as shipped
package data; WordNet is not needed at run time.

Needs Debian's `wordnet-base` (WordNet 3.0 in /usr/share/wordnet) and nltk (a development tool,
not a dependency of exorun):

    apt-get install wordnet-base && pip install nltk
    python scripts/build_nlp_lexicon.py [--wordnet /usr/share/wordnet]
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import warnings
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import exorun.interpret.nlp.lexicon as lx
from exorun.interpret.nlp.lexicon import word_list, words

OUT = Path(__file__).resolve().parent.parent / "exorun" / "interpret" / "nlp" / "wordnet_concepts.json"
SENSES = 1  # the most frequent sense of each seed only: rarer ones drift from the meaning
# The seeds whose most frequent WordNet sense is the one meant here ("bump" is first "to collide",
# "beef" a complaint, "light" a colour): only these are widened.
EXPAND = words("""
    strong powerful forceful intense aggressive vigorous violent weak gentle soft feeble mild faint
    late slow sluggish tardy early quick premature hasty
    increase raise boost intensify strengthen heighten enhance decrease reduce lower lessen weaken soften diminish
    """)
# Senses that WordNet files under a seed but that mean something else in this setting
# ("hard" as difficult, "light" as pale, "fast" as fixed), and words too general to carry a pole.
STOP = words("""
    difficult firm fixed steady secure stiff rigid solid set tight loyal true sound unwavering impregnable
    pale clean clear bright dark easy simple loose cold warm sweet pleasant nice kind good fine right
    big large great long short high low small little new old young first last next previous past former
    former other recent dead advanced modern current present ahead mature immature primitive ancient
    open free quiet loud silent heavy thick deep full empty wide broad narrow thin fat round
    go get take make do put set give run turn move come bring keep hold let
    stale wise idle easygoing lazy relaxed cool calm dull dim faint
    bad noticeable perceptible sick hot smart physical main exquisite terrible wicked wild keen sharp profound
    severe consuming competitive concentrated compelling regent regnant reigning ruling aboriginal archaean
    archaeozoic archean archeozoic azoic primaeval primal primeval primordial proterozoic proto posthumous ripe
    sulky brushed napped temperate vulnerable shoddy wan pallid velvet velvety emphatic exclamatory lurid
    predatory raptorial vulturine vulturous rapacious ravening omnipotent almighty utmost uttermost knockout
    screaming tearing terrific battleful bellicose militant hostile combative pugnacious truculent scrappy
    cheeselike compressible cottony downlike downy fleecy flocculent flossy fluffy woolly wooly overstuffed
    padded cushioned cushiony squeezable spongelike spongy squashy squishy semisoft softish demulcent
    emollient salving mushy
    """)
# WordNet's lexicographer file names, which Debian's wordnet-base leaves out and nltk needs.
LEXNAMES = word_list(
    "adj.all adj.pert adv.all noun.Tops noun.act noun.animal noun.artifact noun.attribute noun.body "
    "noun.cognition noun.communication noun.event noun.feeling noun.food noun.group noun.location noun.motive "
    "noun.object noun.person noun.phenomenon noun.plant noun.possession noun.process noun.quantity noun.relation "
    "noun.shape noun.state noun.substance noun.time verb.body verb.change verb.cognition verb.communication "
    "verb.competition verb.consumption verb.contact verb.creation verb.emotion verb.motion verb.perception "
    "verb.possession verb.social verb.stative verb.weather adj.ppl"
)


def open_wordnet(root: Path):  # -> nltk WordNetCorpusReader
    import nltk
    from nltk.corpus.reader.wordnet import WordNetCorpusReader

    work = Path(tempfile.mkdtemp(prefix="wordnet-"))
    for f in root.iterdir():
        if f.is_file():
            shutil.copy(f, work / f.name)  # nltk refuses files outside its root, so copy, not link
    if not (work / "lexnames").exists():
        cats = {"adj": 3, "adv": 4, "noun": 1, "verb": 2}
        (work / "lexnames").write_text(
            "".join(f"{i:02d}\t{n}\t{cats[n.split('.')[0]]}\n" for i, n in enumerate(LEXNAMES))
        )
    nltk.data.path.append(str(work))
    WordNetCorpusReader.map_wn = lambda self, version="oewn": None  # no other WordNet version to map to
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return WordNetCorpusReader(str(work), None)


def _words(synsets, wn, satellites: bool) -> set[str]:
    out: set[str] = set()
    for s in synsets:
        group = [s, *(s.similar_tos() if satellites else [])]
        for g in group:
            out.update(name.lower() for name in g.lemma_names())
    return {w for w in out if w.isalpha() and len(w) > 2 and w not in STOP}


def derive(wn) -> dict[str, dict[str, object]]:
    found: dict[str, set[str]] = defaultdict(set)
    for seed, (parameter, pole) in lx.DESCRIPTORS.items():
        if seed not in EXPAND:
            continue
        concept = f"descriptor:{parameter}:{pole:+d}"
        adjectives = [s for s in wn.synsets(seed) if s.pos() in ("a", "s")][:SENSES]
        found[concept] |= _words(adjectives, wn, satellites=True)
    for seed, sign in lx.CHANGE_VERBS.items():
        if seed not in EXPAND:
            continue
        found[f"verb:{sign:+d}"] |= _words(wn.synsets(seed, pos="v")[:SENSES], wn, satellites=False)
    reserved = lx.reserved_words()
    found = {concept: found_words - reserved for concept, found_words in found.items()}  # seeds keep theirs
    owners: dict[str, set[str]] = defaultdict(set)
    for concept, found_words in found.items():
        for w in found_words:
            owners[w].add(concept)
    return {
        concept: {"words": sorted(w for w in found_words if len(owners[w]) == 1)}
        for concept, found_words in sorted(found.items())
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--wordnet", type=Path, default=Path("/usr/share/wordnet"))
    args = parser.parse_args()
    wn = open_wordnet(args.wordnet)
    concepts = derive(wn)
    table = {
        "header": (
            "Derived data, not hand-written: WordNet 3.0 (Princeton University, WordNet license; Debian "
            "package wordnet-base) expanded from the seeds in exorun/interpret/nlp/lexicon.py by "
            f"scripts/build_nlp_lexicon.py (first {SENSES} senses, adjective satellites, words claimed by two "
            "concepts dropped). Regenerate with that script; do not edit by hand."
        ),
        "concepts": concepts,
    }
    OUT.write_text(json.dumps(table, indent=1, sort_keys=False) + "\n")
    n = sum(len(c["words"]) for c in concepts.values())
    print(f"wrote {OUT} ({n} words in {len(concepts)} concepts)")


if __name__ == "__main__":
    main()
