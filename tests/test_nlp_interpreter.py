"""`model=nlp`: the offline language interpreter (docs/interpreter.md). Fast tier: the interpreter
is loaded once for the module (about a second), every case then takes well under a millisecond."""

from __future__ import annotations

import math
import time

import pytest

from exorun.app.factory import build_interpreter
from exorun.errors import ConfigError
from exorun.interpret.base import CLARIFY_KINDS, Exemplar, InterpreterInput
from exorun.interpret.nlp.interpreter import NlpInterpreter
from exorun.interpret.nlp.numbers import amounts
from exorun.interpret.nlp.settings import NlpSettings
from exorun.interpret.nlp.text import normalise
from exorun.interpret.rules import RulesInterpreter
from exorun.interpret.schema import Interpretation, schema_errors
from exorun.sim.render import render_scene
from exorun.sim.speech import composed_corpus
from exorun.types import Params

CURRENT = Params(15.0, 0.15)
# Measured on the dev split (n=1000, seed=0): 100.0 % parameter+direction; the floor leaves room
# for lexicon changes, not for a regression of the kind the rules baseline shows (56.7 %).
DEV_FLOOR = 0.95


@pytest.fixture(scope="module")
def nlp() -> NlpInterpreter:
    return NlpInterpreter()


def intent(nlp: NlpInterpreter, text: str) -> tuple[str, str]:
    r = nlp.read(text)
    return r.parameters, r.direction


def ask(nlp: NlpInterpreter, text: str, **kw):
    return nlp.interpret(InterpreterInput(text, kw.pop("pitch", 0.0), kw.pop("frame", None), CURRENT, **kw))


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("it's not strong enough", ("scale", "increase")),
        ("it's not too strong any more, but it comes too soon", ("delay", "increase")),
        ("can you not push so hard?", ("scale", "decrease")),
        ("it doesn't come late enough", ("delay", "increase")),
        ("don't start it so soon", ("delay", "increase")),
        ("nothing is helping me", ("scale", "increase")),
        ("it's neither too strong nor too weak", ("none", "none")),
    ],
)
def test_negation_and_its_scope(nlp, text, expected):
    assert intent(nlp, text) == expected


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("turn it up", ("scale", "increase")),
        ("could you dial it down a touch", ("scale", "decrease")),
        ("back off a little", ("scale", "decrease")),
        ("ease up on the assistance", ("scale", "decrease")),
        ("push it back a bit", ("delay", "increase")),
        ("bring the timing forward", ("delay", "decrease")),
        ("hold off a moment before it helps", ("delay", "increase")),
        ("bring the strength down", ("scale", "decrease")),
        ("going up the ramp it feels fine", ("none", "none")),  # a task, not a particle
    ],
)
def test_phrasal_verbs(nlp, text, expected):
    assert intent(nlp, text) == expected


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("better, but still weak", ("scale", "increase")),
        ("that was worse, go back to less", ("scale", "decrease")),
        ("it's even earlier now, go back later", ("delay", "increase")),
        ("I preferred the gentler one from before", ("scale", "decrease")),
    ],
)
def test_comparatives_against_the_previous_setting(nlp, text, expected):
    assert intent(nlp, text) == expected


def test_intensity_sets_the_step(nlp):
    assert nlp.read("a touch stronger").size == 0
    assert nlp.read("stronger").size == 1
    assert nlp.read("way too weak").size == 2
    small = ask(nlp, "a touch stronger", ask_values=True).interpretation
    large = ask(nlp, "way too weak", ask_values=True).interpretation
    assert CURRENT.scale_pct < small.scale_pct < large.scale_pct


@pytest.mark.parametrize(
    ("text", "parameter", "value"),
    [
        ("five percent more", "scale", 5.0),
        ("20 ms later", "delay", 0.02),
        ("twenty five milliseconds earlier", "delay", 0.025),
        ("a tenth of a second later", "delay", 0.1),
        ("reduce it by 8%", "scale", 8.0),
    ],
)
def test_numbers(text, parameter, value):
    (got,) = amounts(text)
    assert got.parameter == parameter and math.isclose(got.value, value)


