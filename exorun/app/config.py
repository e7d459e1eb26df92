"""Validation of a composed config: every bad value fails here, before any session state
is written, with a message naming the key and what is allowed.

The groups that build a component (`COMPONENTS`) check their own keys: each one's `_target_`
names a settings class beside the component (see `exorun.settings`), and `settings(cfg, ...)`
makes it, refusing a bad, unknown or missing key by name. What stays here is what no such
group can check alone: the sections without a builder of their own (session, track, user,
participant, hardware and motor, tracking) and, in `_cross_group`, the rules between groups."""

from __future__ import annotations

import functools
import importlib
import importlib.util
import math
import os
import re
import shutil
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from importlib.abc import Traversable
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from exorun.app.ranges import FIXED
from exorun.errors import ConfigError
from exorun.interpret.clarify import ClarifySettings
from exorun.interpret.schema import ENVIRONMENTS, TASKS
from exorun.safety import (
    DELAY_MAX_S,
    SCALE_MAX_PCT,
    WATCHDOG_MAX_S,
)
from exorun.settings import (
    Option,
    Settings,
    check_bool,
    check_choice,
    check_integer,
    check_number,
    check_pair,
)
from exorun.tracking.remote import check_tracking_uri

TRACK_TASKS = tuple(t for t in TASKS if t != "unknown")

# The sections built from their `_target_` (each checks its own keys), in the order checked.
COMPONENTS = ("framework", "bandit", "model", "camera", "asr")
# The groups built by hand, with their choices: the participant (from `user` and
# `participant` together), the device (exorun.app.devices) and the tracker (`build_tracker`).
KINDS = {
    "participant.kind": ("simulated", "human"),
    "hardware.kind": ("sim", "mock", "exo"),
    "tracking.kind": ("mlflow", "none"),
}
TRACKING_MODES = ("auto", "foreground", "background")
CAN_LOG_NAME = re.compile(r"[A-Za-z0-9_.-]{1,64}\.(blf|asc|log)")


def _get(cfg: DictConfig, key: str) -> Any:
    value = OmegaConf.select(cfg, key, throw_on_missing=False, default="__missing__")
    if value == "__missing__":
        raise ConfigError(f"missing config key `{key}`: add it to the config group or pass {key}=...")
    return value


def _plain(value: Any) -> Any:
    return OmegaConf.to_container(value, resolve=True) if OmegaConf.is_config(value) else value


def _fixed(cfg: DictConfig, key: str) -> Any:
    """A key whose check needs no other key (exorun.app.ranges, which the front door uses too)."""
    return FIXED[key](key, _get(cfg, key))


def _int(cfg: DictConfig, key: str, lo: int, hi: int | None = None) -> int:
    return check_integer(key, _get(cfg, key), lo, hi)


def _num(cfg: DictConfig, key: str, lo: float | None = None, hi: float | None = None, open_lo: bool = False) -> float:
    return check_number(key, _get(cfg, key), lo, hi, open_lo)


def _choice(cfg: DictConfig, key: str, allowed: Iterable[str]) -> str:
    return check_choice(key, _get(cfg, key), allowed)


def _bool(cfg: DictConfig, key: str) -> bool:
    return check_bool(key, _get(cfg, key))


def _pair(cfg: DictConfig, key: str, lo: float, hi: float, unit: str) -> tuple[float, float]:
    """A [min, max] pair of finite numbers with lo <= min < max <= hi."""
    return check_pair(key, _plain(_get(cfg, key)), lo, hi, unit)


def _probability(cfg: DictConfig, key: str) -> float:
    return _num(cfg, key, 0.0, 1.0)


def _section(cfg: DictConfig, key: str) -> DictConfig:
    node = OmegaConf.select(cfg, key)
    if not OmegaConf.is_dict(node):
        raise ConfigError(f"`{key}` must be a section of keys, got {node!r}.")
    return node


def _settings_section(cfg: DictConfig, key: str, cls: type[Settings]) -> Settings:
    """A plain section (no `_target_`) checked by the settings class that reads it."""
    node = _section(cfg, key)
    return cls.load({str(k): _plain(node[k]) for k in node})


def clarify_settings(cfg: DictConfig) -> ClarifySettings:
    """`session.clarify`, checked; a run whose config predates it never asks (it resumes exactly)."""
    if OmegaConf.select(cfg, "session.clarify") is None:
        return ClarifySettings.disabled()
    return _settings_section(cfg, "session.clarify", ClarifySettings)  # type: ignore[return-value]


