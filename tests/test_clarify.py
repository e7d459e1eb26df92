"""Asking back instead of guessing (docs/clarification.md): the pure decision, one step with a
scripted interpreter and participant, the record, the simulated participant's answers, resume."""

from __future__ import annotations

import dataclasses
import math
import zlib

import pytest

from exorun.errors import ConfigError
from exorun.interpret.base import InterpreterOutput
from exorun.interpret.clarify import ClarifySettings, asr_summary, combine, decide
from exorun.interpret.schema import Interpretation
from exorun.perception.asr import Utterance
from exorun.records.interaction import Clarification, Interaction
from exorun.records.jsonl import read_jsonl
from exorun.records.validate import check_oracle, check_record, validate_record
from exorun.session.ports import BaseParticipant
from exorun.types import Params

VOLATILE = ("timestamp", "session_id", "record_id", "latency_s")
ON = ClarifySettings(
    enabled=True,
    max_questions=2,
    min_confidence=0.4,
    min_avg_logprob=-1.0,
    max_no_speech_prob=0.6,
    max_compression_ratio=2.4,
    tts=False,
)


def _i(parameter: str = "scale", direction: str = "increase", **kw) -> Interpretation:
    fields = {
        "parameters_to_change": parameter,
        "direction": direction,
        "locomotion_task": "ramp_ascent",
        "terrain_grade": "gentle",
        "exertion_demand": "moderate",
        "environment": "outdoor",
    }
    return Interpretation(**(fields | kw))


def _out(parameter="scale", direction="increase", *, clarify=None, confidence=1.0, **kw) -> InterpreterOutput:
    return InterpreterOutput(_i(parameter, direction), 0.001, clarify=clarify, confidence=confidence, **kw)


# -- the pure decision ------------------------------------------------------------------------------
def test_a_clear_request_with_no_asr_evidence_asks_nothing():
    assert decide(_out(), {}, ON) is None
    assert decide(_out(), {"source": "text"}, ON) is None  # typed text: no measures at all


@pytest.mark.parametrize(
    ("meta", "trigger"),
    [
        ({"avg_logprob": -1.5}, "asr_avg_logprob"),
        ({"no_speech_prob": 0.7}, "asr_no_speech_prob"),
        ({"compression_ratio": 3.1}, "asr_compression_ratio"),
        ({"avg_logprob": -0.2, "no_speech_prob": 0.1, "compression_ratio": 2.6}, "asr_compression_ratio"),
    ],
)
def test_doubtful_words_are_asked_for_again(meta, trigger):
    q = decide(_out(), meta, ON)
    assert q is not None and (q.kind, q.trigger, q.text) == ("repeat", trigger, "Sorry, could you say that again?")


@pytest.mark.parametrize("bad", [None, "x", True, math.nan, math.inf])
def test_a_missing_or_unusable_asr_measure_is_no_evidence(bad):
    meta = {"avg_logprob": bad, "no_speech_prob": bad}
    assert decide(_out(), meta, ON) is None
    assert asr_summary({"avg_logprob": -0.3, "no_speech_prob": bad}) == {"avg_logprob": -0.3}


@pytest.mark.parametrize(
    ("out", "kind", "text"),
    [
        (_out("scale", "none", clarify="direction"), "direction", "Stronger or weaker?"),
        (_out("delay", "none", clarify="direction"), "direction", "Earlier or later in the step?"),
        (_out("none", "increase", clarify="parameter"), "parameter", "The strength of the push, or its timing?"),
        (_out("none", "none", clarify="repeat"), "repeat", "Sorry, could you say that again?"),
        (_out(clarify="no-such-kind"), "repeat", "Sorry, could you say that again?"),
    ],
)
def test_the_interpreters_own_doubt_is_asked(out, kind, text):
    q = decide(out, {}, ON)
    assert q is not None and (q.kind, q.text, q.trigger) == (kind, text, "interpreter")


