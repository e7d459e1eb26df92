"""What the simulated participant says: a compositional grammar of spoken feedback on the assistance.

An `Intent` (which parameter, which way, how much) becomes one transcript the way people talk
while walking in a hip exoskeleton: a sentence frame of its (parameter, direction) cell filled
with key words (synonyms for "strong", "early", "push", ...), an intensity that shows through a
modifier only sometimes, and per-utterance style (`StyleRates`): fillers, hedges, a repeated word
or a restart, a negation ("it's not strong enough"), a comparison with the setting walked before
("better than before, but ..."), a mention of the task in everyday words and, now and then, a
number ("like five percent more", "fifty milliseconds later"). The words are data, in the packaged
`lexicon.yaml`; this module only composes them.

The grammar was written without looking at any interpreter, so that an interpreter's accuracy on
it means something. Every lexicon entry (frame, key word, modifier, filler, comparison, task
phrase, number) carries a fixed `split` tag, dev or heldout, written in the file: a dev utterance
is built from dev entries only and a heldout one from heldout entries only, so the two are
disjoint in frames and word choice. The heldout split is never used to develop or tune the
interpreter: tests and benchmarks may measure on it, never train on it. The interpreter's
developers use the dev split.

Labels: "both" carries one shared direction (stronger and later = increase, weaker and earlier =
decrease); "none" is a vague request ("it just feels off") with no direction and no intensity.
Thesis context (*User Intent-Driven and Context-Aware Personalization for Assistive Exoskeletons*,
chapter 5): of 182 prompts, 54.8 % were about scale, 33.7 % delay, 8.4 % both and 3 % ambiguous,
and users found timing hard to perceive and describe.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass, fields
from importlib import resources
from typing import Any, Literal, cast, get_args

import numpy as np
import yaml

from exorun.errors import ConfigError
from exorun.settings import check_number

Parameter = Literal["scale", "delay", "both", "none"]
Direction = Literal["increase", "decrease", "none"]
Intensity = Literal["small", "medium", "large", "none"]
Comparison = Literal["better", "worse", "same"]  # how this setting felt against the previous one
Split = Literal["dev", "heldout"]
Mood = Literal["statement", "imperative", "question"]

PARAMETERS: tuple[Parameter, ...] = get_args(Parameter)
DIRECTIONS: tuple[Direction, ...] = get_args(Direction)
INTENSITIES: tuple[Intensity, ...] = get_args(Intensity)
COMPARISONS: tuple[Comparison, ...] = get_args(Comparison)
SPLITS: tuple[Split, ...] = get_args(Split)
MOODS: tuple[Mood, ...] = get_args(Mood)
TASKS = ("level_ground_walking", "ramp_ascent", "ramp_descent", "stair_ascent", "stair_descent")
OPPOSITE: Mapping[str, Direction] = {"increase": "decrease", "decrease": "increase"}

# Every label the grammar speaks: 6 per parameter (2 directions × 3 intensities) and the vague one.
INTENTS: tuple[tuple[Parameter, Direction, Intensity], ...] = (
    *(
        (p, d, i)
        for p in ("scale", "delay", "both")
        for d in ("increase", "decrease")
        for i in ("small", "medium", "large")
    ),
    ("none", "none", "none"),
)

# How often the intensity shows in a modifier where the frame has room for one: people often do
# not say how much, and "medium" is the unmarked case ("it's too weak").
P_SAY_INTENSITY: Mapping[str, float] = {"small": 0.7, "medium": 0.3, "large": 0.7, "none": 0.0}
# A number replaces the request this often ("maybe like five percent more?"), else follows it.
P_NUMBER_ALONE = 0.5
# What a number says, by intensity: percent of scale, seconds of delay.
AMOUNT_BANDS: Mapping[str, Mapping[str, tuple[float, float]]] = {
    "scale": {"small": (2.0, 3.0), "medium": (4.0, 5.0), "large": (6.0, 10.0)},
    "delay": {"small": (0.02, 0.03), "medium": (0.04, 0.05), "large": (0.06, 0.1)},
}
# How a polar word's form reads (see lexicon.yaml): "too X" is an excess of the word's pole, so
# the request goes against it; "not X enough", "Xer" and a phrase said as is go toward it.
FORM_SENSE: Mapping[str, Literal["toward", "against"]] = {
    "too": "against",
    "enough": "toward",
    "more": "toward",
    "text": "toward",
}
# The words in front of an excess form ("too strong", "so hard", "this gentle").
EXCESS_MARKERS = ("too", "so", "this", "that")
NEGATIONS = re.compile(r"\b(not|never|no|hardly|barely)\b|n't\b")
# Markers a frame may hold that are no slot of words.
MARKERS = ("still", "soft")
PLACEHOLDER = re.compile(r"\{([a-z_0-9]+)(?:\.([a-z]+))?\}")
CORPUS_COMPARISONS: tuple[Comparison | None, ...] = (None, "better", "worse", "same")


@dataclass(frozen=True)
class Intent:
    parameter: Parameter
    direction: Direction  # "none" exactly when parameter == "none"; "both" shares one direction
    intensity: Intensity  # "none" exactly when parameter == "none"

    def __post_init__(self) -> None:
        if (self.parameter, self.direction, self.intensity) not in INTENTS:
            raise ValueError(
                f"no such intent: {self.parameter}/{self.direction}/{self.intensity}; "
                "direction and intensity are 'none' exactly when parameter is 'none'"
            )

    def to_dict(self) -> dict[str, str]:
        return {"parameter": self.parameter, "direction": self.direction, "intensity": self.intensity}


@dataclass(frozen=True)
class StyleRates:
    """Per-utterance probabilities, each in [0, 1] (`load_style` reads them from `user.speech`)."""

    p_filler: float = 0.25  # "um", "uh", "hmm", "okay so"
    p_hedge: float = 0.2  # "I think", "maybe", "kind of"
    p_disfluency: float = 0.1  # a repeated word or restart: "it's, it's too early"
    p_negation: float = 0.25  # "it's not strong enough", "it doesn't come late enough"
    p_comparison: float = 0.3  # when a Comparison is given: "better than before, but ..."
    p_task_mention: float = 0.2  # "on the stairs", "going up this ramp"
    p_number: float = 0.08  # "like five percent more", "a tenth of a second later"

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if isinstance(value, bool) or not isinstance(value, int | float) or not 0.0 <= value <= 1.0:
                raise ValueError(f"StyleRates.{name} = {value!r}: a probability in [0, 1]")


DEFAULT_STYLE = StyleRates()
STYLE_KEYS: tuple[str, ...] = tuple(f.name for f in fields(StyleRates))  # the keys `load_style` reads


def load_style(values: Mapping[str, float]) -> StyleRates:
    """The style rates from `user.speech`: pass only `STYLE_KEYS` (absent ones keep their defaults);
    any other key is refused by name, as is a value that is no finite number in [0, 1]."""
    for key in values:
        if key not in STYLE_KEYS:
            raise ConfigError(
                f"`user.speech.{key}` is not a speech style rate; the rates are: {', '.join(STYLE_KEYS)}."
            )
    return StyleRates(**{key: check_number(f"user.speech.{key}", value, 0.0, 1.0) for key, value in values.items()})


# -- the lexicon --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Entry:
    """One lexicon entry of a slot: its forms and attributes as the YAML writes them."""

    id: str
    split: Split
    slot: str
    fields: Mapping[str, Any]

    def form(self, name: str) -> str | None:
        value = self.fields.get(name)
        return None if value is None else str(value)


@dataclass(frozen=True)
class Slot:
    """A set of interchangeable entries; a polar one (`pole`) means a direction of `parameter`."""

    name: str
    entries: tuple[Entry, ...]
    parameter: str | None = None
    pole: Direction | None = None
    key: bool = False  # a key word: its synonyms are what the splits keep apart


@dataclass(frozen=True)
class Frame:
    """A sentence template for one (parameter, direction) cell."""

    id: str
    split: Split
    parameter: Parameter
    direction: Direction
    text: str
    mood: Mood = "statement"
    negated: bool = False

    @property
    def placeholders(self) -> tuple[tuple[str, str | None], ...]:
        return tuple((m.group(1), m.group(2)) for m in PLACEHOLDER.finditer(self.text))


@dataclass(frozen=True)
class Lexicon:
    frames: tuple[Frame, ...]
    slots: Mapping[str, Slot]

    def restricted(self, split: Literal["all", "dev", "heldout"]) -> Lexicon:
        if split == "all":
            return self
        slots = {
            n: Slot(n, tuple(e for e in s.entries if e.split == split), s.parameter, s.pole, s.key)
            for n, s in self.slots.items()
        }
        return Lexicon(tuple(f for f in self.frames if f.split == split), slots)

    def entries(self) -> dict[str, Split]:
        """Every entry id (frames and words) → its split."""
        out: dict[str, Split] = {f.id: f.split for f in self.frames}
        out.update({e.id: e.split for s in self.slots.values() for e in s.entries})
        return out


def parse_lexicon(data: Mapping[str, Any]) -> Lexicon:
    """The lexicon of a mapping shaped like lexicon.yaml, checked (`check_lexicon`)."""
    try:
        lexicon = _build_lexicon(data)
    except (KeyError, TypeError, AttributeError) as exc:
        raise ValueError(f"the speech lexicon is not shaped like lexicon.yaml: {type(exc).__name__} {exc}") from None
    check_lexicon(lexicon)
    return lexicon


def _build_lexicon(data: Mapping[str, Any]) -> Lexicon:
    slots = {
        name: Slot(
            name,
            tuple(_entry(name, e) for e in spec["entries"]),
            spec.get("parameter"),
            spec.get("pole"),
            bool(spec.get("key", False)),
        )
        for name, spec in data["slots"].items()
    }
    frames = tuple(
        Frame(
            id=str(f["id"]),
            split=f["split"],
            parameter=parameter,
            direction=direction,
            text=str(f["text"]),
            mood=f.get("mood", "statement"),
            negated=bool(f.get("neg", False)),
        )
        for parameter, by_direction in data["frames"].items()
        for direction, items in by_direction.items()
        for f in items
    )
    return Lexicon(frames, slots)


def _entry(slot: str, raw: Mapping[str, Any]) -> Entry:
    rest = {k: v for k, v in raw.items() if k not in ("id", "split")}
    return Entry(str(raw["id"]), raw["split"], slot, rest)


@functools.cache
def packaged_lexicon() -> Lexicon:
    text = resources.files("exorun.sim").joinpath("lexicon.yaml").read_text(encoding="utf-8")
    # libyaml's safe loader where PyYAML has it: the same data, parsed in a tenth of the pure-Python
    # loader's 0.1 s, which every session (and every sweep worker's first job) paid.
    return parse_lexicon(yaml.load(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader)))


def implied_directions(frame: Frame, slots: Mapping[str, Slot]) -> dict[str, set[Direction]]:
    """What the frame's polar words say, by parameter: "too weak" → scale increase."""
    out: dict[str, set[Direction]] = {}
    for name, form in frame.placeholders:
        slot = slots.get(name)
        if slot is None or slot.pole is None or slot.parameter is None:
            continue
        sense = FORM_SENSE.get(_form_name(form))
        if sense is None:  # a form no polar word has: `check_lexicon` names it
            continue
        out.setdefault(slot.parameter, set()).add(slot.pole if sense == "toward" else OPPOSITE[slot.pole])
    return out


