import pytest

from exorun.interpret.base import InterpreterInput
from exorun.interpret.rules import RulesInterpreter, frame_features, parse_intent
from exorun.interpret.schema import schema_errors, validate_interpretation
from exorun.sim.render import render_scene
from exorun.types import Params

PHRASINGS = [
    ("I need a little more help here", "scale", "increase"),
    ("can you make it a lot stronger", "scale", "increase"),
    ("the assistance feels too weak", "scale", "increase"),
    ("I barely feel anything, turn it up", "scale", "increase"),
    ("increase the scale please", "scale", "increase"),
    ("that's way too strong", "scale", "decrease"),
    ("less assistance please", "scale", "decrease"),
    ("tone it down a bit", "scale", "decrease"),
    ("it feels like it's overpowering me", "scale", "decrease"),
    ("it kicks in too early", "delay", "increase"),
    ("the push comes before I'm ready", "delay", "increase"),
    ("can it come a bit later", "delay", "increase"),
    ("increase the delay", "delay", "increase"),
    ("the help comes too late", "delay", "decrease"),
    ("it lags behind my step", "delay", "decrease"),
    ("can it start slightly sooner", "delay", "decrease"),
    ("reduce the delay a little", "delay", "decrease"),
    ("stronger please, and it comes too early", "both", "increase"),
    ("too strong and it comes too late", "both", "decrease"),
    ("stronger but it comes too late", "both", "none"),
    ("it just feels off", "none", "none"),
    ("can you make it feel more balanced", "none", "none"),
]


@pytest.mark.parametrize(("text", "parameter", "direction"), PHRASINGS)
def test_phrasings(text, parameter, direction):
    assert parse_intent(text) == (parameter, direction)


@pytest.mark.parametrize(
    ("task", "pitch", "expected"),
    [
        ("level_ground_walking", 0.3, "level_ground_walking"),
        ("ramp_ascent", 5.0, "ramp_ascent"),
        ("ramp_descent", -4.5, "ramp_descent"),
        ("stair_ascent", 8.0, "stair_ascent"),
        ("stair_descent", -6.0, "stair_descent"),
    ],
)
def test_task_from_frame_and_imu(task, pitch, expected):
    frame = render_scene(task, "indoor", seed=1, label="x")
    out = RulesInterpreter().interpret(InterpreterInput("more help", pitch, frame, Params(10, 0.1)))
    assert out.interpretation.locomotion_task == expected
    assert (out.interpretation.terrain_grade == "none") == (expected == "level_ground_walking")


def test_imu_sign_decides_ascent_vs_descent_on_identical_stairs_frame():
    frame = render_scene("stair_ascent", "indoor", seed=1, label="x")
    up = RulesInterpreter().interpret(InterpreterInput("ok", 7.0, frame, Params(10, 0.1)))
    down = RulesInterpreter().interpret(InterpreterInput("ok", -7.0, frame, Params(10, 0.1)))
    assert (up.interpretation.locomotion_task, down.interpretation.locomotion_task) == (
        "stair_ascent",
        "stair_descent",
    )


@pytest.mark.parametrize("env", ["indoor", "outdoor", "transitional"])
def test_environment_from_frame(env):
    for task in ("level_ground_walking", "stair_ascent", "ramp_descent"):
        assert frame_features(render_scene(task, env, seed=3, label=task))[1] == env


def test_effort_words_raise_exertion():
    base = RulesInterpreter().interpret(InterpreterInput("more help", 0.0, None, Params(10, 0.1)))
    tired = RulesInterpreter().interpret(InterpreterInput("I'm exhausted, more help", 0.0, None, Params(10, 0.1)))
    assert (base.interpretation.exertion_demand, tired.interpretation.exertion_demand) == ("low", "moderate")
    assert any("no frame" in n for n in base.notes)


def test_schema_rejects_bad_replies():
    good = {
        "parameters_to_change": "scale",
        "direction": "increase",
        "locomotion_task": "ramp_ascent",
        "terrain_grade": "gentle",
        "exertion_demand": "high",
        "environment": "indoor",
    }
    assert validate_interpretation(good).direction == "increase"
    assert schema_errors({**good, "direction": "up"})
    assert schema_errors({k: v for k, v in good.items() if k != "environment"})
    assert schema_errors({**good, "mood": "happy"})  # hallucinated extra field
    with pytest.raises(ValueError, match="direction"):
        validate_interpretation({**good, "direction": 3})
