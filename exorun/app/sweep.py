"""Sweep summaries: one row per configuration (all overrides but the seed), mean and 95 %
bootstrap CI over its jobs, and the participants and seeds the jobs ran on. Runs as a Hydra
callback after every multirun, and as `exorun-report <sweep dir>`. An optimising sweeper
(`hydra/sweeper=optuna`) is given one number per job, `objective` (docs/sweeps.md): the
callback checks that setup before the first trial and reports the optimiser's result."""

from __future__ import annotations

import json
import logging
import logging.handlers
import math
import re
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml
from hydra.errors import CompactHydraException
from hydra.experimental.callback import Callback
from hydra.utils import get_class
from omegaconf import DictConfig, OmegaConf
from rich.console import Console
from rich.table import Table

from exorun.app.config import Objective, check_objective
from exorun.errors import ConfigError, ExorunError
from exorun.metrics.labels import METRICS as CATALOGUE
from exorun.metrics.labels import short
from exorun.metrics.stats import bootstrap_mean_ci

METRICS = tuple(
    (lap, key, f"{short(key)} {'L1' if lap == 'lap_1' else 'Lₙ'}", 100 if CATALOGUE[key].rate else 1)
    for lap, key in (
        ("lap_1", "one_shot_rate"),
        ("lap_last", "one_shot_rate"),
        ("lap_last", "no_improvement_rate"),
        ("lap_1", "mean_terminal_likert"),
        ("lap_last", "mean_terminal_likert"),
        ("lap_last", "mean_iterations"),
    )
)


def collect_jobs(sweep_dir: Path, skipped: list[dict[str, str]] | None = None) -> list[dict[str, Any]]:
    """Every job's overrides and summary. A malformed job (unreadable summary.json or
    overrides, missing metrics) is left out, and noted in `skipped` when it is given."""
    jobs = []
    for summary_path in sorted(sweep_dir.glob("*/summary.json")):
        job_dir = summary_path.parent
        overrides_path = job_dir / ".hydra" / "overrides.yaml"
        summary, problem = _read_summary(summary_path)
        if summary is not None and "laps" not in summary and "study" in summary:
            continue  # a study inside a sweep has its own report
        if summary is not None:
            problem = _summary_problem(summary)
        overrides, bad_overrides = _read_overrides(overrides_path)
        where = summary_path
        if problem is None and bad_overrides is not None:
            where, problem = overrides_path, bad_overrides
        if problem is not None:
            if skipped is not None:
                skipped.append({"dir": job_dir.name, "file": str(where), "problem": problem})
            continue
        jobs.append({"dir": job_dir.name, "overrides": overrides, "summary": summary})
    return jobs


def _read_summary(path: Path) -> tuple[dict[str, Any] | None, str | None]:
    """A job's summary.json and what is wrong with it. Lenient JSON (a NaN in a field the table
    does not read must not drop a job); the metrics it reads are checked by `_summary_problem`."""
    try:
        value = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        return None, f"is unreadable ({' '.join(str(exc).split())})"
    if not isinstance(value, dict):
        return None, f"is a JSON {type(value).__name__}, not an object"
    return value, None


def _read_overrides(path: Path) -> tuple[list[str], str | None]:
    """A job's overrides (Hydra's record of its command line) and what is wrong with them."""
    if not path.exists():
        return [], None
    try:
        value = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError, UnicodeDecodeError) as exc:
        return [], f"is unreadable ({' '.join(str(exc).split())})"
    if not isinstance(value, list) or not all(isinstance(o, str) for o in value):
        return [], "is not a list of overrides"
    return value, None


def _summary_problem(summary: Mapping[str, Any]) -> str | None:
    """What a session summary lacks that the sweep table reads (None: nothing)."""
    laps = summary.get("laps")
    if not isinstance(laps, dict) or "lap_1" not in laps:
        return "has no per-lap metrics (`laps.lap_1`)"
    for key, lap in laps.items():
        if not (key.startswith("lap_") and key[4:].isdigit()) or not isinstance(lap, dict):
            return f"has `laps.{key}`, which is not a lap's metrics"
        for _, metric, _, _ in METRICS:
            if metric not in lap:
                return f"lacks `laps.{key}.{metric}`"
            value = lap[metric]
            if value is not None and (
                isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value)
            ):
                return f"has {value!r} at `laps.{key}.{metric}`, not a finite number"
    return None