def check_lexicon(lexicon: Lexicon) -> None:
    """Refuse a lexicon that could mislabel an utterance or leave a split unable to say a cell."""
    problems = [*_id_problems(lexicon), *_frame_problems(lexicon), *_coverage_problems(lexicon)]
    if problems:
        raise ValueError("the speech lexicon is inconsistent:\n  " + "\n  ".join(problems))


def _id_problems(lexicon: Lexicon) -> list[str]:
    ids = [f.id for f in lexicon.frames] + [e.id for s in lexicon.slots.values() for e in s.entries]
    splits = [f.split for f in lexicon.frames] + [e.split for s in lexicon.slots.values() for e in s.entries]
    problems = [f"id {i} is used twice" for i in sorted({i for i in ids if ids.count(i) > 1})]
    problems += [
        f"{i}: split {s!r} is neither dev nor heldout" for i, s in zip(ids, splits, strict=True) if s not in SPLITS
    ]
    return problems


def _frame_problems(lexicon: Lexicon) -> list[str]:
    problems: list[str] = []
    for frame in lexicon.frames:
        if (frame.parameter, frame.direction) not in {(p, d) for p, d, _ in INTENTS}:
            problems.append(f"{frame.id}: no such cell {frame.parameter}/{frame.direction}")
            continue
        if frame.mood not in MOODS:
            problems.append(f"{frame.id}: mood {frame.mood!r} is none of {MOODS}")
        problems += [f"{frame.id}: {p}" for p in _placeholder_problems(frame, lexicon.slots)]
        problems += [f"{frame.id}: {p}" for p in _meaning_problems(frame, lexicon.slots)]
    return problems


