"""The drift scenario of the simulated participant (synthetic): a change point between days
(`user.perception.shift_*` from `shift_day` on), a preferred scale that moves with the trials
walked (`fatigue_shift_scale_pct_per_trial`), and studies over several days (`study.days`,
`user.day`). Off by default, where everything is as before the scenario existed."""

from __future__ import annotations

import json
import signal
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf, open_dict

from exorun.app.config import validate
from exorun.errors import ConfigError, RecordError
from exorun.records.jsonl import read_jsonl
from exorun.records.validate import check_oracle
from exorun.sim.rating import (
    PerceptionSettings,
    felt_loss,
    preference_after,
    session_preference,
    stable_preference,
)
from exorun.types import Params, keyed_rng

from .conftest import CONF, exorun_cmd

PREF = Params(20.0, 0.10)
TASK = "level_ground_walking"


def _perception(**over: Any) -> PerceptionSettings:
    base = dict(
        scale_weight_per_pct=0.45, delay_weight_per_s=14.0, scale_jnd_pct=1.5, delay_jnd_s=0.02,
        too_strong_factor=1.3, too_late_factor=1.0, contrast_gain=0.1, noise_sd=0.7, lapse_rate=0.04,
        fatigue_per_trial=0.015, drift_scale_sd_pct=1.5, drift_delay_sd_s=0.015,
    )  # fmt: skip
    return PerceptionSettings(**{**base, **over})


def _participant(make_cfg, tmp_path: Path | None = None, *overrides: str):
    from exorun.app.factory import build_participant, build_world

    cfg = make_cfg("user=p1", *overrides)
    validate(cfg)
    return build_participant(cfg, build_world(cfg), tmp_path), cfg


def _stable(cfg) -> Params:
    p = cfg.user.preferences[TASK]
    return Params(float(p.scale_pct), float(p.delay_s))


STILL = ("user.perception.drift_scale_sd_pct=0.0", "user.perception.drift_delay_sd_s=0.0")  # no day jitter


# -- the change point between days ------------------------------------------------------------------
def test_the_shift_moves_the_stable_preference_from_shift_day_on_and_not_before():
    p = _perception(shift_day=3, shift_scale_pct=8.0, shift_delay_s=0.05)
    assert stable_preference(PREF, 1, p) == PREF
    assert stable_preference(PREF, 2, p) == PREF
    for day in (3, 4, 30):
        moved = stable_preference(PREF, day, p)
        assert moved.scale_pct == pytest.approx(28.0) and moved.delay_s == pytest.approx(0.15)
    # clipped to the envelope, both ways
    assert stable_preference(Params(27.0, 0.28), 3, p) == Params(30.0, 0.3)
    down = _perception(shift_day=2, shift_scale_pct=-8.0, shift_delay_s=-0.05)
    assert stable_preference(Params(5.0, 0.02), 2, down) == Params(0.0, 0.0)
    # shift_day 0: never, whatever the shift
    assert stable_preference(PREF, 10, _perception(shift_day=0, shift_scale_pct=8.0)) == PREF


def test_the_participant_meets_the_shifted_preference_from_shift_day_on(make_cfg):
    shift = ("user.perception.shift_day=3", "user.perception.shift_scale_pct=8.0", "user.perception.shift_delay_s=0.05")
    for day, moved in ((1, False), (2, False), (3, True), (5, True)):
        person, cfg = _participant(make_cfg, None, *STILL, *shift, f"user.day={day}")
        stable = _stable(cfg)
        shifted = Params(min(30.0, stable.scale_pct + 8.0), min(0.3, stable.delay_s + 0.05))
        assert (person.regret(TASK, shifted) == 0.0) is moved, day
        assert (person.regret(TASK, stable) == 0.0) is not moved, day


