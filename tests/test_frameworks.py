import pytest

from exorun.frameworks.base import is_freeze
from exorun.frameworks.recommender import ValueProposalPolicy, best_exemplar
from exorun.interpret.base import Exemplar, InterpreterInput
from exorun.interpret.noisy import NoisyRulesInterpreter
from exorun.interpret.rules import RulesInterpreter
from exorun.interpret.schema import validate_interpretation
from exorun.interpret.values import propose_values, step_size
from exorun.types import Params
from tests.records import make_record

CTX = {
    "locomotion_task": "ramp_ascent",
    "terrain_grade": "gentle",
    "exertion_demand": "high",
    "environment": "indoor",
}


def interp(parameters="scale", direction="increase", **values):
    return validate_interpretation({"parameters_to_change": parameters, "direction": direction, **CTX, **values})


def test_freeze_detector():
    cur = Params(10.0, 0.1)
    assert is_freeze(interp(scale_pct=10.0, delay_s=0.1), cur)
    assert not is_freeze(interp(scale_pct=16.0, delay_s=0.1), cur)
    assert not is_freeze(interp("none", "none", scale_pct=10.0, delay_s=0.1), cur)  # no change named


@pytest.mark.parametrize(("text", "size"), [("a bit more help", 0), ("more help", 1), ("a lot more help", 2)])
def test_step_size(text, size):
    assert step_size(text) == size


def test_step_rule_without_exemplar():
    cur = Params(10.0, 0.1)
    assert propose_values("scale", "increase", "more help", cur, None) == Params(16.0, 0.1)
    assert propose_values("delay", "decrease", "a bit sooner", cur, None) == Params(10.0, 0.07)
    assert propose_values("both", "increase", "a lot", cur, None) == Params(20.0, 0.18)
    assert propose_values("scale", "increase", "more", Params(28.0, 0.1), None) == Params(30.0, 0.1)  # clamped
    assert propose_values("none", "none", "feels off", cur, None) == cur


def test_step_rule_anchors_to_exemplar_on_the_requested_side():
    cur = Params(10.0, 0.1)
    ex = Exemplar("ramp_ascent", "that was good", interp(), Params(25.0, 0.05), 6)
    assert propose_values("scale", "increase", "more help", cur, ex) == Params(25.0, 0.1)
    # Exemplar on the other side: the request wins, the step rule applies.
    assert propose_values("scale", "decrease", "less help", cur, ex) == Params(4.0, 0.1)
    assert propose_values("none", "none", "feels off", cur, ex) == Params(25.0, 0.05)


def test_exemplar_selection_best_rated_latest_for_task():
    hist = [
        make_record(task="ramp_ascent", likert=6, params_after=Params(20, 0.1), iteration=1),
        make_record(task="ramp_ascent", likert=4, params_after=Params(5, 0.1), iteration=2),
        make_record(task="stair_ascent", likert=7, params_after=Params(30, 0.0), iteration=3),
        make_record(task="ramp_ascent", likert=6, params_after=Params(22, 0.1), iteration=4),
    ]
    assert best_exemplar(hist, "ramp_ascent").iteration == 4
    assert best_exemplar(hist, "level_ground_walking") is None


def test_f1_and_f2_policies():
    f1 = ValueProposalPolicy("f1", exemplars=False, loop=False, max_iterations=1)
    f2 = ValueProposalPolicy("f2", exemplars=True, loop=True, max_iterations=2)
    rec = make_record(task="ramp_ascent", likert=6, params_after=Params(20.0, 0.1), transcript="x")
    for p in (f1, f2):
        p.learn(rec)
    assert f1.exemplar("ramp_ascent") is None
    assert f2.exemplar("ramp_ascent") == Exemplar("ramp_ascent", "x", rec.interpretation, Params(20.0, 0.1), 6)
    d = f1.propose(interp(scale_pct=10.0, delay_s=0.1), Params(10.0, 0.1), "L")
    assert d.detail["freeze"] and d.params == Params(10.0, 0.1)


def test_noisy_rules_injects_at_about_the_configured_rates():
    noisy = NoisyRulesInterpreter(RulesInterpreter(), seed=1, freeze_rate=0.3, ignore_imu_rate=0.0, flip_rate=0.2)
    freezes = flips = 0
    n = 600
    for i in range(n):
        out = noisy.interpret(InterpreterInput("more help", 6.0, None, Params(10, 0.1), ask_values=True, key=f"k{i}"))
        freezes += is_freeze(out.interpretation, Params(10, 0.1))
        flips += out.interpretation.locomotion_task == "ramp_descent"
    assert 0.24 < freezes / n < 0.36
    assert 0.15 < flips / n < 0.25


def test_noisy_rules_ignoring_imu_loses_ramps():
    noisy = NoisyRulesInterpreter(RulesInterpreter(), seed=1, freeze_rate=0, ignore_imu_rate=1.0, flip_rate=0)
    out = noisy.interpret(InterpreterInput("more help", 6.0, None, Params(10, 0.1), key="x"))
    assert out.interpretation.locomotion_task == "level_ground_walking"