def _placeholder_problems(frame: Frame, slots: Mapping[str, Slot]) -> Iterable[str]:
    """Each placeholder must name a slot (or marker) that the frame's own split can fill."""
    for name, form in frame.placeholders:
        if name in MARKERS:
            continue
        slot = slots.get(name)
        if slot is None or name in ("number", "amount", "num_dir"):
            yield f"{{{name}}} is no slot a frame may use"
            continue
        wanted = _form_name(form)
        if not any(e.split == frame.split and e.form(wanted) for e in slot.entries):
            yield f"no {frame.split} entry of {name} has the form {wanted!r}"


def _meaning_problems(frame: Frame, slots: Mapping[str, Slot]) -> Iterable[str]:
    """Polar words must say the frame's label, in a construction that reads the way FORM_SENSE says."""
    implied = implied_directions(frame, slots)
    if frame.parameter == "none":
        if implied or any(n in ("deg", "deg_enough") for n, _ in frame.placeholders):
            yield "a vague request may hold no polar word and no intensity"
        return
    allowed = ("scale", "delay") if frame.parameter == "both" else (frame.parameter,)
    for parameter, directions in implied.items():
        if parameter not in allowed or directions != {frame.direction}:
            yield f"its words say {parameter} {sorted(directions)}, its label {frame.parameter} {frame.direction}"
    for name, form in frame.placeholders:
        if slots.get(name) is None or slots[name].pole is None:
            continue
        if form == "too" and not re.search(rf"\b({'|'.join(EXCESS_MARKERS)}) \{{{name}\.too\}}", frame.text):
            yield f"{{{name}.too}} must follow one of {EXCESS_MARKERS}"
        if form == "enough" and not (frame.negated and f"{{{name}.enough}} enough" in frame.text):
            yield f"{{{name}.enough}} must read 'not ... X enough' in a negated frame"
    if frame.negated and not NEGATIONS.search(PLACEHOLDER.sub("", frame.text)):
        yield "a negated frame must say a negation"