def test_the_shift_comes_before_the_day_jitter(make_cfg):
    """From shift_day on, the day's preference is the shifted stable one plus the same day draw."""
    shift = ("user.perception.shift_day=2", "user.perception.shift_scale_pct=5.0")
    person, cfg = _participant(make_cfg, None, *shift, "user.day=2")
    p = PerceptionSettings.load(OmegaConf.to_container(cfg.user.perception))
    today = session_preference(stable_preference(_stable(cfg), 2, p), keyed_rng(int(cfg.seed), "drift", "f3/day2"), p)
    assert person.regret(TASK, today) == 0.0
    assert person.regret(TASK, Params(today.scale_pct - 5.0, today.delay_s)) > 0.0


# -- drift within a session (fatigue) ---------------------------------------------------------------
def test_the_fatigue_shift_moves_the_preferred_scale_with_the_trials_walked():
    p = _perception(fatigue_shift_scale_pct_per_trial=-0.5)
    assert preference_after(PREF, 0, p) == PREF
    assert preference_after(PREF, 4, p) == Params(18.0, PREF.delay_s)
    assert preference_after(PREF, 100, p) == Params(0.0, PREF.delay_s)  # clipped
    assert preference_after(PREF, 100, _perception(fatigue_shift_scale_pct_per_trial=1.0)).scale_pct == 30.0
    assert preference_after(PREF, 50, _perception()) == PREF  # off by default


def test_the_fatigue_shift_reaches_the_ratings_the_oracle_and_the_regret(make_cfg, tmp_path):
    person, cfg = _participant(make_cfg, tmp_path, *STILL, "user.perception.fatigue_shift_scale_pct_per_trial=0.5")
    stable = _stable(cfg)
    tasks = len(cfg.track.tasks)
    # Trials walked before L2/T0/I3: a lap of tasks, plus two iterations of this episode.
    walked = tasks + 2
    moved = Params(stable.scale_pct + 0.5 * walked, stable.delay_s)
    label = "L2/T0/I3"
    assert person.regret(TASK, moved, label) == 0.0
    assert person.regret(TASK, stable, label) > 0.0
    assert person.regret(TASK, stable) == 0.0  # without a moment: the session's start
    # what the oracle records as the preferred setting when the person speaks at that moment
    person.begin_task(TASK, "indoor")
    person.speak(Params(5.0, 0.2), label)
    person.finish("s")
    line = next(o for o in read_jsonl(tmp_path / "oracle.jsonl", check=check_oracle) if o["label"] == label)
    assert line["hidden"]["preferred"]["scale_pct"] == pytest.approx(moved.scale_pct)
    assert line["hidden"]["preferred"]["delay_s"] == pytest.approx(moved.delay_s)


# -- off by default: as before the scenario ---------------------------------------------------------
def test_the_defaults_reproduce_the_day_to_day_preference_exactly(make_cfg):
    """Day 1, no shift: the day's preference is one `session_preference` draw keyed by the
    framework alone, as before days existed; the new keys may be absent (an older run resumes)."""
    person, cfg = _participant(make_cfg)
    assert cfg.user.day == 1 and cfg.user.perception.shift_day == 0
    assert cfg.user.perception.shift_scale_pct == 0.0 and cfg.user.perception.shift_delay_s == 0.0
    assert cfg.user.perception.fatigue_shift_scale_pct_per_trial == 0.0
    perception = OmegaConf.to_container(cfg.user.perception)
    old = {k: v for k, v in perception.items() if not k.startswith(("shift_", "fatigue_shift"))}
    p_old = PerceptionSettings.load(old)
    assert p_old == PerceptionSettings.load(perception)
    for task, pref in cfg.user.preferences.items():
        stable = Params(float(pref.scale_pct), float(pref.delay_s))
        today = session_preference(stable, keyed_rng(int(cfg.seed), "drift", "f3"), p_old)
        assert today != stable  # the calibrated day-to-day jitter is on
        assert person.regret(task, today) == 0.0
        for label in (None, "L1/T0/I1", "L2/T4/I3"):
            assert person.regret(task, Params(5.0, 0.25), label) == felt_loss(Params(5.0, 0.25), today, p_old).total


