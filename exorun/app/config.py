"""Validation of a composed config: every bad value fails here, before any session state
is written, with a message naming the key and what is allowed."""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Iterator, Mapping
from typing import Any

from omegaconf import DictConfig, OmegaConf

from exorun.bandit.arms import MASK_MODES
from exorun.bandit.context import _FIELDS as CONTEXT_FIELDS
from exorun.errors import ConfigError
from exorun.interpret.schema import ENVIRONMENTS, TASKS
from exorun.safety import (
    DELAY_MAX_S,
    MAX_RATE_HZ,
    REPLY_TIMEOUT_RANGE_S,
    SCALE_MAX_PCT,
    TEMPERATURE_CUTOFF_RANGE_C,
)
from exorun.tracking.remote import check_tracking_uri

TRACK_TASKS = tuple(t for t in TASKS if t != "unknown")

KINDS = {
    "framework.kind": ("bandit", "values"),
    "model.kind": ("rules", "noisy_rules", "ollama", "openai_compat"),
    "camera.kind": ("sim", "file", "directory", "none"),
    "hardware.kind": ("sim", "mock", "exo"),
    "participant.kind": ("simulated", "human"),
    "asr.kind": ("text", "whisper"),
    "tracking.kind": ("mlflow", "none"),
}
TRACKING_MODES = ("auto", "foreground", "background")
CAN_LOG_NAME = re.compile(r"[A-Za-z0-9_.-]{1,64}\.(blf|asc|log)")


def _get(cfg: DictConfig, key: str) -> Any:
    value = OmegaConf.select(cfg, key, throw_on_missing=False, default="__missing__")
    if value == "__missing__":
        raise ConfigError(f"missing config key `{key}`: add it to the config group or pass {key}=...")
    return value


def _int(cfg: DictConfig, key: str, lo: int, hi: int | None = None) -> int:
    value = _get(cfg, key)
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"`{key}` must be an integer, got {value!r}")
    if value < lo or (hi is not None and value > hi):
        bound = f">= {lo}" if hi is None else f"between {lo} and {hi}"
        raise ConfigError(f"`{key}` = {value} is out of range: it must be {bound}.")
    return value


def _num(cfg: DictConfig, key: str, lo: float | None = None, hi: float | None = None, open_lo: bool = False) -> float:
    value = _get(cfg, key)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"`{key}` must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ConfigError(f"`{key}` = {value} is not a finite number: NaN and ±inf are never valid.")
    bad_lo = lo is not None and (value <= lo if open_lo else value < lo)
    bad_hi = hi is not None and value > hi
    if bad_lo or bad_hi:
        lo_txt = "" if lo is None else (f"> {lo}" if open_lo else f">= {lo}")
        hi_txt = "" if hi is None else f"<= {hi}"
        raise ConfigError(
            f"`{key}` = {value} is out of range: it must be {' and '.join(t for t in (lo_txt, hi_txt) if t)}."
        )
    return float(value)


def _choice(cfg: DictConfig, key: str, allowed: Iterable[str]) -> str:
    value = _get(cfg, key)
    allowed = tuple(allowed)
    if value not in allowed:
        raise ConfigError(f"`{key}` = {value!r} is not allowed; choose one of: {', '.join(allowed)}.")
    return value


def _range(cfg: DictConfig, key: str, limit: float, unit: str) -> tuple[float, float]:
    value = _get(cfg, key)
    if not (OmegaConf.is_list(value) or isinstance(value, list | tuple)) or len(value) != 2:
        raise ConfigError(f"`{key}` must be a [low, high] pair, got {value!r}")
    lo, hi = (_as_float(v, key) for v in value)
    if not (0.0 <= lo < hi <= limit):
        raise ConfigError(
            f"`{key}` = [{lo}, {hi}] is outside the safe range: it must satisfy 0 <= low < high <= {limit} {unit}."
        )
    return lo, hi