def _form_name(form: str | None) -> str:
    return form or "text"


def _coverage_problems(lexicon: Lexicon) -> Iterable[str]:
    """Each split can say every cell plainly and through a negation, with every style feature."""
    for split in SPLITS:
        frames = [f for f in lexicon.frames if f.split == split]
        for parameter, direction in dict.fromkeys((p, d) for p, d, _ in INTENTS):
            cell = [f for f in frames if (f.parameter, f.direction) == (parameter, direction)]
            for negated in (False, True):
                if not any(f.negated == negated for f in cell):
                    yield f"{split}: no {'negated' if negated else 'plain'} frame for {parameter}/{direction}"
        yield from _slot_coverage(lexicon.slots, split)


def _slot_coverage(slots: Mapping[str, Slot], split: Split) -> Iterable[str]:
    def have(slot: str, **attrs: Any) -> bool:
        return any(
            e.split == split and all(e.fields.get(k) == v for k, v in attrs.items()) for e in slots[slot].entries
        )

    needs: list[tuple[str, dict[str, Any]]] = [("filler", {}), ("disfluency", {}), ("number", {})]
    needs += [("hedge", {"position": p}) for p in ("prefix", "inner", "suffix")]
    needs += [("comparison", {"comparison": c, "position": "prefix"}) for c in COMPARISONS]
    needs += [("task", {"task": t}) for t in TASKS]
    needs += [("deg", {"intensity": i}) for i in ("small", "medium", "large")]
    needs += [
        ("amount", {"parameter": p, "intensity": i}) for p in ("scale", "delay") for i in ("small", "medium", "large")
    ]
    needs += [
        ("num_dir", {"parameter": p, "direction": d}) for p in ("scale", "delay") for d in ("increase", "decrease")
    ]
    for slot, attrs in needs:
        if slot not in slots:
            yield f"the lexicon has no slot {slot!r}"
        elif not have(slot, **attrs):
            yield f"{split}: no {slot} entry with {attrs}"
    for amount in slots["amount"].entries if "amount" in slots else ():
        band = AMOUNT_BANDS[amount.fields["parameter"]][amount.fields["intensity"]]
        if not band[0] <= float(amount.fields["low"]) <= float(amount.fields["high"]) <= band[1]:
            yield f"{amount.id}: {amount.fields['low']}..{amount.fields['high']} is outside the {band} of its intensity"