def test_numbers_become_the_step_and_name_the_parameter(nlp):
    out = ask(nlp, "add twenty milliseconds", ask_values=True).interpretation
    assert (out.parameters_to_change, out.direction) == ("delay", "increase")
    assert math.isclose(out.delay_s, 0.17) and out.scale_pct == CURRENT.scale_pct
    out = ask(nlp, "five percent less", ask_values=True).interpretation
    assert math.isclose(out.scale_pct, 10.0)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("stronger and later please", ("both", "increase")),
        ("it's too strong and it lags", ("both", "decrease")),
        ("increase the scale and the delay", ("both", "increase")),
        ("turn both down a touch", ("both", "decrease")),
        ("stronger but earlier", ("both", "none")),  # one direction field: cannot be said
    ],
)
def test_both_parameters_in_one_sentence(nlp, text, expected):
    assert intent(nlp, text) == expected


@pytest.mark.parametrize(
    "text", ["it feels weird", "sometimes it's early, sometimes it's late", "what's for lunch", "", "   ", "um uh"]
)
def test_none_rather_than_a_guess(nlp, text):
    assert intent(nlp, text) == ("none", "none")


def test_confidence_is_lower_for_vague_than_for_clear_requests(nlp):
    clear = nlp.read("it's way too strong, make it weaker").confidence
    plain = nlp.read("weaker").confidence
    hedged = nlp.read("maybe it's a bit weak, I guess").confidence
    vague = nlp.read("it feels off").confidence
    assert clear > plain > hedged > vague
    assert all(0.0 <= c <= 1.0 for c in (clear, plain, hedged, vague))


@pytest.mark.parametrize(
    ("text", "kind"),
    [
        ("the timing feels odd", "direction"),  # timing named, which way unclear
        ("sometimes it's early, sometimes it's late", "direction"),
        ("stronger but earlier", "parameter"),  # which to change now: its answer names one, and its way
        ("either the strength or the timing, it needs to go up", "parameter"),
        ("it feels weird", "parameter"),  # something should change: asking which part gets an answer
        ("what's for lunch", "repeat"),
        ("that's perfect", None),  # content: nothing to ask
        ("keep it like that", None),
        ("it's too weak", None),  # clear: nothing to ask
    ],
)
def test_clarify_kinds(nlp, text, kind):
    out = ask(nlp, text)
    assert out.clarify == kind
    assert out.clarify is None or out.clarify in CLARIFY_KINDS


def test_output_is_schema_valid_with_context_as_rules(nlp):
    frame = render_scene("stair_ascent", "outdoor", seed=1, label="x")
    for text in ("it's too weak and I'm exhausted", "that's perfect", "", "stronger but earlier"):
        for pitch in (-6.0, 0.0, 7.0):
            request = InterpreterInput(text, pitch, frame, CURRENT, ask_values=True)
            got, base = nlp.interpret(request), RulesInterpreter().interpret(request)
            assert isinstance(got.interpretation, Interpretation)
            assert schema_errors(got.interpretation.to_dict()) == []
            ctx = ("locomotion_task", "terrain_grade", "exertion_demand", "environment")
            assert [getattr(got.interpretation, k) for k in ctx] == [getattr(base.interpretation, k) for k in ctx]
            assert 0.0 <= got.confidence <= 1.0


def test_exemplar_anchoring_as_rules(nlp):
    ex = Exemplar("level_ground_walking", "stronger", base_interp(), Params(25.0, 0.2), 7)
    out = nlp.interpret(InterpreterInput("stronger", 0.0, None, CURRENT, ask_values=True, exemplar=ex))
    assert out.interpretation.scale_pct == 25.0  # F2's anchor lies on the requested side


def base_interp() -> Interpretation:
    return Interpretation("scale", "increase", "level_ground_walking", "none", "low", "indoor")


def test_malformed_input(nlp):
    # Upstream refuses a non-finite pitch; here it gives an unknown task, never a crash.
    out = ask(nlp, "too weak", pitch=float("nan"))
    assert out.interpretation.locomotion_task == "unknown"
    assert (out.interpretation.parameters_to_change, out.interpretation.direction) == ("scale", "increase")
    assert ask(nlp, "\x00\u202e!!??").clarify == "repeat"
    assert intent(nlp, "TOO STRONG!!!") == ("scale", "decrease")
    assert intent(nlp, "its to strong") == ("scale", "decrease")  # casual spelling


