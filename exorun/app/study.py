"""A study: a protocol's sessions (participants × frameworks), then its report.

`exorun protocol=pilot` composes one session config per (participant, framework) with
Hydra's compose API, runs them in the declared or counterbalanced order with one shared
participant store (so calibration happens once per participant), logs each session as an
MLflow child run of the study's parent run, and writes summary.json, report.md and figures.

With `study.days` = N > 1 every participant comes back on N days: day 1's sessions (every
framework, in the participant's order), then day 2's, …, each session with `user.day` = its day
(the simulated participant's day: its day-to-day draw and any change point, exorun.sim.rating).
The participant's store is shared across days, so a policy rebuilds from every earlier day's
records. Seeds follow the one-day scheme on every day (the days differ by `user.day`). The
summary numbers laps across days: day k's lap l is lap (k − 1) · track.laps + l.

`exorun resume=<study dir>` continues a study: it reads the overrides the study was started
with back from study.json, skips every session that has a summary.json, resumes an
interrupted one from its own config.yaml, and scores each record in oracle.jsonl once. It
refuses a study config.yaml edited since the start (study.json holds its hash) and session
directories the plan has no place for.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import hashlib
import json
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import yaml
from hydra import compose
from hydra.core.global_hydra import GlobalHydra
from hydra.errors import HydraException
from omegaconf import DictConfig, OmegaConf, open_dict
from rich.console import Console
from rich.table import Table

from exorun.app.config import _bool, _choice, _get, _int, _num, user_day, validate
from exorun.app.factory import build_components, build_participant, build_tracker, build_world, session_spec
from exorun.app.protocol_study import (
    ANSWERS_FILE,
    FIGURE_NAMES,
    SCHEDULE_FILE,
    STEPS_FILE,
    ask_questionnaires,
    fill_defaults,
    finished_steps,
    is_protocol,
    load_protocol,
    print_dry_run,
    print_flat_dry_run,
    schedule_of,
    schedule_record,
    step_line,
    take_break,
    with_package_line,
)
from exorun.app.ui import progress_bar
from exorun.errors import ConfigError, CorruptFileError, RecordError
from exorun.metrics.intent import intent_agreement
from exorun.metrics.labels import short
from exorun.protocol.errors import ProtocolError
from exorun.protocol.parse import condition_label
from exorun.protocol.schedule import Step, number_laps
from exorun.protocol.spec import Protocol
from exorun.records.interaction import Interaction
from exorun.records.jsonl import JsonlWriter, corrupt_file_error, inspect_json, read_json, read_jsonl
from exorun.records.lock import DirLock
from exorun.records.validate import check_answer, check_oracle, check_study, read_interactions
from exorun.reports.figures import FIGURE_FILES, draw_study_figures, regret_by_interaction
from exorun.reports.html import render_html
from exorun.reports.protocol_summary import condition_differences, lap_map, protocol_section, questionnaire_summary
from exorun.reports.report import render_report
from exorun.reports.study_summary import EpisodeRow, episode_rows, summarize
from exorun.reports.table import fmt
from exorun.safety import DELAY_MAX_S, SCALE_MAX_PCT
from exorun.session.faults import injected_faults
from exorun.session.session import Session
from exorun.sim.population import draw_user
from exorun.sim.rating import PerceptionSettings, stable_preference
from exorun.types import Params, keyed_rng

FIGURES = tuple(FIGURE_FILES[n] for n in FIGURE_NAMES)  # the PNGs; each has a PDF beside it

# What run_study writes first: the overrides it was given, so a resume composes the sessions
# it has not run yet exactly as the original command line would have.
STUDY_FILE = "study.json"
# The study's own copy of its protocol file, as a config group (.protocol/protocol/_study.yaml): a
# resume composes the sessions left from it, never from protocols/ as it is by then.
PROTOCOL_COPY = ".protocol"
PROTOCOL_COPY_NAME = "_study"
ORDERS = ("declared", "counterbalanced")
MAX_COHORT = 1000  # participants; each runs every framework in this one process: beyond, split the study
MAX_DAYS = 30  # `study.days`: a month of visits; beyond, split the study
# Fewer resamples than this make the 2.5/97.5 % percentiles of a 95 % CI mostly noise; more
# than the maximum only costs time (the CI's Monte Carlo error is already far below 0.01).
MIN_RESAMPLES, MAX_RESAMPLES = 100, 100_000
# Population jitter (standard deviations), bounded by what the drawn values may span: the
# parameter envelope (0–30 %, 0–0.3 s), the tilt a mounted IMU accepts, a factor of e.
POPULATION_SD_MAX = {"scale_sd_pct": SCALE_MAX_PCT, "delay_sd_s": DELAY_MAX_S, "tilt_sd_deg": 45.0, "weight_cv": 1.0}
STUDY_NAME = re.compile(r"[A-Za-z0-9_.-]{1,64}")
# Overrides a resume does not pass on: a fault injected once is not injected again (as for
# a resumed session), and `resume=` belongs to the invocation, not to the study.
NOT_RESUMED = ("debug.sigkill_after_records", "resume")


@dataclass(frozen=True)
class PlannedSession:
    index: int
    participant: str
    profile: str  # the user/ config it is built from
    participant_index: int
    framework: str
    seed: int
    day: int = 1  # which of the study's days (`user.day`)
    days: int = 1  # `study.days`: above 1, the session directory names its day
    # A protocol's run block (exorun.protocol.schedule.Step); the flat form leaves these unset.
    step: int | None = None  # its position in the schedule
    dirname: str | None = None
    label: str | None = None  # the condition the analysis compares it as (else: the framework)
    overrides: tuple[str, ...] = ()  # the block's and the participant's overrides
    lap_offset: int | None = None  # study lap = lap_offset + the session's lap
    calibrate: bool = False

    @property
    def condition(self) -> str:
        return self.label or self.framework

    @property
    def dated(self) -> bool:
        """Its config carries the study's day (`user.day`), checked on resume."""
        return self.days > 1 or self.step is not None


def study_days(study: DictConfig) -> int:
    """`study.days` (validated by validate_study); a study from before the key: 1."""
    return int(study.get("days", 1))