# -- composing an utterance ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Composed:
    """One utterance, the ids of every entry it was built from, and the style features it shows."""

    text: str
    intent: Intent
    ids: tuple[str, ...]
    features: frozenset[str]


@dataclass
class _Draft:
    """What one utterance has used so far (an entry per slot, so "a bit too weak and a bit too early")."""

    rng: np.random.Generator
    ids: list[str]
    features: set[str]
    chosen: dict[str, Entry | None]

    def pick(self, entries: Iterable[Entry], label: str | None = None) -> Entry:
        pool = list(entries)
        entry = pool[int(self.rng.integers(len(pool)))]
        self.ids.append(entry.id)
        if label:
            self.features.add(label)
        return entry


@dataclass(frozen=True)
class _Plan:
    """The style decisions of one utterance, drawn first and always all of them, in one fixed
    order, so the rng state alone decides the text."""

    compare: bool
    still: bool  # after a "better" or "same" comparison: "better than before, but it's still too weak"
    task: bool
    task_first: bool
    number: bool
    number_alone: bool
    negate: bool
    hedge: bool
    disfluent: bool
    filler: bool

    @classmethod
    def draw(
        cls,
        intent: Intent,
        style: StyleRates,
        task: str | None,
        comparison: Comparison | None,
        rng: np.random.Generator,
    ) -> _Plan:
        u = rng.random(9)
        compare = comparison is not None and u[0] < style.p_comparison
        number = intent.parameter in ("scale", "delay") and u[4] < style.p_number
        return cls(
            compare=compare,
            still=compare and comparison in ("better", "same"),
            task=task is not None and u[1] < style.p_task_mention,
            task_first=u[2] < 0.5,
            number=number,
            number_alone=number and u[3] < P_NUMBER_ALONE,
            negate=u[5] < style.p_negation,
            hedge=u[6] < style.p_hedge,
            disfluent=u[7] < style.p_disfluency,
            filler=u[8] < style.p_filler,
        )


