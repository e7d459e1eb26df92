import itertools
import json

import numpy as np
import pytest

from exorun.perception.asr import Utterance
from exorun.records.interaction import Interaction
from exorun.records.jsonl import read_jsonl
from exorun.records.validate import read_interactions, validate_record
from exorun.session.ports import BaseParticipant
from exorun.session.states import TRANSITIONS, State, TransitionError, check_transition

VOLATILE = ("timestamp", "session_id", "record_id", "latency_s")


def _stable(records):
    """Records as dicts (typed ones as their file line) without the fields that differ run to run."""
    as_dicts = [r.to_dict() if isinstance(r, Interaction) else r for r in records]
    return [{k: v for k, v in r.items() if k not in VOLATILE} for r in as_dicts]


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
    assert records == [r.to_dict() for r in result.records] and len(records) > 5
    assert [Interaction.from_dict(r) for r in records] == result.records  # typed, and back without loss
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
    result, _ = run_session(make_cfg("user=p1", "seed=2", "bandit.mask=strict"))
    checked = {"more scale": 0, "less delay": 0}
    for r in result.records:
        i = r.interpretation
        before, after = r.params_before, r.params_after
        if i.parameters_to_change == "scale" and i.direction == "increase" and before.scale_pct < 30:
            checked["more scale"] += 1
            assert after.scale_pct > before.scale_pct
            assert after.delay_s == before.delay_s
        if i.parameters_to_change == "delay" and i.direction == "decrease" and before.delay_s > 0:
            checked["less delay"] += 1
            assert after.delay_s < before.delay_s
            assert after.scale_pct == before.scale_pct
    # Both masks were exercised (a changed run that asks for neither would check nothing).
    assert all(checked.values()), f"the run no longer asks for both changes: {checked}; pick another seed"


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
    history = read_interactions(store / "p1" / "history.jsonl")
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
    x = rebuilt.encoder.encode(history[-1].interpretation)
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


# -- the parts' protocols -----------------------------------------------------------------------
def test_the_participants_trackers_and_speech_satisfy_the_session_ports(make_cfg, tmp_path):
    from exorun.app.console import HumanParticipant
    from exorun.app.factory import build_participant, build_world
    from exorun.perception.asr import TextSpeech, WhisperSpeech
    from exorun.session.ports import BaseParticipant, Participant, Tracker
    from exorun.tracking.mlflow_tracker import MlflowTracker, NullTracker
    from exorun.tracking.sync import BackgroundTracker

    cfg = make_cfg()
    simulated = build_participant(cfg, build_world(cfg))
    human = HumanParticipant("P01", ask=lambda prompt: "")
    for participant in (simulated, human):
        assert isinstance(participant, BaseParticipant) and isinstance(participant, Participant)
    assert (simulated.kind, simulated.patience_iterations) == ("simulated", cfg.user.patience_iterations)
    assert (human.kind, human.patience_iterations) == ("human", None)  # no limit of the participant's own
    assert simulated.finish("s") is None and simulated.observe({}, {}) is None and simulated.reprompt("x") is None
    for tracker in (NullTracker, MlflowTracker, BackgroundTracker):
        assert issubclass(tracker, Tracker), tracker
    assert (TextSpeech.name, WhisperSpeech.name) == ("text", "whisper")


# -- one iteration step (no files) ----------------------------------------------------------------
class Scripted(BaseParticipant):
    """A participant that says and rates what the test scripts."""

    def __init__(self, says, ratings, patience=None):
        self.says, self.ratings = list(says), list(ratings)
        self.patience_iterations = patience
        self.asked, self.rated, self.reprompted = [], [], []

    def begin_task(self, task, environment):
        pass

    def wants_episode(self, current, label):
        return True

    def utter(self, current, label):
        self.asked.append(label)
        said = self.says.pop(0)
        return said if isinstance(said, Utterance) else Utterance(text=said)

    def rate(self, current, label):
        self.rated.append((current, label))
        return self.ratings.pop(0)

    def reprompt(self, reason):
        self.reprompted.append(reason)


class Bench:
    """A device that applies what it is given and records the walks."""

    def __init__(self):
        self.applied, self.walked = [], []

    def apply(self, params):
        self.applied.append(params)
        return params

    def walk(self, duration_s, label):
        self.walked.append((duration_s, label))


def _step(make_cfg, participant, *overrides, **kw):
    from exorun.app.factory import build_interpreter, build_policy
    from exorun.session.step import IterationStep

    cfg = make_cfg(*overrides)
    policy = build_policy(cfg)
    policy.rebuild([])
    device = Bench()
    step = IterationStep(participant, build_interpreter(cfg), policy, device, trial_walk_s=3.0, **kw)
    return step, device