def plan_sessions(study: DictConfig, seed: int, cohort: int | None) -> list[PlannedSession]:
    """The sessions in the order they run: participant by participant; within one, day by day
    (`study.days`), and within a day every framework in the participant's order. Every day
    repeats day 1's seeds: the days differ by `user.day` (the simulated person's day)."""
    frameworks = list(study.frameworks)
    days = study_days(study)
    if cohort is not None:
        profiles = list(study.population.profiles)
        people = [(f"c{i + 1:03d}", profiles[i % len(profiles)]) for i in range(cohort)]
    else:
        people = [(p, p) for p in study.participants]
    if study.order not in ("declared", "counterbalanced"):
        raise ConfigError(f"`study.order` = {study.order!r}; choose declared or counterbalanced.")
    base = list(frameworks)
    if study.order == "counterbalanced":
        keyed_rng(seed, "order").shuffle(base)
    plan = []
    for i, (person, profile) in enumerate(people):
        order = base if study.order == "declared" else base[i % len(base) :] + base[: i % len(base)]
        for day in range(1, days + 1):
            for j, fw in enumerate(order):
                s = seed + i if study.paired_seeds else seed + i * len(order) + j
                plan.append(PlannedSession(len(plan), person, profile, i, fw, s, day, days))
    return plan


def validate_study(cfg: DictConfig) -> None:
    """Raise ConfigError on the first invalid study setting (`cohort`, `seed`, `study.*`),
    before run_study writes anything; each session's own config is validated as it is composed."""
    if not OmegaConf.is_dict(cfg.get("study")):
        raise ConfigError("`study` must be a mapping (set by a protocol file): run a study with protocol=pilot.")
    cohort = _get(cfg, "cohort")
    if cohort is not None and not _whole(cohort, 2, MAX_COHORT):
        raise ConfigError(
            f"`cohort` = {cohort!r} is not allowed: pass a whole number of simulated participants from 2 to "
            f"{MAX_COHORT} (cohort=30), or leave it null to run `study.participants`."
        )
    _int(cfg, "seed", 0)
    name = _get(cfg, "study.name")
    if not isinstance(name, str) or not STUDY_NAME.fullmatch(name):
        raise ConfigError(
            f"`study.name` = {name!r} is not allowed: it names the run directory and the MLflow parent run, "
            "so use 1–64 letters, digits, `_`, `-` or `.`."
        )
    if is_protocol(cfg.study):  # the protocol language: exorun.protocol.parse checks the rest
        fill_defaults(cfg)
    else:
        _group_names(cfg, "study.participants", "user")
        _group_names(cfg, "study.frameworks", "framework")
        _choice(cfg, "study.order", ORDERS)
        _bool(cfg, "study.paired_seeds")
        days = cfg.study.get("days", 1)  # a study from before the key ran one day
        if not _whole(days, 1, MAX_DAYS):
            raise ConfigError(
                f"`study.days` = {days!r} is not allowed: pass a whole number of days from 1 to {MAX_DAYS} "
                "(study.days=3); each participant runs every framework once a day."
            )
    _group_names(cfg, "study.population.profiles", "user")
    resamples = _get(cfg, "study.bootstrap_resamples")
    if not _whole(resamples, MIN_RESAMPLES, MAX_RESAMPLES):
        raise ConfigError(
            f"`study.bootstrap_resamples` = {resamples!r} is not allowed: the participant bootstrap needs a whole "
            f"number of resamples from {MIN_RESAMPLES} to {MAX_RESAMPLES} (the pilot uses 2000)."
        )
    for key, most in POPULATION_SD_MAX.items():
        _num(cfg, f"study.population.{key}", 0.0, most)


def _whole(value: Any, lo: int, hi: int) -> bool:
    """An integer in [lo, hi]; YAML's true/false are not numbers, nor is 2.0 a count."""
    return isinstance(value, int) and not isinstance(value, bool) and lo <= value <= hi


def _group_names(cfg: DictConfig, key: str, group: str) -> list[str]:
    """A non-empty list of distinct options of a config group (checked against the group when
    Hydra is initialised, i.e. always when composing; `exorun-report` reads a finished study)."""
    value = _get(cfg, key)
    choices = _group_options(group)
    hint = f"; choose from: {', '.join(choices)}" if choices else ""
    if not OmegaConf.is_list(value) or not value or not all(isinstance(v, str) for v in value):
        raise ConfigError(f"`{key}` = {value!r} must be a non-empty list of {group}/ config names{hint}.")
    names = [str(v) for v in value]
    for name in names:
        if names.count(name) > 1:
            raise ConfigError(f"`{key}` lists {name!r} twice: each may appear once (a study compares distinct ones).")
        if choices and name not in choices:
            raise ConfigError(f"`{key}` lists {name!r}, which is not a {group}/ config{hint}.")
    return names


def _group_options(group: str) -> list[str]:
    gh = GlobalHydra.instance()
    if not gh.is_initialized():
        return []
    return [o for o in gh.config_loader().get_group_options(group) if not o.startswith("_")]


# Composed configs by override list, for this process: a study's sessions share a few override lists
# (a cohort of 30 on three profiles and two frameworks composes 6 configs, not 60). Hydra's compose
# is deterministic for one list, and each caller gets its own deep copy to change.
_COMPOSED: dict[tuple[str, ...], DictConfig] = {}
_COMPOSED_MAX = 256


def _compose(overrides: tuple[str, ...]) -> DictConfig:
    cached = _COMPOSED.get(overrides)
    if cached is None:
        cached = compose("config", overrides=list(overrides))
        if len(_COMPOSED) >= _COMPOSED_MAX:
            _COMPOSED.clear()
        _COMPOSED[overrides] = cached
    return copy.deepcopy(cached)