def speak_questions(cfg: DictConfig) -> bool:
    """`session.clarify.tts`: a person at the console hears each question asked back, which needs
    espeak-ng; asked for without it, the session refuses to start rather than ask in silence."""
    clarify = clarify_settings(cfg)
    if not (clarify.enabled and clarify.tts and _get(cfg, "participant.kind") == "human"):
        return False
    if shutil.which("espeak-ng") is None:
        raise ConfigError(
            "`session.clarify.tts` = true speaks the questions with espeak-ng, which is not installed: "
            "install it (apt-get install espeak-ng) or pass session.clarify.tts=false."
        )
    return True


def non_finite_keys(node: Any, prefix: str = "") -> Iterator[str]:
    """Every key holding NaN or ±inf, anywhere in the config (interpolations resolved)."""
    if isinstance(node, Mapping) or OmegaConf.is_dict(node):
        items = node.items_ex(resolve=False) if OmegaConf.is_dict(node) else node.items()
        for k, _ in items:
            child = OmegaConf.select(node, str(k), throw_on_missing=False) if OmegaConf.is_dict(node) else node[k]
            yield from non_finite_keys(child, f"{prefix}{k}.")
    elif OmegaConf.is_list(node) or isinstance(node, list | tuple):
        for i, child in enumerate(node):
            yield from non_finite_keys(child, f"{prefix}{i}.")
    elif isinstance(node, float) and not math.isfinite(node):
        yield prefix.rstrip(".")


# -- the sections that build a component ------------------------------------------------------------


def settings(cfg: DictConfig, section: str) -> Settings:
    """The checked settings of `section` (a component's group, or `participant.espeak`):
    the class its `_target_` names, made from the section's keys. A section without
    `_target_` (a run started before the key existed, being resumed) gets the class its
    `kind` has in exorun's own config files."""
    node = _get(cfg, section)
    if not OmegaConf.is_dict(node):
        raise ConfigError(f"`{section}` must be a section of keys, got {node!r}.")
    kind = OmegaConf.select(node, "kind", throw_on_missing=False)  # None: a section without kinds
    target = OmegaConf.select(node, "_target_", throw_on_missing=False) or _shipped_target(section, kind)
    cls = _settings_class(section, str(target))
    if issubclass(cls, Option) and kind not in (None, cls.KIND) and kind not in shipped_targets(section):
        raise _unknown_kind(section, kind)  # a kind no option has; a known one the option refuses itself
    values: dict[str, Any] = {}
    unset = []
    for key in node:
        if key == "_target_":
            continue
        if OmegaConf.is_missing(node, key):
            unset.append(str(key))
        else:
            values[str(key)] = _plain(node[key])
    return cls.load(values, unset)


def _shipped_target(section: str, kind: Any) -> str:
    shipped = shipped_targets(section)
    if kind in shipped:
        return shipped[kind]
    if kind is not None:
        raise _unknown_kind(section, kind)
    raise ConfigError(f"`{section}._target_` is not set: name the settings class that builds `{section}`.")


def _unknown_kind(section: str, kind: Any) -> ConfigError:
    kinds = [k for k in shipped_targets(section) if k is not None]
    return ConfigError(f"`{section}.kind` = {kind!r} is not allowed; choose one of: {', '.join(kinds)}.")


# Settings classes that moved, by the `_target_` that runs recorded before the move carry (resume).
MOVED = {"exorun.interpret.nlp.interpreter.NlpSettings": "exorun.interpret.nlp.settings.NlpSettings"}


def _settings_class(section: str, target: str) -> type[Settings]:
    module, _, name = MOVED.get(target, target).rpartition(".")
    try:
        cls = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError, ValueError) as exc:  # no such module or name, or a bare name
        raise ConfigError(
            f"`{section}._target_` = {target!r} cannot be imported ({type(exc).__name__}: {exc}): "
            "name a settings class by its dotted path, as exorun's config files do."
        ) from None
    if not (isinstance(cls, type) and issubclass(cls, Settings) and section == cls.SECTION):
        raise ConfigError(
            f"`{section}._target_` = {target!r} is not a settings class for `{section}`: name a subclass of "
            f"exorun.settings.Settings whose SECTION is {section!r}."
        )
    return cls


SOURCE_CONF = Path(__file__).resolve().parents[2] / "conf"