def _at(iteration=1, **kw):
    from exorun.session.step import Position
    from exorun.types import Params

    fields = {
        "lap": 1,
        "task": "ramp_ascent",
        "task_index": 1,
        "episode": 2,
        "iteration": iteration,
        "params": Params(15.0, 0.15),
        "pitch_rel_deg": 5.123456,
        "frame": None,
    }
    return Position(**(fields | kw))


STAMP_ARGS = ("sid", "p1", "f3", 0)


def test_a_step_hears_interprets_proposes_applies_walks_and_rates(make_cfg, tmp_path, monkeypatch):
    from exorun.records.interaction import Interaction
    from exorun.session.step import Stamp, Stepped

    monkeypatch.chdir(tmp_path)
    participant = Scripted(["more help please, it is too weak"], [3])
    step, device = _step(make_cfg, participant)
    out = step.run(_at(), Stamp(*STAMP_ARGS))
    assert isinstance(out, Stepped) and isinstance(out.interaction, Interaction)
    rec = out.interaction.to_dict()
    validate_record(rec)
    assert rec["record_id"] == "sid/L1/T1/I1" and (rec["participant"], rec["framework"], rec["seed"]) == ("p1", "f3", 0)
    assert (rec["task"], rec["task_index"], rec["episode"], rec["iteration"]) == ("ramp_ascent", 1, 2, 1)
    assert rec["transcript"] == "more help please, it is too weak" and rec["pelvis_pitch_deg"] == 5.1235
    assert rec["params_before"] == {"scale_pct": 15.0, "delay_s": 0.15}
    assert device.applied == [out.applied] and rec["params_after"] == out.applied.to_dict()
    assert device.walked == [(3.0, "L1/T1/I1")] and participant.rated == [(out.applied, "L1/T1/I1")]
    assert rec["interpretation"]["direction"] == "increase" and rec["params_after"]["scale_pct"] > 15.0
    assert (rec["likert"], rec["reward"], rec["episode_end"]) == (3, pytest.approx(-1 / 3), None)
    assert rec["speech"] == {"source": "text", "reprompts": 0, "audio": [], "asr": {"source": "text"}}
    assert set(rec["latency_s"]) == {"speech", "asr", "interpreter", "policy"}
    assert not out.no_change and out.notice is None
    assert list(tmp_path.iterdir()) == []  # a step writes nothing


def test_a_step_reprompts_silence_and_ends_the_episode_when_nothing_is_heard(make_cfg):
    from exorun.session.step import Stamp, Stepped, Unintelligible

    participant = Scripted(["", "   ", "a bit more support"], [5])
    step, _ = _step(make_cfg, participant)
    out = step.run(_at(), Stamp(*STAMP_ARGS))
    assert isinstance(out, Stepped)
    assert participant.asked == ["L1/T1/I1", "L1/T1/I1/R1", "L1/T1/I1/R2"]
    assert participant.reprompted == ["empty feedback", "empty feedback"]
    assert out.interaction.speech["reprompts"] == 2 and out.interaction.episode_end == "satisfied"

    participant = Scripted(["", "", ""], [])
    step, device = _step(make_cfg, participant, max_reprompts=2)
    out = step.run(_at(), Stamp(*STAMP_ARGS))
    assert isinstance(out, Unintelligible)
    assert out.notice == "no intelligible feedback after 2 re-prompts; episode ended"
    assert len(participant.reprompted) == 2  # not after the last attempt
    assert participant.rated == [] and device.applied == [] and device.walked == []  # no policy step


@pytest.mark.parametrize(
    ("overrides", "patience", "iteration", "likert", "end"),
    [
        ((), None, 1, 5, "satisfied"),
        ((), None, 5, 4, None),  # no patience limit of the participant's own
        ((), 3, 3, 4, "gave_up"),
        ((), 3, 2, 4, None),
        (("framework.max_iterations=4",), 3, 4, 4, "iteration_cap"),  # the system's cap comes first
        (("framework=f3_single",), None, 1, 2, "single_shot"),
    ],
)
def test_a_step_says_why_the_episode_ends(make_cfg, overrides, patience, iteration, likert, end):
    from exorun.session.step import Stamp

    participant = Scripted(["too weak, more help"], [likert], patience=patience)
    step, _ = _step(make_cfg, participant, *overrides)
    assert step.run(_at(iteration), Stamp(*STAMP_ARGS)).interaction.episode_end == end