def test_a_user_config_without_the_new_keys_still_builds_day_1(make_cfg):
    from exorun.app.factory import build_participant, build_world

    cfg = make_cfg("user=p1")
    reference = build_participant(cfg, build_world(cfg))
    with open_dict(cfg):
        del cfg.user["day"]
        for key in ("shift_day", "shift_scale_pct", "shift_delay_s", "fatigue_shift_scale_pct_per_trial"):
            del cfg.user.perception[key]
    validate(cfg)
    person = build_participant(cfg, build_world(cfg))
    for task in cfg.user.preferences:
        for params in (Params(5.0, 0.25), Params(22.0, 0.05)):
            assert person.regret(task, params) == reference.regret(task, params)
    assert [person.rate(Params(12.0, 0.1), f"L1/T{i}/I1") for i in range(5)] == [
        reference.rate(Params(12.0, 0.1), f"L1/T{i}/I1") for i in range(5)
    ]


def test_a_later_day_draws_its_own_rating_noise(make_cfg):
    """Day 2 keeps the seed, but its rating draws are keyed by the day: they do not replay day 1's."""
    day1, _ = _participant(make_cfg, None, *STILL)
    day2, _ = _participant(make_cfg, None, *STILL, "user.day=2")
    labels = [f"L{lap}/T{t}/I{i}" for lap in (1, 2) for t in range(5) for i in (1, 2, 3)]
    r1 = [day1.rate(Params(14.0, 0.12), label) for label in labels]
    r2 = [day2.rate(Params(14.0, 0.12), label) for label in labels]
    assert r1 != r2


# -- studies over several days ----------------------------------------------------------------------
@pytest.fixture
def study_cfg():
    def _make(*overrides: str):
        return compose("config", overrides=["protocol=pilot_flat", "tracking=none", *overrides])

    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        yield _make


def test_days_plan_a_session_per_participant_framework_and_day(study_cfg, tmp_path):
    from exorun.app.study import _session_dir, plan_sessions, session_config

    one = plan_sessions(study_cfg().study, 0, 2)
    cfg = study_cfg("study.days=2")
    plan = plan_sessions(cfg.study, 0, 2)
    assert len(plan) == 2 * len(one) == 2 * 2 * 3
    assert [p.index for p in plan] == list(range(len(plan)))
    keys = [(p.participant, p.framework, p.day) for p in plan]
    assert len(set(keys)) == len(keys)
    # participant by participant, day by day, the frameworks in order within a day
    assert keys[:6] == [("c001", fw, d) for d in (1, 2) for fw in ("f1", "f2", "f3")]
    # the one-day seed scheme on every day
    assert {(p.participant, p.framework): p.seed for p in plan if p.day == 2} == {
        (p.participant, p.framework): p.seed for p in one
    }
    dirs = [_session_dir(tmp_path, p).name for p in plan]
    assert len(set(dirs)) == len(dirs) and dirs[:4] == [
        "00_c001_f1_d1",
        "01_c001_f2_d1",
        "02_c001_f3_d1",
        "03_c001_f1_d2",
    ]
    # one day: the plan and the directories as before days existed
    assert [_session_dir(tmp_path, p).name for p in one][:2] == ["00_c001_f1", "01_c001_f2"]
    assert all(p.day == 1 and p.days == 1 for p in one)
    # each session's config carries its day, which keys the participant's day draw
    from exorun.app.factory import build_participant, build_world

    d1, d2 = (session_config(["tracking=none"], p, cfg, tmp_path) for p in plan[2:6:3])
    assert (d1.user.id, d1.framework.name, d1.user.day) == ("c001", "f3", 1)
    assert (d2.user.id, d2.framework.name, d2.user.day) == ("c001", "f3", 2)
    assert d1.user.preferences == d2.user.preferences  # the same person
    a, b = build_participant(d1, build_world(d1)), build_participant(d2, build_world(d2))
    assert a._today != b._today  # another day's draw