class Grammar:
    """Speaks intents in the words of one split of the lexicon ("all": any entry)."""

    def __init__(
        self, lexicon: Mapping[str, Any] | None = None, split: Literal["all", "dev", "heldout"] = "all"
    ) -> None:
        if split not in ("all", *SPLITS):
            raise ValueError(f"split {split!r}: choose all, dev or heldout")
        full = packaged_lexicon() if lexicon is None else parse_lexicon(lexicon)
        self.split = split
        self.lexicon = full.restricted(split)
        self._cells: dict[tuple[str, str, bool], tuple[Frame, ...]] = {}
        for frame in self.lexicon.frames:
            key = (frame.parameter, frame.direction, frame.negated)
            self._cells[key] = (*self._cells.get(key, ()), frame)

    def frames(self) -> tuple[Frame, ...]:
        """The sentence frames this grammar may use."""
        return self.lexicon.frames

    def entries(self) -> dict[str, Split]:
        """Every entry id this grammar may use (frames and words) → its split."""
        return self.lexicon.entries()

    def say(
        self,
        intent: Intent,
        rng: np.random.Generator,
        *,
        style: StyleRates = DEFAULT_STYLE,
        task: str | None = None,
        comparison: Comparison | None = None,
    ) -> str:
        """One transcript of `intent`, never empty; the same rng state gives the same text."""
        return self.compose(intent, rng, style=style, task=task, comparison=comparison).text

    def compose(
        self,
        intent: Intent,
        rng: np.random.Generator,
        *,
        style: StyleRates = DEFAULT_STYLE,
        task: str | None = None,
        comparison: Comparison | None = None,
    ) -> Composed:
        """`say`, with the ids of the entries used and the style features shown."""
        if task is not None and task not in TASKS:
            raise ValueError(f"task {task!r} is none of {TASKS}")
        if comparison is not None and comparison not in COMPARISONS:
            raise ValueError(f"comparison {comparison!r} is none of {COMPARISONS}")
        d = _Draft(rng, [], set(), {})
        plan = _Plan.draw(intent, style, task, comparison, rng)
        number = d.pick(self._slot("number").entries) if plan.number else None
        frame = None if plan.number_alone else self._frame(intent, plan.negate, d)
        mood = frame.mood if frame is not None else cast(Mood, number.fields["mood"] if number else "statement")
        hedge = self._hedge(mood, frame is not None and "{soft}" in frame.text, d) if plan.hedge else None
        if frame is not None:
            core = self._render(frame.text, intent, d, still=plan.still, hedge=hedge)
        else:
            core = self._number(number, intent, d)
        if plan.disfluent:
            core = self._disfluent(core, d)
        place = d.pick(e for e in self._slot("task").entries if e.fields["task"] == task) if plan.task else None
        if place is not None and not plan.task_first:
            core = _before_question(core, " " + str(place.form("text")))
        if number is not None and frame is not None:
            core += (" " if core.endswith("?") else ", ") + self._number(number, intent, d)
        compared = self._comparison(comparison, d) if plan.compare and comparison else None
        head = [
            self._filler(d) if plan.filler else "",
            _text_at(compared, "prefix"),
            f"{place.form('text')}," if place is not None and plan.task_first else "",
            _text_at(hedge, "prefix"),
        ]
        tail = _text_at(compared, "suffix") + _text_at(hedge, "suffix")
        if place is not None:
            d.features.add("task")
        text = _tidy(" ".join([*head, _before_question(core, tail)]))
        return Composed(text, intent, tuple(dict.fromkeys(d.ids)), frozenset(d.features))

    # -- the parts ------------------------------------------------------------------------------------

    def _slot(self, name: str) -> Slot:
        return self.lexicon.slots[name]

    def _frame(self, intent: Intent, negate: bool, d: _Draft) -> Frame:
        negated = self._cells.get((intent.parameter, intent.direction, True), ())
        plain = self._cells.get((intent.parameter, intent.direction, False), ())
        pool = negated if (negate and negated) or not plain else plain
        if not pool:
            raise ValueError(f"the {self.split} lexicon has no frame for {intent.parameter}/{intent.direction}")
        frame = pool[int(d.rng.integers(len(pool)))]
        d.ids.append(frame.id)
        if frame.negated:
            d.features.add("negation")
        return frame

    def _hedge(self, mood: Mood, has_inner: bool, d: _Draft) -> Entry | None:
        fits = [
            e
            for e in self._slot("hedge").entries
            if (e.fields["position"] == "inner" and has_inner)
            or (e.fields["position"] != "inner" and mood in e.fields.get("moods", ()))
        ]
        return d.pick(fits, "hedge") if fits else None

    def _render(self, template: str, intent: Intent, d: _Draft, *, still: bool, hedge: Entry | None) -> str:
        needed: dict[str, set[str]] = {}
        for m in PLACEHOLDER.finditer(template):
            needed.setdefault(m.group(1), set()).add(_form_name(m.group(2)))

        def fill(m: re.Match[str]) -> str:
            name, form = m.group(1), _form_name(m.group(2))
            if name == "still":
                return "still" if still else ""
            if name == "soft":
                return str(hedge.form("text")) if hedge is not None and hedge.fields["position"] == "inner" else ""
            entry = self._word(name, needed[name], intent, d)
            return "" if entry is None else str(entry.form(form) or "")

        return PLACEHOLDER.sub(fill, template)

    def _word(self, name: str, forms: set[str], intent: Intent, d: _Draft) -> Entry | None:
        """One entry per slot per utterance; a degree slot only sometimes, and by intensity."""
        if name in d.chosen:
            return d.chosen[name]
        entries = [e for e in self._slot(name).entries if all(e.form(f) for f in forms)]
        if name in ("deg", "deg_enough"):
            says = d.rng.random() < P_SAY_INTENSITY[intent.intensity]
            entries = [e for e in entries if e.fields["intensity"] == intent.intensity] if says else []
        d.chosen[name] = d.pick(entries, "degree" if name.startswith("deg") else None) if entries else None
        return d.chosen[name]

    def _number(self, number: Entry | None, intent: Intent, d: _Draft) -> str:
        template = "" if number is None else str(number.form("text"))
        amount = d.pick(
            e
            for e in self._slot("amount").entries
            if (e.fields["parameter"], e.fields["intensity"]) == (intent.parameter, intent.intensity)
        )
        way = d.pick(
            e
            for e in self._slot("num_dir").entries
            if (e.fields["parameter"], e.fields["direction"]) == (intent.parameter, intent.direction)
        )
        d.features.add("number")
        return template.replace("{amount}", str(amount.form("text"))).replace("{num_dir}", str(way.form("text")))

    def _disfluent(self, core: str, d: _Draft) -> str:
        """A repeated first word ("it's, it's too early") or a restart ("it's too— it's too early")."""
        pattern = str(d.pick(self._slot("disfluency").entries, "disfluency").fields["pattern"])
        words = core.split(" ")
        first, first_two = words[0].rstrip(",?"), " ".join(words[:2]).rstrip(",?")
        if "{all}" in pattern:
            return pattern.format(w=first, w2=first_two, all=core)
        return " ".join([pattern.format(w=first, w2=first_two), *words[1:]])

    def _comparison(self, comparison: Comparison, d: _Draft) -> Entry:
        pool = [e for e in self._slot("comparison").entries if e.fields["comparison"] == comparison]
        d.features.add(f"comparison:{comparison}")
        return d.pick(pool, "comparison")

    def _filler(self, d: _Draft) -> str:
        return str(d.pick(self._slot("filler").entries, "filler").form("text"))