def _as_float(value: Any, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(f"`{key}` holds {value!r}: every entry must be a finite number.")
    return float(value)


def _pair(cfg: DictConfig, key: str, lo: float, hi: float, unit: str) -> tuple[float, float]:
    """A [min, max] pair of finite numbers with lo <= min < max <= hi."""
    value = _get(cfg, key)
    if not (OmegaConf.is_list(value) or isinstance(value, list | tuple)) or len(value) != 2:
        raise ConfigError(f"`{key}` must be a [min, max] pair, got {value!r}")
    a, b = (_as_float(v, key) for v in value)
    if not (lo <= a < b <= hi):
        raise ConfigError(f"`{key}` = [{a}, {b}] is out of range: it must satisfy {lo} <= min < max <= {hi} {unit}.")
    return a, b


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


def _probability(cfg: DictConfig, key: str) -> float:
    return _num(cfg, key, 0.0, 1.0)


def validate(cfg: DictConfig) -> None:
    """Raise ConfigError on the first invalid value."""
    for key in non_finite_keys(cfg):  # NaN/±inf are bad input everywhere, checked or not below
        raise ConfigError(f"`{key}` is not a finite number: NaN and ±inf are never valid; pass a number.")
    for section in ("session", "ui", "debug", "bandit", "framework", "track", "hardware", "user", "store"):
        if not OmegaConf.is_dict(OmegaConf.select(cfg, section)):
            raise ConfigError(f"`{section}` must be a section of keys, got {OmegaConf.select(cfg, section)!r}.")
    for key, allowed in KINDS.items():
        _choice(cfg, key, allowed)
    name = _get(cfg, "framework.name")
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_-]{1,32}", name):
        raise ConfigError(f"`framework.name` = {name!r}: use 1–32 letters, digits, - or _ (it names runs and records).")
    _int(cfg, "seed", 0)
    # bandit
    _int(cfg, "bandit.scale_arms", 2, 301)
    _int(cfg, "bandit.delay_arms", 2, 301)
    _range(cfg, "bandit.scale_range_pct", SCALE_MAX_PCT, "%")
    _range(cfg, "bandit.delay_range_s", DELAY_MAX_S, "s")
    _num(cfg, "bandit.alpha", 0.0, 100.0)
    _num(cfg, "bandit.ridge", 0.0, 1e6, open_lo=True)
    _choice(cfg, "bandit.mask", MASK_MODES)
    _choice(cfg, "bandit.credit", ("acted", "both"))
    context = _get(cfg, "bandit.context")
    for field in context:
        if field not in CONTEXT_FIELDS:
            raise ConfigError(f"`bandit.context` has {field!r}; allowed fields: {', '.join(CONTEXT_FIELDS)}.")
    if cfg.tracking.kind == "mlflow" and "mode" in cfg.tracking:  # runs from before the key existed resume
        _choice(cfg, "tracking.mode", TRACKING_MODES)
    check_tracking_uri(cfg)  # transcripts leave the machine only with tracking.allow_remote=true
    # framework
    _int(cfg, "framework.max_iterations", 1, 100)
    _choice(cfg, "framework.learn_from", ("own", "all"))
    single_shot = _get(cfg, "framework.kind") == "values" and not _get(cfg, "framework.loop")
    if single_shot and _get(cfg, "framework.max_iterations") != 1:
        raise ConfigError("`framework.max_iterations` must be 1 when `framework.loop` is false.")
    if _get(cfg, "model.kind") in ("ollama", "openai_compat"):
        _num(cfg, "model.timeout_s", 0.0, 600.0, open_lo=True)
        _int(cfg, "model.retries", 0, 10)
        _num(cfg, "model.backoff_s", 0.0, 10.0)
        _num(cfg, "model.backoff_max_s", 0.0, 60.0)
        _num(cfg, "model.deadline_s", 0.0, 3600.0, open_lo=True)
        _int(cfg, "model.image_max_side", 32, 4096)
        _int(cfg, "model.jpeg_quality", 10, 100)
        _choice(cfg, "model.fallback", ("rules", "no_change"))
    if _get(cfg, "camera.kind") in ("file", "directory") and OmegaConf.is_missing(cfg.camera, "path"):
        raise ConfigError("`camera.path` is required for this camera: pass camera.path=/path/to/frames.")
    if _get(cfg, "model.kind") == "noisy_rules":
        for key in ("freeze_rate", "ignore_imu_rate", "flip_rate"):
            _probability(cfg, f"model.{key}")
    # session
    _num(cfg, "session.initial_scale_pct", 0.0, SCALE_MAX_PCT)
    _num(cfg, "session.initial_delay_s", 0.0, DELAY_MAX_S)
    _num(cfg, "session.imu_capture_s", 0.0, 60.0, open_lo=True)
    _num(cfg, "session.calibration_s", 5.0, 600.0)
    _bool(cfg, "session.recalibrate")
    _int(cfg, "asr.max_reprompts", 0, 20)
    if _get(cfg, "asr.kind") == "whisper":
        _int(cfg, "asr.beam_size", 1, 20)
        _choice(cfg, "asr.compute_type", ("int8", "int8_float16", "int8_float32", "float16", "float32", "default"))
        _choice(cfg, "asr.device", ("cpu", "cuda", "auto"))
    voice = OmegaConf.select(cfg, "participant.voice")
    if voice not in (None, "espeak"):
        raise ConfigError(f"`participant.voice` = {voice!r}; choose null or espeak.")
    if voice == "espeak" and _get(cfg, "asr.kind") != "whisper":
        raise ConfigError("`participant.voice=espeak` produces audio: use it with asr=whisper.")
    # track
    _int(cfg, "track.laps", 1, 100)
    tasks = _get(cfg, "track.tasks")
    if not tasks:
        raise ConfigError("`track.tasks` is empty: list at least one task.")
    for i, _task in enumerate(tasks):
        _choice(cfg, f"track.tasks.{i}.name", TRACK_TASKS)
        _choice(cfg, f"track.tasks.{i}.environment", ENVIRONMENTS)
    # hardware
    _num(cfg, "hardware.scale_max_pct", 0.0, SCALE_MAX_PCT, open_lo=True)
    _num(cfg, "hardware.delay_max_s", 0.0, DELAY_MAX_S, open_lo=True)
    _num(cfg, "hardware.imu_rate_hz", 1.0, 2000.0)
    _num(cfg, "session.task_walk_s", 0.0, 600.0)
    _num(cfg, "session.trial_walk_s", 0.0, 600.0)
    if _get(cfg, "hardware.kind") in ("mock", "exo"):
        _validate_device(cfg)
    _validate_misc(cfg)
    # participant: one id rule for everyone, since the id names a directory in the store
    _participant_id(cfg)
    # participant
    if _get(cfg, "participant.kind") == "simulated":
        _validate_simulated_user(cfg, [t.name for t in tasks])
    else:
        _validate_human(cfg)