def test_the_drift_protocol_shifts_every_cohort_participant_from_day_3(study_cfg, tmp_path):
    from exorun.app.protocol_study import load_protocol
    from exorun.app.study import _group_options, _plan, session_config, validate_study

    cfg = compose("config", overrides=["protocol=drift", "tracking=none", "cohort=4"])
    validate_study(cfg)
    protocol = load_protocol(cfg, "protocols/drift.yaml", _group_options)
    assert protocol.levels("framework") == ("f3", "random_mask", "f4", "f4_static")
    assert [s.day for s in protocol.sessions] == [1, 2, 3]
    _, plan = _plan(cfg, protocol)
    assert len(plan) == 4 * 3 * 4  # people × days × frameworks
    assert all("track.laps=2" in p.overrides for p in plan)
    for planned in plan[::5]:
        scfg = session_config(["protocol=drift", "tracking=none", "cohort=4"], planned, cfg, tmp_path)
        assert scfg.user.id == planned.participant and scfg.user.day == planned.day and scfg.track.laps == 2
        perception = scfg.user.perception
        assert (perception.shift_day, perception.shift_scale_pct, perception.shift_delay_s) == (3, 8.0, 0.05)


def test_a_session_dir_of_another_day_is_refused(study_cfg, tmp_path):
    from exorun.app.study import load_session_config, plan_sessions, session_config

    cfg = study_cfg("study.days=2", "study.frameworks=[f3]")
    plan = plan_sessions(cfg.study, 0, None)
    day1, day2 = plan[0], plan[1]
    assert (day1.participant, day1.day, day2.participant, day2.day) == ("p1", 1, "p1", 2)
    run_dir = tmp_path / "s"
    run_dir.mkdir()
    OmegaConf.save(session_config([], day2, cfg, tmp_path), run_dir / "config.yaml")
    load_session_config(run_dir, day2)
    with pytest.raises(RecordError, match="day"):
        load_session_config(run_dir, day1)


# -- validation -------------------------------------------------------------------------------------
@pytest.mark.parametrize("value", ["0", "31", "-1", "2.5", "2.0", "nan", "inf", "true", "abc", "null"])
def test_bad_study_days_name_the_key(study_cfg, value):
    from exorun.app.study import validate_study

    with pytest.raises(ConfigError) as exc:
        validate_study(study_cfg(f"study.days={value}"))
    assert "`study.days`" in str(exc.value) and "\n" not in str(exc.value)


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("user.day=0", "user.day"),
        ("user.day=-2", "user.day"),
        ("user.day=1.5", "user.day"),
        ("user.day=2.0", "user.day"),
        ("user.day=nan", "user.day"),
        ("user.day=true", "user.day"),
        ("user.day=null", "user.day"),
        ("user.perception.shift_day=-1", "user.perception.shift_day"),
        ("user.perception.shift_day=2.5", "user.perception.shift_day"),
        ("user.perception.shift_day=nan", "user.perception.shift_day"),
        ("user.perception.shift_day=true", "user.perception.shift_day"),
        ("user.perception.shift_scale_pct=nan", "user.perception.shift_scale_pct"),
        ("user.perception.shift_scale_pct=31", "user.perception.shift_scale_pct"),
        ("user.perception.shift_scale_pct=abc", "user.perception.shift_scale_pct"),
        ("user.perception.shift_delay_s=-inf", "user.perception.shift_delay_s"),
        ("user.perception.shift_delay_s=0.5", "user.perception.shift_delay_s"),
        ("user.perception.fatigue_shift_scale_pct_per_trial=nan", "user.perception.fatigue_shift_scale_pct_per_trial"),
        ("user.perception.fatigue_shift_scale_pct_per_trial=5", "user.perception.fatigue_shift_scale_pct_per_trial"),
    ],
)
def test_bad_drift_values_name_the_key(make_cfg, override, key):
    with pytest.raises(ConfigError) as err:
        validate(make_cfg(override))
    assert f"`{key}`" in str(err.value) and "\n" not in str(err.value)


def test_the_human_profile_has_a_day_and_accepts_a_later_one(make_cfg):
    from exorun.app.config import user_day

    cfg = make_cfg("participant=human", "user=human", "store=lab")
    assert cfg.user.day == 1 and user_day(cfg) == 1
    cfg.user.day = 4
    assert user_day(cfg) == 4


