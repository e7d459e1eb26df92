"""The `exorun` entry point (Hydra main)."""

from __future__ import annotations

import atexit
import contextlib
import errno
import os
import re
import shutil
import sys
import tempfile
import traceback
from pathlib import Path
from typing import Any

import hydra
import yaml
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException
from rich.console import Console

from exorun.app import launcher, sweep_check
from exorun.app.config import SOURCE_CONF, Objective, check_objective, conf_is_packaged, validate
from exorun.app.outputs import NO_VALUE, check_writable
from exorun.app.sweep import TrialFailed, is_optimiser, objective_value, record_failed_job, trial_failed_message
from exorun.app.ui import SessionProgress
from exorun.errors import ConfigError, CorruptFileError, ExorunError
from exorun.records.jsonl import read_json, read_jsonl
from exorun.records.lock import LOCK_NAME, DirLock, LockHeld, is_locked
from exorun.reports.table import lap_table

# What Hydra (and our lock) put into a new run directory before exorun writes anything.
FRESH_ENTRIES = {".hydra", ".hydra-resume", "cli.log", LOCK_NAME}
# Files that mean a directory holds an exorun run (or study) of its own.
RUN_MARKERS = ("session.json", "interactions.jsonl", "summary.json", "sessions", "study.json")


def config_path() -> str:
    """Hydra's search path for the shipped config groups (`exorun.app.config.conf_is_packaged`)."""
    return "pkg://exorun.conf" if conf_is_packaged() else str(SOURCE_CONF)


OmegaConf.register_new_resolver("exorun.run_dir", lambda resume, default: resume if resume else default, replace=True)


def run_name(study: object, user: object, framework: object) -> str:
    """The run directory's name; any character outside [A-Za-z0-9_-] becomes `_`, so a bad
    id (rejected later by validation) can never make Hydra create a path outside outputs/."""
    name = f"study_{study}" if study else f"{user}_{framework}"
    return re.sub(r"[^A-Za-z0-9_-]", "_", name)[:80]


OmegaConf.register_new_resolver("exorun.run_name", run_name, replace=True)
# A resumed run keeps its original .hydra/ untouched; the resume invocation's goes beside it.
OmegaConf.register_new_resolver(
    "exorun.hydra_subdir", lambda resume: ".hydra-resume" if resume else ".hydra", replace=True
)

# No source-path column in console.log lines: an operator reads the run, not ui.py:50.
console = Console(stderr=False, highlight=False, log_path=False)
err_console = Console(stderr=True, highlight=False, soft_wrap=True)


def load_resumed_config(run_dir: Path) -> DictConfig:
    path = run_dir / "config.yaml"
    if not path.exists():
        raise ConfigError(
            f"cannot resume {run_dir}: it has no config.yaml. Pass the directory of an earlier "
            "exorun session (it contains config.yaml and interactions.jsonl)."
        )
    try:
        cfg = OmegaConf.load(path)
    except Exception as exc:  # YAML/UTF-8 errors of every kind: name the file, not the parser
        raise ConfigError(
            f"cannot resume {run_dir}: its config.yaml is unreadable ({type(exc).__name__}: {exc}). "
            f"Restore it from {run_dir / '.hydra' / 'config.yaml'} or start a new run."
        ) from None
    if not OmegaConf.is_dict(cfg) or "user" not in cfg or "framework" not in cfg:
        raise ConfigError(f"cannot resume {run_dir}: {path} is not an exorun session config.")
    cfg.resume = str(run_dir)
    cfg.debug.sigkill_after_records = None  # a fault injected once is not injected again
    return cfg  # type: ignore[return-value]