def _validate_misc(cfg: DictConfig) -> None:
    """The smaller groups: camera, interpreter thresholds, speech, UI and debug switches."""
    _bool(cfg, "ui.progress")
    kill = OmegaConf.select(cfg, "debug.sigkill_after_records")
    if kill is not None:
        _int(cfg, "debug.sigkill_after_records", 1)
    if _get(cfg, "camera.kind") == "sim":
        _int(cfg, "camera.size", 16, 1024)
    if _get(cfg, "model.kind") in ("rules", "noisy_rules"):
        gentle = _num(cfg, "model.gentle_deg", 0.0, 45.0, open_lo=True)
        moderate = _num(cfg, "model.moderate_deg", 0.0, 45.0, open_lo=True)
        steep = _num(cfg, "model.steep_deg", 0.0, 45.0, open_lo=True)
        _num(cfg, "model.slope_deg", 0.0, 45.0, open_lo=True)
        if not gentle < moderate < steep:
            raise ConfigError(
                f"the grade thresholds must rise: model.gentle_deg ({gentle}) < model.moderate_deg ({moderate}) "
                f"< model.steep_deg ({steep})."
            )
    if OmegaConf.select(cfg, "participant.espeak") is not None:
        _int(cfg, "participant.espeak.speed_wpm", 80, 450)
        _int(cfg, "participant.espeak.pitch", 0, 99)
        if OmegaConf.select(cfg, "participant.espeak.noise_dbfs") is not None:
            _num(cfg, "participant.espeak.noise_dbfs", -120.0, 0.0)
    if _get(cfg, "asr.kind") == "whisper":
        _num(cfg, "asr.silence_dbfs", -120.0, 0.0)
        _num(cfg, "asr.no_speech_threshold", 0.0, 1.0)
        _num(cfg, "asr.min_avg_logprob", -20.0, 0.0)
        _int(cfg, "asr.cpu_threads", 0, 256)
    _bool(cfg, "asr.keep_audio")


def _bool(cfg: DictConfig, key: str) -> bool:
    value = _get(cfg, key)
    if not isinstance(value, bool):
        raise ConfigError(f"`{key}` must be true or false, got {value!r}")
    return value