def test_low_confidence_asks_about_what_is_missing():
    assert decide(_out("scale", "none", confidence=0.2), {}, ON).kind == "direction"
    assert decide(_out("none", "none", confidence=0.2), {}, ON).kind == "parameter"
    q = decide(_out(confidence=0.2), {}, ON)
    assert (q.kind, q.trigger) == ("repeat", "confidence")
    assert decide(_out(confidence=0.4), {}, ON) is None  # at the threshold: clear enough


def test_disabled_and_the_guards_fallback_ask_nothing():
    off = ClarifySettings.disabled()
    assert decide(_out(clarify="direction", confidence=0.0), {"avg_logprob": -5.0}, off) is None
    assert decide(_out(clarify="direction", no_change=True), {}, ON) is None


def test_an_answer_supplies_what_was_asked_and_keeps_the_rest():
    before = _out("scale", "none", clarify="direction", confidence=0.3)
    answer = InterpreterOutput(_i("none", "increase", locomotion_task="unknown"), 0.0, clarify="parameter")
    merged = combine("direction", before, answer)
    assert (merged.interpretation.parameters_to_change, merged.interpretation.direction) == ("scale", "increase")
    assert merged.interpretation.locomotion_task == "ramp_ascent"  # the request's context stays
    assert merged.clarify is None and decide(merged, {}, ON) is None  # the parameter was settled before
    # An answer naming its parameter wins; one naming neither leaves the direction still asked.
    named = combine("direction", before, _out("delay", "decrease"))
    assert (named.interpretation.parameters_to_change, named.interpretation.direction) == ("delay", "decrease")
    vague = combine("direction", before, _out("none", "none"))
    assert vague.clarify == "direction" and decide(vague, {}, ON).kind == "direction"
    # "repeat": the answer is the request.
    again = _out("delay", "increase")
    assert combine("repeat", _out("none", "none", clarify="repeat"), again) == again


# -- config -----------------------------------------------------------------------------------------
def test_the_config_section_is_validated_naming_the_key(make_cfg):
    from exorun.app.config import clarify_settings, validate

    cfg = make_cfg()
    assert clarify_settings(cfg) == ON  # the shipped defaults
    for override, key in [
        ("session.clarify.max_questions=0", "session.clarify.max_questions"),
        ("session.clarify.min_confidence=1.5", "session.clarify.min_confidence"),
        ("session.clarify.min_avg_logprob=nan", "session.clarify.min_avg_logprob"),
        ("session.clarify.max_no_speech_prob=-0.1", "session.clarify.max_no_speech_prob"),
        ("session.clarify.max_compression_ratio=inf", "session.clarify.max_compression_ratio"),
        ("session.clarify.enabled=maybe", "session.clarify.enabled"),
        ("+session.clarify.extra=1", "session.clarify.extra"),
    ]:
        with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
            validate(make_cfg(override))
    old = make_cfg("~session.clarify")  # a run from before the section: never asks, resumes as it ran
    validate(old)
    assert clarify_settings(old) == ClarifySettings.disabled()


def test_tts_for_questions_needs_espeak(make_cfg, monkeypatch):
    import exorun.app.config as config

    monkeypatch.setattr(config.shutil, "which", lambda name: None)
    with pytest.raises(ConfigError, match=r"session\.clarify\.tts"):
        config.validate(make_cfg("participant=human", "session.clarify.tts=true"))
    assert config.speak_questions(make_cfg("participant=human")) is False
    assert config.speak_questions(make_cfg("session.clarify.tts=true")) is False  # nobody at a console to hear it
    monkeypatch.setattr(config.shutil, "which", lambda name: "/usr/bin/espeak-ng")
    assert config.speak_questions(make_cfg("participant=human", "session.clarify.tts=true")) is True


# -- one step, scripted ---------------------------------------------------------------------------
class Interpreter:
    """Reads each transcript as the test scripts it."""

    name = "scripted"

    def __init__(self, replies: dict[str, InterpreterOutput]):
        self.replies, self.keys = replies, []

    def check(self):
        pass

    def interpret(self, request):
        self.keys.append(request.key)
        return self.replies[request.transcript]