def test_a_step_hands_audio_to_its_sink_and_keeps_what_the_speech_heard(make_cfg):
    from exorun.perception.asr import Heard
    from exorun.perception.audio import Audio
    from exorun.session.step import Stamp

    class Ears:
        name = "ears"

        def listen(self, utterance):
            ok = utterance.intended_text != "mumble"
            return Heard(utterance.intended_text, ok, "" if ok else "unintelligible", {"latency_s": 0.25})

    clip = Audio(np.zeros(1600, dtype=np.float32), 16000)
    said = [Utterance(audio=clip, intended_text="mumble"), Utterance(audio=clip, intended_text="more help please")]
    kept = []

    def sink(label, audio):
        kept.append((label, audio))
        return f"audio/{label.replace('/', '_')}.wav"

    participant = Scripted(said, [4])
    step, _ = _step(make_cfg, participant, speech=Ears(), keep_audio=sink)
    speech = step.run(_at(), Stamp(*STAMP_ARGS)).interaction.speech
    assert [label for label, _ in kept] == ["L1/T1/I1", "L1/T1/I1/R1"] and kept[0][1] is clip
    assert speech["audio"] == ["audio/L1_T1_I1.wav", "audio/L1_T1_I1_R1.wav"]
    assert speech["source"] == "ears" and speech["reprompts"] == 1 and speech["intended_text"] == "more help please"
    assert participant.reprompted == ["unintelligible"]

    step, _ = _step(make_cfg, Scripted(said[1:], [4]), speech=Ears(), keep_audio=None)  # keep_audio=false
    assert step.run(_at(), Stamp(*STAMP_ARGS)).interaction.speech["audio"] == []


# -- the run store ---------------------------------------------------------------------------------
def _store(run_dir, participant="p1", framework="f3", seed=0):
    from exorun.session.runstore import RunStore

    store = RunStore(run_dir)
    return store, store.open(participant, framework, seed)


def test_the_run_store_creates_session_json_and_a_resume_reopens_it(tmp_path):
    import hashlib

    run = tmp_path / "run"
    run.mkdir()
    (run / "config.yaml").write_text("seed: 0\nuser:\n  id: p1\n")
    store, sid = _store(run)
    assert not store.resumed and sid.startswith("p1-f3-")
    meta = json.loads((run / "session.json").read_text())
    assert (meta["session_id"], meta["participant"], meta["framework"], meta["seed"]) == (sid, "p1", "f3", 0)
    assert meta["config_sha256"] == hashlib.sha256((run / "config.yaml").read_bytes()).hexdigest()
    store.close()
    again, sid2 = _store(run)
    assert again.resumed and sid2 == sid
    again.close()
    without, _ = _store(tmp_path / "in_process")  # no config.yaml: an in-process session
    assert json.loads((tmp_path / "in_process" / "session.json").read_text())["config_sha256"] is None
    without.close()


def test_the_run_store_refuses_another_runs_config_or_session_json(tmp_path):
    from exorun.errors import CorruptFileError

    run = tmp_path / "run"
    (run / ".hydra").mkdir(parents=True)
    for path in (run / "config.yaml", run / ".hydra" / "config.yaml"):
        path.write_text("seed: 0\nuser:\n  id: p1\n")
    store, _ = _store(run)
    store.close()
    (run / "interactions.jsonl").unlink()

    (run / "config.yaml").write_text("seed: 7\nuser:\n  id: p2\n")
    with pytest.raises(CorruptFileError, match="no longer matches the run it belongs to") as err:
        _store(run, "p2", "f3", 7)
    assert "changed: seed, user.id" in str(err.value)
    assert f"cp {run / '.hydra' / 'config.yaml'} {run / 'config.yaml'}" in str(err.value)
    assert not (run / "interactions.jsonl").exists()  # refused before a run file was opened

    (run / "config.yaml").write_text((run / ".hydra" / "config.yaml").read_text())
    with pytest.raises(CorruptFileError, match="unchanged since the run began") as err:
        _store(run, "p1", "f3", 3)  # config.yaml is the run's own: session.json is what differs
    assert str(err.value).startswith(f"{run / 'session.json'} does not match")
    assert "seed 3 where session.json says 0" in str(err.value)

    meta = json.loads((run / "session.json").read_text())
    (run / "session.json").write_text(json.dumps({**meta, "config_sha256": None}))  # a run from before the hash
    with pytest.raises(CorruptFileError, match=r"it has participant 'p2' where session\.json says 'p1'"):
        _store(run, "p2", "f3", 0)