def session_config(
    base_overrides: Sequence[str], planned: PlannedSession, study_cfg: DictConfig, study_dir: Path
) -> DictConfig:
    chosen = [f"user={planned.profile}"] + ([f"framework={planned.framework}"] if planned.framework else [])
    overrides = [*planned.overrides, *base_overrides, *chosen]
    try:
        cfg = _compose(tuple(overrides))
    except HydraException as exc:  # MissingConfigException is also an OSError: not a disk problem here
        raise ConfigError(
            f"cannot compose session {planned.index + 1} ({planned.participant} · {planned.framework}) from "
            f"the overrides {' '.join(overrides)}: {_one_paragraph(exc)}. Check `study.participants`, "
            "`study.frameworks`, `study.population.profiles` and the command line's overrides."
        ) from None
    with open_dict(cfg):
        cfg.seed = planned.seed
        cfg.study = None
        cfg.cohort = None
        cfg.resume = None
        if planned.profile != "human":  # a real participant's data stays in the lab store they are enrolled in
            cfg.store.dir = str(study_dir / "participants")
        cfg.ui.progress = False
        if planned.dated:  # the study's day; a flat one-day study keeps the profile's (or the command line's)
            cfg.user.day = planned.day
        if planned.calibrate:  # the protocol's calibration block: calibrate at this run's start
            cfg.session.recalibrate = True
        if planned.step is not None and cfg.participant.get("questionnaire"):
            cfg.participant.questionnaire = False  # the protocol's blocks ask the questionnaires
        if planned.profile == "human":  # an enrolled person: the profile holds only the id
            cfg.user.id = planned.participant
        elif planned.participant != planned.profile:
            user = OmegaConf.to_container(cfg.user, resolve=True)
            population = OmegaConf.to_container(study_cfg.study.population, resolve=True)
            cfg.user = draw_user(user, planned.participant_index, int(study_cfg.seed), population)  # type: ignore[arg-type]
    validate(cfg)
    return cfg


def run_study(
    cfg: DictConfig,
    study_dir: Path,
    launch_dir: Path,
    task_overrides: Sequence[str],
    console: Console,
    show_progress: bool = True,
    source: str | None = None,
    protocol_root: Path | None = None,
    protocol_file: Path | None = None,
) -> dict[str, Any]:
    """Run (or, with `cfg.resume` set, continue) the study in `study_dir`; its summary.

    A resume ignores `task_overrides`: the sessions are composed from the overrides the study
    was started with (study.json), so it cannot turn into another study half-way. `source` names
    the protocol file in messages. With `study.dry_run` the schedule is printed and nothing is
    run or written (the summary then says `dry_run`). A study of real participants stops after
    each of their sessions (`paused` in the summary): resume it when the next one comes.
    `protocol_root`: the search-path folder holding a protocol given as a file (`protocol=x.yaml`);
    `protocol_file`: the protocol's YAML file, which the study copies (`.protocol/`) for its resume."""
    try:
        validate_study(cfg)
    except ProtocolError as exc:
        raise exc.in_file(source or str(study_dir / "config.yaml")) from None
    resuming = bool(cfg.get("resume"))
    dry_run = bool(cfg.study.get("dry_run")) and not resuming
    if resuming:
        finished = _finished_summary(study_dir)
        if finished is not None:  # nothing left to do: change nothing, report it again
            return finished
        check_study_config(study_dir)
        overrides = _with_protocol_copy(
            study_dir, [o for o in stored_overrides(study_dir) if _key(o) not in NOT_RESUMED]
        )
    else:
        if (study_dir / STUDY_FILE).exists():
            raise ConfigError(f"{study_dir} already holds a study: continue it with `exorun resume={study_dir}`.")
        overrides = [o for o in task_overrides if _key(o) not in ("resume", "study.dry_run")]
    study = cfg.study
    protocol = None
    if is_protocol(study):
        protocol = load_protocol(cfg, source or str(study_dir / "config.yaml"), _group_options)
    base = [o for o in overrides if _key(o) not in ("user", "framework", "seed")]
    if protocol_root is not None:  # compose from the file where it is now; a resume composes from the copy
        base.append(f"hydra.searchpath=[file://{protocol_root}]")
    # A block that names no framework runs the command line's (or the config's default).
    framework = next((o.partition("=")[2] for o in overrides if _key(o) == "framework"), None)
    steps, plan = _plan(cfg, protocol, framework)
    # Compose and validate every session before any runs: a bad value fails the whole study up front.
    paths = {s.index: s.path for s in steps or ()}
    configs = [_session_config(base, p, cfg, study_dir, paths.get(p.step), source) for p in plan]
    if steps is not None:
        steps, plan = _with_composed(steps, plan, configs)
    if dry_run:
        if protocol is not None and steps is not None:
            print_dry_run(console, protocol, steps)
        else:
            print_flat_dry_run(console, str(study.name), plan, configs)
        return {"dry_run": True, "study": {"name": str(study.name), "steps": len(steps or plan), "sessions": len(plan)}}
    if resuming:  # a session that started runs on from the config it started with
        _check_no_strays(study_dir, plan)
        configs = [
            load_session_config(_session_dir(study_dir, p), p) if _started(_session_dir(study_dir, p)) else c
            for p, c in zip(plan, configs, strict=True)
        ]
    else:
        study_dir.mkdir(parents=True, exist_ok=True)
        copied = _copy_protocol(study_dir, protocol_file)
        OmegaConf.save(cfg, study_dir / "config.yaml", resolve=True)
        # A resume runs under config.yaml: its hash lets the resume refuse one edited since (check_study_config).
        digest = _sha256(study_dir / "config.yaml")
        meta = {"overrides": overrides, "sessions": len(plan), "created": _now(), "config_sha256": digest}
        if copied:
            meta["protocol_copy"] = f"{PROTOCOL_COPY}/protocol/{PROTOCOL_COPY_NAME}.yaml"
        if steps is not None:
            _write_atomic(study_dir / SCHEDULE_FILE, json.dumps(schedule_record(steps), indent=1))
        _write_atomic(study_dir / STUDY_FILE, meta)
    entries: list[tuple[Step | None, PlannedSession | None, DictConfig | None]]
    if steps is None:
        entries = [(None, p, c) for p, c in zip(plan, configs, strict=True)]
    else:
        by_step = {p.step: (p, c) for p, c in zip(plan, configs, strict=True)}
        entries = [(s, *by_step.get(s.index, (None, None))) for s in steps]
    scored = {o["record_id"] for o in read_jsonl(study_dir / "oracle.jsonl", check=check_oracle)}
    done_steps = finished_steps(study_dir) if protocol is not None else set()
    parent = _parent_tracker(cfg, study_dir, launch_dir)
    # The directory's name makes the id unique (two studies of one name), and stays on resume.
    parent.start(f"study-{study.name}-{study_dir.name}", resumed=resuming)
    oracle = JsonlWriter(study_dir / "oracle.jsonl")
    step_log = JsonlWriter(study_dir / STEPS_FILE) if protocol is not None else None
    if protocol is not None and protocol.jobs > 1:
        _prerun(study_dir, launch_dir, protocol, plan, configs, parent, console)
    records: list[Interaction] = []
    runs: dict[int, list[Interaction]] = {}  # schedule index → the run's records (questionnaires read them)
    paused: str | None = None
    ran = False
    progress = progress_bar(console, show_progress)
    try:
        with progress:
            bar = progress.add_task("study", total=len(entries))
            for k, (step, planned, scfg) in enumerate(entries):
                if protocol is not None and protocol.human and ran and step is not None:
                    before = entries[k - 1][0]
                    if before is not None and (before.participant, before.session) != (step.participant, step.session):
                        paused = f"{step.participant} · session {step.session} (day {step.day})"
                        break
                if planned is not None and scfg is not None:
                    progress.update(bar, description=f"{planned.participant} · {planned.condition}")
                    session_records, done = _run_planned(study_dir, launch_dir, planned, scfg, parent)
                    ran = ran or not done
                    runs[planned.step if planned.step is not None else planned.index] = session_records
                    records += _on_study_laps(session_records, planned, int(cfg.track.laps))
                    # A kill between a session's end and its oracle lines leaves some unscored: score those once.
                    _write_oracle(oracle, scfg, [r for r in session_records if r.record_id not in scored])
                    what = f"session {planned.index + 1}/{len(plan)}: {planned.participant} · {planned.condition}"
                elif step is not None and step_log is not None and protocol is not None:
                    progress.update(bar, description=f"{step.participant} · {step.kind}")
                    done = step.index in done_steps
                    if not done:
                        oracle.close()  # flushed: the simulated respondent reads this block's regret
                        _other_step(study_dir, step, protocol, runs, configs_by_step(plan, configs), console, step_log)
                        oracle = JsonlWriter(study_dir / "oracle.jsonl")
                        ran = True
                    what = f"step {step.index + 1}/{len(entries)}: {step.participant} · {step.kind}"
                progress.advance(bar)
                if not show_progress:
                    console.log(f"{what} {'already done' if done else 'done'}")
    except BaseException:
        parent.finish("FAILED")
        raise
    finally:
        oracle.close()
        if step_log is not None:
            step_log.close()
    if paused is not None:
        parent.finish("FINISHED")
        return {"paused": True, "next": paused, "study": {"name": str(study.name), "steps": len(entries)}}
    # The analysis is fast (vectorised bootstrap); the figures (PNG + PDF each) take seconds: say so.
    with _status(console, show_progress, f"study {study.name}: analysis, report and figures …"):
        summary = write_study_outputs(study_dir, cfg, records, plan, configs, protocol, steps)
    parent.finish("FINISHED", summary=summary)
    return summary