def run_session(cfg: DictConfig, run_dir: Path, launch_dir: Path, show_progress: bool) -> tuple[dict, str | None]:
    """The session's summary and a line saying where it is tracked (None without tracking)."""
    try:
        validate(cfg)
    except (OmegaConfBaseException, TypeError, AttributeError, KeyError) as exc:
        # a section replaced by a scalar or null (`user.preferences=5`, `debug=null`), a broken ${...}
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ConfigError(
            f"the config has a section of the wrong shape ({type(exc).__name__}: {first}); "
            "check the overrides that replace a whole section (`key=null`, `key=5`) with `exorun --cfg job`."
        ) from None
    if cfg.resume and (run_dir / "summary.json").exists():  # finished: touch nothing, not even the CAN log
        return _finished_summary(run_dir), _finish_tracking(cfg, run_dir)
    # Here, not at the top: a pool sweep's own process runs no session, and its import of this
    # module is on the sweep's critical path (its workers' fork server imports them: forkserver.py).
    from exorun.app.factory import build_components, session_spec
    from exorun.session.faults import injected_faults
    from exorun.session.session import Session

    parts = build_components(cfg, run_dir, launch_dir)
    parts.interpreter.check()  # a VLM server that is down or lacks the model fails here, before any state
    if not cfg.resume:
        run_dir.mkdir(parents=True, exist_ok=True)
        OmegaConf.save(cfg, run_dir / "config.yaml", resolve=True)
    spec = session_spec(cfg)
    total = spec.laps * len(spec.tasks)
    human = cfg.participant.kind == "human"
    tasks = [t.name for t in spec.tasks]
    with SessionProgress(console, total, enabled=show_progress and not human, tasks=tasks) as progress:
        listeners = [progress, parts.participant] if human else [progress]
        faults = injected_faults(cfg.debug.sigkill_after_records)  # tests' kill-and-resume
        session = Session(spec, parts, run_dir, listeners=listeners, record_listeners=faults)
        result = session.run()
    return result.summary, parts.tracker.describe()


def _finish_tracking(cfg: DictConfig, run_dir: Path) -> str | None:
    """A finished run whose MLflow logging was cut short (a kill after the summary) is
    completed from its files, as `exorun-sync` would; a fully logged one is left alone."""
    if cfg.tracking.kind != "mlflow" or (run_dir / "mlflow_sync.json").exists():
        return None
    if not (run_dir / "mlflow.json").exists():
        return None
    from exorun.tracking.sync import sync_run

    done = sync_run(run_dir.resolve(), None)
    return f"MLflow: run {done['run_id']} completed from the run's files ({done['status']})"


def _finished_summary(run_dir: Path) -> dict:
    """A finished run's summary; its records are still checked, so damage is reported, not hidden."""
    from exorun.records.validate import check_progress, check_record

    read_jsonl(run_dir / "interactions.jsonl", check=check_record)
    read_jsonl(run_dir / "progress.jsonl", check=check_progress)
    path = run_dir / "summary.json"
    try:
        summary = read_json(path)
        _ = summary["participant"], summary["framework"], summary["seed"], summary["laps"]
    except (KeyError, TypeError):
        raise CorruptFileError(
            f"{path} is not a session summary. Move it aside and resume again: the session's records "
            "are intact and the resume rewrites it."
        ) from None
    return summary


def main() -> None:
    """Console entry point."""
    # Participant data (transcripts, audio, ratings) is private: files 0600, directories 0700.
    os.umask(0o077)
    try:
        sys.argv[1:] = protocol_arguments(sys.argv[1:], Path.cwd())
        check_output_overrides(sys.argv[1:], Path.cwd())
    except ExorunError as exc:
        err_console.print(f"[bold red]exorun: {type(exc).__name__}:[/] {exc}")
        sys.exit(2)
    try:
        hydra_main()
    except SystemExit as exc:
        # Hydra reports a bad override or an unknown choice (its own message) with exit 1
        # before any job starts; to exorun that is bad input like any other: exit 2.
        if exc.code == 1 and not _job_started:
            sys.exit(2)
        raise


