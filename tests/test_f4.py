"""F4: the preference model's updates on known cases, request validation on a User-3 scenario,
propensities, pooling across tasks, forgetting between sessions, pre-emption, and that a
rebuilt policy equals one that learnt record by record."""

from __future__ import annotations

import numpy as np
import pytest

from exorun.app.config import compose_config
from exorun.app.factory import build_policy
from exorun.errors import ConfigError
from exorun.frameworks.f4 import F4Policy, F4Settings, F4WithoutLearning
from exorun.frameworks.preference import (
    Axes,
    RaterModel,
    direction_loglik,
    latent_rating,
    normalise,
    pooled_offset,
    rating_logprob,
)
from exorun.interpret.schema import Interpretation
from exorun.types import Params
from tests.records import make_record

TASK = "ramp_ascent"


def interp(parameters="scale", direction="increase", task=TASK, **values) -> Interpretation:
    return Interpretation(parameters, direction, task, "gentle", "high", "indoor", **values)


@pytest.fixture
def policy() -> F4Policy:
    return build_policy(compose_config(["framework=f4"]))  # type: ignore[return-value]


def scale_marginal(policy: F4Policy, task: str = TASK) -> np.ndarray:
    return policy.posterior(task).sum(axis=1)


def mass_above(policy: F4Policy, value: float, task: str = TASK) -> float:
    return float(scale_marginal(policy, task)[policy.axes.scale_pct > value].sum())


def mean_scale(policy: F4Policy, task: str = TASK) -> float:
    return float(scale_marginal(policy, task) @ policy.axes.scale_pct)


# -- the likelihoods on known cases --------------------------------------------------------------


def test_a_stated_direction_says_which_side_the_ideal_is_on():
    values = np.linspace(0, 30, 61)
    ll = direction_loglik(values, 10.0, +1.0, tolerance=1.5, softness=2.0, wrong=0.1)
    p = np.exp(ll)
    assert p[values >= 16].min() > 0.85  # far above: almost surely said
    assert p[values <= 8].max() < 0.15  # below: said only by mistake, about the error rate
    assert p[values <= 4] == pytest.approx(np.full((values <= 4).sum(), 0.1), abs=1e-3)


def test_a_rating_concentrates_the_belief_around_what_was_rated_well_or_away_from_what_was_not():
    axes = Axes.over(61, 61)
    rater = RaterModel(0.4, 1.5, 12.0, 0.02, 1.0, 0.05)
    good = normalise(rating_logprob(latent_rating(axes, 20.0, 0.1, rater), 7, rater))
    bad = normalise(rating_logprob(latent_rating(axes, 20.0, 0.1, rater), 1, rater))
    near = np.abs(axes.scale_pct - 20.0) <= 3.0
    assert good.sum(axis=1)[near].sum() > 0.5  # a 7 at 20 %: the ideal is near 20 %
    assert bad.sum(axis=1)[near].sum() < 0.05  # a 1 at 20 %: it is not


def test_rating_probabilities_are_a_distribution():
    axes = Axes.over(11, 11)
    rater = RaterModel(0.4, 1.5, 12.0, 0.02, 1.0, 0.05)
    latent = latent_rating(axes, 12.0, 0.1, rater)
    total = sum(np.exp(rating_logprob(latent, k, rater)) for k in range(1, 8))
    assert np.allclose(total, 1.0)


def test_the_person_offset_is_a_precision_weighted_mean():
    assert pooled_offset([], person_sd=5.0, task_sd=3.0) == (0.0, 25.0)
    mean, var = pooled_offset([(6.0, 0.0)], person_sd=5.0, task_sd=3.0)
    assert mean == pytest.approx(6.0 * (1 / 9) / (1 / 25 + 1 / 9))
    assert var == pytest.approx(1 / (1 / 25 + 1 / 9))


# -- the policy's updates -------------------------------------------------------------------------


def test_too_weak_moves_the_belief_above_the_setting_from_then_on(policy):
    before = mass_above(policy, 12.0)
    rec = make_record(
        interpretation=interp(scale_pct=16.0),
        params_before=Params(10.0, 0.15),
        params_after=Params(16.0, 0.15),
        likert=4,
    )
    policy.learn(rec)
    assert mass_above(policy, 12.0) > before + 0.15
    assert mass_above(policy, 12.0) > 0.85
    # A later vague request ("it feels off") still proposes above the old setting, mostly.
    later = [policy.propose(interp("none", "none"), Params(16.0, 0.15), f"L1/T0/I{i}") for i in range(2, 40)]
    assert np.mean([d.params.scale_pct > 10.0 for d in later]) > 0.8


def test_a_lot_moves_further_than_a_bit(policy):
    def after(step: float) -> float:
        p = build_policy(compose_config(["framework=f4"]))
        rec = make_record(
            interpretation=interp(scale_pct=10.0 + step),
            params_before=Params(10.0, 0.15),
            params_after=Params(10.0, 0.15),  # nothing changed yet: only the statement counts
            likert=3,
        )
        p.learn(rec)
        return mean_scale(p)

    assert after(10.0) > after(3.0) + 1.0


