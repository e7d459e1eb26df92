"""The simulated participant: its rating model's properties (JND, asymmetry, contrast, fatigue,
drift, lapses), what it means to say, and its oracle file. Fast: no session is run here."""

from collections import Counter

import numpy as np
import pytest

from exorun.errors import ConfigError
from exorun.records.jsonl import read_jsonl
from exorun.records.validate import check_oracle
from exorun.sim.intent import SpeechSettings, choose_intent
from exorun.sim.rating import (
    PerceptionSettings,
    comfort,
    felt_loss,
    latent_rating,
    rating_probabilities,
    sample_rating,
    session_preference,
)
from exorun.types import Params

PREF = Params(20.0, 0.10)


def _perception(**over) -> PerceptionSettings:
    base = dict(
        scale_weight_per_pct=0.45, delay_weight_per_s=14.0, scale_jnd_pct=1.5, delay_jnd_s=0.04,
        too_strong_factor=1.3, too_late_factor=1.0, contrast_gain=0.3, noise_sd=0.6, lapse_rate=0.04,
        fatigue_per_trial=0.015, drift_scale_sd_pct=1.5, drift_delay_sd_s=0.015,
    )  # fmt: skip
    return PerceptionSettings(**{**base, **over})


def _participant(make_cfg, tmp_path=None, user="p1", *overrides):
    from exorun.app.factory import build_participant, build_world

    cfg = make_cfg(f"user={user}", *overrides)
    return build_participant(cfg, build_world(cfg), tmp_path), cfg


# -- feeling and rating ------------------------------------------------------------------------------
def test_errors_inside_the_jnd_are_not_felt_beyond_it_they_are():
    p = _perception()
    assert felt_loss(Params(PREF.scale_pct + 1.4, PREF.delay_s - 0.039), PREF, p).total == 0.0
    assert felt_loss(Params(PREF.scale_pct - 1.6, PREF.delay_s), PREF, p).scale_loss > 0.0
    assert felt_loss(Params(PREF.scale_pct, PREF.delay_s + 0.05), PREF, p).delay_loss > 0.0


def test_delay_is_much_harder_to_feel_than_scale():
    """A tenth of each range: 3 % of scale costs more than 0.03 s of delay (which is inside the JND)."""
    p = _perception()
    assert felt_loss(Params(PREF.scale_pct - 3, PREF.delay_s), PREF, p).total > 0.5
    assert felt_loss(Params(PREF.scale_pct, PREF.delay_s + 0.03), PREF, p).total == 0.0
    assert (
        felt_loss(Params(PREF.scale_pct, PREF.delay_s + 0.3 * 0.5), PREF, p).total
        < felt_loss(Params(PREF.scale_pct + 30 * 0.5, PREF.delay_s), PREF, p).total
    )


def test_too_strong_is_disliked_more_than_too_weak():
    p = _perception()
    assert felt_loss(Params(26.0, 0.10), PREF, p).total > felt_loss(Params(14.0, 0.10), PREF, p).total
    symmetric = _perception(too_strong_factor=1.0)
    assert felt_loss(Params(26.0, 0.10), PREF, symmetric).total == pytest.approx(
        felt_loss(Params(14.0, 0.10), PREF, symmetric).total
    )


def test_contrast_an_improvement_feels_better_than_the_same_setting_met_cold():
    p = _perception()
    now = comfort(1.5, 0, p)
    assert (
        latent_rating(now, comfort(4.0, 0, p), p)
        > latent_rating(now, None, p)
        > latent_rating(now, comfort(0.0, 0, p), p)
    )
    assert latent_rating(now, comfort(4.0, 0, p), _perception(contrast_gain=0.0)) == now


def test_fatigue_lowers_comfort_over_a_session():
    p = _perception()
    assert comfort(0.0, 20, p) < comfort(0.0, 0, p)
    assert comfort(0.0, 20, _perception(fatigue_per_trial=0.0)) == comfort(0.0, 0, p)