def _session_config(
    base: Sequence[str], planned: PlannedSession, cfg: DictConfig, study_dir: Path, path: str | None, source: str | None
) -> DictConfig:
    """session_config, a protocol run's failure naming the file and the block it came from."""
    try:
        return session_config(base, planned, cfg, study_dir)
    except ConfigError as exc:
        if path is None:
            raise
        where = f"{source}: " if source else ""
        raise ConfigError(
            f"{where}`{path}` ({planned.participant} · {planned.condition}, session run {planned.index + 1}): {exc}"
        ) from None


def _copy_protocol(study_dir: Path, protocol_file: Path | None) -> bool:
    """The protocol file, copied into the study (with the package line Hydra needs at the top)."""
    if protocol_file is None or not protocol_file.is_file():
        return False
    text = with_package_line(protocol_file.read_text(encoding="utf-8"))
    target = study_dir / PROTOCOL_COPY / "protocol" / f"{PROTOCOL_COPY_NAME}.yaml"
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(text, encoding="utf-8")
    return True


def _with_protocol_copy(study_dir: Path, overrides: list[str]) -> list[str]:
    """A resume's overrides: the study's copy of its protocol in place of `protocol=<name>` (a study
    from before the copy, or without one, composes from protocols/ as it is)."""
    path = study_dir / STUDY_FILE
    copy = read_json(path, check=check_study).get("protocol_copy") if path.exists() else None
    if not copy or not (study_dir / copy).is_file():
        return overrides
    kept = [o for o in overrides if _key(o) not in ("protocol", "hydra.searchpath")]
    return [
        *kept,
        f"protocol={PROTOCOL_COPY_NAME}",
        f"hydra.searchpath=[file://{(study_dir / PROTOCOL_COPY).resolve()}]",
    ]


def _status(console: Console, show: bool, text: str) -> Any:
    return console.status(text) if show else contextlib.nullcontext()


def _plan(
    cfg: DictConfig, protocol: Protocol | None, framework: str | None = None
) -> tuple[list[Step] | None, list[PlannedSession]]:
    """(the protocol's schedule or None for the flat form, the session runs in order).
    `framework`: what a block that names none runs (the command line's choice)."""
    cohort = None if cfg.cohort is None else int(cfg.cohort)
    if protocol is None:
        return None, plan_sessions(cfg.study, int(cfg.seed), cohort)
    steps = schedule_of(cfg, protocol)
    if framework:
        steps = [
            dataclasses.replace(s, framework=framework) if s.kind == "run" and not s.framework else s for s in steps
        ]
    plan = [
        PlannedSession(
            k,
            s.participant,
            s.profile,
            s.participant_index,
            s.framework or "",
            int(s.seed or 0),
            s.day,
            step=s.index,
            dirname=s.name,
            label=s.label,
            overrides=(*(("participant=human",) if protocol.human else ()), *s.overrides),
            lap_offset=s.lap_offset,
            calibrate=s.calibrate,
        )
        for k, s in enumerate(x for x in steps if x.kind == "run")
    ]
    return steps, plan


def _with_composed(
    steps: list[Step], plan: list[PlannedSession], configs: Sequence[DictConfig]
) -> tuple[list[Step], list[PlannedSession]]:
    """The schedule with what composing decided: each run's laps (a block without `laps`, or the
    command line's `track.laps=`) and framework (a block that names none runs the composed one)."""
    by_step = {p.step: c for p, c in zip(plan, configs, strict=True)}
    frameworks = {i: str(c.framework.name) for i, c in by_step.items()}
    steps = [
        dataclasses.replace(
            s, framework=frameworks[s.index], label=frameworks[s.index] if s.label == "run" else s.label
        )
        if s.kind == "run"
        else s
        for s in steps
    ]
    steps = number_laps(steps, {i: int(c.track.laps) for i, c in by_step.items() if i is not None})
    runs = {s.index: s for s in steps if s.kind == "run"}
    plan = [
        dataclasses.replace(
            p, lap_offset=runs[p.step].lap_offset, framework=frameworks[p.step], label=runs[p.step].label
        )
        for p in plan
    ]
    return steps, plan


