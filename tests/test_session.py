import itertools
import json

import numpy as np
import pytest

from exorun.records.interaction import validate_record
from exorun.records.jsonl import read_jsonl
from exorun.session.states import TRANSITIONS, State, TransitionError, check_transition

VOLATILE = ("timestamp", "session_id", "record_id", "latency_s")


def _stable(records):
    return [{k: v for k, v in r.items() if k not in VOLATILE} for r in records]


def test_full_session_follows_the_state_machine(make_cfg, run_session):
    result, events = run_session(make_cfg("user=p2"))
    assert result.state is State.DONE
    seq = [(e.src, e.dst) for e in events]
    assert seq[0] == ("setup", "calibrate") and seq[1] == ("calibrate", "lap_start")
    assert seq[-1] == ("lap_end", "done")
    for src, dst in seq:
        assert State(dst) in TRANSITIONS[State(src)]
    assert sum(1 for _, d in seq if d == "task_start") == 10  # 2 laps × 5 tasks
    assert sum(1 for _, d in seq if d == "lap_start") == 2
    on_disk = [json.loads(line) for line in (result.run_dir / "events.jsonl").read_text().splitlines()]
    assert len(on_disk) == len(events)


def test_illegal_transitions_are_refused():
    with pytest.raises(TransitionError):
        check_transition(State.SETUP, State.ITERATION)
    check_transition(State.ITERATION, State.ABORTED)  # abort is always allowed


def test_records_schema_and_loop_rules(make_cfg, run_session):
    cfg = make_cfg("user=p3", "seed=3")
    result, _ = run_session(cfg)
    records = read_jsonl(result.run_dir / "interactions.jsonl")
    assert records == result.records and len(records) > 5
    for r in records:
        validate_record(r)
        assert 0 <= r["params_after"]["scale_pct"] <= 30 and 0 <= r["params_after"]["delay_s"] <= 0.3
        assert r["reward"] == pytest.approx((r["likert"] - 4) / 3)
    by_episode = {}
    for r in records:
        by_episode.setdefault(r["episode"], []).append(r)
    for recs in by_episode.values():
        *middle, last = recs
        assert all(m["likert"] < 5 and m["episode_end"] is None for m in middle)
        assert last["episode_end"] in ("satisfied", "iteration_cap", "gave_up")
        assert (last["likert"] >= 5) == (last["episode_end"] == "satisfied")
        assert len(recs) <= cfg.framework.max_iterations
        for a, b in itertools.pairwise(recs):
            assert b["params_before"] == a["params_after"]
    history = read_jsonl(result.run_dir / "participants" / "p3" / "history.jsonl")
    assert [h["record_id"] for h in history] == [r["record_id"] for r in records]
    summary = json.loads((result.run_dir / "summary.json").read_text())
    assert set(summary["laps"]) == {"lap_1", "lap_2"}
    assert set(summary["laps"]["lap_1"]) >= {
        "episodes",
        "one_shot_rate",
        "no_improvement_rate",
        "mean_terminal_likert",
        "mean_within_episode_gain",
    }


def test_direction_masks_what_the_bandit_picks(make_cfg, run_session):
    result, _ = run_session(make_cfg("user=p1", "seed=1", "bandit.mask=strict"))
    for r in result.records:
        i = r["interpretation"]
        before, after = r["params_before"], r["params_after"]
        if i["parameters_to_change"] == "scale" and i["direction"] == "increase" and before["scale_pct"] < 30:
            assert after["scale_pct"] > before["scale_pct"]
            assert after["delay_s"] == before["delay_s"]
        if i["parameters_to_change"] == "delay" and i["direction"] == "decrease" and before["delay_s"] > 0:
            assert after["delay_s"] < before["delay_s"]
            assert after["scale_pct"] == before["scale_pct"]


def test_same_seed_same_records_different_seed_different(make_cfg, run_session, tmp_path):
    a, _ = run_session(make_cfg("user=p1", "seed=5"), tmp_path / "a")
    b, _ = run_session(make_cfg("user=p1", "seed=5"), tmp_path / "b")
    c, _ = run_session(make_cfg("user=p1", "seed=6"), tmp_path / "c")
    assert _stable(a.records) == _stable(b.records)
    assert _stable(a.records) != _stable(c.records)