def test_drift_varies_the_preference_between_sessions_and_does_not_grow_with_order():
    p = _perception(drift_scale_sd_pct=2.0, drift_delay_sd_s=0.02)
    days = [session_preference(PREF, np.random.default_rng(i), p) for i in range(2000)]
    offsets = np.array([d.scale_pct - PREF.scale_pct for d in days])
    assert 1.7 < offsets.std() < 2.3 and abs(offsets.mean()) < 0.2
    # Independent draws: the 1000th session is no further from the stable preference than the first.
    assert abs(np.abs(offsets[:1000]).mean() - np.abs(offsets[1000:]).mean()) < 0.2
    still = _perception(drift_scale_sd_pct=0.0, drift_delay_sd_s=0.0)
    assert session_preference(PREF, np.random.default_rng(0), still) == PREF


def test_the_likelihood_is_the_sampler():
    """`rating_probabilities` (the twin's likelihood) matches `sample_rating`'s frequencies."""
    p = _perception()
    for latent in (1.2, 4.4, 6.8):
        rng = np.random.default_rng(0)
        counts = np.bincount([sample_rating(latent, rng, p) for _ in range(20000)], minlength=8)[1:]
        probs = rating_probabilities(np.array([latent]), p.noise_sd, p.lapse_rate)[0]
        assert probs.sum() == pytest.approx(1.0)
        assert np.abs(counts / counts.sum() - probs).max() < 0.015


def test_lapses_rate_something_unrelated():
    rng = np.random.default_rng(1)
    careful = [sample_rating(7.0, rng, _perception(lapse_rate=0.0, noise_sd=0.3)) for _ in range(500)]
    lapsing = [sample_rating(7.0, rng, _perception(lapse_rate=0.3, noise_sd=0.3)) for _ in range(500)]
    assert min(careful) >= 6 and min(lapsing) <= 2


@pytest.mark.parametrize(
    "key, value", [("noise_sd", float("nan")), ("lapse_rate", 1.5), ("delay_jnd_s", -0.1), ("noise_sd", float("inf"))]
)
def test_bad_perception_values_are_refused_by_name(key, value):
    with pytest.raises(ConfigError, match=rf"user\.perception\.{key}"):
        _perception(**{key: value})


# -- what the person means -----------------------------------------------------------------------------
def _speech(**over) -> SpeechSettings:
    base = dict(
        scale_salience=1.6, perceive_sd=0.4, p_both=0.3, p_vague=0.03, p_misattribution=0.08,
        p_wrong_delay_direction=0.3, small_loss=1.0, large_loss=2.5, p_filler=0.25, p_hedge=0.2,
        p_disfluency=0.1, p_negation=0.25, p_comparison=0.3, p_task_mention=0.2, p_number=0.08,
    )  # fmt: skip
    return SpeechSettings(**{**base, **over})


def test_intents_follow_the_felt_error_with_salience_and_mistakes():
    p, s = _perception(), _speech()
    walked = Params(PREF.scale_pct - 8, PREF.delay_s - 0.12)  # both should increase
    rng = np.random.default_rng(0)
    meant = [choose_intent(felt_loss(walked, PREF, p), walked, PREF, rng, s) for _ in range(3000)]
    said = Counter((m.intent.parameter, m.intent.direction) for m in meant)
    how = Counter(m.attribution for m in meant)
    assert said[("scale", "increase")] > said[("delay", "increase")] > said[("delay", "decrease")] > 0
    assert said[("both", "increase")] > 0 and said[("none", "none")] > 0
    # Scale's direction is wrong only when the person blames scale for something else.
    faithful_scale = [m for m in meant if m.intent.parameter == "scale" and m.attribution == "faithful"]
    assert all(m.intent.direction == "increase" for m in faithful_scale)
    assert 0.04 < how["misattributed"] / len(meant) < 0.12
    # A larger error is more often "a lot".
    far = Params(PREF.scale_pct - 12, PREF.delay_s)
    near = Params(PREF.scale_pct - 3, PREF.delay_s)
    large = [
        np.mean([choose_intent(felt_loss(w, PREF, p), w, PREF, rng, s).intent.intensity == "large" for _ in range(500)])
        for w in (far, near)
    ]
    assert large[0] > 0.8 > 0.2 > large[1]