@pytest.mark.parametrize(
    ("framework", "kind", "loop", "cap", "exemplars"),
    [
        ("f1", "values", False, 1, False),
        ("f2", "values", True, 2, True),
        ("f2_loop", "values", True, 6, True),
        ("f3", "bandit", True, 6, None),
        ("f3_single", "bandit", False, 1, None),
        ("random_mask", "bandit", True, 6, None),
    ],
)
def test_framework_and_ablation_configs(make_cfg, framework, kind, loop, cap, exemplars):
    f = make_cfg(f"framework={framework}").framework
    assert (f.name, f.kind, f.loop, f.max_iterations) == (framework, kind, loop, cap)
    if exemplars is not None:
        assert f.exemplars == exemplars


@pytest.mark.parametrize("framework", ["f1", "f3_single"])
def test_single_shot_frameworks_never_iterate(make_cfg, run_session, framework):
    result, _ = run_session(make_cfg(f"framework={framework}", "user=p2"))
    assert result.records and all(r.iteration == 1 for r in result.records)
    assert all(r.episode_end in ("satisfied", "single_shot") for r in result.records)


def test_f2_corrects_once_and_records_exemplars(make_cfg, run_session):
    result, _ = run_session(make_cfg("framework=f2", "user=p1"))
    assert max(r.iteration for r in result.records) <= 2
    lap2 = [r for r in result.records if r.lap == 2 and r.iteration == 1]
    assert lap2 and all(r.decision["exemplar"] is not None for r in lap2)
    assert all("freeze" in r.decision for r in result.records)


@pytest.mark.parametrize("framework", ["f1", "f2", "f2_loop", "f3", "f3_single", "random_mask"])
def test_each_framework_option_builds_its_policy_from_its_settings(make_cfg, framework):
    from exorun.app.factory import build_policy
    from exorun.frameworks.f3 import F3Policy

    cfg = make_cfg(f"framework={framework}", "bandit.scale_arms=5", "bandit.alpha=1", "seed=9")
    policy = build_policy(cfg)
    f = cfg.framework
    assert (policy.name, policy.loop, policy.max_iterations) == (framework, f.loop, f.max_iterations)
    if f.kind == "bandit":
        assert isinstance(policy, F3Policy) and policy.seed == 9 and not policy.asks_values
        assert policy.grids["scale"].n == 5 and policy.bandits["scale"].alpha == 1.0  # the bandit group's keys
    else:
        assert isinstance(policy, ValueProposalPolicy) and policy.use_exemplars == f.exemplars and policy.asks_values


def test_f3_policy_takes_keywords_and_refuses_unknown_modes():
    from exorun.bandit.arms import ArmGrid
    from exorun.bandit.context import ContextEncoder
    from exorun.frameworks.f3 import F3Policy

    kw = dict(
        scale_grid=ArmGrid(0, 30, 7), delay_grid=ArmGrid(0, 0.3, 7), encoder=ContextEncoder(), alpha=0.5,
        ridge=1.0, mask_mode="strict", credit="acted", seed=0,
    )  # fmt: skip
    assert F3Policy(**kw).name == "f3"
    with pytest.raises(TypeError):
        F3Policy(*kw.values())  # eleven positional arguments no more
    with pytest.raises(ValueError, match="mask_mode"):
        F3Policy(**{**kw, "mask_mode": "sometimes"})
    with pytest.raises(ValueError, match="credit"):
        F3Policy(**{**kw, "credit": "all"})


def test_noisy_rules_settings_build_with_the_session_seed(make_cfg):
    from exorun.app.factory import build_interpreter

    noisy = build_interpreter(make_cfg("model=noisy_rules", "model.flip_rate=0.5", "model.steep_deg=9", "seed=4"))
    assert isinstance(noisy, NoisyRulesInterpreter) and noisy.seed == 4 and noisy.flip_rate == 0.5
    assert noisy.base.th.steep_deg == 9.0


def test_the_random_mask_control_never_learns(make_cfg, run_session):
    """Its choices after a whole session's history are the fresh policy's (F3's are not), and
    every choice stays inside the interpreter's direction mask."""
    from exorun.app.factory import build_policy
    from exorun.frameworks.f3 import RandomInMaskPolicy

    cfg = make_cfg("framework=random_mask", "user=p1")
    result, _ = run_session(cfg)
    records = result.records
    fresh, taught = build_policy(cfg), build_policy(cfg)
    assert isinstance(taught, RandomInMaskPolicy)
    taught.rebuild(records)
    for r in records:
        taught.learn(r)
    for r in records[:20]:
        label = f"probe/{r.record_id}"
        assert taught.propose(r.interpretation, r.params_before, label) == fresh.propose(
            r.interpretation, r.params_before, label
        )
    f3 = build_policy(make_cfg("framework=f3", "user=p1"))
    f3_fresh = build_policy(make_cfg("framework=f3", "user=p1"))
    f3.rebuild(records)
    assert any(
        f3.propose(r.interpretation, r.params_before, "p").params
        != f3_fresh.propose(r.interpretation, r.params_before, "p").params
        for r in records
    )
    for r in records:
        if r.interpretation.direction == "increase" and r.interpretation.parameters_to_change == "scale":
            assert r.params_after.scale_pct >= r.params_before.scale_pct