def _key(override: str) -> str:
    return override.split("=")[0].lstrip("+~")


def config_key(overrides: Sequence[str], varying: set[str] | None = None) -> str:
    """The configuration a job belongs to: its overrides without the seed (and, when
    `varying` is given, only the keys that differ between jobs)."""
    kept = sorted(o for o in overrides if _key(o) != "seed" and (varying is None or _key(o) in varying))
    return " ".join(kept) or "(defaults)"


def summarize_sweep(sweep_dir: Path) -> dict[str, Any]:
    """The sweep table over the jobs whose summary.json is sound; `skipped` lists the others
    (file and problem), in sweep_summary.json and .md too, so a damaged job never hides."""
    skipped: list[dict[str, str]] = []
    jobs = collect_jobs(sweep_dir, skipped)
    values: dict[str, set[str]] = {}
    for job in jobs:
        for o in job["overrides"]:
            values.setdefault(_key(o), set()).add(o)
    varying = {k for k in values if len(values[k]) > 1 or sum(k in map(_key, j["overrides"]) for j in jobs) < len(jobs)}
    fixed = sorted(o for k, v in values.items() if k not in varying and k != "seed" for o in v)
    groups: dict[str, list[dict[str, Any]]] = {}
    for job in jobs:
        groups.setdefault(config_key(job["overrides"], varying), []).append(job)
    rows = []
    for key, members in groups.items():
        row: dict[str, Any] = {"config": key, "jobs": len(members), "metrics": {}}
        for lap_key, metric, label, _ in METRICS:
            values = []
            for m in members:
                laps = m["summary"]["laps"]
                lap = (
                    laps[sorted(laps, key=lambda k: int(k.split("_")[1]))[-1]]
                    if lap_key == "lap_last"
                    else laps[lap_key]
                )
                if lap[metric] is not None:
                    values.append(lap[metric])
            row["metrics"][label] = (
                None if not values else dict(zip(("mean", "lo", "hi"), bootstrap_mean_ci(values), strict=True))
            )
        rows.append(row)
    out = {"sweep_dir": str(sweep_dir), "jobs": len(jobs), "fixed": fixed, "configurations": rows, "skipped": skipped}
    out["tuned_on"] = tuned_on(sweep_dir)
    result = optimisation(sweep_dir)
    if result is not None:
        out["optimisation"] = result
    (sweep_dir / "sweep_summary.json").write_text(json.dumps(out, indent=2))
    markdown = render_markdown(out)
    if skipped:
        markdown += "\nLeft out (malformed job summaries):\n\n" + "".join(
            f"- `{s['file']}` {s['problem']}\n" for s in skipped
        )
    (sweep_dir / "sweep_summary.md").write_text(markdown)
    return out


def tuned_on(sweep_dir: Path) -> dict[str, list[Any]]:
    """The participants and seeds the sweep's jobs ran (a study job: its participants and its
    seed), read from their summaries: what a policy tuned by this sweep was tuned on."""
    participants: set[str] = set()
    seeds: set[int] = set()
    for path in sweep_dir.glob("*/summary.json"):
        summary, _ = _read_summary(path)
        if summary is None:
            continue
        study = summary.get("study")
        if isinstance(study, dict):
            people, seed = summary.get("participants"), study.get("seed")
        else:
            people, seed = [summary.get("participant")], summary.get("seed")
        participants.update(str(p) for p in people or () if p is not None)
        if isinstance(seed, int) and not isinstance(seed, bool):
            seeds.add(seed)
    return {"participants": sorted(participants), "seeds": sorted(seeds)}


def tuned_on_text(tuned: Mapping[str, Sequence[Any]]) -> str:
    people, seeds = tuned.get("participants") or [], tuned.get("seeds") or []
    return (
        f"tuned on participant(s) {', '.join(map(str, people)) or '(none)'} · "
        f"seed(s) {', '.join(map(str, seeds)) or '(none)'}"
    )


OPTIMISATION_RESULTS = "optimization_results.yaml"  # what the optuna sweeper writes into the sweep directory


