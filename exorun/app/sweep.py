"""Sweep summaries: one row per configuration (all overrides but the seed), mean and 95 %
bootstrap CI over its jobs. Runs as a Hydra callback after every multirun, and as
`exorun-report <sweep dir>`."""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml
from hydra.experimental.callback import Callback
from omegaconf import DictConfig
from rich.console import Console
from rich.table import Table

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
    (sweep_dir / "sweep_summary.json").write_text(json.dumps(out, indent=2))
    markdown = render_markdown(out)
    if skipped:
        markdown += "\nLeft out (malformed job summaries):\n\n" + "".join(
            f"- `{s['file']}` {s['problem']}\n" for s in skipped
        )
    (sweep_dir / "sweep_summary.md").write_text(markdown)
    return out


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
    return "\n".join(lines) + "\n"


def sweep_table(out: Mapping[str, Any]) -> Table:
    fixed = " ".join(out["fixed"])
    title = f"sweep: {out['jobs']} jobs · mean ± 95 % CI half-width" + (f" · fixed: {fixed}" if fixed else "")
    table = Table(title=title, title_justify="left")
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


class SweepCallback(Callback):
    """Before a multirun: open the MLflow store and create the experiment once, under the
    store's creation lock (see `exorun.tracking.mlflow_tracker`). After it: the sweep summary table."""

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        tracking = config.get("tracking")
        if tracking is not None and tracking.get("kind") == "mlflow":
            from exorun.app.factory import resolve_uri
            from exorun.errors import ExorunError
            from exorun.tracking.remote import check_tracking_uri

            try:
                check_tracking_uri(config)  # before the store is touched: nothing leaves unless opted in
                prepare_experiment(resolve_uri(str(tracking.uri), Path.cwd()), str(tracking.experiment))
            except ExorunError as exc:  # a remote or stuck store: no job could log to it, so start none
                print(f"exorun: {type(exc).__name__}: {exc}", file=sys.stderr)
                raise SystemExit(2) from None

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        sweep_dir = Path(config.hydra.sweep.dir)
        if not sweep_dir.is_absolute():
            sweep_dir = Path.cwd() / sweep_dir
        out = summarize_sweep(sweep_dir)
        console = Console(highlight=False, width=None if Console().is_terminal else 140)
        if out["jobs"]:
            console.print(sweep_table(out))
            console.print(f"sweep summary: {sweep_dir / 'sweep_summary.md'}", soft_wrap=True)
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


def prepare_experiment(uri: str, name: str) -> str:
    """The experiment's id, creating the store and the experiment if needed."""
    from exorun.tracking.mlflow_tracker import open_experiment

    return open_experiment(uri, name)[1]