def _validate_device(cfg: DictConfig) -> None:
    """The full device path: every limit the control loop and the motors rely on. The device
    layer checks the safety limits again when it is built (defence in depth)."""

    rate_hz = _num(cfg, "hardware.rate_hz", 10.0, MAX_RATE_HZ)
    _bool(cfg, "hardware.realtime")
    _choice(cfg, "hardware.can.interface", ("socketcan",) if cfg.hardware.kind == "exo" else ("virtual",))
    _num(cfg, "hardware.mass_kg", 20.0, 200.0)
    _num(cfg, "hardware.can.reply_timeout_s", *REPLY_TIMEOUT_RANGE_S)
    log = OmegaConf.select(cfg, "hardware.can.log")
    if log is not None and (not isinstance(log, str) or not CAN_LOG_NAME.fullmatch(log)):
        raise ConfigError(
            f"`hardware.can.log` = {log!r}: give a file name (written inside the run directory) ending in "
            ".blf, .asc or .log, or null for no log."
        )
    _int(cfg, "hardware.can.bitrate", 10_000, 1_000_000)
    # the motor model: MIT-mode ranges as the firmware defines them
    _pair(cfg, "motor.p_range_rad", -100.0, 100.0, "rad")
    _pair(cfg, "motor.v_range_rad_s", -100.0, 100.0, "rad/s")
    _pair(cfg, "motor.kp_range", 0.0, 1000.0, "")
    _pair(cfg, "motor.kd_range", 0.0, 10.0, "")
    t_lo, t_hi = _pair(cfg, "motor.t_range_nm", -100.0, 100.0, "N·m")
    _int(cfg, "motor.temperature_offset_c", 0, 100)
    _num(cfg, "motor.max_temperature_c", *TEMPERATURE_CUTOFF_RANGE_C)
    rating_nm = min(abs(t_lo), abs(t_hi))
    limit = _num(cfg, "hardware.safety.torque_limit_nm", 0.0, 10.0, open_lo=True)
    if limit > rating_nm:
        raise ConfigError(
            f"`hardware.safety.torque_limit_nm` = {limit} exceeds the motor's torque range "
            f"(`motor.t_range_nm` allows ±{rating_nm} N·m): lower the limit."
        )
    # the watchdog must span at least two ticks, or one late tick faults the device
    _num(cfg, "hardware.safety.watchdog_s", 2.0 / rate_hz, 1.0)
    _num(cfg, "hardware.safety.fade_s", 0.0, 2.0)
    _num(cfg, "hardware.safety.ramp_s", 0.0, 10.0)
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


def _participant_id(cfg: DictConfig) -> str:
    """`user.id` names the participant's folder in the store: the enrolment pattern keeps it
    inside the store's root (no `/`, `..`, empty or over-long names)."""
    from exorun.app.enroll import ID_PATTERN

    if OmegaConf.is_missing(cfg.user, "id"):
        raise ConfigError("`user.id` is required for a real participant: pass user=human user.id=P07.")
    pid = _get(cfg, "user.id")
    if not isinstance(pid, str) or not ID_PATTERN.fullmatch(pid):
        raise ConfigError(
            f"`user.id` = {pid!r}: use a pseudonymous id of 1–32 letters, digits, - or _ (e.g. P07); "
            "it names the participant's folder in the store."
        )
    return pid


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


def _validate_simulated_user(cfg: DictConfig, track_tasks: list[str]) -> None:
    _choice(cfg, "user.kind", ("simulated",))
    _int(cfg, "user.patience_iterations", 1, 100)
    for section in ("user.preferences", "user.body", "user.body.task_lean_deg", "user.perception", "user.speech"):
        if not OmegaConf.is_dict(OmegaConf.select(cfg, section)):
            raise ConfigError(f"`{section}` must be a section of keys, got {OmegaConf.select(cfg, section)!r}.")
    prefs: Mapping[str, Any] = _get(cfg, "user.preferences")
    for task in track_tasks:
        if task not in prefs:
            raise ConfigError(
                f"`user.preferences` of participant {cfg.user.id} has no entry for task {task!r} "
                f"on track {cfg.track.name}; add `{task}: {{scale_pct: ..., delay_s: ...}}`."
            )
        _num(cfg, f"user.preferences.{task}.scale_pct", 0.0, SCALE_MAX_PCT)
        _num(cfg, f"user.preferences.{task}.delay_s", 0.0, DELAY_MAX_S)
    _num(cfg, "user.perception.scale_weight_per_pct", 0.0, 10.0, open_lo=True)
    _num(cfg, "user.perception.delay_weight_per_s", 0.0, 1000.0, open_lo=True)
    _num(cfg, "user.perception.noise_sd", 0.0, 5.0)
    for key in ("p_both", "p_ambiguous", "p_wrong_delay_direction"):
        _probability(cfg, f"user.speech.{key}")
    _num(cfg, "user.speech.scale_salience", 0.0, 10.0, open_lo=True)
    _num(cfg, "user.body.resting_tilt_deg", -30.0, 30.0)
    _num(cfg, "user.body.sway_deg", 0.0, 10.0)
    _num(cfg, "user.body.acc_noise_mps2", 0.0, 5.0)
    for task in _get(cfg, "user.body.task_lean_deg"):
        _num(cfg, f"user.body.task_lean_deg.{task}", -30.0, 30.0)