def optimisation(sweep_dir: Path) -> dict[str, Any] | None:
    """The optimiser's result (`optimization_results.yaml`) beside the objective it was given (a
    trial's config: the optuna sweeper writes no multirun.yaml); None for a sweep that no optimiser
    drove, or one that ended before its result."""
    results = _read_yaml(sweep_dir / OPTIMISATION_RESULTS)
    if not isinstance(results, dict) or "best_value" not in results:
        return None
    goal: Any = {}
    for path in sorted(sweep_dir.glob("*/.hydra/config.yaml")):
        config = _read_yaml(path)
        goal = config.get("objective") if isinstance(config, dict) else None
        if isinstance(goal, dict):
            break
    goal = goal if isinstance(goal, dict) else {}
    return {
        "optimiser": results.get("name"),
        "metric": goal.get("metric"),
        "direction": goal.get("direction"),
        "condition": goal.get("condition"),
        "best_value": results.get("best_value"),
        "best_params": results.get("best_params"),
        "trials": len(list(sweep_dir.glob("*/.hydra"))),  # a study's trials too, which the table leaves out
        "results": str(sweep_dir / OPTIMISATION_RESULTS),
    }


def _read_yaml(path: Path) -> Any:
    try:
        return yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return None


def optimisation_text(result: Mapping[str, Any]) -> str:
    params = " ".join(f"{k}={v}" for k, v in (result.get("best_params") or {}).items()) or "(no parameters)"
    value = result.get("best_value")
    shown = f"{value:.4g}" if isinstance(value, int | float) else str(value)
    return (
        f"optimised {result.get('metric')} ({result.get('direction')}) over {result.get('trials')} trial(s): "
        f"best {shown} at {params}"
    )


def _fmt(entry: Mapping[str, Any] | None, scale: float) -> str:
    if entry is None:
        return "—"
    pattern = "{:.0f}" if scale == 100 else "{:.2f}"
    text = pattern.format(entry["mean"] * scale)
    if entry["lo"] is not None:
        text += f" ± {pattern.format((entry['hi'] - entry['lo']) / 2 * scale)}"
    return text


def render_markdown(out: Mapping[str, Any]) -> str:
    labels = [m[2] for m in METRICS]
    lines = [
        f"# Sweep summary — {out['jobs']} jobs",
        "",
        "Mean ± half-width of the 95 % bootstrap CI over each configuration's jobs (seeds). "
        "Rates in %. Simulated participants (synthetic).",
        "",
        f"Fixed overrides: {' '.join(out['fixed']) or '(none)'}",
        "",
        "| configuration | jobs | " + " | ".join(labels) + " |",
        "|---|---|" + "---|" * len(labels),
    ]
    for row in out["configurations"]:
        cells = [_fmt(row["metrics"][label], scale) for _, _, label, scale in METRICS]
        lines.append(f"| {row['config']} | {row['jobs']} | " + " | ".join(cells) + " |")
    if "tuned_on" in out:
        lines += ["", f"{tuned_on_text(out['tuned_on']).capitalize()}."]
    if out.get("optimisation"):
        lines += ["", f"{optimisation_text(out['optimisation']).capitalize()} ({out['optimisation']['results']})."]
    return "\n".join(lines) + "\n"


def sweep_table(out: Mapping[str, Any]) -> Table:
    fixed = " ".join(out["fixed"])
    title = f"sweep: {out['jobs']} jobs · mean ± 95 % CI half-width" + (f" · fixed: {fixed}" if fixed else "")
    caption = tuned_on_text(out["tuned_on"]) if "tuned_on" in out else None
    table = Table(title=title, title_justify="left", caption=caption, caption_justify="left")
    table.add_column("configuration", overflow="fold")
    table.add_column("jobs", justify="right")
    for _, _, label, _ in METRICS:
        table.add_column(label, justify="right")
    for row in out["configurations"]:
        table.add_row(
            row["config"],
            str(row["jobs"]),
            *(_fmt(row["metrics"][label], scale) for _, _, label, scale in METRICS),
        )
    return table


FAILED_JOBS = "failed_jobs.jsonl"