def test_one_task_informs_the_others_through_the_person_offset(policy):
    prior_stairs = mean_scale(policy, "stair_ascent")
    for i, task in enumerate(("level_ground_walking", "ramp_descent")):
        for it in (1, 2):
            policy.learn(
                make_record(
                    task=task,
                    task_index=i,
                    episode=i + 1,
                    iteration=it,
                    interpretation=interp(task=task, scale_pct=29.0),
                    params_before=Params(25.0, 0.15),
                    params_after=Params(29.0, 0.15),
                    likert=7 if it == 2 else 6,
                    episode_end="satisfied" if it == 2 else None,
                )
            )
    assert mean_scale(policy, "stair_ascent") > prior_stairs + 4.0  # a strong-assistance person


def test_the_proposal_stays_inside_the_stated_direction_and_its_propensity_is_its_probability(policy):
    current = Params(12.0, 0.15)
    request = interp("scale", "decrease", scale_pct=6.0)
    for i in range(1, 30):
        d = policy.propose(request, current, f"L1/T0/I{i}")
        assert d.params.scale_pct < 12.0
        assert d.params.delay_s == 0.15  # the parameter not named keeps its value
        assert d.detail["propensity"] == pytest.approx(
            policy.action_probability(request, current, f"L1/T0/I{i}", d.params)
        )
    # The propensities of every allowed cell sum to one; a setting it would never propose has 0.
    total = sum(policy.action_probability(request, current, "x", Params(float(v), 0.15)) for v in policy.axes.scale_pct)
    assert total == pytest.approx(1.0)
    assert policy.action_probability(request, current, "x", Params(20.0, 0.15)) == 0.0  # against the request
    assert policy.action_probability(request, current, "x", Params(6.0, 0.2)) == 0.0  # moved the other one
    assert policy.action_probability(request, current, "x", Params(6.1, 0.15)) == 0.0  # not a cell


def test_a_proposal_is_drawn_by_its_label_so_a_resumed_run_draws_the_same(policy):
    a = policy.propose(interp(), Params(10.0, 0.1), "L1/T2/I1")
    b = policy.propose(interp(), Params(10.0, 0.1), "L1/T2/I1")
    assert a == b


# -- validation: a request its outcome contradicts (the thesis's user 3) ---------------------------


def _user3(policy: F4Policy, *, guard: bool) -> F4Policy:
    if not guard:
        policy.guards = type(policy.guards)(**{**policy.guards.__dict__, "drop_likert": 6})
    first = make_record(
        interpretation=interp("scale", "increase", scale_pct=16.0),
        params_before=Params(10.0, 0.10),
        params_after=Params(16.0, 0.10),
        likert=4,
    )
    asked_later = make_record(
        iteration=2,
        interpretation=interp("delay", "increase", delay_s=0.2),
        params_before=Params(16.0, 0.10),
        params_after=Params(16.0, 0.20),
        likert=1,  # asked for later timing, got it, rated it 1
    )
    policy.learn(first)
    policy.learn(asked_later)
    return policy


def test_a_request_rated_far_worse_after_it_was_granted_is_down_weighted_and_the_decision_says_why(policy):
    guarded = _user3(policy, guard=True)
    unguarded = _user3(build_policy(compose_config(["framework=f4"])), guard=False)

    def later_than(p: F4Policy) -> float:
        marginal = p.posterior(TASK).sum(axis=0)
        return float(marginal[p.axes.delay_s > 0.12].sum())

    assert later_than(guarded) < later_than(unguarded) - 0.05  # the wrong "later" is learnt less
    decision = guarded.propose(interp("none", "none"), Params(16.0, 0.2), "L1/T0/I3")
    checks = decision.detail["validation"]
    assert checks[0]["check"] == "contradicted_request"
    assert checks[0]["record"].endswith("/I2")
    assert "increase delay" in checks[0]["why"] and "rated the change 1" in checks[0]["why"]
    assert "validation" not in guarded.propose(interp("none", "none"), Params(16.0, 0.2), "L1/T0/I4").detail


def test_an_inconsistent_rater_weighs_less():
    p = build_policy(compose_config(["framework=f4"]))
    for it, likert in enumerate((7, 7, 1, 7, 1), start=1):  # the same setting, wildly different ratings
        p.learn(
            make_record(
                iteration=it,
                interpretation=interp("none", "none"),
                params_before=Params(20.0, 0.1),
                params_after=Params(20.0, 0.1),
                likert=likert,
            )
        )
    assert p._rating_weight < 1.0
    assert any(n["check"] == "inconsistent_rater" for n in p._pending)


# -- forgetting, rebuild, pre-emption ----------------------------------------------------------


def _history() -> list:
    recs = []
    for s, session in enumerate(("day1", "day2")):
        for it in (1, 2):
            recs.append(
                make_record(
                    session_id=session,
                    iteration=it,
                    episode=1,
                    interpretation=interp(scale_pct=22.0 + s),
                    params_before=Params(16.0, 0.1),
                    params_after=Params(22.0 + s, 0.1),
                    likert=6 if it == 2 else 4,
                    episode_end="satisfied" if it == 2 else None,
                )
            )
    return recs