def protocol_arguments(argv: list[str], cwd: Path) -> list[str]:
    """`--dry-run` as `study.dry_run=true`, and `protocol=<file.yaml>` (a protocol outside
    protocols/) as a config group Hydra can find: the file's folder joins the search path."""
    global _protocol_file
    # `study.dry_run=true` as well as --dry-run: a protocol file need not declare the key.
    out = [f"++{a}" if a.startswith("study.dry_run=") else a for a in argv if a != "--dry-run"]
    args = _overrides(out)
    value = args.get("protocol", "")
    if "--dry-run" in argv:
        if value in ("", *NO_VALUE):
            raise ConfigError(
                "--dry-run prints a study's schedule without running it: add protocol=<name> (protocol=pilot)."
            )
        out.append("++study.dry_run=true")
    if value.endswith((".yaml", ".yml")) or "/" in value:
        path = _under(cwd, value)
        if not path.is_file():
            raise ConfigError(
                f"`protocol={value}`: {path} is not a file. Name a protocol in protocols/ (protocol=pilot) or "
                "the path of a protocol YAML file (protocol=studies/my_study.yaml)."
            )
        text = _protocol_text(path, value)
        root = Path(tempfile.mkdtemp(prefix="exorun-protocol-"))
        atexit.register(shutil.rmtree, root, True)  # the study keeps its own copy (.protocol/)
        (root / "protocol").mkdir()
        name = f"_file_{re.sub(r'[^A-Za-z0-9_]', '_', path.stem)}"
        (root / "protocol" / f"{name}.yaml").write_text(text, encoding="utf-8")
        out = [a for a in out if _overrides([a]).get("protocol") is None]
        out += [f"protocol={name}", f"hydra.searchpath=[file://{root}]"]
        _protocol_file = (str(path), root)
    return out


def _protocol_text(path: Path, value: str) -> str:
    """The protocol file's text as Hydra reads a protocol: at the top level of the config. A file
    that forgot the `# @package _global_` line gets it (else its `study:` would land under
    `protocol.study` and one plain session would run instead of the study)."""
    try:
        text = path.read_text(encoding="utf-8")
        data = yaml.safe_load(text)
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        detail = " ".join(str(exc).split())
        raise ConfigError(f"`protocol={value}`: {path} is not readable YAML ({detail}). Fix the file.") from None
    if not isinstance(data, dict) or not isinstance(data.get("study"), dict):
        raise ConfigError(
            f"`protocol={value}`: {path} declares no `study:` mapping at its top level, so it is not a protocol "
            "(docs/protocols.md shows one)."
        )
    from exorun.app.protocol_study import with_package_line

    return with_package_line(text)


# A protocol given as a file path: (the path its messages name, the search-path root that holds it).
_protocol_file: tuple[str, Path] | None = None


def protocol_file() -> Path | None:
    """The YAML file of the protocol this invocation composed (a study copies it for its resume)."""
    if _protocol_file:
        return Path(_protocol_file[0])
    choice = HydraConfig.get().runtime.choices.get("protocol")
    if not choice:
        return None
    from exorun.app.protocol_study import shipped_protocol

    return shipped_protocol(choice)


def protocol_source() -> str | None:
    """The protocol file a study was composed from (for its error messages)."""
    if _protocol_file:
        return _protocol_file[0]
    choice = HydraConfig.get().runtime.choices.get("protocol")
    if not choice:
        return None
    return str(SOURCE_CONF / "protocol" / f"{choice}.yaml") if not conf_is_packaged() else f"protocols/{choice}.yaml"


PATH_KEYS = ("hydra.run.dir", "hydra.sweep.dir")
# Config groups a session cannot do without (`protocol` may be null: one session).
REQUIRED_GROUPS = (
    "user",
    "participant",
    "track",
    "framework",
    "bandit",
    "model",
    "camera",
    "asr",
    "hardware",
    "motor",
    "store",
    "tracking",
)
# Hydra keys whose change would let runs share or escape a directory.
OWNED_HYDRA_KEYS = ("hydra.run", "hydra.sweep", "hydra.sweep.subdir", "hydra.output_subdir", "hydra.job.chdir")
# Set by main() when the command line names an output directory that does not exist yet:
# its first missing ancestor, the highest folder a rejection may remove again.
_created_root: Path | None = None
_job_started = False  # a job ran: an exit 1 after this is exorun's, not Hydra's composition error


