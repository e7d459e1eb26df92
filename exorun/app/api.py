"""exorun from Python (a notebook, a script): compose a session or a study with Hydra's compose
API, run it with the CLI's validation, and read a finished run or study back as pandas tables.

    import exorun
    result = exorun.run_session(["framework=f3", "user=p3", "tracking=none"])
    result.summary["laps"]["lap_2"]["one_shot_rate"]
    study = exorun.run_study("two_day_drift", ["cohort=2", "tracking=none"])
    data = exorun.load_study(study.dir)
    data.records.groupby(["framework", "lap"]).likert.mean()

Everything it runs is an ordinary run (or study) directory, as `exorun …` writes it; the default
directory is `outputs/api/<time>_<name>` under the current directory.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

from omegaconf import DictConfig, OmegaConf
from rich.console import Console

from exorun.errors import ConfigError, CorruptFileError

if TYPE_CHECKING:
    import pandas as pd


@dataclass(frozen=True)
class RunResult:
    """A finished session: its directory and summary (the records are in `load_run(dir)`)."""

    dir: Path
    summary: dict[str, Any]


@dataclass(frozen=True)
class StudyResult:
    dir: Path
    summary: dict[str, Any]


@dataclass(frozen=True)
class RunData:
    """A run directory as tables: one row per interaction, one per task walked (progress)."""

    dir: Path
    config: dict[str, Any]
    summary: dict[str, Any] | None
    records: pd.DataFrame
    progress: pd.DataFrame


@dataclass(frozen=True)
class StudyData:
    """A study directory as tables: every session's records (with the study's participant,
    condition and session columns), the schedule and the questionnaire answers."""

    dir: Path
    config: dict[str, Any]
    summary: dict[str, Any] | None
    records: pd.DataFrame
    schedule: pd.DataFrame
    questionnaires: pd.DataFrame


@contextlib.contextmanager
def _hydra() -> Iterator[None]:
    """Hydra initialised on exorun's config groups (the shipped ones, or a checkout's conf/)."""
    from hydra import initialize_config_dir, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra

    import exorun.app.cli  # noqa: F401  (registers the config's resolvers)
    from exorun.app.config import SOURCE_CONF, conf_is_packaged

    GlobalHydra.instance().clear()
    if conf_is_packaged():
        init = initialize_config_module("exorun.conf", version_base="1.3")
    else:
        init = initialize_config_dir(str(SOURCE_CONF), version_base="1.3")
    with init:
        yield


def _compose(overrides: Sequence[str]) -> DictConfig:
    from hydra import compose
    from hydra.errors import HydraException

    try:
        return compose("config", overrides=list(overrides))
    except HydraException as exc:
        text = " ".join(str(exc).split("Config search path")[0].split())
        raise ConfigError(f"cannot compose a config from {' '.join(overrides) or 'the defaults'}: {text}") from None


def compose_config(overrides: Sequence[str] = ()) -> DictConfig:
    """The config `exorun <overrides>` would run (validated when it runs)."""
    with _hydra():
        return _compose(overrides)


def run_session(
    cfg_or_overrides: DictConfig | Sequence[str] = (), run_dir: str | Path | None = None, progress: bool = False
) -> RunResult:
    """Run one session: a composed config (`compose_config`) or overrides as on the command line.
    The CLI's validation applies (ConfigError on bad input, before anything is written)."""
    from exorun.app import cli
    from exorun.app.config import validate
    from exorun.records.lock import DirLock

    cfg = cfg_or_overrides if isinstance(cfg_or_overrides, DictConfig) else compose_config(cfg_or_overrides)
    if cfg.get("study") is not None:
        raise ConfigError("this config is a study (a protocol is set): run it with exorun.run_study.")
    validate(cfg)  # before any directory exists: a rejected config leaves nothing behind
    target = _fresh_dir(run_dir, f"{cfg.user.id}_{cfg.framework.name}")
    with DirLock(target, "run directory"):
        summary, _ = cli.run_session(cfg, target, Path.cwd(), progress)
    return RunResult(target, summary)