def _prerun(
    study_dir: Path,
    launch_dir: Path,
    protocol: Protocol,
    plan: Sequence[PlannedSession],
    configs: Sequence[DictConfig],
    parent: Any,
    console: Console,
) -> None:
    """`study.jobs` > 1: every unfinished session run first, participants in parallel
    (exorun.app.launch); the schedule's walk then finds them finished."""
    from exorun.app.launch import run_in_parallel

    groups: dict[str, list[tuple[PlannedSession, dict[str, Any]]]] = {}
    for p, c in zip(plan, configs, strict=True):
        if not (_session_dir(study_dir, p) / "summary.json").exists():
            groups.setdefault(p.participant, []).append((p, OmegaConf.to_container(c, resolve=True)))  # type: ignore[arg-type]
    parent_id = None
    if getattr(parent, "started", None) is not None:
        parent.started.wait(120)
        parent_id = parent.run_id
    jobs = min(protocol.jobs, max(1, len(groups)))
    groups_ = list(groups.values())
    run_in_parallel(
        study_dir, launch_dir, groups_, _run_planned, parent_id, protocol.launcher, jobs, console, protocol.submitit
    )


def configs_by_step(plan: Sequence[PlannedSession], configs: Sequence[DictConfig]) -> dict[int, DictConfig]:
    return {p.step: c for p, c in zip(plan, configs, strict=True) if p.step is not None}


def _run_planned(
    study_dir: Path, launch_dir: Path, planned: PlannedSession, scfg: DictConfig, parent: Any
) -> tuple[list[Interaction], bool]:
    """(the session's records, whether it had finished before): a finished one is read back,
    an unfinished one runs (or resumes) in its own run directory."""
    run_dir = _session_dir(study_dir, planned)
    if (run_dir / "summary.json").exists():  # finished before a kill: its records are final, it is not run again
        return read_interactions(run_dir / "interactions.jsonl"), True
    # The session directory's own lock, the one `exorun resume=<session dir>` takes first:
    # such a resume meanwhile is refused before it builds a device (and opens the CAN log).
    with DirLock(run_dir, "run directory"):
        if not _started(run_dir):
            OmegaConf.save(scfg, run_dir / "config.yaml", resolve=True)
        parts = build_components(scfg, run_dir, launch_dir, parent_tracker=parent)
        faults = injected_faults(scfg.debug.sigkill_after_records)
        # The operator console shows the session as it goes (its panels listen to the session's events).
        listeners = [parts.participant] if scfg.participant.kind == "human" else []
        session = Session(session_spec(scfg), parts, run_dir, listeners=listeners, record_listeners=faults)
        return session.run().records, False


def _other_step(
    study_dir: Path,
    step: Step,
    protocol: Protocol,
    runs: dict[int, list[Interaction]],
    configs: dict[int, DictConfig],
    console: Console,
    step_log: JsonlWriter,
) -> None:
    """A break or a questionnaire step, then its line in steps.jsonl (a resume skips it)."""
    if step.kind == "break":
        step_log.append(step_line(step, take_break(step, protocol.human, console)))
        return
    about = [r for i in step.about for r in runs.get(i, [])]
    regret = {o["record_id"]: o["regret"] for o in read_jsonl(study_dir / "oracle.jsonl", check=check_oracle)}
    seed = int(configs[step.about[0]].seed) if step.about and step.about[0] in configs else 0

    def answer(q: Any) -> tuple[dict[str, Any], str]:
        if protocol.human:
            from exorun.app.console import ask_questionnaire

            intro = f"{step.participant} · session {step.session} · after {step.label or 'the session'}"
            return ask_questionnaire(input, console, q, intro), "operator"
        from exorun.sim.questionnaire import experience_of, simulated_answers

        experience = experience_of(about, {r.record_id: regret[r.record_id] for r in about if r.record_id in regret})
        return simulated_answers(q, experience, seed, (step.participant, step.index, q.name)), "simulated"

    ask_questionnaires(study_dir, step, protocol, about, answer)
    step_log.append(step_line(step, {"questionnaires": list(step.questionnaires)}))


def write_study_outputs(
    study_dir: Path,
    cfg: DictConfig,
    records: list[Interaction],
    plan: Sequence[PlannedSession],
    configs: Sequence[DictConfig],
    protocol: Protocol | None = None,
    steps: Sequence[Step] | None = None,
) -> dict[str, Any]:
    """summary.json, report.md, figures — recomputable from the sessions' files alone.
    summary.json comes last: a study that has one is finished (a resume then changes nothing).
    A protocol's summary compares its conditions (labels) where the flat form compares frameworks."""
    regret = {r["record_id"]: r["regret"] for r in read_jsonl(study_dir / "oracle.jsonl", check=check_oracle)}
    rows = episode_rows(records, regret)
    if protocol is not None:
        frameworks = _labels(protocol, plan)
        days = 1
        laps = max(int(p.lap_offset or 0) + int(c.track.laps) for p, c in zip(plan, configs, strict=True))
    else:
        frameworks = list(dict.fromkeys(cfg.study.frameworks))
        days = study_days(cfg.study)
        laps = int(cfg.track.laps) * days  # laps numbered across days (`_on_study_laps`)
    if days > 1 or protocol is not None:
        # episode_rows orders by session id, and one participant's days of a framework may share the
        # id's second (its random tail then decides): in study-lap order instead, so a resumed study
        # sums its CIs in the uninterrupted one's order and the settled parameters are the last day's.
        rows.sort(key=lambda r: (r.participant, r.framework, r.lap))
    summary = summarize(rows, frameworks, laps, int(cfg.study.bootstrap_resamples), int(cfg.seed))
    summary["interpreter_vs_intent"] = _intent_agreement(study_dir, plan, frameworks)
    summary["study"] = {
        "name": str(cfg.study.name),
        "sessions": len(plan),
        "seed": int(cfg.seed),
        "order": [f"{p.participant}:{p.framework}" + (f":d{p.day}" if p.days > 1 else "") for p in plan],
        "cohort": cfg.cohort,
        "synthetic": True,
    }
    if days > 1:  # a one-day study's summary stays as it was before days existed
        summary["study"]["days"] = days
        summary["study"]["laps_per_day"] = int(cfg.track.laps)
    chosen = FIGURES
    if protocol is not None:
        assert steps is not None
        summary["study"]["order"] = [f"{p.participant}:{p.condition}:s{_session_of(steps, p)}" for p in plan]
        summary["protocol"] = _protocol_summary(study_dir, cfg, protocol, steps, rows, frameworks, laps)
        if protocol.analysis.figures:
            chosen = tuple(f for f, n in zip(FIGURES, FIGURE_NAMES, strict=True) if n in protocol.analysis.figures)
    text = json.dumps(summary, indent=2)
    figures = study_dir / "figures"
    figures.mkdir(exist_ok=True)
    optimum = {fw: _optimum(plan, configs, fw) for fw in frameworks}
    written = draw_study_figures(
        summary, rows, frameworks, laps, optimum, figures, chosen, regret_by_interaction(records, regret)
    )
    pngs = [f"figures/{f}" for f in written if f.endswith(".png")]
    meta = {
        "name": cfg.study.name,
        "track": cfg.track.name,
        "seed": cfg.seed,
        "sessions": len(plan),
        "order": cfg.study.order if protocol is None else _order_text(protocol),
        "resamples": cfg.study.bootstrap_resamples,
        "model": str(cfg.model.kind),
    }
    if days > 1:
        meta.update(days=days, laps_per_day=int(cfg.track.laps))
    if protocol is not None:
        meta.update(participants=len(summary["participants"]), steps=len(steps or ()))
    report = render_report(summary, meta, pngs)
    if protocol is not None:
        report += protocol_section(summary)
    (study_dir / "report.md").write_text(report)
    # The same report as one HTML file (figures embedded: MLflow's artifact view follows no links).
    images = {f: (study_dir / f).read_bytes() for f in pngs}
    (study_dir / "report.html").write_text(render_html(report, [f"figures/{f}" for f in written], images))
    _write_atomic(study_dir / "summary.json", text)
    return summary


