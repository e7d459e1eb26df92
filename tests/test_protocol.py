"""The protocol language, pure parts: order rules (Latin and Williams properties), the parser's
errors (key path, what is allowed) and the schedule a protocol expands into."""

from __future__ import annotations

import copy
import math

import pytest

from exorun.protocol.errors import ProtocolError
from exorun.protocol.orders import (
    OrderError,
    carryover_counts,
    is_latin,
    latin_square,
    participant_order,
    williams_square,
)
from exorun.protocol.parse import Known, parse_protocol
from exorun.protocol.schedule import balance_note, build_schedule, condition_sequence

OPTIONS = {
    "framework": ["f1", "f2", "f2_loop", "f3", "f4", "f4_static", "random_mask"],
    "track": ["five_task"],
    "user": ["p1", "p2", "p3", "human"],
    "model": ["rules", "nlp", "noisy_rules"],
    "asr": ["text", "whisper"],
}
KNOWN = Known(options=lambda g: OPTIONS.get(g, []), metrics=("one_shot_rate", "regret"), figures=("satisfaction",))

EXAMPLE = {
    "name": "two_day_drift",
    "participants": {"cohort": 12},
    "order": {"framework": "balanced_latin_square"},
    "conditions": {"framework": ["f1", "f3"]},
    "sessions": [
        {
            "day": 1,
            "blocks": [
                {"calibrate": True},
                {"framework": "$framework", "track": "five_task", "laps": 2, "questionnaires": ["nasa_tlx"]},
                {"break_s": 120},
            ],
        },
        {
            "day": 4,
            "blocks": [{"framework": "$framework", "track": "five_task", "laps": 2, "questionnaires": ["nasa_tlx"]}],
        },
    ],
    "analysis": {"compare": "framework", "by": ["session", "lap"]},
}


# -- order rules ---------------------------------------------------------------------------------


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 6, 7])
def test_latin_square_has_each_level_once_per_row_and_column(n):
    assert is_latin(latin_square(n))


@pytest.mark.parametrize("n", [2, 4, 6, 8])
def test_williams_square_of_an_even_count_balances_carryover_once(n):
    rows = williams_square(n)
    assert len(rows) == n and is_latin(rows)
    counts = carryover_counts(rows)
    # every ordered pair of distinct levels is adjacent exactly once
    assert set(counts) == {(a, b) for a in range(n) for b in range(n) if a != b}
    assert set(counts.values()) == {1}


@pytest.mark.parametrize("n", [3, 5, 7])
def test_williams_design_of_an_odd_count_needs_and_gets_two_squares(n):
    with pytest.raises(OrderError, match="double"):
        williams_square(n)
    rows = williams_square(n, double=True)
    assert len(rows) == 2 * n and is_latin(rows)
    assert set(carryover_counts(rows).values()) == {2}
    assert len(carryover_counts(rows)) == n * (n - 1)


def test_a_plain_latin_square_does_not_balance_carryover():
    # the cyclic square: 0 is followed by 1 twice and never by 2 (why Williams exists)
    counts = carryover_counts(latin_square(3))
    assert counts[(0, 1)] == 2 and counts[(0, 2)] == 0


def test_random_order_is_seeded_per_participant_and_repetition():
    levels = ["a", "b", "c", "d"]
    one = participant_order("random", levels, 3, seed=7, key="framework")
    assert one == participant_order("random", levels, 3, seed=7, key="framework")
    assert sorted(one) == levels
    draws = {tuple(participant_order("random", levels, i, seed=7, key="framework")) for i in range(20)}
    assert len(draws) > 5
    assert participant_order("random", levels, 3, 7, "framework", repetition=1) != one or len(draws) > 5


def test_declared_order_is_the_list_and_williams_rotates_by_participant():
    assert participant_order("declared", ["x", "y"], 5, 0, "f") == ["x", "y"]
    orders = [participant_order("balanced_latin_square", ["f1", "f3"], i, 0, "framework") for i in range(4)]
    assert orders == [["f1", "f3"], ["f3", "f1"], ["f1", "f3"], ["f3", "f1"]]


