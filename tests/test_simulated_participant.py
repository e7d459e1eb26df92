from collections import Counter

from exorun.interpret.rules import parse_intent
from exorun.types import Params


def _participant(make_cfg, user="p1"):
    from exorun.app.factory import build_participant, build_world

    cfg = make_cfg(f"user={user}")
    return build_participant(cfg, build_world(cfg)), cfg


def test_ratings_fall_with_distance_and_delay_is_harder_to_feel(make_cfg):
    p, cfg = _participant(make_cfg)
    p.begin_task("level_ground_walking", "indoor")
    pref = cfg.user.preferences.level_ground_walking
    best = Params(pref.scale_pct, pref.delay_s)

    def mean_rating(params):
        return sum(p.rate(params, f"r{i}") for i in range(200)) / 200

    assert mean_rating(best) > 6.3
    assert mean_rating(Params(pref.scale_pct - 10, pref.delay_s)) < mean_rating(
        Params(pref.scale_pct - 5, pref.delay_s)
    )
    # A tenth of each range: 3 % of scale is felt more than 0.03 s of delay.
    assert mean_rating(Params(pref.scale_pct - 3, pref.delay_s)) < mean_rating(
        Params(pref.scale_pct, pref.delay_s + 0.03)
    )


def test_speech_mix_direction_and_variety(make_cfg):
    p, cfg = _participant(make_cfg, "p3")
    p.begin_task("ramp_ascent", "indoor")
    pref = cfg.user.preferences.ramp_ascent
    current = Params(pref.scale_pct - 8, pref.delay_s - 0.08)  # both should increase
    said = [p.speak(current, f"s{i}") for i in range(400)]
    parsed = Counter(parse_intent(s) for s in said)
    scale = sum(v for (param, _), v in parsed.items() if param == "scale")
    delay = sum(v for (param, _), v in parsed.items() if param == "delay")
    assert scale > delay > 0
    assert parsed[("scale", "decrease")] == 0  # scale direction is felt reliably
    wrong = parsed[("delay", "decrease")] / max(1, delay)
    assert 0.1 < wrong < 0.6  # p3 sometimes asks for the wrong delay direction
    assert len(set(said)) >= 8


def test_wants_episode_only_when_unsatisfied(make_cfg):
    p, cfg = _participant(make_cfg)
    p.begin_task("stair_ascent", "indoor")
    pref = cfg.user.preferences.stair_ascent
    assert not any(p.wants_episode(Params(pref.scale_pct, pref.delay_s), f"w{i}") for i in range(30))
    assert all(p.wants_episode(Params(0.0, 0.3), f"w{i}") for i in range(30))