class Asked(BaseParticipant):
    def __init__(self, says: str, answers: list[str], likert: int = 3):
        self.says, self.answers, self.likert = says, list(answers), likert
        self.questions, self.rated = [], []

    def begin_task(self, task, environment):
        pass

    def wants_episode(self, current, label):
        return True

    def utter(self, current, label):
        return Utterance(text=self.says)

    def clarify(self, question, current, label):
        self.questions.append((question, label))
        return Utterance(text=self.answers.pop(0))

    def rate(self, current, label):
        self.rated.append((current, label))
        return self.likert


class Policy:
    asks_values, loop, max_iterations = False, True, 10

    def __init__(self):
        self.proposed, self.learnt = [], []

    def exemplar(self, task):
        return None

    def propose(self, interpretation, current, label):
        from exorun.frameworks.base import Decision

        self.proposed.append(interpretation)
        step = 2.0 if interpretation.direction == "increase" else -2.0
        return Decision(Params(current.scale_pct + step, current.delay_s), {"arms": {}})

    def learn(self, record):
        self.learnt.append(record)

    def rebuild(self, history):
        pass


class Device:
    def __init__(self):
        self.applied = []

    def apply(self, params):
        self.applied.append(params)
        return params

    def walk(self, duration_s, label):
        pass


def _run(participant, replies, settings=ON):
    from exorun.session.step import IterationStep, Position, Stamp

    policy, device, interpreter = Policy(), Device(), Interpreter(replies)
    step = IterationStep(participant, interpreter, policy, device, trial_walk_s=1.0, clarify=settings)
    at = Position(1, "ramp_ascent", 1, 1, 2, Params(15.0, 0.15), 4.0, None)
    return step.run(at, Stamp("sid", "p1", "f3", 0)), policy, device, interpreter


def test_a_direction_question_is_answered_and_the_policy_steps_on_the_combined_request():
    replies = {"it's the push": _out("scale", "none", clarify="direction"), "more": _out("none", "increase")}
    participant = Asked("it's the push", ["more"])
    stepped, policy, device, interpreter = _run(participant, replies)
    assert participant.questions == [("Stronger or weaker?", "L1/T1/I2/Q1")]
    assert interpreter.keys == ["L1/T1/I2", "L1/T1/I2/Q1"]
    assert [(i.parameters_to_change, i.direction) for i in policy.proposed] == [("scale", "increase")]
    assert not stepped.no_change and device.applied == [Params(17.0, 0.15)]
    rec = stepped.interaction
    validate_record(rec)
    (c,) = rec.clarifications
    assert (c.kind, c.trigger, c.question, c.transcript, c.heard) == (
        "direction",
        "interpreter",
        "Stronger or weaker?",
        "more",
        True,
    )
    assert c.interpretation.parameters_to_change == "none" and c.confidence == 1.0  # the answer's own reading
    assert rec.interpretation.direction == "increase" and rec.transcript == "it's the push"
    assert "clarify" in rec.latency_s


def test_a_repeat_then_resolved():
    replies = {
        "mmf": _out("none", "none", clarify="repeat", confidence=0.1),
        "hm": _out("none", "none", clarify="repeat", confidence=0.1),
        "later please": _out("delay", "increase"),
    }
    participant = Asked("mmf", ["hm", "later please"])
    stepped, policy, _, _ = _run(participant, replies)
    assert [q for q, _ in participant.questions] == ["Sorry, could you say that again?"] * 2
    assert [c.kind for c in stepped.interaction.clarifications] == ["repeat", "repeat"]
    assert policy.proposed[0].parameters_to_change == "delay" and not stepped.no_change


def test_still_unclear_after_n_questions_takes_no_policy_step_and_the_episode_goes_on():
    replies = {"hmm": _out("scale", "none", clarify="direction"), "dunno": _out("none", "none")}
    participant = Asked("hmm", ["dunno", "", "never asked"])
    stepped, policy, device, _ = _run(participant, replies)
    assert len(participant.questions) == 2  # bounded at max_questions
    assert policy.proposed == [] and stepped.no_change  # the session skips `learn` on no_change
    assert device.applied == [Params(15.0, 0.15)] and participant.rated == [(Params(15.0, 0.15), "L1/T1/I2")]
    rec = stepped.interaction
    assert rec.decision == {"no_change": True, "clarify": "unresolved"} and rec.params_after == rec.params_before
    assert rec.episode_end is None and "still unclear" in stepped.notice
    second = rec.clarifications[1]
    assert (second.heard, second.interpretation, second.confidence) == (False, None, None)
    validate_record(rec)