def conf_is_packaged() -> bool:
    """An installed wheel ships conf/ as `exorun.conf`; a source checkout (where `exorun` may be
    imported from the tree, beside an installed copy) has conf/ at its top."""
    try:
        return importlib.util.find_spec("exorun.conf") is not None
    except ModuleNotFoundError:
        return False


def shipped_conf() -> Traversable:
    """The config groups exorun ships (see `conf_is_packaged`)."""
    return resources.files("exorun.conf") if conf_is_packaged() else SOURCE_CONF


@functools.cache
def shipped_targets(section: str) -> dict[str | None, str]:
    """`kind` → `_target_` of each option exorun ships for `section` (conf/<group>/*.yaml);
    the kind is None for a section without one (`bandit`, `participant.espeak`)."""
    group, _, inner = section.partition(".")
    folder = shipped_conf() / group
    out: dict[str | None, str] = {}
    if not folder.is_dir():
        return out
    for entry in sorted(folder.iterdir(), key=lambda e: e.name):
        if not entry.name.endswith(".yaml"):
            continue
        node = OmegaConf.create(entry.read_text(encoding="utf-8"))
        node = OmegaConf.select(node, inner) if inner else node
        if OmegaConf.is_dict(node) and node.get("_target_"):
            out.setdefault(node.get("kind"), str(node["_target_"]))
    return out


# -- the whole config -------------------------------------------------------------------------------


def validate(cfg: DictConfig) -> None:
    """Raise ConfigError on the first invalid value."""
    for key in non_finite_keys(cfg):  # NaN/±inf are bad input everywhere, checked or not below
        raise ConfigError(f"`{key}` is not a finite number: NaN and ±inf are never valid; pass a number.")
    for name in ("session", "ui", "debug", "track", "hardware", "user", "participant", "store"):
        _section(cfg, name)
    for key, allowed in KINDS.items():
        _choice(cfg, key, allowed)
    parts = {name: settings(cfg, name) for name in COMPONENTS}
    _fixed(cfg, "seed")
    if "threads" in cfg:  # a run recorded before the key existed resumes with the libraries' defaults
        _fixed(cfg, "threads")
    if cfg.tracking.kind == "mlflow" and "mode" in cfg.tracking:  # runs from before the key existed resume
        _choice(cfg, "tracking.mode", TRACKING_MODES)
    check_tracking_uri(cfg)  # transcripts leave the machine only with tracking.allow_remote=true
    # session
    _fixed(cfg, "session.initial_scale_pct")
    _fixed(cfg, "session.initial_delay_s")
    _fixed(cfg, "session.imu_capture_s")
    _fixed(cfg, "session.calibration_s")
    _fixed(cfg, "session.recalibrate")
    _fixed(cfg, "session.task_walk_s")
    _fixed(cfg, "session.trial_walk_s")
    speak_questions(cfg)  # checks session.clarify, and that espeak-ng is there when asked to speak
    _fixed(cfg, "ui.progress")
    if OmegaConf.select(cfg, "debug.sigkill_after_records") is not None:
        _int(cfg, "debug.sigkill_after_records", 1)
    # track
    _fixed(cfg, "track.laps")
    tasks = _get(cfg, "track.tasks")
    if not tasks:
        raise ConfigError("`track.tasks` is empty: list at least one task.")
    for i, _task in enumerate(tasks):
        _choice(cfg, f"track.tasks.{i}.name", TRACK_TASKS)
        _choice(cfg, f"track.tasks.{i}.environment", ENVIRONMENTS)
    # hardware
    _fixed(cfg, "hardware.scale_max_pct")
    _fixed(cfg, "hardware.delay_max_s")
    _fixed(cfg, "hardware.imu_rate_hz")
    if _get(cfg, "hardware.kind") in ("mock", "exo"):
        _validate_device(cfg)
    # participant: one id rule for everyone, since the id names a directory in the store
    _participant_id(cfg)
    user_day(cfg)
    voice = OmegaConf.select(cfg, "participant.voice")
    if voice not in (None, "espeak"):
        raise ConfigError(f"`participant.voice` = {voice!r}; choose null or espeak.")
    if OmegaConf.select(cfg, "participant.espeak") is not None:
        espeak = settings(cfg, "participant.espeak")
        if voice == "espeak":  # espeak-ng is asked for its voices only where it speaks
            espeak.check_installed()  # type: ignore[attr-defined]
    _cross_group(cfg, parts)
    if cfg.participant.kind == "simulated":
        _validate_simulated_user(cfg)
    else:
        _validate_human(cfg)