def _overrides(argv: list[str]) -> dict[str, str]:
    """key → value of plain `key=value` overrides, `+key`/`++key` spellings included."""
    out = {}
    for arg in argv:
        key, sep, value = arg.partition("=")
        if sep and not arg.startswith("-"):
            out[key.lstrip("+~")] = value.strip()
    return out


def check_output_overrides(argv: list[str], cwd: Path) -> None:
    """Refuse an output directory given on the command line before Hydra writes into it:
    a new run's directory is new or empty, a sweep's too, and `resume=` names an earlier run
    that no other process is writing."""
    global _created_root
    args = _overrides(argv)
    for group in REQUIRED_GROUPS:
        if group in args and args[group] in NO_VALUE:
            raise ConfigError(
                f"`{group}` cannot be empty: choose one of its options (`exorun --help` lists them), "
                f"e.g. {group}={_default_choice(group)}."
            )
    resume = args.get("resume", "")
    resume = "" if resume in NO_VALUE else resume
    for key, value in args.items():
        if key in OWNED_HYDRA_KEYS or (key.startswith(("hydra.run.", "hydra.sweep.")) and key not in PATH_KEYS):
            raise ConfigError(
                f"`{key}` is set by exorun itself (it keeps every run in a directory of its own); "
                "choose where runs go with hydra.run.dir=/path or hydra.sweep.dir=/path."
            )
        if key in (*PATH_KEYS, "resume") and "${" in value:
            raise ConfigError(f"`{key}` = {value!r}: give a plain path (no ${{...}} interpolation).")
    if resume and args.get("hydra.run.dir", "") not in NO_VALUE:
        raise ConfigError("`resume=` continues a run in its own directory: drop `hydra.run.dir` from the command.")
    named = {k: args[k] for k in ("hydra.run.dir", "hydra.sweep.dir") if args.get(k, "") not in NO_VALUE}
    if resume:
        named["resume"] = resume
    for target in [_under(cwd, v) for v in named.values()] or [cwd / "outputs"]:
        check_writable(target)
    for key, value in named.items():
        path = _under(cwd, value)
        if path.resolve() == Path(path.resolve().anchor):
            raise ConfigError(f"`{key}` = {value!r} is a filesystem root: pick a directory of its own.")
        if key == "resume":
            if not (path / "config.yaml").is_file():
                load_resumed_config(path)  # raises: says what a run directory holds
            if is_locked(path):
                DirLock(path, "run directory").acquire()  # raises LockHeld naming the holder
        elif not (key == "hydra.run.dir" and resume):
            check_fresh_run_dir(path, strict=True, sweep=key == "hydra.sweep.dir")
            if not path.exists():
                _created_root = _first_missing(path)


def _default_choice(group: str) -> str:
    defaults = {"user": "p1", "participant": "simulated", "track": "five_task", "framework": "f3", "bandit": "linucb"}
    more = {"model": "rules", "camera": "sim", "asr": "text", "hardware": "sim", "motor": "ak80_9_v2_0"}
    return {**defaults, **more, "store": "run", "tracking": "mlflow"}[group]


def _under(cwd: Path, value: str) -> Path:
    path = Path(value).expanduser()
    return path if path.is_absolute() else cwd / path


def _first_missing(path: Path) -> Path:
    while not path.parent.exists() and path.parent != path:
        path = path.parent
    return path