# What a small speech recogniser writes for the words meant (homophones, near-misses, split and merged
# words): written for these tests from general knowledge of such errors, not copied from any transcript.
@pytest.mark.parametrize(
    ("heard", "expected"),
    [
        ("it's way to week today", ("scale", "increase")),  # too weak
        ("the assist feels two week", ("scale", "increase")),
        ("a little less a cyst, please", ("scale", "decrease")),  # assist
        ("Let's assistance, please.", ("scale", "decrease")),  # less assistance
        ("Let us strength a bit.", ("scale", "decrease")),
        ("less assist and please", ("scale", "decrease")),  # assistance, split
        ("Last boost, please.", ("scale", "decrease")),
        ("not enough moves", ("scale", "increase")),  # boost
        ("less tork please", ("scale", "decrease")),
        ("make it wicker", ("scale", "decrease")),  # weaker
        ("it's knot strong enough", ("scale", "increase")),
        ("it feels too win", ("scale", "increase")),  # wimpy
        ("it comes on to lay", ("delay", "decrease")),  # too late
        ("it's a bit to fest", ("delay", "increase")),  # too fast
        ("weight for me", ("delay", "increase")),  # wait
        ("it kicks into early", ("delay", "increase")),  # in too, merged
    ],
)
def test_speech_recognition_errors_are_repaired(nlp, heard, expected):
    assert intent(nlp, heard) == expected


@pytest.mark.parametrize(
    "text",
    [
        "a week ago it felt fine",
        "the last push was better",
        "let's push it back a bit",
        "i lost weight",
        "let me lay it down",
        "the latter was better",
    ],
)
def test_a_word_that_makes_sense_where_it_is_heard_is_kept(text):
    assert normalise(text) == text


def test_deterministic(nlp):
    texts = [u.text for u in composed_corpus("dev", 50, 3)]
    first = [nlp.read(t) for t in texts]
    again = NlpInterpreter()  # a second session's interpreter reads the same
    assert [again.read(t) for t in texts] == first


def test_dev_split_accuracy_floor(nlp):
    corpus = composed_corpus("dev", 400, 0)
    hits = sum(intent(nlp, u.text) == (u.intent.parameter, u.intent.direction) for u in corpus)
    assert hits / len(corpus) >= DEV_FLOOR


def test_latency_is_milliseconds(nlp):
    texts = [u.text for u in composed_corpus("dev", 200, 1)]
    times = []
    for t in texts:
        t0 = time.perf_counter()
        ask(nlp, t)
        times.append(time.perf_counter() - t0)
    assert sorted(times)[len(times) // 2] < 0.030


def test_config_group_builds_it(make_cfg):
    cfg = make_cfg("model=nlp")
    interpreter = build_interpreter(cfg)
    assert isinstance(interpreter, NlpInterpreter) and interpreter.name == "nlp"
    assert interpreter.min_confidence == cfg.model.min_confidence


def test_settings_refuse_bad_keys():
    good = {
        "slope_deg": 2.5,
        "gentle_deg": 2.5,
        "moderate_deg": 5.0,
        "steep_deg": 8.0,
        "wordnet": True,
        "embedding": False,
        "embedding_gate": 0.7,
    }
    with pytest.raises(ConfigError, match="min_confidence"):
        NlpSettings.load({**good, "min_confidence": 1.5})
    with pytest.raises(ConfigError, match="wordnet"):
        NlpSettings.load({**good, "min_confidence": 0.4, "wordnet": "yes"})
    with pytest.raises(ConfigError, match="not a setting"):
        NlpSettings.load({**good, "min_confidence": 0.4, "temperature": 0.0})
    with pytest.raises(ConfigError, match="embedding_gate"):
        NlpSettings.load({**good, "min_confidence": 0.4, "embedding_gate": -0.1})


def test_a_run_recorded_with_the_settings_old_target_still_resumes():
    from exorun.app.config import compose_config, settings

    cfg = compose_config(["model=nlp", "model._target_=exorun.interpret.nlp.interpreter.NlpSettings"])
    assert isinstance(settings(cfg, "model"), NlpSettings)


def test_min_confidence_turns_unsure_readings_into_questions():
    strict = NlpInterpreter(min_confidence=0.99)
    r = strict.read("it's too weak")
    assert (r.parameters, r.direction, r.clarify) == ("none", "none", "direction")


def test_a_runaway_transcript_is_cut_and_read_in_milliseconds(nlp):

    t0 = time.perf_counter()
    out = nlp.interpret(InterpreterInput("more " * 20000, 0.0, None, Params(15.0, 0.15)))
    assert time.perf_counter() - t0 < 5.0  # uncut, this took about 26 s
    assert any("cut to its first" in n for n in out.notes)
    assert (out.interpretation.parameters_to_change, out.interpretation.direction) == ("scale", "increase")