def _cross_group(cfg: DictConfig, parts: Mapping[str, Settings]) -> None:
    """The rules between groups; each group's own keys are checked already."""
    who, profile = str(cfg.participant.kind), _choice(cfg, "user.kind", ("simulated", "human"))
    if profile != who:
        if who == "human":
            raise ConfigError(
                f"`participant=human` runs a real participant, but `user` = {cfg.user.id} is a simulated "
                "profile (`user.kind` = 'simulated'): drop the user= override and pass user.id=P07."
            )
        raise ConfigError(
            "`user.kind` = 'human' is a real participant: pass participant=human (it selects user=human), "
            "or choose a simulated profile (user=p1)."
        )
    if OmegaConf.select(cfg, "participant.voice") == "espeak" and parts["asr"].kind != "whisper":
        raise ConfigError("`participant.voice=espeak` produces audio: use it with asr=whisper.")
    if who == "simulated":  # the hidden preferences cover every task of the track
        prefs = _section(cfg, "user.preferences")
        for task in cfg.track.tasks:
            if task.name not in prefs:
                raise ConfigError(
                    f"`user.preferences` of participant {cfg.user.id} has no entry for task {task.name!r} "
                    f"on track {cfg.track.name}; add `{task.name}: {{scale_pct: ..., delay_s: ...}}`."
                )


def _validate_device(cfg: DictConfig) -> None:
    """The full device path: every limit the control loop and the motors rely on. The device
    layer checks the safety limits again when it is built (defence in depth)."""

    rate_hz = _fixed(cfg, "hardware.rate_hz")
    _fixed(cfg, "hardware.realtime")
    if cfg.hardware.kind == "exo" and not cfg.hardware.realtime:
        # Accelerated time ticks as fast as the CPU allows: on real motors that is not a control loop.
        raise ConfigError(
            "`hardware.realtime` = false with `hardware=exo`: the real exoskeleton runs only in real time. "
            "Accelerated time is for the simulated device path (`hardware=mock`)."
        )
    _validate_loop(cfg)
    _choice(cfg, "hardware.can.interface", ("socketcan",) if cfg.hardware.kind == "exo" else ("virtual",))
    _fixed(cfg, "hardware.mass_kg")
    _fixed(cfg, "hardware.can.reply_timeout_s")
    log = OmegaConf.select(cfg, "hardware.can.log")
    if log is not None and (not isinstance(log, str) or not CAN_LOG_NAME.fullmatch(log)):
        raise ConfigError(
            f"`hardware.can.log` = {log!r}: give a file name (written inside the run directory) ending in "
            ".blf, .asc or .log, or null for no log."
        )
    _fixed(cfg, "hardware.can.bitrate")
    # the motor model: MIT-mode ranges as the firmware defines them
    _pair(cfg, "motor.p_range_rad", -100.0, 100.0, "rad")
    _pair(cfg, "motor.v_range_rad_s", -100.0, 100.0, "rad/s")
    _pair(cfg, "motor.kp_range", 0.0, 1000.0, "")
    _pair(cfg, "motor.kd_range", 0.0, 10.0, "")
    t_lo, t_hi = _pair(cfg, "motor.t_range_nm", -100.0, 100.0, "N·m")
    _fixed(cfg, "motor.temperature_offset_c")
    _fixed(cfg, "motor.max_temperature_c")
    rating_nm = min(abs(t_lo), abs(t_hi))
    limit = _fixed(cfg, "hardware.safety.torque_limit_nm")
    if limit > rating_nm:
        raise ConfigError(
            f"`hardware.safety.torque_limit_nm` = {limit} exceeds the motor's torque range "
            f"(`motor.t_range_nm` allows ±{rating_nm} N·m): lower the limit."
        )
    # the watchdog must span at least two ticks, or one late tick faults the device
    _num(cfg, "hardware.safety.watchdog_s", 2.0 / rate_hz, WATCHDOG_MAX_S)
    _fixed(cfg, "hardware.safety.fade_s")
    _fixed(cfg, "hardware.safety.ramp_s")
    _num(cfg, "hardware.controller.lowpass_hz", 0.1, min(100.0, rate_hz / 2.0))
    motors = _get(cfg, "hardware.motors")
    if not (OmegaConf.is_list(motors) or isinstance(motors, list)) or len(motors) != 2:
        raise ConfigError(f"`hardware.motors` must list exactly two motors (left and right), got {motors!r}")
    for i in range(2):
        _int(cfg, f"hardware.motors.{i}.id", 1, 0x7FF)
        _choice(cfg, f"hardware.motors.{i}.side", ("left", "right"))
        sign = _num(cfg, f"hardware.motors.{i}.sign")
        if sign not in (-1.0, 1.0):
            raise ConfigError(f"`hardware.motors.{i}.sign` = {sign}: it must be 1 or -1.")
    if {str(m.side) for m in motors} != {"left", "right"} or motors[0].id == motors[1].id:
        raise ConfigError("`hardware.motors` must be one left and one right motor with different CAN ids.")