def check_fresh_run_dir(path: Path, strict: bool = False, sweep: bool = False) -> None:
    """A new run's directory must not exist, or be empty. `strict` (before Hydra runs):
    nothing at all in it; after Hydra: only what Hydra and the lock just put there."""
    if path.exists() and not path.is_dir():
        raise ConfigError(f"the output directory {path} is a file: pass a directory path.")
    if not path.is_dir():
        return
    if sweep and any(path.iterdir()):
        raise ConfigError(
            f"the sweep directory {path} is not empty (an earlier sweep's runs?): pass a new hydra.sweep.dir; "
            "exorun never writes one sweep's jobs over another's."
        )
    if any((path / m).exists() for m in RUN_MARKERS) or any(path.glob("*/session.json")):
        raise ConfigError(
            f"{path} already holds an exorun run. Continue it with `exorun resume={path}`, "
            "or choose a new directory; a run directory is never reused for another run."
        )
    allowed = set() if strict else FRESH_ENTRIES
    foreign = sorted(p.name for p in path.iterdir() if p.name not in allowed)
    if foreign:
        listed = ", ".join(foreign[:3]) + (", ..." if len(foreign) > 3 else "")
        raise ConfigError(
            f"the output directory {path} is not empty ({listed}): exorun writes only into a new or empty directory."
        )


def launch_context() -> dict[str, Any]:
    """What a job run in a worker process (hydra/launcher=pool, exorun/app/launcher.py) needs of
    this invocation's main(): a protocol given as a file, the output folder main() created. Asked
    for as the jobs start: an exit 1 from then on is exorun's, not a Hydra composition error."""
    global _job_started
    _job_started = True
    return {"protocol_file": _protocol_file, "created_root": _created_root}


def adopt_launch_context(context: dict[str, Any]) -> None:
    """In a worker process: the launching main()'s `launch_context()`."""
    global _protocol_file, _created_root
    _protocol_file, _created_root = context["protocol_file"], context["created_root"]


def _only_locks(path: Path) -> bool:
    """A folder holding nothing but lock files (a `store=run` participant folder locked, never written)."""
    return path.is_dir() and all(p.is_dir() or p.name == LOCK_NAME for p in path.rglob("*"))


def discard_fresh_dir(run_dir: Path, launch_dir: Path) -> None:
    """Remove a new run directory this invocation made but never wrote a record into, and
    the empty folders made for it (date folders under the launch directory, or the missing
    ancestors of a `hydra.run.dir`): a rejected config leaves nothing behind. Never the launch
    directory or anything above it."""
    with contextlib.suppress(OSError):
        if not run_dir.is_dir() or run_dir == launch_dir or run_dir in launch_dir.parents:
            return
        if any(p.name not in FRESH_ENTRIES | {"config.yaml"} and not _only_locks(p) for p in run_dir.iterdir()):
            return
        for p in run_dir.iterdir():
            shutil.rmtree(p) if p.is_dir() else p.unlink()
        run_dir.rmdir()
        top = _created_root if _created_root is not None else launch_dir
        parent = run_dir.parent
        while parent != launch_dir and (parent == top or top in parent.parents) and not any(parent.iterdir()):
            parent.rmdir()
            parent = parent.parent