def test_history_carries_learning_across_sessions(make_cfg, run_session, tmp_path):
    store = tmp_path / "participants"
    first, _ = run_session(make_cfg("user=p1", "seed=1", f"store.dir={store}"), tmp_path / "s1")
    second, events = run_session(make_cfg("user=p1", "seed=2", f"store.dir={store}"), tmp_path / "s2")
    assert events[0].dst == "lap_start" and events[0].info == {"calibration": "reused"}
    history = read_jsonl(store / "p1" / "history.jsonl")
    assert len(history) == len(first.records) + len(second.records)

    # The rebuilt bandits equal a batch refit on the whole persisted history.
    from exorun.app.factory import build_policy

    cfg = make_cfg("user=p1", "seed=2", f"store.dir={store}")
    rebuilt = build_policy(cfg)
    rebuilt.rebuild(history)
    assert rebuilt.bandits["scale"].counts.sum() > 0
    live = build_policy(cfg)
    live.rebuild(history[: len(first.records)])
    for rec in second.records:
        live.learn(rec)
    x = rebuilt.encoder.encode(history[-1]["interpretation"])
    for p in ("scale", "delay"):
        np.testing.assert_allclose(live.bandits[p].scores(x), rebuilt.bandits[p].scores(x), atol=1e-9)


def test_isolated_by_default(make_cfg, run_session, tmp_path):
    a, _ = run_session(make_cfg("user=p1"), tmp_path / "a")
    b, events = run_session(make_cfg("user=p1"), tmp_path / "b")
    assert events[0].dst == "calibrate"  # no shared store: a fresh participant each run
    assert _stable(a.records) == _stable(b.records)


def test_recalibrate_flag(make_cfg, run_session, tmp_path):
    store = tmp_path / "p"
    run_session(make_cfg(f"store.dir={store}", "track.laps=1"), tmp_path / "a")
    _, events = run_session(make_cfg(f"store.dir={store}", "track.laps=1", "session.recalibrate=true"), tmp_path / "b")
    assert events[0].dst == "calibrate"


def test_exception_aborts_and_zeroes_device(make_cfg, tmp_path):
    from exorun.app.factory import build_components, session_spec
    from exorun.session.session import Session

    cfg = make_cfg()
    parts = build_components(cfg, tmp_path / "r", tmp_path)

    def boom(*a, **k):
        raise RuntimeError("interpreter crashed")

    parts.interpreter.interpret = boom
    events = []
    with pytest.raises(RuntimeError):
        Session(session_spec(cfg), parts, tmp_path / "r", [events.append]).run()
    assert events[-1].dst == "aborted" and "interpreter crashed" in events[-1].info["error"]
    assert parts.device.params.scale_pct == 0.0 and not parts.device.enabled


def test_resume_right_after_an_episode_ended_moves_on(make_cfg, tmp_path):
    """The killed process had finished the episode but not the task: the resumed session must
    not ask the participant about that task again (a second episode would change history)."""
    import shutil

    from exorun.app.factory import build_components, session_spec
    from exorun.session.session import Session

    cfg = make_cfg("user=p2", "seed=4")
    ref = tmp_path / "ref"
    Session(session_spec(cfg), build_components(cfg, ref, tmp_path), ref).run()
    records = read_jsonl(ref / "interactions.jsonl")
    cut = next(i for i, r in enumerate(records) if r["episode_end"] is not None) + 1
    end = records[cut - 1]
    k = tmp_path / "k"
    (k / "participants" / "p2").mkdir(parents=True)
    shutil.copy(ref / "session.json", k / "session.json")
    shutil.copy(ref / "participants" / "p2" / "calibration.json", k / "participants" / "p2" / "calibration.json")
    lines = (ref / "interactions.jsonl").read_text().splitlines(keepends=True)[:cut]
    (k / "interactions.jsonl").write_text("".join(lines))
    (k / "participants" / "p2" / "history.jsonl").write_text("".join(lines))
    progress = [
        p for p in read_jsonl(ref / "progress.jsonl") if (p["lap"], p["task_index"]) < (end["lap"], end["task_index"])
    ]
    (k / "progress.jsonl").write_text("".join(json.dumps(p) + "\n" for p in progress))

    parts = build_components(cfg, k, tmp_path)
    asked = []
    real = parts.participant.wants_episode

    def spy(params, label):
        asked.append(label)
        return real(params, label)

    parts.participant.wants_episode = spy
    result = Session(session_spec(cfg), parts, k).run()
    assert f"L{end['lap']}/T{end['task_index']}" not in asked
    assert _stable(result.records) == _stable(records)