def test_rebuild_equals_learning_record_by_record():
    history = _history()
    a = build_policy(compose_config(["framework=f4"]))
    b = build_policy(compose_config(["framework=f4"]))
    a.rebuild(history)
    for rec in history:
        b.learn(rec)
    assert np.array_equal(a.beliefs[TASK].loglik, b.beliefs[TASK].loglik)
    req, cur = interp(), Params(10.0, 0.1)
    assert a.propose(req, cur, "L1/T0/I1") == b.propose(req, cur, "L1/T0/I1")


def test_a_new_session_discounts_the_evidence_before_it():
    history = _history()
    keep = build_policy(compose_config(["framework=f4", "framework.guards.per_session=1.0"]))
    forget = build_policy(compose_config(["framework=f4", "framework.guards.per_session=0.5"]))
    keep.rebuild(history[:2])
    forget.rebuild(history[:2])
    assert np.array_equal(keep.beliefs[TASK].loglik, forget.beliefs[TASK].loglik)  # one session: the same
    keep.rebuild(history)
    forget.rebuild(history)
    assert not np.array_equal(keep.beliefs[TASK].loglik, forget.beliefs[TASK].loglik)


def test_preempt_sets_what_satisfied_before_and_keeps_a_setting_already_as_good(policy):
    policy.rebuild(_history())
    scene = interp("none", "none")
    d = policy.preempt(scene, Params(0.0, 0.0), "L2/T0")
    assert d is not None and abs(d.params.scale_pct - 22.5) <= 3.0
    assert d.detail["p_satisfied"][d.detail["preempt"]] > d.detail["p_satisfied"]["carried"]
    assert policy.preempt(scene, d.params, "L2/T0") is None  # already there: nothing to change
    off = build_policy(compose_config(["framework=f4", "framework.preempt=false"]))
    assert off.preempt(scene, Params(0.0, 0.0), "L2/T0") is None


def test_the_no_learning_control_never_learns():
    p = build_policy(compose_config(["framework=f4_static"]))
    assert isinstance(p, F4WithoutLearning)
    p.rebuild(_history())
    assert p.beliefs == {}
    for rec in _history():
        p.learn(rec)
    assert p.beliefs == {}


# -- config ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("override", "words"),
    [
        ("framework.temperature=nan", "framework.temperature"),
        ("framework.temperature=0", "framework.temperature"),
        ("framework.rater.noise_sd=inf", "framework.rater.noise_sd"),
        ("framework.prior.scale_pct.stair_ascent=45", "framework.prior.scale_pct.stair_ascent"),
        ("framework.guards.per_session=1.5", "framework.guards.per_session"),
    ],
)
def test_bad_f4_settings_are_refused_by_name(override, words):
    from exorun.app.config import validate

    with pytest.raises(ConfigError, match=words.replace(".", r"\.")):
        validate(compose_config(["framework=f4", override]))


def test_a_prior_must_name_every_task():
    cfg = compose_config(["framework=f4"])
    values = dict(cfg.framework)
    values.pop("_target_")
    prior = dict(values["prior"])
    prior["scale_pct"] = {"level_ground_walking": 10.0}
    values["prior"] = prior
    with pytest.raises(ConfigError, match="missing ramp_ascent"):
        F4Settings.load(values)


def test_the_tabulated_normal_cdf_matches_scipy():
    from scipy.special import ndtr

    from exorun.frameworks.preference import normal_cdf

    z = np.linspace(-12, 12, 20001)
    assert np.abs(normal_cdf(z) - ndtr(z)).max() < 1e-6


def test_the_listed_distribution_is_what_propose_draws_from(policy):
    request, current = interp("both", "increase", scale_pct=16.0, delay_s=0.15), Params(10.0, 0.1)
    dist = policy.action_distribution(request, current, "L1/T0/I1")
    assert sum(p for _, p in dist) == pytest.approx(1.0)
    assert all(s.scale_pct > 10.0 and s.delay_s > 0.1 for s, _ in dist)  # inside the stated direction
    chosen = policy.propose(request, current, "L1/T0/I1")
    assert dict((s, p) for s, p in dist)[chosen.params] == pytest.approx(chosen.detail["propensity"])


def test_a_vague_request_can_be_answered_by_the_best_guess_deterministically():
    p = build_policy(compose_config(["framework=f4", "framework.vague=best"]))
    request, current = interp("none", "none"), Params(2.0, 0.02)
    a = p.propose(request, current, "L1/T0/I1")
    b = p.propose(request, current, "L2/T3/I1")
    assert a.params == b.params and a.detail["propensity"] == 1.0  # no draw: the same for any label
    assert p.action_distribution(request, current, "L1/T0/I1") == [(a.params, 1.0)]
    assert a.params.scale_pct > current.scale_pct  # "not this" at a very weak setting: the belief is above it