def _labels(protocol: Protocol, plan: Sequence[PlannedSession]) -> list[str]:
    """The compared conditions in declared order (the first is the reference of the differences)."""
    compare = protocol.analysis.compare
    if compare and protocol.factors:
        return list(dict.fromkeys(condition_label(c, compare) for c in protocol.conditions))
    return list(dict.fromkeys(p.condition for p in plan))


def _session_of(steps: Sequence[Step], planned: PlannedSession) -> int:
    return next(s.session for s in steps if s.index == planned.step)


def _order_text(protocol: Protocol) -> str:
    return (
        ", ".join(f"{f}: {o.rule}" + (" (doubled)" if o.double else "") for f, o in protocol.order.items())
        or "declared"
    )


def _protocol_summary(
    study_dir: Path,
    cfg: DictConfig,
    protocol: Protocol,
    steps: Sequence[Step],
    rows: list[EpisodeRow],
    labels: list[str],
    laps: int,
) -> dict[str, Any]:
    resamples, seed = int(cfg.study.bootstrap_resamples), int(cfg.seed)
    runs = [r for r in schedule_record(steps) if r["kind"] == "run"]
    reference, others = labels[0], labels[1:]
    controls = protocol.analysis.controls
    comparisons = condition_differences(
        rows,
        reference,
        [o for o in others if o not in controls.values()],
        laps,
        protocol.analysis.metrics,
        resamples,
        seed,
    )
    for cond, control in controls.items():
        comparisons.update(
            condition_differences(rows, control, [cond], laps, protocol.analysis.metrics, resamples, seed)
        )
    answers = read_jsonl(study_dir / ANSWERS_FILE, check=check_answer)
    laps_of = lap_map(runs)
    breakdowns = {}
    for part in ("session", "day"):
        if part in protocol.analysis.by:  # the same statistics, pooled over each session's (day's) laps
            of = {int(k.removeprefix("lap_")): v[part] for k, v in laps_of.items()}
            values = sorted(set(of.values()))
            regrouped = [dataclasses.replace(r, lap=values.index(of[r.lap]) + 1) for r in rows if r.lap in of]
            per = summarize(regrouped, labels, len(values), resamples, seed)["frameworks"]
            breakdowns[f"by_{part}"] = {
                label: {f"{part}_{values[int(k.removeprefix('lap_')) - 1]}": m for k, m in v.items() if k != "all"}
                for label, v in per.items()
            }
    return {
        **breakdowns,
        "compare": list(protocol.analysis.compare),
        "by": list(protocol.analysis.by),
        "conditions": labels,
        "reference": reference,
        "controls": dict(controls),
        "lap_map": laps_of,
        "comparisons": comparisons,
        "questionnaires": questionnaire_summary(answers, resamples, seed),
        "synthetic_answers": any(a.get("synthetic") for a in answers),
        "schedule": SCHEDULE_FILE,
        "sessions_per_participant": len(protocol.sessions),
    }


def study_table(summary: dict[str, Any]) -> Table:
    table = Table(title=f"study {summary['study']['name']} · simulated participants", title_justify="left")
    keys = ("one_shot_rate", "no_improvement_rate", "mean_terminal_likert", "mean_within_episode_gain", "regret")
    for col in ("fw", "lap", "episodes", *map(short, keys)):
        table.add_column(col, justify="right")
    for fw, laps in summary["frameworks"].items():
        for lap, m in laps.items():
            if lap == "all":
                continue
            table.add_row(
                fw.upper(),
                lap.removeprefix("lap_"),
                str(m["episodes"]),
                fmt(m["one_shot_rate"], "{:.0%}"),
                fmt(m["no_improvement_rate"], "{:.0%}"),
                fmt(m["mean_terminal_likert"], "{:.2f}"),
                fmt(m["mean_within_episode_gain"], "{:+.2f}"),
                fmt(m["regret"], "{:.2f}"),
            )
    return table


def _on_study_laps(records: list[Interaction], planned: PlannedSession, laps: int) -> list[Interaction]:
    """The records as the study's summary numbers them: day k's lap l is lap (k − 1) · laps + l
    (in memory only; interactions.jsonl keeps each session's own laps). Day 1's are unchanged."""
    offset = planned.lap_offset if planned.lap_offset is not None else (planned.day - 1) * laps
    if planned.label is not None:  # a protocol's run: its records count for the condition it ran
        return [dataclasses.replace(r, lap=r.lap + offset, framework=planned.label) for r in records]
    if offset == 0:
        return records
    return [dataclasses.replace(r, lap=r.lap + offset) for r in records]