def run_job(cfg: DictConfig) -> dict | float | None:
    """One Hydra job: a session, a resumed session or a study; errors become one paragraph.
    Returns the summary (also in summary.json), or under an optimising sweeper the one number
    it is given, `objective` read from that summary (docs/sweeps.md)."""
    global _job_started
    _job_started = True
    hc = HydraConfig.get()
    multirun = hc.mode == RunMode.MULTIRUN
    goal: Objective | None = None
    study: dict | None = None
    launch_dir = Path(hc.runtime.cwd)
    resume = bool(cfg.resume)
    run_dir = Path(str(cfg.resume)) if resume else Path(hc.runtime.output_dir)
    if not run_dir.is_absolute():
        run_dir = launch_dir / run_dir
    lock = DirLock(run_dir, "run directory")
    try:
        if resume:
            ignored = [o for o in hc.overrides.task if not o.startswith("resume=")]
            if ignored:
                err_console.print(
                    f"[yellow]exorun: resuming uses the run's own config; ignoring {' '.join(ignored)}[/]"
                )
            if not (run_dir / "config.yaml").exists():
                discard_fresh_dir(run_dir, launch_dir)  # `resume=<typo>`: Hydra made it a moment ago
                load_resumed_config(run_dir)  # raises: says what a run directory holds
            lock.acquire()
            cfg = load_resumed_config(run_dir)
        else:
            lock.acquire()
            check_fresh_run_dir(run_dir)
        if multirun and is_optimiser(hc.sweeper):  # checked before the first trial too (SweepCallback)
            goal = check_objective(cfg)
        if cfg.get("study") is not None:
            study = _run_study(cfg, run_dir, launch_dir, list(hc.overrides.task), multirun)
        else:
            progress = OmegaConf.select(cfg, "ui.progress") is True and not multirun  # validated in run_session
            summary, tracking_line = run_session(cfg, run_dir, launch_dir, progress)
    except LockHeld as exc:  # another process owns the run directory (touch nothing) or the participant
        err_console.print(f"[bold red]exorun: {type(exc).__name__}:[/] {exc}")
        if lock.held and not resume:
            lock.release()
            discard_fresh_dir(run_dir, launch_dir)
        return _fail(multirun, 2, f"{type(exc).__name__}: {exc}")
    except ExorunError as exc:
        err_console.print(f"[bold red]exorun: {type(exc).__name__}:[/] {exc}")
        lock.release()
        if not resume:
            discard_fresh_dir(run_dir, launch_dir)
        unfinished = (run_dir / "session.json").exists() and not (run_dir / "summary.json").exists()
        if resume and isinstance(exc, ConfigError):  # the run's own config: resuming again would loop
            err_console.print(
                f"This is {run_dir / 'config.yaml'}: restore it from {run_dir / '.hydra' / 'config.yaml'} "
                f"(Hydra's copy of the composed config), then resume with: exorun resume={run_dir}"
            )
        elif isinstance(exc, CorruptFileError) and unfinished and "exorun-doctor" in str(exc):
            err_console.print(f"{_on_disk(run_dir)} After exorun-doctor --fix, resume with: exorun resume={run_dir}")
        elif unfinished and not isinstance(exc, CorruptFileError):
            err_console.print(f"{_on_disk(run_dir)} Resume with: exorun resume={run_dir}")
        return _fail(multirun, 2, f"{type(exc).__name__}: {exc}")
    except OSError as exc:  # disk full, read-only, a file where a directory should be, ...
        err_console.print(f"[bold red]exorun: {os_error_paragraph(exc, run_dir)}[/]")
        if (run_dir / "session.json").exists():
            err_console.print(f"{_on_disk(run_dir)} Once that is fixed, resume with: exorun resume={run_dir}")
        else:
            lock.release()
            discard_fresh_dir(run_dir, launch_dir)
        return _fail(multirun, 2, f"{type(exc).__name__}: {exc}")
    except Exception as exc:  # an operator gets one paragraph; the traceback goes to a file
        log = _write_error_log(run_dir, launch_dir)
        err_console.print(
            f"[bold red]exorun: unexpected {type(exc).__name__}:[/] {exc}\n"
            f"Torque was zeroed and {_on_disk(run_dir).lower()} Details: {log}"
        )
        return _fail(multirun, 1, f"unexpected {type(exc).__name__}: {exc}")
    except KeyboardInterrupt:
        err_console.print(f"[bold yellow]exorun: interrupted; torque zeroed.[/] Resume with: exorun resume={run_dir}")
        sys.exit(130)
    finally:
        lock.release()
    if study is not None:
        return _job_result(study, goal)
    who = "real participant" if cfg.participant.kind == "human" else "simulated participant"
    title = f"{summary['participant']} · {summary['framework']} · seed {summary['seed']} · {who}"
    console.print(lap_table(summary, title))
    if summary.get("device"):
        console.print(device_line(summary["device"]), soft_wrap=True)
        limit = OmegaConf.select(cfg, "hardware.safety.torque_limit_nm")
        for warning in device_warnings(
            summary["device"], limit, OmegaConf.select(cfg, "hardware.loop.warn_missed_rate")
        ):
            console.print(f"[bold yellow]warning:[/] [yellow]{warning}[/]", soft_wrap=True)
    console.print(f"run directory: {run_dir}", soft_wrap=True)
    if tracking_line:
        console.print(tracking_line, soft_wrap=True)
    return _job_result(summary, goal)