def test_disabled_asks_nothing_and_the_record_is_as_before():
    replies = {"hmm": _out("scale", "none", clarify="direction")}
    participant = Asked("hmm", [])
    stepped, policy, _, _ = _run(participant, replies, ClarifySettings.disabled())
    assert participant.questions == [] and len(policy.proposed) == 1
    assert "clarifications" not in stepped.interaction.to_dict()
    assert set(stepped.interaction.latency_s) == {"speech", "asr", "interpreter", "policy"}


def test_a_participant_that_cannot_be_asked_leaves_the_request_unclear():
    class Mute(Asked):
        clarify = BaseParticipant.clarify

    replies = {"hmm": _out("scale", "none", clarify="direction")}
    stepped, policy, _, _ = _run(Mute("hmm", []), replies)
    assert policy.proposed == [] and [c.heard for c in stepped.interaction.clarifications] == [False, False]


# -- the record -------------------------------------------------------------------------------------
def test_records_round_trip_with_and_without_clarifications():
    replies = {"it's the push": _out("scale", "none", clarify="direction"), "more": _out("none", "increase")}
    stepped, *_ = _run(Asked("it's the push", ["more"]), replies)
    rec = stepped.interaction
    line = rec.to_dict()
    assert check_record(line) == [] and Interaction.from_dict(line) == rec
    assert isinstance(Interaction.from_dict(line).clarifications[0], Clarification)
    plain = {k: v for k, v in line.items() if k != "clarifications"}  # a record from before questions
    assert check_record(plain) == [] and Interaction.from_dict(plain).clarifications is None
    assert "clarifications" not in Interaction.from_dict(plain).to_dict()
    for broken in ([], [{**line["clarifications"][0], "kind": "when"}], [{"kind": "repeat"}]):
        assert check_record({**line, "clarifications": broken}), broken


# -- the simulated participant ----------------------------------------------------------------------
def _simulated(make_cfg, tmp_path, *overrides):
    from exorun.app.factory import build_participant, build_world

    cfg = make_cfg(*overrides)
    return build_participant(cfg, build_world(cfg), tmp_path)


def test_the_simulated_participant_answers_from_what_it_meant_deterministically(make_cfg, tmp_path):
    from exorun.sim.participant import question_kind

    assert [question_kind(q) for q in ("Stronger or weaker?", "The strength of the push, or its timing?")] == [
        "direction",
        "parameter",
    ]
    assert question_kind("Sorry, could you say that again?") == "repeat"
    first = _simulated(make_cfg, tmp_path / "a", "user=p2")
    again = _simulated(make_cfg, tmp_path / "b", "user=p2")
    answers = []
    for who in (first, again):
        who.begin_task("level_ground_walking", "indoor")
        said = []
        for i in range(1, 9):
            label = f"L1/T0/I{i}"
            who.utter(Params(5.0 + i, 0.1), label)
            said.append(who.clarify("Stronger or weaker?", Params(5.0 + i, 0.1), f"{label}/Q1").text)
            said.append(who.clarify("Sorry, could you say that again?", Params(5.0 + i, 0.1), f"{label}/Q2").text)
        answers.append(said)
    assert answers[0] == answers[1] and all(answers[0])
    lines = read_jsonl(tmp_path / "a" / "oracle.jsonl")
    assert all(check_oracle(line) == [] for line in lines)
    meant = {line["label"]: line["intended"] for line in lines if line["event"] == "utterance"}
    for line in (line for line in lines if line["event"] == "clarify"):
        intended = meant[line["label"].split("/Q")[0]]
        if intended["parameter"] != "none" or line["kind"] == "repeat":
            assert line["answered"] == intended  # answers what it meant
        assert line["text"] in answers[0]