def test_the_run_store_writes_and_reads_back_what_a_resume_needs(make_cfg, tmp_path):
    from exorun.session.step import Stamp

    store, sid = _store(tmp_path / "run")
    step, _ = _step(make_cfg, Scripted(["more help please"] * 2, [3, 4]))
    typed = [step.run(_at(i), Stamp(sid, "p1", "f3", 0)).interaction for i in (1, 2)]
    for rec in typed:
        store.append_record(rec)
    records = [r.to_dict() for r in typed]
    store.append_checkpoint("start", {"params": {"scale_pct": 0.0, "delay_s": 0.0}})
    store.append_checkpoint("L1/T1/I1", {"params": records[0]["params_after"]})
    progress = {"lap": 1, "task_index": 0, "task": "x", "params": records[1]["params_after"], "episode": 1}
    store.append_progress({**progress, "timestamp": "2025-01-01T00:00:00+00:00"})
    store.append_event({"seq": 1})
    store.close()
    assert not store.finished
    store.write_summary({"interactions": 2})
    assert store.finished and json.loads((tmp_path / "run" / "summary.json").read_text()) == {"interactions": 2}

    again, _ = _store(tmp_path / "run")
    assert again.read_records() == typed
    assert again.read_checkpoints() == {
        "start": (1, {"params": {"scale_pct": 0.0, "delay_s": 0.0}}),
        "L1/T1/I1": (2, {"params": records[0]["params_after"]}),
    }
    assert [p["params"] for p in again.read_progress()] == [records[1]["params_after"]]
    assert again.read_episodes() == []
    err = again.refused_checkpoint(2, ValueError("too many ticks"))
    assert str(err).startswith(f"{tmp_path / 'run' / 'device.jsonl'} line 2 is a checkpoint the device refuses")
    assert str(err).endswith("no longer exactly like an uninterrupted run.")
    again.close()


def test_the_run_store_reads_back_only_the_frames_it_wrote(tmp_path):
    import os

    from exorun.errors import CorruptFileError
    from exorun.types import Frame

    store, _ = _store(tmp_path / "run")
    pixels = np.random.default_rng(0).integers(0, 256, (12, 16, 3), dtype=np.uint8)
    name = store.save_frame(1, 2, 3, Frame(pixels, "sim:L1/T2/E"))
    assert name == "frames/L1_T2_E3.png"
    frame = store.load_frame(4, name, "sim:L1/T2/E")
    assert np.array_equal(frame.rgb, pixels) and frame.source == "sim:L1/T2/E"  # lossless

    def refused(problem):
        with pytest.raises(CorruptFileError) as err:
            store.load_frame(4, name, "sim")
        assert str(err.value).startswith(f"{tmp_path / 'run' / 'episodes.jsonl'} line 4 names the episode's frame")
        assert problem in str(err.value) and "remove line 4 of episodes.jsonl" in str(err.value)

    (tmp_path / "run" / name).write_bytes(b"not a png")
    refused("is not a readable image")
    (tmp_path / "run" / name).unlink()
    refused("does not exist")
    (tmp_path / "elsewhere.png").write_bytes(b"")
    os.symlink(tmp_path / "elsewhere.png", tmp_path / "run" / name)
    refused("outside the run directory, so exorun did not open it")
    store.close()


# -- record listeners (fault injection) ------------------------------------------------------------
def test_record_listeners_hear_each_record_once_it_is_durable_and_before_the_history(make_cfg, tmp_path):
    from exorun.app.factory import build_components, session_spec
    from exorun.session.session import Session

    cfg = make_cfg("track.laps=1")
    run = tmp_path / "r"
    heard = []

    def listener(record, count):
        on_disk = read_jsonl(run / "interactions.jsonl")
        history = read_jsonl(run / "participants" / "p1" / "history.jsonl")
        heard.append((count, on_disk[-1] == record.to_dict(), len(on_disk), len(history)))

    result = Session(session_spec(cfg), build_components(cfg, run, tmp_path), run, record_listeners=[listener]).run()
    n = len(result.records)
    assert n > 2 and heard == [(i, True, i, i - 1) for i in range(1, n + 1)]


def test_the_kill_fault_fires_once_the_run_file_holds_n_records(make_cfg, tmp_path, monkeypatch):
    import os
    import signal

    import exorun.session.faults as faults
    from exorun.app.factory import build_components, session_spec
    from exorun.session.session import Session

    assert faults.injected_faults(None) == []
    (fault,) = faults.injected_faults(3)
    assert isinstance(fault, faults.SigkillAfterRecords) and fault.records == 3
    run = tmp_path / "r"
    kills = []

    def kill(pid, sig):  # what the process would see at that moment, instead of dying
        history = read_jsonl(run / "participants" / "p1" / "history.jsonl")
        kills.append((pid, sig, len(read_jsonl(run / "interactions.jsonl")), len(history)))

    monkeypatch.setattr(faults.os, "kill", kill)
    cfg = make_cfg("track.laps=1")
    Session(session_spec(cfg), build_components(cfg, run, tmp_path), run, record_listeners=[fault]).run()
    assert kills == [(os.getpid(), signal.SIGKILL, 3, 2)]
