"""The simulated participant's speech grammar (exorun.sim.speech) and its lexicon's fixed split.

The checks of meaning here read lexicon.yaml on their own (their own table of what "too X",
"not X enough" and "Xer" mean), so a mislabelled frame fails them even if the grammar's own
loader were wrong the same way.
"""

from __future__ import annotations

import copy
import math
import re
from collections import Counter
from importlib import resources

import numpy as np
import pytest
import yaml

from exorun.errors import ConfigError
from exorun.sim.speech import (
    INTENTS,
    TASKS,
    Composed,
    Grammar,
    Intent,
    StyleRates,
    composed_corpus,
    corpus,
    load_style,
)

RAW = yaml.safe_load(resources.files("exorun.sim").joinpath("lexicon.yaml").read_text(encoding="utf-8"))
STYLE_FEATURES = {
    "filler",
    "hedge",
    "disfluency",
    "negation",
    "comparison",
    "comparison:better",
    "comparison:worse",
    "comparison:same",
    "task",
    "number",
    "degree",
}
NEGATION = re.compile(r"\b(not|never|no|hardly|barely)\b|n't\b")
PLACEHOLDER = re.compile(r"\{([a-z_0-9]+)(?:\.([a-z]+))?\}")
FLIP = {"increase": "decrease", "decrease": "increase"}


@pytest.fixture(scope="module")
def dev() -> list[Composed]:
    return composed_corpus("dev", 3000, seed=11)


@pytest.fixture(scope="module")
def heldout() -> list[Composed]:
    return composed_corpus("heldout", 3000, seed=12)


def raw_frames() -> list[dict]:
    return [
        {**f, "parameter": p, "direction": d}
        for p, cells in RAW["frames"].items()
        for d, fs in cells.items()
        for f in fs
    ]


def raw_entries() -> dict[str, str]:
    """Every id → split tag, as the YAML file writes it."""
    out = {f["id"]: f["split"] for f in raw_frames()}
    for slot in RAW["slots"].values():
        out.update({e["id"]: e["split"] for e in slot["entries"]})
    return out


# -- coverage --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("split", ["dev", "heldout"])
def test_every_intent_and_every_style_feature_is_spoken(split, dev, heldout):
    utterances = dev if split == "dev" else heldout
    said = {(u.intent.parameter, u.intent.direction, u.intent.intensity) for u in utterances}
    assert said == set(INTENTS)
    features = set().union(*(u.features for u in utterances))
    assert features >= STYLE_FEATURES, STYLE_FEATURES - features


@pytest.mark.parametrize("split", ["dev", "heldout"])
def test_every_entry_of_a_split_is_used(split, dev, heldout):
    """Every frame and every word of the split shows up in a few thousand utterances."""
    utterances = dev if split == "dev" else heldout
    used = {i for u in utterances for i in u.ids}
    assert used == set(Grammar(split=split).entries())


def test_the_splits_are_large_enough_and_near_sixty_forty():
    cells = Counter()
    dev_share = {}
    for f in raw_frames():
        cells[f["parameter"], f["direction"], f["split"]] += 1
    for p, d in {(p, d) for p, d, _ in INTENTS}:
        total = cells[p, d, "dev"] + cells[p, d, "heldout"]
        need = {"scale": 12, "delay": 12, "both": 6, "none": 10}[p]
        assert total >= need, (p, d, total)
        dev_share[p, d] = cells[p, d, "dev"] / total
    assert all(0.5 <= s <= 0.7 for s in dev_share.values()), dev_share
    entries = raw_entries()
    assert 0.5 <= sum(s == "dev" for s in entries.values()) / len(entries) <= 0.7
    negated = [f["split"] for f in raw_frames() if f.get("neg")]
    compared = [e["split"] for e in RAW["slots"]["comparison"]["entries"]]
    for splits in (negated, compared):
        assert 0.5 <= splits.count("dev") / len(splits) <= 0.7


def test_thousands_of_distinct_utterances(dev, heldout):
    assert len({u.text for u in dev}) >= 2000 and len({u.text for u in heldout}) >= 2000


# -- separation of the splits ------------------------------------------------------------------------