def _validate_loop(cfg: DictConfig) -> None:
    """The control-loop process: where it runs, its real-time request, the timeouts either side
    uses to notice the other has died."""
    if not _fixed(cfg, "hardware.loop.process") and cfg.hardware.kind == "exo":
        raise ConfigError(
            "`hardware.loop.process` = false with `hardware=exo`: on the real exoskeleton the control loop runs "
            "in its own process, so nothing the session does can hold up a tick or leave torque on after a crash."
        )
    _fixed(cfg, "hardware.loop.priority")
    _fixed(cfg, "hardware.loop.nice")
    if "slice_us" in cfg.hardware.loop:  # a run recorded before the key existed resumes with the kernel's slice
        _fixed(cfg, "hardware.loop.slice_us")
    cpu = _get(cfg, "hardware.loop.cpu")
    if cpu is not None:
        _int(cfg, "hardware.loop.cpu", 0, (os.cpu_count() or 1) - 1)
    _fixed(cfg, "hardware.loop.lock_memory")
    _fixed(cfg, "hardware.loop.gc_freeze")
    # the heartbeat timeouts' bounds, and why: exorun.app.ranges
    _fixed(cfg, "hardware.loop.session_timeout_s")
    _fixed(cfg, "hardware.loop.loop_timeout_s")
    _fixed(cfg, "hardware.loop.warn_missed_rate")


def _participant_id(cfg: DictConfig) -> str:
    """`user.id` names the participant's folder in the store: the enrolment pattern keeps it
    inside the store's root (no `/`, `..`, empty or over-long names)."""
    from exorun.app.enroll import ID_PATTERN

    if OmegaConf.is_missing(cfg.user, "id"):
        raise ConfigError("`user.id` is required for a real participant: pass participant=human user.id=P07.")
    pid = _get(cfg, "user.id")
    if not isinstance(pid, str) or not ID_PATTERN.fullmatch(pid):
        raise ConfigError(
            f"`user.id` = {pid!r}: use a pseudonymous id of 1–32 letters, digits, - or _ (e.g. P07); "
            "it names the participant's folder in the store."
        )
    return pid


def user_day(cfg: DictConfig) -> int:
    """`user.day`: which day of a study the session is (1, 2, …; a study over `study.days` sets
    it). Only the simulator and the study runner read it. A run recorded before the key existed
    has none: day 1."""
    if "day" not in _section(cfg, "user"):
        return 1
    return _int(cfg, "user.day", 1)


def _validate_human(cfg: DictConfig) -> None:
    from pathlib import Path

    pid = _participant_id(cfg)
    if cfg.store.dir is None:
        raise ConfigError("a real participant needs a stable data directory: pass store=lab (or store.dir=/path).")
    if not (Path(str(cfg.store.dir)) / pid / "participant.json").exists():
        raise ConfigError(
            f"participant {pid} is not enrolled in {cfg.store.dir}: run "
            f"`exorun-enroll {pid} --data-dir {cfg.store.dir}` first."
        )


def _validate_simulated_user(cfg: DictConfig) -> None:
    """A simulated participant's hidden profile (`user=p1`): only the simulator reads it."""
    from exorun.sim.intent import SpeechSettings
    from exorun.sim.rating import PerceptionSettings

    _fixed(cfg, "user.patience_iterations")
    for name in ("user.preferences", "user.body", "user.body.task_lean_deg", "user.perception", "user.speech"):
        _section(cfg, name)
    for task in _get(cfg, "user.preferences"):
        _num(cfg, f"user.preferences.{task}.scale_pct", 0.0, SCALE_MAX_PCT)
        _num(cfg, f"user.preferences.{task}.delay_s", 0.0, DELAY_MAX_S)
    _settings_section(cfg, "user.perception", PerceptionSettings)
    _settings_section(cfg, "user.speech", SpeechSettings)
    _choice(cfg, "participant.speech_split", ("heldout", "dev", "all"))
    _fixed(cfg, "user.body.resting_tilt_deg")
    _fixed(cfg, "user.body.sway_deg")
    _fixed(cfg, "user.body.acc_noise_mps2")
    for task in _get(cfg, "user.body.task_lean_deg"):
        _num(cfg, f"user.body.task_lean_deg.{task}", -30.0, 30.0)