def _write_oracle(oracle: JsonlWriter, cfg: DictConfig, records: list[Interaction]) -> None:
    """Simulation only, after the fact: what each applied setting lost against the hidden optimum
    as it was at the trial that rated it (the preference may move within a session)."""
    if not records or cfg.participant.kind == "human":  # a real person's preference is not known
        return
    person = build_participant(cfg, build_world(cfg))
    for r in records:
        oracle.append(
            {
                "record_id": r.record_id,
                "regret": person.regret(r.task, r.params_after, f"L{r.lap}/T{r.task_index}/I{r.iteration}"),
            }
        )


def _intent_agreement(study_dir: Path, plan: Sequence[PlannedSession], frameworks: list[str]) -> dict[str, Any]:
    """Per framework: how often the interpreter read what the simulated person meant (simulation
    only: each session's oracle.jsonl against its records, joined by protocol position)."""
    pairs: dict[str, list[tuple[dict[str, Any], dict[str, Any]]]] = {fw: [] for fw in frameworks}
    for planned in plan:
        run_dir = _session_dir(study_dir, planned)
        if not (run_dir / "oracle.jsonl").exists():
            continue
        meant = {}  # position → the last attempt's intent (a re-prompt's words are the ones heard)
        for line in read_jsonl(run_dir / "oracle.jsonl", check=check_oracle):
            if "intended" in line:  # an utterance (rating lines carry what was felt)
                meant[line["label"].split("/R")[0]] = line["intended"]
        for r in read_interactions(run_dir / "interactions.jsonl"):
            intended = meant.get(f"L{r.lap}/T{r.task_index}/I{r.iteration}")
            if intended is not None:
                pairs[planned.condition].append((intended, r.interpretation.to_dict()))
    return {fw: intent_agreement(p) for fw, p in pairs.items()}


def _optimum(plan: Sequence[PlannedSession], configs: Sequence[DictConfig], fw: str) -> dict:
    """Each participant's stable preference per task on its last day (moved by a change point
    that day has reached), the target Fig 5.3 draws the settled parameters against."""
    out = {}
    for p, c in zip(plan, configs, strict=True):
        if p.condition == fw and c.participant.kind != "human":  # a real person's preference is not known
            perception = PerceptionSettings.load(OmegaConf.to_container(c.user.perception, resolve=True))  # type: ignore[arg-type]
            for task, pref in c.user.preferences.items():
                moved = stable_preference(Params(float(pref.scale_pct), float(pref.delay_s)), user_day(c), perception)
                out[(p.participant, task)] = (moved.scale_pct, moved.delay_s)
    return out


def _parent_tracker(cfg: DictConfig, study_dir: Path, launch_dir: Path) -> Any:
    from exorun.tracking.mlflow_tracker import MlflowTracker, NullTracker

    tracker = build_tracker(cfg, study_dir, launch_dir, live=True)
    if isinstance(tracker, NullTracker):
        return tracker
    tracker.tags = {"study": str(cfg.study.name), "seed": str(cfg.seed), "kind": "study"}
    tracker.artifacts = ("config.yaml", "summary.json", "report.md", "report.html", "figures")
    # The study config's default participant and framework describe no session of the study.
    tracker.params = {k: v for k, v in tracker.params.items() if not k.startswith(("user.", "framework."))}
    assert isinstance(tracker, MlflowTracker)
    return tracker


def recompute_study(study_dir: Path) -> dict[str, Any]:
    """Rebuild summary.json, report.md and figures from the files a finished study left on disk.
    Every problem is an ExorunError naming the file (exorun-report prints it as one paragraph)."""
    path = study_dir / "config.yaml"
    cfg = load_yaml(path)
    try:
        validate_study(cfg)
        protocol = load_protocol(cfg, str(path), _group_options) if is_protocol(cfg.study) else None
        steps, plan = _plan(cfg, protocol)
    except ConfigError as exc:
        raise CorruptFileError(f"{path} is not a valid study config: {exc}") from None
    configs = []
    for k, planned in enumerate(plan):
        run_dir = _session_dir(study_dir, planned)
        if not (run_dir / "summary.json").exists():
            raise RecordError(
                f"{run_dir} has no summary.json: session {planned.index + 1} of {len(plan)} did not finish, so the "
                f"study has no report yet. Finish it with `exorun resume={study_dir}` (it writes the report)."
            )
        if not planned.framework:  # a protocol block that named none ran the composed framework
            framework = OmegaConf.select(load_yaml(run_dir / "config.yaml"), "framework.name")
            plan[k] = planned = dataclasses.replace(planned, framework=str(framework))
        configs.append(load_session_config(run_dir, planned))
    if steps is not None:
        steps, plan = _with_composed(steps, plan, configs)
        done = finished_steps(study_dir)
        missing = [s for s in steps if s.kind != "run" and s.index not in done]
        if missing:
            first = missing[0]
            raise RecordError(
                f"{study_dir / STEPS_FILE} lacks step {first.index + 1} ({first.kind}, {first.participant}) and "
                f"{len(missing) - 1} more: the study did not finish, so it has no report yet. Finish it with "
                f"`exorun resume={study_dir}` (it asks what is left and writes the report)."
            )
    records: list[Interaction] = []
    for planned in plan:
        run_dir = _session_dir(study_dir, planned)
        records += _on_study_laps(read_interactions(run_dir / "interactions.jsonl"), planned, int(cfg.track.laps))
    return write_study_outputs(study_dir, cfg, records, plan, configs, protocol, steps)


def load_yaml(path: Path) -> DictConfig:
    """A config.yaml exorun wrote, or CorruptFileError naming it (in one paragraph)."""
    backup = path.parent / ".hydra" / "config.yaml"
    restore = (
        f"Restore it from {backup} (the unresolved original) or a backup."
        if backup.is_file()
        else "Restore it from a backup: it is the config this run began with."
    )
    if not path.is_file():
        raise CorruptFileError(f"{path} is missing: exorun wrote it when the run began and needs it. {restore}")
    try:
        cfg = OmegaConf.load(path)
    except Exception as exc:  # YAML/UTF-8 errors of every kind: name the file, not the parser
        raise CorruptFileError(
            f"{path} is unreadable ({type(exc).__name__}: {_one_paragraph(exc)}). Nothing was changed. {restore}"
        ) from None
    if not OmegaConf.is_dict(cfg):
        raise CorruptFileError(f"{path} is not a YAML mapping, so not an exorun config. {restore}")
    return cfg  # type: ignore[return-value]