def test_no_utterance_and_no_entry_is_shared_by_dev_and_heldout(dev, heldout):
    held = heldout
    assert not {u.text for u in dev} & {u.text for u in held}
    dev_ids, held_ids = {i for u in dev for i in u.ids}, {i for u in held for i in u.ids}
    assert not dev_ids & held_ids
    tags = raw_entries()
    assert {tags[i] for i in dev_ids} == {"dev"}
    assert {tags[i] for i in held_ids} == {"heldout"}


def test_the_yaml_split_tags_are_exactly_what_the_grammar_uses():
    tags = raw_entries()
    assert Grammar().entries() == tags
    for split in ("dev", "heldout"):
        assert Grammar(split=split).entries() == {i: s for i, s in tags.items() if s == split}
        assert {f.split for f in Grammar(split=split).frames()} == {split}


def _texts_of(split: str) -> list[str]:
    texts = [PLACEHOLDER.sub(" ", f["text"]) for f in raw_frames() if f["split"] == split]
    for slot in RAW["slots"].values():
        for e in slot["entries"]:
            if e["split"] == split:
                texts += [PLACEHOLDER.sub(" ", str(v)) for k, v in e.items() if k not in ("id", "split")]
    return texts


def test_key_words_of_one_split_never_appear_in_the_other():
    """Disjoint in word choice too: no synonym of the dev split ("strong", "early", "push") is
    written anywhere in the heldout entries, and the reverse."""
    leaks = []
    for split, other in (("dev", "heldout"), ("heldout", "dev")):
        other_text = "\n".join(_texts_of(other))
        for name, slot in RAW["slots"].items():
            if not slot.get("key"):
                continue
            for e in slot["entries"]:
                if e["split"] != split:
                    continue
                for key, word in e.items():
                    if key in ("id", "split", "parameter", "direction"):
                        continue
                    if re.search(rf"(?<![\w']){re.escape(str(word))}(?![\w'])", other_text):
                        leaks.append(f"{e['id']} ({name}: {word!r}) appears in the {other} split")
    assert not leaks, "\n".join(leaks)


# -- determinism ---------------------------------------------------------------------------------------


def test_same_seed_same_corpus_other_seed_other_corpus():
    assert corpus("dev", 300, seed=1) == corpus("dev", 300, seed=1)
    assert corpus("dev", 300, seed=1) != corpus("dev", 300, seed=2)
    assert corpus("heldout", 300, seed=1) == corpus("heldout", 300, seed=1)


def test_say_depends_on_the_rng_state_only():
    grammar = Grammar()
    rng = np.random.default_rng(7)
    rng.random(3)
    twin = copy.deepcopy(rng)
    intent = Intent("delay", "increase", "small")
    kwargs = {"task": "stair_ascent", "comparison": "better"}
    assert [grammar.say(intent, rng, **kwargs) for _ in range(50)] == [
        grammar.say(intent, twin, **kwargs) for _ in range(50)
    ]


# -- meaning -------------------------------------------------------------------------------------------


def _meaning(frame: dict) -> dict[str, set[str]]:
    """What the polar words of a raw frame say, read from the template: "too X" is too much of
    X's pole (so: the other way), "not X enough" and "Xer" ask for more of it, a phrase said as is
    means its pole."""
    out: dict[str, set[str]] = {}
    for m in PLACEHOLDER.finditer(frame["text"]):
        slot = RAW["slots"].get(m.group(1), {})
        if "pole" not in slot:
            continue
        form, pole, text = m.group(2) or "text", slot["pole"], frame["text"]
        if form == "too":
            assert re.search(rf"\b(too|so|this|that) \{{{m.group(1)}\.too\}}", text), f"{frame['id']}: not 'too X'"
            direction = FLIP[pole]
        elif form == "enough":
            assert f"{m.group(0)} enough" in text and NEGATION.search(text[: m.start()]), (
                f"{frame['id']}: 'not X enough'"
            )
            direction = pole
        else:
            assert form in ("more", "text"), f"{frame['id']}: form {form}"
            direction = pole
        out.setdefault(slot["parameter"], set()).add(direction)
    return out