def test_a_small_loss_above_a_large_one_is_refused():
    with pytest.raises(ConfigError, match=r"user\.speech\.small_loss"):
        _speech(small_loss=3.0, large_loss=2.0)


# -- the participant --------------------------------------------------------------------------------------
def test_wants_episode_only_when_unsatisfied(make_cfg):
    p, cfg = _participant(make_cfg, None, "p1", "user.perception.lapse_rate=0.0")
    p.begin_task("stair_ascent", "indoor")
    pref = cfg.user.preferences.stair_ascent
    assert not any(p.wants_episode(Params(pref.scale_pct, pref.delay_s), f"L1/T{i}") for i in range(30))
    assert all(p.wants_episode(Params(0.0, 0.3), f"L1/T{i}") for i in range(30))


def test_the_oracle_has_one_line_per_utterance_and_a_resumed_participant_reads_it_back(make_cfg, tmp_path):
    p, _ = _participant(make_cfg, tmp_path)
    p.begin_task("ramp_ascent", "indoor")
    settings = [Params(5.0, 0.25), Params(12.0, 0.2), Params(18.0, 0.1)]
    said = [p.speak(s, f"L1/T1/I{i + 1}") for i, s in enumerate(settings)]
    lines = read_jsonl(tmp_path / "oracle.jsonl", check=check_oracle)
    assert [line["label"] for line in lines] == ["L1/T1/I1", "L1/T1/I2", "L1/T1/I3"]
    assert all(line["task"] == "ramp_ascent" and line["lap"] == 1 and line["episode"] == 1 for line in lines)
    assert {"parameter", "direction", "intensity"} <= set(lines[0]["intended"])
    assert lines[0]["hidden"]["comparison"] is None and lines[1]["hidden"]["comparison"] is not None
    rated = p.rate(settings[2], "L1/T1/I3")  # ... and the kill came before the record
    # A resumed session's participant (a new object on the same run directory) continues exactly.
    again, _ = _participant(make_cfg, tmp_path)
    again.begin_task("ramp_ascent", "indoor")
    assert again.speak(settings[2], "L1/T1/I3") == said[2]  # the words heard before the kill
    assert again.rate(settings[2], "L1/T1/I3") == rated
    lines = read_jsonl(tmp_path / "oracle.jsonl", check=check_oracle)
    # Nothing written twice: three utterances, one rating.
    assert [line["event"] for line in lines] == ["utterance"] * 3 + ["rated"]
    again.begin_task("ramp_descent", "indoor")
    again.speak(settings[0], "L1/T2/I1")
    assert read_jsonl(tmp_path / "oracle.jsonl")[-1]["episode"] == 2


def test_each_session_is_another_day(make_cfg):
    """Drift: the F1 and F3 sessions of one person meet different draws of the same preference."""
    f1, cfg = _participant(make_cfg, None, "p1", "framework=f1")
    f3, _ = _participant(make_cfg, None, "p1", "framework=f3")
    again, _ = _participant(make_cfg, None, "p1", "framework=f3")
    assert f1._today != f3._today and f3._today == again._today
    stable = cfg.user.preferences.level_ground_walking
    assert f3._today["level_ground_walking"] != Params(stable.scale_pct, stable.delay_s)