# -- end to end: two days of a tiny cohort, killed on day 2 and resumed ------------------------------
STUDY = ("protocol=pilot_flat", "tracking=none", "track.laps=1", "cohort=2", "study.frameworks=[f3]", "study.days=2")
VOLATILE = ("record_id", "session_id", "timestamp", "latency_s")


def _run(cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*exorun_cmd(), *args], cwd=cwd, capture_output=True, text=True, timeout=180)


def _ok(proc: subprocess.CompletedProcess[str]) -> subprocess.CompletedProcess[str]:
    assert proc.returncode == 0, f"{proc.args} failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}"
    return proc


def _sessions(d: Path) -> list[Path]:
    return sorted(p for p in (d / "sessions").iterdir() if p.is_dir())


def _stable_records(path: Path) -> list[dict[str, Any]]:
    return [{k: v for k, v in r.items() if k not in VOLATILE} for r in read_jsonl(path)]


@pytest.mark.slow
def test_a_two_day_study_runs_and_resumes_after_a_sigkill_on_day_2(tmp_path):
    _ok(_run(tmp_path, *STUDY, "hydra.run.dir=reference"))
    ref = tmp_path / "reference"
    names = [s.name for s in _sessions(ref)]
    assert names == ["00_c001_f3_d1", "01_c001_f3_d2", "02_c002_f3_d1", "03_c002_f3_d2"]
    for s in _sessions(ref):
        cfg = OmegaConf.load(s / "config.yaml")
        assert cfg.user.day == int(s.name[-1]) and (s / "summary.json").exists()
    # one store per participant across the days: day 2 rebuilt from day 1's records
    c001 = ref / "participants" / "c001"
    assert c001.is_dir()
    summary = json.loads((ref / "summary.json").read_text())
    assert summary["study"]["days"] == 2 and summary["study"]["laps_per_day"] == 1
    assert set(summary["frameworks"]["f3"]) == {"lap_1", "lap_2", "all"}  # day 2's lap 1 is lap 2
    day2 = [r for s in _sessions(ref) if s.name.endswith("_d2") for r in read_jsonl(s / "interactions.jsonl")]
    assert {r["lap"] for r in day2} == {1}  # the records keep their own session's laps
    assert summary["frameworks"]["f3"]["lap_2"]["episodes"] == len({(r["session_id"], r["episode"]) for r in day2})

    # Kill on day 2: the first day-2 session with more records than every session before it.
    counts = [len(read_jsonl(s / "interactions.jsonl")) for s in _sessions(ref)]
    target = next(
        (i for i, s in enumerate(_sessions(ref)) if s.name.endswith("_d2") and counts[i] > max(counts[:i])), None
    )
    assert target is not None, f"no day-2 session can be killed alone with these record counts: {counts}"
    kill_after = max(counts[:target]) + 1
    killed = _run(tmp_path, *STUDY, f"debug.sigkill_after_records={kill_after}", "hydra.run.dir=resumed")
    assert killed.returncode == -signal.SIGKILL, killed.stderr
    d = tmp_path / "resumed"
    at_kill = _sessions(d)
    assert [s.name for s in at_kill] == names[: target + 1]
    assert not (at_kill[target] / "summary.json").exists() and (at_kill[target] / "session.json").exists()
    assert all((s / "summary.json").exists() for s in at_kill[:target])
    _ok(_run(tmp_path, f"resume={d}"))

    assert [s.name for s in _sessions(d)] == names
    for mine, theirs in zip(_sessions(d), _sessions(ref), strict=True):
        assert _stable_records(mine / "interactions.jsonl") == _stable_records(theirs / "interactions.jsonl")
    assert json.loads((d / "summary.json").read_text()) == summary
    regret = [o["regret"] for o in read_jsonl(d / "oracle.jsonl", check=check_oracle)]
    ref_regret = [o["regret"] for o in read_jsonl(ref / "oracle.jsonl", check=check_oracle)]
    assert sorted(regret) == sorted(ref_regret) and len(regret) == sum(counts)
    assert np.isfinite(regret).all()