def test_every_polar_word_says_its_frames_label():
    """Negations included: "not strong enough" is scale increase, "it's not early enough" is
    delay decrease, "I don't need it this strong" is scale decrease."""
    for frame in raw_frames():
        meaning = _meaning(frame)
        p, d = frame["parameter"], frame["direction"]
        if p == "none":
            assert not meaning, frame["id"]
        elif p == "both":
            assert set(meaning) <= {"scale", "delay"} and all(v == {d} for v in meaning.values()), frame["id"]
        else:
            assert meaning in ({}, {p: {d}}), (frame["id"], meaning)


def test_negated_frames_say_a_negation_and_every_cell_has_some():
    frames = raw_frames()
    for frame in frames:
        if frame.get("neg"):
            assert NEGATION.search(PLACEHOLDER.sub("", frame["text"])), frame["id"]
        else:
            assert ".enough}" not in frame["text"], f"{frame['id']}: 'X enough' without a negation"
    for p, d, _ in INTENTS:
        for split in ("dev", "heldout"):
            assert any(
                f.get("neg") and f["split"] == split and (f["parameter"], f["direction"]) == (p, d) for f in frames
            )


def test_negated_utterances_keep_the_negation(dev, heldout):
    negated = [u for u in dev + heldout if "negation" in u.features]
    assert len(negated) > 300
    assert all(NEGATION.search(u.text) for u in negated)


@pytest.mark.parametrize(
    ("frame_id", "old", "new"),
    [
        ("f.scale_up.not_enough", "{scale_high.enough}", "{scale_low.enough}"),  # "not gentle enough" as scale up
        ("f.delay_down.not_early_enough", "{delay_early.enough}", "{delay_late.enough}"),
        ("f.scale_down.too_strong", "too {scale_high.too}", "{scale_high.more}"),
    ],
)
def test_the_grammar_refuses_a_mislabelled_frame(frame_id, old, new):
    broken = copy.deepcopy(RAW)
    frame = next(f for cells in broken["frames"].values() for fs in cells.values() for f in fs if f["id"] == frame_id)
    assert old in frame["text"]
    frame["text"] = frame["text"].replace(old, new)
    with pytest.raises(ValueError, match=re.escape(frame_id)):
        Grammar(broken)


def test_the_grammar_refuses_a_split_that_cannot_say_a_cell():
    broken = copy.deepcopy(RAW)
    broken["frames"]["both"]["increase"] = [f for f in broken["frames"]["both"]["increase"] if f["split"] == "dev"]
    with pytest.raises(ValueError, match="heldout: no"):
        Grammar(broken)


# -- labels, numbers, tasks, text ----------------------------------------------------------------------


def test_labels_none_exactly_without_direction_and_both_shares_one():
    for p, d, i in INTENTS:
        assert (p == "none") == (d == "none") == (i == "none")
        Intent(p, d, i)
    for bad in [
        ("none", "increase", "none"),
        ("scale", "none", "small"),
        ("scale", "increase", "none"),
        ("x", "increase", "small"),
    ]:
        with pytest.raises(ValueError):
            Intent(*bad)  # type: ignore[arg-type]
    labels = [intent for _, intent in corpus("heldout", 400, seed=0)]
    assert {i.direction for i in labels if i.parameter == "both"} == {"increase", "decrease"}
    assert all((i.parameter == "none") == (i.direction == "none") for i in labels)
    assert Intent("both", "increase", "large").to_dict() == {
        "parameter": "both",
        "direction": "increase",
        "intensity": "large",
    }


def test_amounts_match_their_intensity():
    bands = {
        "scale": {"small": (2, 3), "medium": (4, 5), "large": (6, 10)},
        "delay": {"small": (0.02, 0.03), "medium": (0.04, 0.05), "large": (0.06, 0.1)},
    }
    for e in RAW["slots"]["amount"]["entries"]:
        lo, hi = bands[e["parameter"]][e["intensity"]]
        assert lo <= e["low"] <= e["high"] <= hi, e["id"]
        assert ("percent" in e["text"]) == (e["parameter"] == "scale"), e["id"]