def _job_result(summary: dict, goal: Objective | None) -> dict | float | None:
    """What the sweeper gets back: the summary, or an optimiser's number (the summary stays in
    summary.json). A job without that number fails its trial, like any failed job."""
    if goal is None:
        return summary
    try:
        value = objective_value(summary, goal)
    except ExorunError as exc:
        err_console.print(f"[bold red]exorun: {type(exc).__name__}:[/] {exc}")
        return _fail(True, 2, f"{type(exc).__name__}: {exc}")
    console.print(f"objective: {goal.metric} = {value:.4g} ({goal.direction})", soft_wrap=True)
    return value


def device_line(stats: dict[str, Any]) -> str:
    """The control loop in one line, after the session (summary.json has it all)."""
    clock = stats.get("clock", "accelerated")
    missed = f"{stats['missed_deadlines']} missed ({stats['missed_rate']:.3%})"
    if clock == "accelerated":
        missed += " (ticks whose compute exceeded a period)"
    text = (
        f"control loop: {stats['ticks']} ticks at {stats['rate_hz']:.0f} Hz, {clock} clock, {missed}; "
        f"tick compute median {stats['compute_median_us']:.0f} µs, p99 {stats['compute_p99_us']:.0f} µs"
    )
    if clock == "real":
        text += f"; latency p99 {stats['latency_p99_us']:.0f} µs"
    mode = (stats.get("process") or {}).get("realtime")
    if mode:
        text += f"; {mode['scheduler']}" + (f" {mode['priority']}" if mode["scheduler"] == "SCHED_FIFO" else "")
    if stats.get("faults"):
        text += f"; faults: {'; '.join(stats['faults'])}"
    return text


def device_warnings(stats: dict[str, Any], torque_limit_nm: Any, warn_missed_rate: Any) -> list[str]:
    """What an operator must not miss in the device summary: deadlines missed beyond
    `hardware.loop.warn_missed_rate`, and assistance that reached the torque limit. The loop
    keeps no count of clipped ticks: the largest torque its CAN frames carried is what tells."""
    out = []
    period_ms = 1e3 / float(stats.get("rate_hz") or 1.0)
    rate, threshold = float(stats.get("missed_rate") or 0.0), float(warn_missed_rate or 0.001)
    if rate > threshold:
        p99 = f"tick compute p99 {stats.get('compute_p99_us', 0.0) / 1e3:.1f} ms against a {period_ms:.1f} ms period"
        if stats.get("clock") == "real":
            out.append(
                f"the control loop missed {rate:.1%} of its deadlines (over hardware.loop.warn_missed_rate "
                f"= {threshold:.1%}); {p99}: check its real-time settings (summary.json: device.process.realtime)"
            )
        else:
            out.append(
                f"{rate:.1%} of the control loop's ticks computed longer than a period ({p99}): in real time "
                "they would be missed deadlines (here the accelerated clock waited, so the session's results "
                "are unaffected); a busy machine, or a controller too slow for the device?"
            )
    peak = float(stats.get("max_abs_torque_nm") or 0.0)
    # 1 %: the 12-bit CAN torque encoding rounds the limit itself to a step or so either side.
    if torque_limit_nm and peak >= 0.99 * float(torque_limit_nm):
        out.append(
            f"the assistance reached the {float(torque_limit_nm):.1f} N·m torque limit (largest |torque| "
            f"{peak:.1f} N·m, hardware.safety.torque_limit_nm): its peaks were clipped, and a higher scale "
            "adds less than it asks for"
        )
    return out


def _fail(multirun: bool, code: int, error: str = "") -> None:
    if multirun:  # one bad job must not lose the rest of a sweep, but the sweep reports it
        hc = HydraConfig.get()
        sweep_dir = Path(hc.runtime.cwd) / str(hc.sweep.dir)
        record_failed_job(sweep_dir, int(hc.job.num), list(hc.overrides.task), code, error)
        if is_optimiser(hc.sweeper):  # it needs a number or a failed trial: raising marks the trial failed
            raise TrialFailed(trial_failed_message(int(hc.job.num), error, sweep_dir))
        return None
    sys.exit(code)