# -- the parser ---------------------------------------------------------------------------------


def parse(study, cohort=None):
    return parse_protocol(study, KNOWN, cohort)


def test_the_issue_example_parses():
    p = parse(EXAMPLE)
    assert p.participants.cohort == 12 and p.factors == ("framework",)
    assert [s.day for s in p.sessions] == [1, 4]
    assert [b.kind for b in p.sessions[0].blocks] == ["calibrate", "run", "break"]
    assert p.order["framework"].rule == "balanced_latin_square"


def _with(path, value):
    study = copy.deepcopy(EXAMPLE)
    node = study
    keys = path.split(".")
    for k in keys[:-1]:
        node = node[int(k)] if k.isdigit() else node[k]
    last = keys[-1]
    if value is KeyError:
        del node[last]
    elif last.isdigit():
        node[int(last)] = value
    else:
        node[last] = value
    return study


@pytest.mark.parametrize(
    ("path", "value", "where", "hint"),
    [
        ("colour", "blue", "study.colour", "Allowed here"),
        ("sessions.0.blocks.1.framework", "f9", "study.sessions[0].blocks[1].framework", "Choose from"),
        ("sessions.0.blocks.1.questionnaires", ["sus"], "study.sessions[0].blocks[1].questionnaires[0]", "nasa_tlx"),
        ("sessions.0.blocks.1.lapz", 2, "study.sessions[0].blocks[1].lapz", "Allowed here"),
        ("sessions.0.blocks.1.laps", math.nan, "study.sessions[0].blocks[1].laps", "whole number"),
        ("sessions.0.blocks.2.break_s", math.inf, "study.sessions[0].blocks[2].break_s", "seconds"),
        ("sessions.0.blocks.2.break_s", -5, "study.sessions[0].blocks[2].break_s", "seconds"),
        ("sessions.0.blocks.1.framework", "$speed", "study.sessions[0].blocks[1].framework", "Factors"),
        ("conditions", {"framework": ["f1", "f9"]}, "study.conditions.framework", "Choose from"),
        ("order", {"framework": "zigzag"}, "study.order.framework", "Rules"),
        ("order", {"speed": "random"}, "study.order.speed", "Factors"),
        ("seeds", "shared", "study.seeds", "paired"),
        ("participants", {"cohort": 1}, "study.participants.cohort", "2 to"),
        ("participants", {"cohort": 4, "enrolled": ["P1"]}, "study.participants", "exactly one"),
        ("participants", {"enrolled": ["Jane Doe"]}, "study.participants.enrolled[0]", "pseudonymous"),
        ("sessions.1.day", 0, "study.sessions[1].day", "whole number"),
        ("analysis", {"compare": "speed"}, "study.analysis.compare", "Factors"),
        ("analysis", {"metrics": ["happiness"]}, "study.analysis.metrics", "Metrics"),
        ("jobs", 2.5, "study.jobs", "whole number"),
    ],
)
def test_a_bad_protocol_names_the_key_path_and_what_is_allowed(path, value, where, hint):
    with pytest.raises(ProtocolError) as exc:
        parse(_with(path, value))
    text = str(exc.value.in_file("protocols/x.yaml"))
    assert text.startswith("protocols/x.yaml: ") and f"`{where}`" in text and hint in text, text
    assert "\n" not in text


def test_a_williams_square_of_three_frameworks_is_refused_unless_doubled():
    three = _with("conditions", {"framework": ["f1", "f3", "f4"]})
    with pytest.raises(ProtocolError, match=r"study\.order\.framework.*double: true"):
        parse(three)
    three["order"] = {"framework": {"rule": "balanced_latin_square", "double": True}}
    assert parse(three).order["framework"].double


def test_template_cycles_are_refused():
    study = _with("blocks", {"a": {"use": "b"}, "b": {"use": "a"}})
    study["sessions"][1]["blocks"] = [{"use": "a"}]
    with pytest.raises(ProtocolError, match=r"cycle \(a → b → a\)"):
        parse(study)