def record_failed_job(sweep_dir: Path, job: int, overrides: list[str], code: int, error: str) -> None:
    """One line per failed job, appended by the job's own process (joblib workers included;
    a short O_APPEND write is atomic), so the sweep can report it when it ends."""
    line = json.dumps({"job": job, "overrides": overrides, "exit_code": code, "error": error[:500]}) + "\n"
    try:
        sweep_dir.mkdir(parents=True, exist_ok=True)
        with open(sweep_dir / FAILED_JOBS, "a", encoding="utf-8") as fh:
            fh.write(line)
    except OSError:
        pass  # the job already printed its paragraph; a full disk must not hide it behind another


def failed_jobs(sweep_dir: Path) -> list[dict[str, Any]]:
    path = sweep_dir / FAILED_JOBS
    if not path.exists():
        return []
    out = []
    for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
        try:
            out.append(json.loads(line))
        except ValueError:
            continue
    return sorted(out, key=lambda f: f.get("job", 0))


# -- optimising sweepers -----------------------------------------------------------------------------

BASIC_SWEEPER = "hydra._internal.core_plugins.basic_sweeper.BasicSweeper"
# Keys whose values are who (and which draw) a session runs on: an optimiser given them would pick
# the participant or seed that scores best, not the setting that works for the participant.
PARTICIPANT_KEYS = ("user", "user.id", "participant", "seed", "cohort")


def is_optimiser(sweeper: Any) -> bool:
    """A sweeper that reads each job's return value to choose the next (optuna, nevergrad, ax):
    every sweeper but Hydra's basic one and its subclasses, which launch the grid they are given
    and ignore the values."""
    target = OmegaConf.select(sweeper, "_target_") if OmegaConf.is_config(sweeper) else None
    if target is None:
        return False
    try:
        cls = get_class(str(target))
    except (ImportError, AttributeError, ValueError):  # Hydra could not have built it either
        return target != BASIC_SWEEPER
    # By name: Hydra's plugin scan loads its core plugins' modules afresh, so the class object a
    # module imported before the scan need not be the one a sweeper derives from.
    return not any(f"{c.__module__}.{c.__qualname__}" == BASIC_SWEEPER for c in cls.__mro__)


class TrialFailed(CompactHydraException):
    """A job of an optimising sweep failed. Raised by the job, so the optimiser marks its trial
    failed; Hydra prints a CompactHydraException as its message alone, without a traceback."""


def trial_failed_message(job: int, error: str, sweep_dir: Path) -> str:
    return (
        f"exorun: trial {job} failed ({error.rstrip('.')}). The optimiser (hydra-optuna-sweeper 1.2) ends the "
        f"optimisation at a failed trial; the finished trials are in {sweep_dir} "
        f"(`exorun-report {sweep_dir}` tables them, {FAILED_JOBS} lists the failure)."
    )


def objective_value(summary: Mapping[str, Any], goal: Objective) -> float:
    """The number an optimiser is given for a finished job: `goal` read from its summary, a
    session's `laps` or a study's `frameworks[condition]`. ConfigError when the summary has none."""
    if isinstance(summary.get("frameworks"), dict):  # a study
        frameworks = summary["frameworks"]
        if goal.condition is None and len(frameworks) != 1:
            raise ConfigError(
                f"the study compares {', '.join(frameworks)}: name the condition to optimise with "
                "objective.condition=<one of them>."
            )
        condition = goal.condition if goal.condition is not None else next(iter(frameworks))
        if condition not in frameworks:
            raise ConfigError(
                f"`objective.condition` = {condition!r} is not a condition of the study; "
                f"it has {', '.join(frameworks)}."
            )
        laps = frameworks[condition]
    elif isinstance(summary.get("laps"), dict):
        laps = summary["laps"]
    else:
        raise ConfigError(
            "the job has no numbers to optimise (a study's dry run, or one paused for its next real participant)."
        )
    numbered = sorted((k for k in laps if k.startswith("lap_") and k[4:].isdigit()), key=lambda k: int(k[4:]))
    lap = numbered[-1] if goal.lap == "lap_last" and numbered else goal.lap
    if not isinstance(laps.get(lap), dict):
        raise ConfigError(
            f"`objective.metric` = {goal.metric}: the job's summary has no {lap} (it has {', '.join(laps)})."
        )
    value = laps[lap].get(goal.name)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(
            f"`objective.metric` = {goal.metric} is undefined for this job ({value!r} at {lap}.{goal.name} of its "
            "summary): choose a metric every job defines."
        )
    return float(value)