def test_a_resumed_simulated_participant_gives_the_same_answer_again(make_cfg, tmp_path):
    who = _simulated(make_cfg, tmp_path, "user=p1")
    who.begin_task("level_ground_walking", "indoor")
    who.utter(Params(10.0, 0.1), "L1/T0/I1")
    text = who.clarify("Stronger or weaker?", Params(10.0, 0.1), "L1/T0/I1/Q1").text
    who.finish("s")
    again = _simulated(make_cfg, tmp_path, "user=p1")
    assert again.clarify("Stronger or weaker?", Params(10.0, 0.1), "L1/T0/I1/Q1").text == text
    lines = read_jsonl(tmp_path / "oracle.jsonl")
    assert sum(line["event"] == "clarify" for line in lines) == 1  # not written twice


def test_the_oracle_check_knows_answer_lines():
    good = {
        "label": "L1/T0/I2/Q1",
        "event": "clarify",
        "question": "Stronger or weaker?",
        "kind": "direction",
        "answered": {"parameter": "scale", "direction": "increase", "intensity": "small"},
        "text": "more",
    }
    assert check_oracle(good) == []
    assert {p.key for p in check_oracle({**good, "label": "L1/T0/I2"})} == {"label"}
    assert {p.key for p in check_oracle({**good, "kind": "why"})} == {"kind"}
    assert {p.key for p in check_oracle({**good, "answered": {"parameter": "x"}})} >= {"answered.parameter"}


# -- a whole session, killed in a clarified iteration and resumed ---------------------------------
class Doubting:
    """The rules interpreter, doubting the direction of every other request (by its words)."""

    def __init__(self, inner):
        self.inner, self.name = inner, inner.name

    def check(self):
        pass

    def interpret(self, request):
        out = self.inner.interpret(request)
        if "/Q" not in request.key and zlib.crc32(request.transcript.encode()) % 2 == 0:
            return dataclasses.replace(out, clarify="direction", confidence=0.3)
        return out


def _session(cfg, run_dir, tmp_path, kill_at=None):
    from exorun.app.factory import build_components, session_spec
    from exorun.session.session import Session

    parts = build_components(cfg, run_dir, tmp_path)
    parts.interpreter = Doubting(parts.interpreter)
    learnt = []
    real_learn = parts.policy.learn
    parts.policy.learn = lambda record: (learnt.append(record.record_id), real_learn(record))
    if kill_at is not None:
        real_rate = parts.participant.rate

        def rate(current, label):
            if label == kill_at:  # killed after the answer was given, before the rating
                raise KeyboardInterrupt
            return real_rate(current, label)

        parts.participant.rate = rate
    return Session(session_spec(cfg), parts, run_dir), learnt


@pytest.mark.slow
def test_a_session_killed_in_a_clarified_iteration_resumes_exactly(make_cfg, tmp_path):
    cfg = make_cfg("user=p2", "seed=4", "track.laps=1")
    ref_session, learnt = _session(cfg, tmp_path / "ref", tmp_path)
    ref = ref_session.run().records
    asked = [r for r in ref if r.clarifications]
    assert asked, "no request was doubted: pick another seed"
    no_step = {r.record_id for r in ref if r.decision.get("no_change")}
    assert set(learnt) == {r.record_id for r in ref} - no_step  # no policy step, nothing learnt
    target = asked[-1]
    label = f"L{target.lap}/T{target.task_index}/I{target.iteration}"
    killed, _ = _session(cfg, tmp_path / "k", tmp_path, kill_at=label)
    with pytest.raises(KeyboardInterrupt):
        killed.run()
    resumed, _ = _session(cfg, tmp_path / "k", tmp_path)
    records = resumed.run().records

    def stable(rs):
        return [{k: v for k, v in r.to_dict().items() if k not in VOLATILE} for r in rs]

    assert stable(records) == stable(ref)
    # The person's memory is line for line the uninterrupted one's: the interrupted answer was
    # given again from it, word for word, and not written twice.
    assert read_jsonl(tmp_path / "k" / "oracle.jsonl") == read_jsonl(tmp_path / "ref" / "oracle.jsonl")