def run_study(
    protocol: str | Path, overrides: Sequence[str] = (), study_dir: str | Path | None = None, progress: bool = False
) -> StudyResult:
    """Run a study: a protocol of protocols/ by name (`"pilot"`) or a protocol YAML file's path,
    with overrides as on the command line (`["cohort=4", "tracking=none"]`)."""
    from exorun.app.cli import protocol_arguments
    from exorun.app.protocol_study import shipped_protocol
    from exorun.app.study import run_study as run
    from exorun.app.study import validate_study
    from exorun.records.lock import DirLock

    name = str(protocol)
    args = protocol_arguments([f"protocol={name}", *overrides], Path.cwd())
    searchpath = [a for a in args if a.startswith("hydra.searchpath=[file://")]
    root = Path(searchpath[0].split("file://", 1)[1].rstrip("]")) if searchpath else None
    source = name if root is not None else f"protocols/{name}.yaml"
    with _hydra():
        cfg = _compose(args)
        if cfg.get("study") is None:
            raise ConfigError(f"protocol {name!r} declares no study (it has no `study:` key).")
        validate_study(cfg)
        target = _fresh_dir(study_dir, f"study_{cfg.study.name}")
        task = [a for a in args if not a.startswith("hydra.")]
        with DirLock(target, "run directory"):
            console = Console(quiet=not progress)
            file = Path(name) if root is not None else shipped_protocol(name)
            summary = run(
                cfg, target, Path.cwd(), task, console, progress, source=source, protocol_root=root, protocol_file=file
            )
    return StudyResult(target, summary)


def _fresh_dir(path: str | Path | None, name: str) -> Path:
    from exorun.app.cli import check_fresh_run_dir

    if path is None:
        stamp = datetime.now().strftime("%Y-%m-%d/%H-%M-%S-%f")
        path = Path.cwd() / "outputs" / "api" / f"{stamp}_{name}"
    target = Path(path).resolve()
    check_fresh_run_dir(target, strict=True)
    return target


def load_run(run_dir: str | Path) -> RunData:
    """A run directory's records and progress as DataFrames (checked as `exorun-report` checks them)."""
    import pandas as pd

    from exorun.records.jsonl import read_json, read_jsonl
    from exorun.records.validate import check_progress, read_interactions

    d = Path(run_dir)
    if not (d / "config.yaml").is_file():
        raise CorruptFileError(f"{d} is not an exorun run directory (it has no config.yaml).")
    records = [_flat(r.to_dict()) for r in read_interactions(d / "interactions.jsonl")]
    progress = read_jsonl(d / "progress.jsonl", check=check_progress)
    summary = read_json(d / "summary.json") if (d / "summary.json").exists() else None
    config = OmegaConf.to_container(OmegaConf.load(d / "config.yaml"), resolve=False)
    return RunData(d, config, summary, pd.DataFrame(records), pd.json_normalize(progress))  # type: ignore[arg-type]


def load_study(study_dir: str | Path) -> StudyData:
    """A study directory as DataFrames: records of every session (plus its schedule position),
    the schedule (protocol-language studies) and the questionnaire answers."""
    import pandas as pd

    from exorun.app.protocol_study import ANSWERS_FILE, SCHEDULE_FILE
    from exorun.records.jsonl import read_json, read_jsonl
    from exorun.records.validate import check_answer

    d = Path(study_dir)
    if not (d / "study.json").is_file() and not (d / "sessions").is_dir():
        raise CorruptFileError(f"{d} is not an exorun study directory (no study.json, no sessions/).")
    rows = []
    for session in sorted((d / "sessions").iterdir()) if (d / "sessions").is_dir() else []:
        if not (session / "interactions.jsonl").exists():
            continue
        run = load_run(session)
        frame = run.records.assign(session_dir=session.name)
        rows.append(frame)
    records = pd.concat(rows, ignore_index=True) if rows else pd.DataFrame()
    schedule = pd.DataFrame(_schedule(d / SCHEDULE_FILE))
    answers = read_jsonl(d / ANSWERS_FILE, check=check_answer)
    summary = read_json(d / "summary.json") if (d / "summary.json").exists() else None
    config = (
        OmegaConf.to_container(OmegaConf.load(d / "config.yaml"), resolve=False) if (d / "config.yaml").exists() else {}
    )
    return StudyData(d, config, summary, records, schedule, pd.json_normalize(answers))  # type: ignore[arg-type]


def _schedule(path: Path) -> list[dict[str, Any]]:
    """schedule.json's rows (a flat-form study has none), or CorruptFileError naming the file."""
    import json

    if not path.exists():
        return []
    try:
        rows = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CorruptFileError(f"{path} is not valid JSON ({exc}); the study wrote it when it began.") from None
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        raise CorruptFileError(f"{path} is not a list of schedule rows.")
    return rows


def _flat(record: dict[str, Any]) -> dict[str, Any]:
    """One interaction as one row: nested parameters and the interpretation as columns."""
    out = dict(record)
    for key in ("params_before", "params_after"):
        value = out.pop(key, None) or {}
        for k, v in value.items():
            out[f"{key}.{k}"] = v
    interp = out.pop("interpretation", None) or {}
    for k, v in interp.items():
        out[f"interpretation.{k}"] = v
    return out


__all__ = [
    "RunData",
    "RunResult",
    "StudyData",
    "StudyResult",
    "compose_config",
    "load_run",
    "load_study",
    "run_session",
    "run_study",
]