def _text_at(entry: Entry | None, position: str) -> str:
    """The entry's words if it goes at `position`; a suffix keeps its own lead (", I think", " — ...")."""
    if entry is None or entry.fields.get("position") != position:
        return ""
    text = str(entry.form("text"))
    return text if position != "suffix" or text.startswith(",") else " " + text


def _before_question(text: str, addition: str) -> str:
    """`addition` at the end of `text`, before its question mark if it asks."""
    if not addition:
        return text
    if text.endswith("?"):
        return text[:-1] + addition + "?"
    return text + addition


def _tidy(text: str) -> str:
    text = re.sub(r"\s+", " ", text).strip()
    text = re.sub(r"\s+([,?.!])", r"\1", text)
    return re.sub(r",(\s*,)+", ",", text)


# -- corpora ---------------------------------------------------------------------------------------------


def balanced_intents(n: int, rng: np.random.Generator) -> list[Intent]:
    """n intents, each parameter a quarter of them, every (direction, intensity) of a parameter
    equally often, in a shuffled order (uniform over parameters so that each has enough to measure)."""
    by_parameter = {p: [Intent(*c) for c in INTENTS if c[0] == p] for p in PARAMETERS}
    ordered = [by_parameter[PARAMETERS[i % 4]][(i // 4) % len(by_parameter[PARAMETERS[i % 4]])] for i in range(n)]
    return [ordered[int(i)] for i in rng.permutation(n)]


def composed_corpus(
    split: Literal["dev", "heldout"], n: int, seed: int, style: StyleRates = DEFAULT_STYLE
) -> list[Composed]:
    """`corpus`, keeping the ids and features of each utterance."""
    if split not in SPLITS:
        raise ValueError(f"a corpus is of the dev or the heldout split, not {split!r}")
    if n < 0:
        raise ValueError(f"n = {n}: a corpus size is >= 0")
    grammar = Grammar(split=split)
    rng = np.random.default_rng(seed)
    out = []
    for intent in balanced_intents(n, rng):
        task = TASKS[int(rng.integers(len(TASKS)))]
        comparison = CORPUS_COMPARISONS[int(rng.integers(len(CORPUS_COMPARISONS)))]
        out.append(grammar.compose(intent, rng, style=style, task=task, comparison=comparison))
    return out


def corpus(
    split: Literal["dev", "heldout"], n: int, seed: int, style: StyleRates = DEFAULT_STYLE
) -> list[tuple[str, Intent]]:
    """A reproducible labelled corpus: n utterances with intents drawn over every (parameter,
    direction, intensity) combination (`balanced_intents`), random tasks (the five task names)
    and comparisons (none in about a quarter: a task's first setting has nothing before it). The heldout split is for
    measuring an interpreter only, never for developing or tuning one."""
    return [(c.text, c.intent) for c in composed_corpus(split, n, seed, style)]
