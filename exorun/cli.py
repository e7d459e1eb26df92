"""The `exorun` entry point (Hydra main)."""

from __future__ import annotations

import importlib.util
import sys
import traceback
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf
from rich.console import Console

from exorun.analysis.table import lap_table
from exorun.config import validate
from exorun.errors import ConfigError, ExorunError
from exorun.factory import build_components, session_spec
from exorun.protocol.session import Session
from exorun.ui import SessionProgress


def config_path() -> str:
    """The installed wheel ships conf/ as `exorun.conf`; a source checkout reads conf/ directly."""
    try:
        if importlib.util.find_spec("exorun.conf") is not None:
            return "pkg://exorun.conf"
    except ModuleNotFoundError:
        pass
    return str(Path(__file__).resolve().parent.parent / "conf")


OmegaConf.register_new_resolver("exorun.run_dir", lambda resume, default: resume if resume else default, replace=True)
OmegaConf.register_new_resolver(
    "exorun.run_name",
    lambda study, user, framework: f"study_{study}" if study else f"{user}_{framework}",
    replace=True,
)
# A resumed run keeps its original .hydra/ untouched; the resume invocation's goes beside it.
OmegaConf.register_new_resolver(
    "exorun.hydra_subdir", lambda resume: ".hydra-resume" if resume else ".hydra", replace=True
)

console = Console(stderr=False, highlight=False)
err_console = Console(stderr=True, highlight=False, soft_wrap=True)


def load_resumed_config(run_dir: Path) -> DictConfig:
    path = run_dir / "config.yaml"
    if not path.exists():
        raise ConfigError(
            f"cannot resume {run_dir}: it has no config.yaml. Pass the directory of an earlier "
            "exorun session (it contains config.yaml and interactions.jsonl)."
        )
    cfg = OmegaConf.load(path)
    cfg.resume = str(run_dir)
    cfg.debug.sigkill_after_records = None  # a fault injected once is not injected again
    return cfg  # type: ignore[return-value]


def run_session(cfg: DictConfig, run_dir: Path, launch_dir: Path, show_progress: bool) -> tuple[dict, str | None]:
    """The session's summary and a line saying where it is tracked (None without tracking)."""
    validate(cfg)
    parts = build_components(cfg, run_dir, launch_dir)
    check = getattr(parts.interpreter, "check", None)
    if check is not None:
        check()  # a VLM server that is down or lacks the model fails here, before any state
    if not cfg.resume:
        run_dir.mkdir(parents=True, exist_ok=True)
        OmegaConf.save(cfg, run_dir / "config.yaml", resolve=True)
    spec = session_spec(cfg)
    total = spec.laps * len(spec.tasks)
    human = cfg.participant.kind == "human"
    with SessionProgress(console, total, enabled=show_progress and not human) as progress:
        listeners = [progress, parts.participant] if human else [progress]
        session = Session(spec, parts, run_dir, listeners=listeners)
        result = session.run()
    describe = getattr(parts.tracker, "describe", None)
    return result.summary, describe() if describe else None


def main() -> None:
    """Console entry point."""
    hydra_main()


def run_job(cfg: DictConfig) -> dict | None:
    """One Hydra job: a session, a resumed session or a study; errors become one paragraph."""
    hc = HydraConfig.get()
    multirun = hc.mode == RunMode.MULTIRUN
    launch_dir = Path(hc.runtime.cwd)
    try:
        if cfg.resume:
            ignored = [o for o in hc.overrides.task if not o.startswith("resume=")]
            if ignored:
                err_console.print(
                    f"[yellow]exorun: resuming uses the run's own config; ignoring {' '.join(ignored)}[/]"
                )
            run_dir = Path(str(cfg.resume))
            if not run_dir.is_absolute():
                run_dir = launch_dir / run_dir
            cfg = load_resumed_config(run_dir)
        else:
            run_dir = Path(hc.runtime.output_dir)
        if cfg.get("study") is not None:
            return _run_study(cfg, run_dir, launch_dir, list(hc.overrides.task), multirun)
        summary, tracking_line = run_session(cfg, run_dir, launch_dir, bool(cfg.ui.progress) and not multirun)
    except ExorunError as exc:
        err_console.print(f"[bold red]exorun: {type(exc).__name__}:[/] {exc}")
        if "run_dir" in locals() and (run_dir / "session.json").exists() and not (run_dir / "summary.json").exists():
            err_console.print(f"Every finished interaction is on disk. Resume with: exorun resume={run_dir}")
        if multirun:  # one bad job must not lose the rest of a sweep
            return None
        sys.exit(2)
    except Exception as exc:  # an operator gets one paragraph; the traceback goes to a file
        log = run_dir / "error.log" if "run_dir" in locals() else launch_dir / "exorun-error.log"
        log.parent.mkdir(parents=True, exist_ok=True)
        log.write_text(traceback.format_exc())
        err_console.print(
            f"[bold red]exorun: unexpected {type(exc).__name__}:[/] {exc}\n"
            f"Torque was zeroed and every finished interaction is on disk. Details: {log}"
        )
        if multirun:
            return None
        sys.exit(1)
    except KeyboardInterrupt:
        err_console.print(f"[bold yellow]exorun: interrupted; torque zeroed.[/] Resume with: exorun resume={run_dir}")
        sys.exit(130)
    who = "real participant" if cfg.participant.kind == "human" else "simulated participant"
    title = f"{summary['participant']} · {summary['framework']} · seed {summary['seed']} · {who}"
    console.print(lap_table(summary, title))
    console.print(f"run directory: {run_dir}", soft_wrap=True)
    if tracking_line:
        console.print(tracking_line, soft_wrap=True)
    return summary


# Decorating a module-level function by call (not with @) keeps `exorun.cli.run_job`
# importable, so the joblib launcher pickles the task function by reference.
hydra_main = hydra.main(version_base="1.3", config_path=config_path(), config_name="config")(run_job)


def _run_study(cfg: DictConfig, run_dir: Path, launch_dir: Path, overrides: list[str], multirun: bool) -> dict:
    from exorun.protocol.study import FIGURES, run_study, study_table

    summary = run_study(cfg, run_dir, launch_dir, overrides, console, show_progress=not multirun)
    console.print(study_table(summary))
    console.print(f"report: {run_dir / 'report.md'}", soft_wrap=True)
    console.print(f"figures: {', '.join(str(run_dir / 'figures' / f) for f in FIGURES)}", soft_wrap=True)
    return summary


if __name__ == "__main__":
    # `python -m exorun.cli`: run the imported module's main, not this __main__ copy, so the
    # joblib launcher pickles `exorun.cli.run_job` by reference.
    from exorun.cli import main as _main

    _main()