def test_a_number_is_said_in_the_units_and_size_of_the_intent(dev, heldout):
    amounts = {e["id"]: e for e in RAW["slots"]["amount"]["entries"]}
    said = [(u, i) for u in dev + heldout for i in u.ids if i in amounts]
    assert len(said) > 100
    for u, i in said:
        assert (amounts[i]["parameter"], amounts[i]["intensity"]) == (u.intent.parameter, u.intent.intensity), u.text
        assert amounts[i]["text"] in u.text


def test_vague_requests_carry_no_polar_word_number_or_degree(dev, heldout):
    polar = {e["id"] for s in RAW["slots"].values() if "pole" in s for e in s["entries"]}
    quantities = {e["id"] for n in ("amount", "deg", "deg_enough", "num_dir") for e in RAW["slots"][n]["entries"]}
    vague = [u for u in dev + heldout if u.intent.parameter == "none"]
    assert len(vague) > 1000
    assert all(not (set(u.ids) & (polar | quantities)) for u in vague)


def test_tasks_are_named_in_everyday_words(dev, heldout):
    by_task = Counter((e["task"], e["split"]) for e in RAW["slots"]["task"]["entries"])
    assert all(by_task[t, s] for t in TASKS for s in ("dev", "heldout"))
    assert not [u.text for u in dev + heldout if "_" in u.text]


def test_the_text_is_never_empty_and_has_no_template_left(dev, heldout):
    for u in dev + heldout:
        assert u.text.strip() and u.text == u.text.strip()
        assert "{" not in u.text and "}" not in u.text and "  " not in u.text and " ," not in u.text, u.text


def test_no_style_gives_a_bare_request_and_full_style_shows_everything():
    rng = np.random.default_rng(0)
    grammar = Grammar(split="dev")
    bare = StyleRates(0, 0, 0, 0, 0, 0, 0)
    for p, d, i in INTENTS:
        u = grammar.compose(Intent(p, d, i), rng, style=bare, task="ramp_ascent", comparison="worse")
        assert u.features <= {"degree"} and len(u.ids) <= 8, u
    full = StyleRates(1, 1, 1, 0, 1, 1, 1)
    u = grammar.compose(Intent("scale", "increase", "large"), rng, style=full, task="ramp_ascent", comparison="better")
    assert {"filler", "disfluency", "comparison:better", "task", "number"} <= u.features


def test_corpus_is_of_one_split():
    with pytest.raises(ValueError):
        corpus("all", 10, seed=0)  # type: ignore[arg-type]


# -- style from the config -----------------------------------------------------------------------------


def test_load_style_reads_the_rates():
    assert load_style({}) == StyleRates()
    style = load_style({"p_filler": 0.5, "p_number": 1, "p_negation": 0})
    assert (style.p_filler, style.p_number, style.p_negation, style.p_hedge) == (0.5, 1.0, 0.0, 0.2)


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("p_filler", math.nan),
        ("p_hedge", math.inf),
        ("p_number", -math.inf),
        ("p_negation", -0.1),
        ("p_comparison", 1.5),
        ("p_task_mention", True),
        ("p_disfluency", "0.1"),
        ("p_fillers", 0.1),  # unknown
        ("scale_salience", 1.6),  # a participant key, not a style rate
    ],
)
def test_load_style_refuses_bad_rates_naming_the_key(key, value):
    with pytest.raises(ConfigError, match=re.escape(f"`user.speech.{key}`")):
        load_style({key: value})


def test_the_packaged_lexicon_reads_the_same_with_either_yaml_loader() -> None:
    # packaged_lexicon parses with libyaml's loader when PyYAML has it (ten times faster): it must
    # read the very data the pure-Python safe loader reads.
    from exorun.sim.speech import packaged_lexicon, parse_lexicon

    if not hasattr(yaml, "CSafeLoader"):
        pytest.skip("this PyYAML is built without libyaml: packaged_lexicon uses the pure-Python loader")
    text = resources.files("exorun.sim").joinpath("lexicon.yaml").read_text(encoding="utf-8")
    assert packaged_lexicon() == parse_lexicon(yaml.load(text, Loader=yaml.SafeLoader))