# -- what an optimising sweeper is given ------------------------------------------------------------

# A session's per-lap metrics an optimiser may be given: those every lap defines. Left out:
# `mean_within_episode_gain` (null for a lap where no episode engaged the loop) and the counts.
SESSION_OBJECTIVES = ("mean_terminal_likert", "one_shot_rate", "no_improvement_rate", "mean_iterations")
DIRECTIONS = ("minimize", "maximize")


@dataclass(frozen=True)
class Objective:
    """`objective`, checked: `lap` is `lap_<k>`, `lap_last` or (a study) `all`, laps pooled."""

    lap: str
    name: str
    direction: str
    condition: str | None  # a study: whose numbers (a key of its summary's `frameworks`)

    @property
    def metric(self) -> str:
        return f"{self.lap}.{self.name}"


def study_objectives() -> tuple[str, ...]:
    """A study's statistics (each per lap and over `all` laps), but the episode count."""
    from exorun.reports.study_summary import STATISTICS

    return tuple(k for k in STATISTICS if k != "episodes")


def check_objective(cfg: DictConfig) -> Objective:
    """`objective`, checked against the job it scores: a session's summary (`laps`), or with a
    protocol the study's (`frameworks[condition]`). A study's laps and conditions are known only
    once it is planned, so those two are checked when its summary is read."""
    _section(cfg, "objective")
    study = OmegaConf.select(cfg, "study") is not None
    names = study_objectives() if study else SESSION_OBJECTIVES
    metric = _get(cfg, "objective.metric")
    lap, _, name = str(metric).partition(".")
    known_lap = lap == "lap_last" or (study and lap == "all") or re.fullmatch(r"lap_[1-9][0-9]*", lap) is not None
    if not isinstance(metric, str) or not known_lap or name not in names:
        laps = "lap_1 … lap_N, lap_last" + (", all (laps pooled)" if study else "")
        raise ConfigError(
            f"`objective.metric` = {metric!r} is not a {'study' if study else 'session'} metric: give "
            f"<lap>.<metric>, <lap> one of {laps}, <metric> one of {', '.join(names)} "
            f"(e.g. objective.metric=lap_last.{names[0]})."
        )
    if not study and lap != "lap_last" and int(lap[4:]) > _fixed(cfg, "track.laps"):
        raise ConfigError(
            f"`objective.metric` = {metric!r}: the session walks {cfg.track.laps} lap(s); "
            "use lap_last or a lap up to it."
        )
    direction = _choice(cfg, "objective.direction", DIRECTIONS)
    condition = _get(cfg, "objective.condition")
    if condition is not None and (not study or not isinstance(condition, str) or not condition):
        raise ConfigError(
            f"`objective.condition` = {condition!r}: only a study (protocol=...) has conditions; name one of its "
            "conditions as a string (objective.condition=f3), or null for a session or a one-condition study."
        )
    return Objective(lap, name, direction, condition)


# -- composing outside `exorun` ---------------------------------------------------------------------


def compose_config(overrides: Sequence[str]) -> DictConfig:
    """The config the `exorun` command would compose with these overrides, for the tools that run
    one component (`exorun-interpret`, the benchmarks); an unknown group choice or a malformed
    override becomes a ConfigError naming it."""
    from hydra import compose, initialize_config_dir, initialize_config_module
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    try:
        if conf_is_packaged():
            with initialize_config_module("exorun.conf", version_base="1.3"):
                return compose("config", overrides=list(overrides))
        with initialize_config_dir(config_dir=str(SOURCE_CONF), version_base="1.3"):
            return compose("config", overrides=list(overrides))
    except (HydraException, OmegaConfBaseException, ValueError) as exc:  # ValueError: e.g. `track=null`
        # Hydra's own message names the group and lists the available choices.
        message = str(exc).split("Config search path:")[0]
        head, _, options = message.partition("Available options")
        first = " ".join(head.split()) or type(exc).__name__
        if options:  # "in 'model':\n\tnlp\n\trules…" → "available: nlp, rules"
            first += "; available: " + ", ".join(options.split(":", 1)[-1].split())
        given = " ".join(overrides) or "(no overrides)"
        raise ConfigError(f"cannot compose the config from {given}: {first}") from None