def test_on_the_device_path_the_person_rates_what_was_delivered(make_cfg):
    """With a felt board (hardware=mock) the rating follows the delivered assistance: a setting
    the motors delivered at the preference rates high even when the applied value was far off (a
    clamp), and the applied preference rates low when the delivery fell short."""
    from exorun.sim.felt import Stride, attach_felt, summarize

    p, cfg = _participant(make_cfg, None, "p1", "user.perception.lapse_rate=0.0")
    board = attach_felt(p._world)
    pref = cfg.user.preferences.level_ground_walking
    p.begin_task("level_ground_walking", "indoor")

    def walk(felt_scale_pct: float, t_s: float) -> None:
        stride = Stride(felt_scale_pct, float(pref.delay_s), 5.0, start_s=t_s)
        board.tick(t_s + 1.0)
        board.publish(stride, summarize([stride]))

    labels = [f"L1/T0/I{i}" for i in range(1, 41)]
    delivered_low, delivered_right = [], []
    for i, label in enumerate(labels):
        applied = Params(pref.scale_pct, pref.delay_s)
        p.speak(applied, label)  # marks the walk's start on the rig's clock
        walk(pref.scale_pct - 12.0 if i % 2 else pref.scale_pct, 10.0 * i + 5.0)
        (delivered_low if i % 2 else delivered_right).append(p.rate(applied, label))
    assert np.mean(delivered_right) - np.mean(delivered_low) > 3.0
    # Without the board (hardware=sim) the same applied setting is felt as applied.
    p._world.felt = None
    assert np.mean([p.rate(Params(pref.scale_pct, pref.delay_s), lab) for lab in labels]) > 5.5


def test_a_resumed_participant_on_the_device_path_speaks_of_the_walk_it_rated(make_cfg, tmp_path):
    """After a kill the new process has measured no stride yet: the next utterance is about the
    walk the last rating recorded, exactly as the uninterrupted participant's."""
    from exorun.sim.felt import Stride, attach_felt, summarize

    def person(run_dir):
        p, _ = _participant(make_cfg, run_dir)
        return p, attach_felt(p._world)

    def walk(board, felt_scale_pct, t_s):
        stride = Stride(felt_scale_pct, 0.05, 5.0, start_s=t_s)
        board.tick(t_s + 1.0)
        board.publish(stride, summarize([stride]))

    runs = {}
    for name in ("uninterrupted", "killed"):
        p, board = person(tmp_path / name)
        p.begin_task("level_ground_walking", "indoor")
        walk(board, 4.0, 1.0)  # the task walk
        p.speak(Params(15.0, 0.15), "L1/T0/I1")
        walk(board, 9.0, 3.0)  # the trial walk: the applied 30 % delivered as 9 % (a clamp)
        p.rate(Params(30.0, 0.15), "L1/T0/I1")
        if name == "killed":  # a new process: a new board with no strides on it
            p, board = person(tmp_path / name)
            p.begin_task("level_ground_walking", "indoor")
        runs[name] = (p.speak(Params(30.0, 0.15), "L1/T0/I2"), read_jsonl(tmp_path / name / "oracle.jsonl")[-1])
    (said, line), (said_again, line_again) = runs["uninterrupted"], runs["killed"]
    assert line["felt"]["scale_pct"] == 9.0 and line_again["felt"] == line["felt"]
    assert said_again == said and line_again["hidden"]["comparison"] == line["hidden"]["comparison"]


def test_a_reprompt_is_about_the_same_walk(make_cfg, tmp_path):
    from exorun.sim.felt import Stride, attach_felt, summarize

    p, _ = _participant(make_cfg, tmp_path)
    board = attach_felt(p._world)
    p.begin_task("level_ground_walking", "indoor")
    stride = Stride(7.0, 0.05, 5.0, start_s=1.0)
    board.tick(2.0)
    board.publish(stride, summarize([stride]))
    p.speak(Params(20.0, 0.15), "L1/T0/I1")
    p.speak(Params(20.0, 0.15), "L1/T0/I1/R1")
    first, again = read_jsonl(tmp_path / "oracle.jsonl")[-2:]
    assert again["label"] == "L1/T0/I1/R1" and again["felt"] == first["felt"] == {"scale_pct": 7.0, "delay_s": 0.05}