# -- the person at the console ------------------------------------------------------------------
def test_the_console_asks_the_question_and_reads_the_answer_like_feedback(monkeypatch):
    import io

    from rich.console import Console

    import exorun.app.console as console_mod
    from exorun.app.console import HumanParticipant

    spoken = []
    monkeypatch.setattr(console_mod.subprocess, "Popen", lambda argv, **kw: spoken.append(argv))
    out = io.StringIO()
    typed = iter(["stronger"])
    human = HumanParticipant(
        "P01", console=Console(file=out, width=120), ask=lambda prompt: next(typed), speak_questions=True
    )
    answer = human.clarify("Stronger or weaker?", Params(10.0, 0.1), "L1/T0/I1/Q1")
    assert answer == Utterance(text="stronger")
    assert "Stronger or weaker?" in out.getvalue() and spoken == [["espeak-ng", "Stronger or weaker?"]]
    quiet = HumanParticipant("P01", console=Console(file=io.StringIO()), ask=lambda prompt: "weaker")
    spoken.clear()
    assert quiet.clarify("Stronger or weaker?", Params(10.0, 0.1), "L1/T0/I1/Q1").text == "weaker"
    assert spoken == []  # no tts asked for: printed only


def test_an_unresolved_record_must_be_no_change_and_have_asked():
    replies = {"hmm": _out("scale", "none", clarify="direction"), "dunno": _out("none", "none")}
    stepped, *_ = _run(Asked("hmm", ["dunno", "dunno"]), replies)
    line = stepped.interaction.to_dict()
    assert check_record(line) == []
    learnt = {**line, "decision": {"clarify": "unresolved"}}
    silent = {k: v for k, v in line.items() if k != "clarifications"}
    for bad in (learnt, silent):
        assert [p.key for p in check_record(bad)] == ["decision/clarify"]


def test_an_exorun_sigkilled_around_a_clarified_iteration_resumes_exactly(tmp_path):
    """The whole command, with the interpreter that says when it is unsure (model=nlp)."""
    import subprocess

    from tests.conftest import exorun_cmd

    # The dev split: development data only (the held-out split is for measuring the interpreter).
    common = ("model=nlp", "participant.speech_split=dev", "user=p2", "seed=2", "tracking=none", "track.laps=1")
    common = (*common, "ui.progress=false")

    def exorun(*args):
        return subprocess.run([*exorun_cmd(), *args], cwd=tmp_path, capture_output=True, text=True, timeout=300)

    assert exorun(*common, "hydra.run.dir=ref").returncode == 0
    ref = read_jsonl(tmp_path / "ref" / "interactions.jsonl")
    first = next((i for i, r in enumerate(ref) if "clarifications" in r), None)
    assert first is not None, "nothing was asked back in this run: pick another seed"
    kill_at = max(1, first)  # the clarified iteration is the resumed process's (or right after the kill)
    killed = exorun(*common, "hydra.run.dir=k", f"debug.sigkill_after_records={kill_at}")
    assert killed.returncode == -9, killed.stderr
    resumed = exorun("resume=k")
    assert resumed.returncode == 0, resumed.stderr

    def stable(rs):
        return [{k: v for k, v in r.items() if k not in VOLATILE} for r in rs]

    assert stable(read_jsonl(tmp_path / "k" / "interactions.jsonl")) == stable(ref)
    assert read_jsonl(tmp_path / "k" / "oracle.jsonl") == read_jsonl(tmp_path / "ref" / "oracle.jsonl")


# -- with the real offline interpreter (model=nlp) ------------------------------------------------
@pytest.fixture(scope="module")
def nlp():
    from exorun.interpret.nlp.interpreter import NlpInterpreter

    return NlpInterpreter()