def check_optimisation(config: DictConfig) -> Objective:
    """Before the first trial: `objective` fits the job, the optimiser's direction agrees with
    it, and the optimiser's storage is one that works here (docs/sweeps.md)."""
    goal = check_objective(config)
    sweeper = config.hydra.sweeper
    if "direction" in sweeper:  # optuna
        direction = sweeper.direction
        if OmegaConf.is_list(direction):
            raise ConfigError(
                "`hydra.sweeper.direction` lists several directions, but an exorun job gives the optimiser one "
                f"number (`objective.metric`): pass hydra.sweeper.direction={goal.direction}."
            )
        name = getattr(direction, "name", str(direction))  # the sweeper's schema may keep an Enum
        if name != goal.direction:
            raise ConfigError(
                f"`objective.direction` = {goal.direction} but the optimiser would {name} "
                f"(`hydra.sweeper.direction`): pass hydra.sweeper.direction={goal.direction}, or "
                f"objective.direction={name} if {'lower' if name == 'minimize' else 'higher'} {goal.metric} is better."
            )
    storage = OmegaConf.select(config, "hydra.sweeper.storage")
    if storage is not None and not str(storage).startswith("redis"):
        raise ConfigError(
            f"`hydra.sweeper.storage` = {storage!r}: optuna 2.10 (what hydra-optuna-sweeper 1.2 allows) cannot "
            "open a database with SQLAlchemy 2, which MLflow needs. Pass hydra.sweeper.storage=null: the study "
            "stays in memory, and optimization_results.yaml and every trial's run directory keep its results."
        )
    return goal


def searched_keys(config: DictConfig) -> list[str]:
    """The keys the sweep varies: its sweep overrides (`a=1,2`, `a=interval(0,1)`) and the
    sweeper's own search space (`hydra.sweeper.params`)."""
    task = OmegaConf.to_container(config.hydra.overrides.task) if "overrides" in config.hydra else []
    varied = [o.partition("=")[0].lstrip("+~") for o in task or [] if re.search(r"[,(]", o.partition("=")[2])]
    params = OmegaConf.select(config, "hydra.sweeper.params")
    return [*varied, *(str(k) for k in (params or {}))]


def optimisation_start(config: DictConfig, goal: Objective) -> tuple[str, str | None]:
    """What the optimisation tunes on, as a line, and a warning when the participant or the
    seed is itself in the search space."""
    if config.get("study") is not None:
        people = OmegaConf.to_container(config.study.participants) if "participants" in config.study else None
        who = f"study {config.study.get('name')}'s participants {people}" + (
            f" (cohort {config.cohort})" if config.get("cohort") else ""
        )
        who += f", condition {goal.condition}" if goal.condition else ""
    else:
        who = f"participant {OmegaConf.select(config, 'user.id')}"
    line = f"exorun: optimising {goal.metric} ({goal.direction}) on {who}, seed {config.seed}"
    chosen = [k for k in searched_keys(config) if k in PARTICIPANT_KEYS]
    warning = None
    if chosen:
        warning = (
            f"the optimiser chooses {', '.join(chosen)} itself: it will favour the participant or seed that "
            "scores best, not the setting that suits a participant. Fix them (user=p1 seed=0), or optimise a "
            "study's pooled number over several participants (protocol=..., objective.metric=all.<metric>)."
        )
    return line, warning


