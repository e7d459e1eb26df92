import pytest

from exorun.metrics.episodes import Episode, episode_metrics, per_lap_metrics
from tests.records import make_record


def test_episode_flags():
    assert Episode(1, "t", (5,)).one_shot
    e = Episode(1, "t", (2, 4, 6))
    assert e.loop_engaged and not e.one_shot and not e.no_improvement and e.gain == 4
    assert Episode(1, "t", (3, 3)).no_improvement
    assert Episode(1, "t", (4, 2)).no_improvement
    assert not Episode(1, "t", (3, 4)).no_improvement  # improved, though not satisfied


def test_episode_metrics_by_hand():
    eps = [
        Episode(1, "a", (6,)),
        Episode(1, "b", (2, 5)),
        Episode(1, "c", (3, 2, 3)),
        Episode(1, "d", (1, 7)),
    ]
    m = episode_metrics(eps)
    assert m["episodes"] == 4
    assert m["one_shot_rate"] == pytest.approx(0.25)
    assert m["no_improvement_rate"] == pytest.approx(0.25)
    assert m["mean_terminal_likert"] == pytest.approx((6 + 5 + 3 + 7) / 4)
    assert m["mean_within_episode_gain"] == pytest.approx((3 + 6) / 2)
    assert m["loop_engaged_episodes"] == 2


def test_empty_lap_has_no_rates():
    m = episode_metrics([])
    assert m["episodes"] == 0 and m["one_shot_rate"] is None


def test_per_lap_from_records_orders_iterations():
    recs = [
        make_record(session_id="s", lap=1, task_index=0, task="x", episode=1, iteration=2, likert=6),
        make_record(session_id="s", lap=1, task_index=0, task="x", episode=1, iteration=1, likert=3),
        make_record(session_id="s", lap=2, task_index=0, task="x", episode=2, iteration=1, likert=5),
    ]
    m = per_lap_metrics(recs, 2)
    assert m["lap_1"]["mean_within_episode_gain"] == 3
    assert m["lap_2"]["one_shot_rate"] == 1.0