def load_session_config(run_dir: Path, planned: PlannedSession) -> DictConfig:
    """A started session's own config.yaml, checked against the study's plan for its directory."""
    path = run_dir / "config.yaml"
    cfg = load_yaml(path)
    keys = ("user.id", "framework.name", "seed")
    found = tuple(OmegaConf.select(cfg, k) for k in keys)
    expected: tuple[Any, ...] = (planned.participant, planned.framework, planned.seed)
    what = "participant, framework, seed"
    if planned.dated:  # the days of one participant and framework share a seed: the day tells them apart
        found += (OmegaConf.select(cfg, "user.day", default=1),)
        expected += (planned.day,)
        what += ", day"
    if found != expected:
        raise RecordError(
            f"{path} is for {what} {found}, but the study's plan puts "
            f"{expected} in {run_dir.name}: the session directory does not belong to this study. Move it "
            "aside, or restore the study's own config.yaml."
        )
    human = OmegaConf.select(cfg, "participant.kind") == "human"  # a real person has no hidden preferences
    if not human and not OmegaConf.is_dict(OmegaConf.select(cfg, "user.preferences")):
        raise CorruptFileError(f"{path} has no `user.preferences`, so it is not an exorun session config.")
    with open_dict(cfg):
        cfg.debug.sigkill_after_records = None  # a fault injected once is not injected again
    return cfg


def stored_overrides(study_dir: Path) -> list[str]:
    """The overrides the study was started with: study.json, or Hydra's record of the command
    line for a study started before study.json existed."""
    path = study_dir / STUDY_FILE
    if path.exists():
        return list(read_json(path, check=check_study)["overrides"])
    hydra_file = study_dir / ".hydra" / "overrides.yaml"
    if not hydra_file.is_file():
        raise ConfigError(
            f"cannot resume the study in {study_dir}: it has neither {STUDY_FILE} nor .hydra/overrides.yaml, so "
            "the overrides it was started with are unknown. Start the study again in a new directory."
        )
    try:
        value = yaml.safe_load(hydra_file.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise corrupt_file_error(hydra_file, None, f"is not valid YAML ({_one_paragraph(exc)})") from None
    if not isinstance(value, list) or not all(isinstance(o, str) for o in value):
        raise corrupt_file_error(hydra_file, None, "is not a list of overrides")
    return value


def check_study_config(study_dir: Path) -> None:
    """A resume runs under the study's config.yaml, so it must be the one the study began with:
    an edited one plans other sessions (another order, seed or cohort) beside the ones already run."""
    path = study_dir / STUDY_FILE
    original = read_json(path, check=check_study).get("config_sha256") if path.exists() else None
    config = study_dir / "config.yaml"
    if original is None or _sha256(config) == original:  # None: a study from before the hash
        return
    hydra_copy = study_dir / ".hydra" / "config.yaml"
    if _sha256(hydra_copy) == original:
        restore = f"Restore it with `cp {hydra_copy} {config}` (Hydra's copy, identical to the original)"
    else:  # Hydra keeps its copy unresolved: where the config has interpolations it is no backup
        restore = "Restore the config.yaml the study began with"
    what = "it is missing" if not config.exists() else "its content differs"
    raise CorruptFileError(
        f"{config} no longer matches the study it belongs to ({what}; {path.name} holds the SHA-256 of the "
        f"config the study began with, {original[:12]}…). "
        f"exorun stopped before running anything, so no session ran under the changed config. {restore}, then "
        "resume again; to run a changed study, start it in a new directory."
    )


def _check_no_strays(study_dir: Path, plan: Sequence[PlannedSession]) -> None:
    """Every session directory is one the plan runs: others were started under another plan."""
    sessions = study_dir / "sessions"
    if not sessions.is_dir():
        return
    planned = {_session_dir(study_dir, p).name for p in plan}
    strays = sorted(d.name for d in sessions.iterdir() if d.is_dir() and d.name not in planned)
    if strays:
        listed = ", ".join(strays[:3]) + (f" and {len(strays) - 3} more" if len(strays) > 3 else "")
        raise RecordError(
            f"{sessions} holds session directories the study's plan has no place for ({listed}): they were started "
            f"under another plan (an edited config.yaml or study.json?). exorun stopped before running anything. "
            f"Restore the study's original config.yaml, or move those directories out of {sessions}, then resume again."
        )


def _finished_summary(study_dir: Path) -> dict[str, Any] | None:
    """The summary of a finished study; None when it is unfinished, or its summary.json is
    unreadable (then the resume rewrites it from the sessions, all of which are skipped)."""
    path = study_dir / "summary.json"
    if not path.exists():
        return None
    summary, _, problem = inspect_json(path)
    if problem is not None or summary is None or not {"study", "frameworks"} <= summary.keys():
        return None
    return summary


def _key(override: str) -> str:
    return override.split("=")[0].lstrip("+~")


def _session_dir(study_dir: Path, planned: PlannedSession) -> Path:
    """`<index>_<participant>_<framework>`, with `_d<day>` in a study over several days."""
    if planned.dirname:
        return study_dir / "sessions" / planned.dirname
    day = f"_d{planned.day}" if planned.days > 1 else ""
    return study_dir / "sessions" / f"{planned.index:02d}_{planned.participant}_{planned.framework}{day}"


def _started(run_dir: Path) -> bool:
    """The session wrote state of its own (Session resumes from it); config.yaml alone may be half-written."""
    return (run_dir / "session.json").exists() or (run_dir / "interactions.jsonl").exists()


def _one_paragraph(exc: BaseException) -> str:
    """Hydra's and YAML's multi-line messages as one line, without Hydra's config search path."""
    text = str(exc).split("Config search path")[0]
    return " ".join(text.split()).rstrip(".")


def _write_atomic(path: Path, data: dict[str, Any] | str) -> None:
    """A reader sees the old file or the new one, never half of one (summary.json marks a finished study)."""
    tmp = path.with_suffix(".tmp")
    tmp.write_text(data if isinstance(data, str) else json.dumps(data, indent=2))
    os.replace(tmp, path)


def _sha256(path: Path) -> str | None:
    return hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else None


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")