class SweepCallback(Callback):
    """Before a multirun: under an optimiser, check its setup and say what it tunes on; open the
    MLflow store and create the experiment once, under the store's creation lock (see
    `exorun.tracking.mlflow_tracker`). After it: the sweep summary table, the participants and
    seeds it ran on, and an optimiser's result."""

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        if is_optimiser(config.hydra.sweeper):
            try:
                goal = check_optimisation(config)
            except ExorunError as exc:  # every trial would fail (or mislead) alike: start none
                print(f"exorun: {type(exc).__name__}: {exc}", file=sys.stderr)
                raise SystemExit(2) from None
            line, warning = optimisation_start(config, goal)
            console = Console(highlight=False, soft_wrap=True)
            console.print(line)
            if warning:
                console.print(f"[bold yellow]warning:[/] [yellow]{warning}[/]")
        tracking = config.get("tracking")
        if tracking is not None and tracking.get("kind") == "mlflow":
            from exorun.app.factory import resolve_uri
            from exorun.tracking.remote import check_tracking_uri

            try:
                check_tracking_uri(config)  # before the store is touched: nothing leaves unless opted in
                held = _hold_store_logs()
                prepare_experiment(resolve_uri(str(tracking.uri), Path.cwd()), str(tracking.experiment))
            except ExorunError as exc:  # a remote or stuck store: no job could log to it, so start none
                print(f"exorun: {type(exc).__name__}: {exc}", file=sys.stderr)
                raise SystemExit(2) from None
            _store_logs_to(held, _sweep_dir(config) / SWEEP_LOG)

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        sweep_dir = _sweep_dir(config)
        out = summarize_sweep(sweep_dir)
        console = Console(highlight=False, width=None if Console().is_terminal else 140)
        if out["jobs"]:
            console.print(sweep_table(out))
            console.print(f"sweep summary: {sweep_dir / 'sweep_summary.md'}", soft_wrap=True)
        if out.get("optimisation"):
            result = out["optimisation"]
            console.print(f"{optimisation_text(result)}; {tuned_on_text(out['tuned_on'])}", soft_wrap=True)
            console.print(f"optimisation results: {result['results']}", soft_wrap=True)
        for bad in out.get("skipped", []):
            console.print(f"[yellow]left out of the table: {bad['file']} {bad['problem']}[/]", soft_wrap=True)
        failed = failed_jobs(sweep_dir)
        if failed:  # the sweep did not do what was asked: say which jobs, and exit non-zero
            table = Table(title=f"{len(failed)} job(s) failed", title_style="bold red")
            for col in ("job", "overrides", "error"):
                table.add_column(col, overflow="fold")
            for f in failed:
                table.add_row(str(f.get("job")), " ".join(f.get("overrides", [])), str(f.get("error", "")))
            console.print(table)
            console.print(f"failed jobs: {sweep_dir / FAILED_JOBS}", soft_wrap=True)
            raise SystemExit(max(int(f.get("exit_code", 1)) for f in failed))


def _sweep_dir(config: DictConfig) -> Path:
    sweep_dir = Path(config.hydra.sweep.dir)
    return sweep_dir if sweep_dir.is_absolute() else Path.cwd() / sweep_dir


SWEEP_LOG = "sweep.log"
# The format of a job's cli.log (conf/hydra/job_logging/exorun_console.yaml).
LOG_FORMAT = "[%(asctime)s][%(name)s][%(levelname)s] - %(message)s"


STORE_LOGGERS = ("mlflow", "alembic")


def _hold_store_logs() -> logging.handlers.BufferingHandler:
    """MLflow's and Alembic's lines while the sweep opens the store, held back from the console
    (a job's go to its cli.log: conf/hydra/job_logging/exorun_console.yaml takes these loggers back).
    Importing MLflow gives its loggers a console handler: import it first, then replace that."""
    import mlflow  # noqa: F401

    held = logging.handlers.BufferingHandler(capacity=10_000)
    for name in STORE_LOGGERS:
        logger = logging.getLogger(name)
        logger.handlers = [held]
        logger.propagate = False
    return held


def _store_logs_to(held: logging.handlers.BufferingHandler, path: Path) -> None:
    """The held lines, and any later ones of the sweep's own process, into `path` (the sweep
    directory's sweep.log; none when nothing was logged)."""
    if not held.buffer:
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    handler = logging.FileHandler(path, encoding="utf-8")
    handler.setFormatter(logging.Formatter(LOG_FORMAT))
    for record in held.buffer:
        handler.handle(record)
    for name in STORE_LOGGERS:
        logging.getLogger(name).handlers = [handler]


def prepare_experiment(uri: str, name: str) -> str:
    """The experiment's id, creating the store and the experiment if needed."""
    from exorun.tracking.mlflow_tracker import open_experiment

    return open_experiment(uri, name)[1]