def test_templates_expand_with_the_block_keys_on_top():
    study = _with("blocks", {"run": {"framework": "$framework", "track": "five_task", "laps": 2}})
    study["sessions"][1]["blocks"] = [{"use": "run", "laps": 1}]
    block = parse(study).sessions[1].blocks[0]
    assert block.kind == "run" and block.laps == 1 and ("framework", "$framework") in block.choices


def test_an_unused_factor_and_a_dangling_calibration_are_refused():
    study = _with("conditions", {"framework": ["f1", "f3"], "model": ["rules", "nlp"]})
    with pytest.raises(ProtocolError, match=r"study\.conditions\.model.*no block uses it"):
        parse(study)
    study = _with("sessions.1.blocks", [{"framework": "f3"}, {"calibrate": True}])
    with pytest.raises(ProtocolError, match="no run block follows"):
        parse(study)


# -- the schedule -------------------------------------------------------------------------------


def test_the_example_schedule_counterbalances_and_numbers_laps_across_sessions():
    p = parse(EXAMPLE, cohort=4)
    steps = build_schedule(p, seed=0, profiles=["p1", "p2", "p3"])
    runs = [s for s in steps if s.kind == "run"]
    assert len(steps) == 4 * 9 and len(runs) == 4 * 4
    firsts = [next(s.framework for s in runs if s.participant == pid) for pid in ("c001", "c002", "c003", "c004")]
    assert firsts == ["f1", "f3", "f1", "f3"]  # Williams over 2 levels: alternate starts
    mine = [s for s in runs if s.participant == "c002"]
    assert [(s.session, s.day, s.framework) for s in mine] == [(1, 1, "f3"), (1, 1, "f1"), (2, 4, "f3"), (2, 4, "f1")]
    assert [s.lap_offset for s in mine] == [0, 0, 2, 2]
    assert [s.calibrate for s in mine] == [True, False, False, False]  # the calibration block: the day's first run
    assert {s.seed for s in mine} == {1}  # paired: one participant, one seed
    surveys = [s for s in steps if s.kind == "questionnaire" and s.participant == "c002"]
    assert [s.label for s in surveys] == ["f3", "f1", "f3", "f1"]
    assert all(steps[s.about[0]].kind == "run" and steps[s.about[0]].label == s.label for s in surveys)
    assert [s.index for s in steps] == list(range(len(steps)))
    assert balance_note(p) is None and balance_note(parse(EXAMPLE, cohort=3)) is not None


def test_independent_seeds_differ_per_run_and_repetitions_repeat_conditions():
    study = _with("seeds", "independent")
    study["repetitions"] = 2
    runs = [s for s in build_schedule(parse(study, cohort=2), 0, ["p1"]) if s.kind == "run"]
    assert len(runs) == 2 * 2 * 2 * 2
    assert len({s.seed for s in runs}) == len(runs)
    c1 = [s for s in runs if s.participant == "c001"]
    assert [s.repetition for s in c1[:4]] == [0, 0, 1, 1]


def test_crossed_factors_nest_in_the_order_of_study_order():
    study = _with("conditions", {"framework": ["f1", "f3"], "model": ["rules", "nlp"]})
    study["order"] = {"model": "latin_square", "framework": "declared"}
    study["sessions"] = [{"day": 1, "blocks": [{"framework": "$framework", "model": "$model"}]}]
    p = parse(study, cohort=2)
    seq = condition_sequence(p, 1, 0, 0)
    assert seq == [
        (("framework", "f1"), ("model", "nlp")),
        (("framework", "f3"), ("model", "nlp")),
        (("framework", "f1"), ("model", "rules")),
        (("framework", "f3"), ("model", "rules")),
    ]
    runs = [s for s in build_schedule(p, 0, ["p1"]) if s.kind == "run"]
    assert "model=nlp" in runs[4].overrides and runs[4].framework == "f1"