def _on_disk(run_dir: Path) -> str:
    """What is safe: the number of interactions durably recorded."""
    path = run_dir / "interactions.jsonl"
    try:
        with open(path, "rb") as fh:
            n = sum(1 for line in fh if line.endswith(b"\n"))
    except OSError:
        n = 0
    if n == 0:
        return "No interaction had been recorded yet."
    return f"Interactions 1–{n} are on disk in {path}."


_OS_HINTS = {
    errno.ENOSPC: "the disk is full: free some space",
    errno.EDQUOT: "the disk quota is exhausted: free some space",
    errno.EROFS: "the file system is read-only: pass a writable directory with hydra.run.dir=/path",
    errno.EACCES: "permission denied: pass a writable directory with hydra.run.dir=/path",
    errno.EPERM: "permission denied: pass a writable directory with hydra.run.dir=/path",
    errno.ENAMETOOLONG: "a path is too long: use a shorter id or directory",
    errno.ENOTDIR: "a file stands where a directory is expected: move it aside",
    errno.EEXIST: "a file stands where a directory is expected: move it aside",
    errno.EISDIR: "a directory stands where a file is expected: move it aside",
}


def os_error_paragraph(exc: OSError, run_dir: Path) -> str:
    where = exc.filename or run_dir
    hint = _OS_HINTS.get(exc.errno or 0, "check the path and the disk")
    return f"cannot write {where}: {exc.strerror or exc} — {hint}."


def _write_error_log(run_dir: Path, launch_dir: Path) -> str:
    for log in (run_dir / "error.log", launch_dir / "exorun-error.log"):
        try:
            log.parent.mkdir(parents=True, exist_ok=True)
            log.write_text(traceback.format_exc())
            return str(log)
        except OSError:
            continue
    return "(no error log: the disk refused it too)"


sweep_check.install()  # a sweep composes each job once, not twice (exorun/app/sweep_check.py)
launcher.register(launch_context, adopt_launch_context)  # hydra/launcher=pool (exorun/app/launcher.py)

# Decorating a module-level function by call (not with @) keeps `exorun.app.cli.run_job`
# importable, so the joblib launcher pickles the task function by reference.
hydra_main = hydra.main(version_base="1.3", config_path=config_path(), config_name="config")(run_job)


def _run_study(cfg: DictConfig, run_dir: Path, launch_dir: Path, overrides: list[str], multirun: bool) -> dict:
    from exorun.app.study import FIGURES, run_study, study_table

    resume = bool(cfg.get("resume"))
    source = None if resume else protocol_source()
    root = None if resume or _protocol_file is None else _protocol_file[1]
    summary = run_study(
        cfg,
        run_dir,
        launch_dir,
        overrides,
        console,
        show_progress=not multirun,
        source=source,
        protocol_root=root,
        protocol_file=None if resume else protocol_file(),
    )
    if summary.get("dry_run"):
        discard_fresh_dir(run_dir, launch_dir)  # Hydra made it; a dry run writes nothing
        return summary
    if summary.get("paused"):
        console.print(
            f"session done. Next: {summary['next']}. When they are here: exorun resume={run_dir}", soft_wrap=True
        )
        return summary
    console.print(study_table(summary))
    console.print(f"report: {run_dir / 'report.md'}", soft_wrap=True)
    drawn = [str(run_dir / "figures" / f) for f in FIGURES if (run_dir / "figures" / f).exists()]
    console.print(f"figures: {', '.join(drawn)}", soft_wrap=True)
    return summary


if __name__ == "__main__":
    # `python -m exorun.app.cli`: run the imported module's main, not this __main__ copy, so the
    # joblib launcher pickles `exorun.app.cli.run_job` by reference.
    from exorun.app.cli import main as _main

    _main()