class Reading:
    """The real interpreter, keyed like the scripted one (the step passes each transcript through)."""

    name = "nlp"

    def __init__(self, nlp):
        self.nlp, self.keys = nlp, []

    def check(self):
        pass

    def interpret(self, request):
        self.keys.append(request.key)
        return self.nlp.interpret(request)


def _run_nlp(nlp, participant):
    from exorun.session.step import IterationStep, Position, Stamp

    policy, device = Policy(), Device()
    step = IterationStep(participant, Reading(nlp), policy, device, trial_walk_s=1.0, clarify=ON)
    at = Position(1, "ramp_ascent", 1, 1, 2, Params(15.0, 0.15), 0.0, None)
    return step.run(at, Stamp("sid", "p1", "f3", 0)), policy


def test_nlp_a_timing_complaint_is_asked_about_the_timing_and_more_completes_it(nlp):
    participant = Asked("the timing feels off", ["more"])
    _stepped, policy = _run_nlp(nlp, participant)
    assert [q for q, _ in participant.questions] == ["Earlier or later in the step?"]
    assert [(i.parameters_to_change, i.direction) for i in policy.proposed] == [("delay", "increase")]


def test_nlp_a_change_of_one_unsaid_part_is_asked_which_and_keeps_its_direction(nlp):
    participant = Asked("either the strength or the timing, it needs to go up", ["the timing"])
    _stepped, policy = _run_nlp(nlp, participant)
    assert [q for q, _ in participant.questions] == ["The strength of the push, or its timing?"]
    assert [(i.parameters_to_change, i.direction) for i in policy.proposed] == [("delay", "increase")]


def test_nlp_a_vague_complaint_is_asked_which_part_not_to_repeat_itself(nlp):
    participant = Asked("it feels off", ["it's the push, it's too weak"])
    _stepped, policy = _run_nlp(nlp, participant)
    assert [q for q, _ in participant.questions] == ["The strength of the push, or its timing?"]
    assert [(i.parameters_to_change, i.direction) for i in policy.proposed] == [("scale", "increase")]


def test_an_answer_that_was_not_heard_gets_the_same_question_again(nlp):
    participant = Asked("the timing feels off", ["", "later"])
    stepped, policy = _run_nlp(nlp, participant)
    assert [q for q, _ in participant.questions] == ["Earlier or later in the step?"] * 2
    assert [(i.parameters_to_change, i.direction) for i in policy.proposed] == [("delay", "increase")]
    assert [c.trigger for c in stepped.interaction.clarifications] == ["interpreter", "not_heard"]


def test_the_effect_bench_pairs_participants_and_tests_their_differences(monkeypatch):
    """bench/clarify_effect.py: per-participant statistics on − off, a CI and a sign-flip p."""
    import importlib.util
    import sys
    from pathlib import Path
    from types import SimpleNamespace

    path = Path(__file__).resolve().parent.parent / "bench" / "clarify_effect.py"
    spec = importlib.util.spec_from_file_location("clarify_effect_under_test", path)
    bench = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, spec.name, bench)  # dataclasses look their module up there
    spec.loader.exec_module(bench)

    def rec(participant, episode, iteration, likert):
        return SimpleNamespace(
            participant=participant,
            session_id=f"s-{participant}",
            lap=1,
            task_index=0,
            episode=episode,
            iteration=iteration,
            likert=likert,
        )

    # Five people, each needing one iteration fewer with asking on (their last record per episode counts).
    off = [rec(p, e, i, 5) for p in "abcde" for e in (1, 2) for i in (1, 2, 3)]
    on = [rec(p, e, i, 5) for p in "abcde" for e in (1, 2) for i in (1, 2)]
    rows = {r["statistic"]: r for r in bench.paired(off, on)}
    fewer = rows["iterations per episode"]
    assert fewer["participants"] == 5 and fewer["difference"] == pytest.approx(-1.0)
    assert fewer["p_value"] == pytest.approx(2 / 2**5)  # all five the same way: the smallest p of n = 5
    assert rows["terminal rating (Likert)"]["difference"] == 0.0
    assert "paired by participant (n = 5)" in bench.paired_table(list(rows.values()))