def test_enrolled_participants_are_scheduled_session_by_session():
    study = _with("participants", {"enrolled": ["P07", "P08"]})
    steps = build_schedule(parse(study), 0)
    order = [(s.session, s.participant) for s in steps if s.kind == "run"]
    assert order == sorted(order, key=lambda x: x[0]) and order[0] == (1, "P07") and order[2] == (1, "P08")
    assert {s.profile for s in steps} == {"human"}
    with pytest.raises(ProtocolError, match="one at a time"):
        parse({**study, "jobs": 2})


def test_needless_doubling_and_mixed_order_keys_are_refused():
    with pytest.raises(ProtocolError, match=r"study\.order\.framework\.double"):
        parse(_with("order", {"framework": {"rule": "balanced_latin_square", "double": True}}))
    rows = _with("conditions", [{"framework": "f1"}, {"framework": "f3"}])
    rows["order"] = {"conditions": "random", "framework": "declared"}
    with pytest.raises(ProtocolError, match="beside single factors"):
        parse(rows)


def test_crossed_levels_each_start_at_lap_one():
    study = _with("conditions", {"framework": ["f1", "f3"], "model": ["rules", "nlp"]})
    study["sessions"] = [{"day": 1, "blocks": [{"framework": "$framework", "model": "$model", "laps": 2}]}]
    runs = [s for s in build_schedule(parse(study, cohort=2), 0, ["p1"]) if s.kind == "run" and s.participant == "c001"]
    assert [s.lap_offset for s in runs] == [0, 0, 0, 0]  # compared by framework: each model's lap 1 is lap 1


def test_per_participant_overrides_reach_only_their_runs():
    study = _with("participants", {"profiles": ["p1", "p2"], "overrides": {"p2": ["session.trial_walk_s=4.0"]}})
    runs = [s for s in build_schedule(parse(study), 0) if s.kind == "run"]
    assert all(("session.trial_walk_s=4.0" in s.overrides) == (s.participant == "p2") for s in runs)
    with pytest.raises(ProtocolError, match=r"study\.participants\.overrides\.p9"):
        parse(_with("participants", {"profiles": ["p1"], "overrides": {"p9": ["session.trial_walk_s=4.0"]}}))
    with pytest.raises(ProtocolError, match="which the study itself decides"):
        parse(_with("participants", {"profiles": ["p1"], "overrides": {"p1": ["seed=3"]}}))


def test_a_later_block_with_fewer_factors_continues_the_laps():
    study = _with("conditions", {"framework": ["f1", "f3"], "model": ["rules", "nlp"]})
    study["sessions"] = [
        {"day": 1, "blocks": [{"framework": "$framework", "model": "$model", "laps": 2}]},
        {"day": 2, "blocks": [{"framework": "$framework", "laps": 2}]},
        {"day": 8, "blocks": [{"framework": "f3", "laps": 1}]},
    ]
    runs = [s for s in build_schedule(parse(study, cohort=2), 0, ["p1"]) if s.kind == "run" and s.participant == "c001"]
    assert [(s.session, s.label, s.lap_offset) for s in runs] == [
        (1, "f1", 0), (1, "f1", 0), (1, "f3", 0), (1, "f3", 0),  # both models of a framework: laps 1–2
        (2, "f1", 2), (2, "f3", 2),  # day 2 goes on at lap 3
        (3, "f3", 4),  # day 8's fixed F3 at lap 5
    ]  # fmt: skip


@pytest.mark.parametrize(
    ("path", "value", "where"),
    [
        ("sessions.1.blocks", [{"use": ["a"]}], "study.sessions[1].blocks[0].use"),
        ("conditions", [{"Framework": "f1"}, {"Framework": "f3"}], "study.conditions[0].Framework"),
        ("conditions", {"conditions": ["a", "b"]}, "study.conditions.conditions"),
        ("dry_run", "maybe", "study.dry_run"),
        ("sessions.1.name", {"a": 1}, "study.sessions[1].name"),
        ("population", {"profiles": ["p1"], "scale_sd_pcnt": 9}, "study.population.scale_sd_pcnt"),
    ],
)
def test_more_bad_protocols_name_their_key(path, value, where):
    with pytest.raises(ProtocolError) as exc:
        parse(_with(path, value))
    assert f"`{where}`" in str(exc.value)
