"""A study: a protocol's sessions (participants × frameworks), then its report.

`exorun protocol=pilot` composes one session config per (participant, framework) with
Hydra's compose API, runs them in the declared or counterbalanced order with one shared
participant store (so calibration happens once per participant), logs each session as an
MLflow child run of the study's parent run, and writes summary.json, report.md and figures.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hydra import compose
from omegaconf import DictConfig, OmegaConf, open_dict
from rich.console import Console
from rich.table import Table

from exorun.analysis.figures import fig_comparison, fig_outcomes, fig_satisfaction, fig_settled
from exorun.analysis.report import render_report
from exorun.analysis.study import episode_rows, summarize
from exorun.analysis.table import fmt
from exorun.config import validate
from exorun.errors import ConfigError
from exorun.factory import build_components, build_participant, build_tracker, build_world, session_spec
from exorun.participants.population import draw_user
from exorun.protocol.session import Session
from exorun.tracking.jsonl import JsonlWriter, read_jsonl
from exorun.types import Params, keyed_rng
from exorun.ui import progress_bar

FIGURES = (
    "fig5_1_satisfaction_recovery.png",
    "fig5_2_episode_outcomes.png",
    "fig5_3_settled_parameters.png",
    "framework_comparison.png",
)


@dataclass(frozen=True)
class PlannedSession:
    index: int
    participant: str
    profile: str  # the user/ config it is built from
    participant_index: int
    framework: str
    seed: int


def plan_sessions(study: DictConfig, seed: int, cohort: int | None) -> list[PlannedSession]:
    frameworks = list(study.frameworks)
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
        for j, fw in enumerate(order):
            s = seed + i if study.paired_seeds else seed + i * len(order) + j
            plan.append(PlannedSession(len(plan), person, profile, i, fw, s))
    return plan


def session_config(
    base_overrides: Sequence[str], planned: PlannedSession, study_cfg: DictConfig, study_dir: Path
) -> DictConfig:
    cfg = compose("config", overrides=[*base_overrides, f"user={planned.profile}", f"framework={planned.framework}"])
    with open_dict(cfg):
        cfg.seed = planned.seed
        cfg.study = None
        cfg.cohort = None
        cfg.store.dir = str(study_dir / "participants")
        cfg.ui.progress = False
        if planned.participant != planned.profile:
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
) -> dict[str, Any]:
    study = cfg.study
    cohort = None if cfg.cohort is None else int(cfg.cohort)
    if cohort is not None and cohort < 2:
        raise ConfigError(f"`cohort` = {cohort}: a cohort needs at least 2 participants.")
    base = [o for o in task_overrides if o.split("=")[0].lstrip("+~") not in ("user", "framework", "seed")]
    plan = plan_sessions(study, int(cfg.seed), cohort)
    # Compose and validate every session before any runs: a bad value fails the whole study up front.
    configs = [session_config(base, p, cfg, study_dir) for p in plan]
    study_dir.mkdir(parents=True, exist_ok=True)
    OmegaConf.save(cfg, study_dir / "config.yaml", resolve=True)
    parent = _parent_tracker(cfg, study_dir, launch_dir)
    parent.start(f"study-{study.name}")
    oracle = JsonlWriter(study_dir / "oracle.jsonl")
    records: list[dict[str, Any]] = []
    progress = progress_bar(console, show_progress)
    try:
        with progress:
            bar = progress.add_task("study", total=len(plan))
            for planned, scfg in zip(plan, configs, strict=True):
                progress.update(bar, description=f"{planned.participant} · {planned.framework}")
                run_dir = study_dir / "sessions" / f"{planned.index:02d}_{planned.participant}_{planned.framework}"
                run_dir.mkdir(parents=True, exist_ok=True)
                OmegaConf.save(scfg, run_dir / "config.yaml", resolve=True)
                parts = build_components(scfg, run_dir, launch_dir, parent_tracker=parent)
                result = Session(session_spec(scfg), parts, run_dir).run()
                records += result.records
                _write_oracle(oracle, scfg, result.records)
                progress.advance(bar)
                if not show_progress:
                    console.log(
                        f"session {planned.index + 1}/{len(plan)}: {planned.participant} · {planned.framework} done"
                    )
    except BaseException:
        parent.finish("FAILED")
        raise
    finally:
        oracle.close()
    summary = write_study_outputs(study_dir, cfg, records, plan, configs)
    parent.finish("FINISHED", summary=summary)
    return summary


def write_study_outputs(
    study_dir: Path,
    cfg: DictConfig,
    records: list[dict[str, Any]],
    plan: Sequence[PlannedSession],
    configs: Sequence[DictConfig],
) -> dict[str, Any]:
    """summary.json, report.md, figures — recomputable from the sessions' files alone."""
    regret = {r["record_id"]: r["regret"] for r in read_jsonl(study_dir / "oracle.jsonl")}
    rows = episode_rows(records, regret)
    frameworks = list(dict.fromkeys(cfg.study.frameworks))
    laps = int(cfg.track.laps)
    summary = summarize(rows, frameworks, laps, int(cfg.study.bootstrap_resamples), int(cfg.seed))
    summary["study"] = {
        "name": str(cfg.study.name),
        "sessions": len(plan),
        "seed": int(cfg.seed),
        "order": [f"{p.participant}:{p.framework}" for p in plan],
        "cohort": cfg.cohort,
        "synthetic": True,
    }
    (study_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    figures = study_dir / "figures"
    figures.mkdir(exist_ok=True)
    fig_satisfaction(summary, frameworks, laps, figures / FIGURES[0])
    fig_outcomes(summary, frameworks, laps, figures / FIGURES[1])
    settled_fw = "f3" if "f3" in frameworks else frameworks[-1]
    fig_settled(rows, settled_fw, _optimum(plan, configs, settled_fw), figures / FIGURES[2])
    fig_comparison(summary, frameworks, figures / FIGURES[3])
    meta = {
        "name": cfg.study.name,
        "track": cfg.track.name,
        "seed": cfg.seed,
        "sessions": len(plan),
        "order": cfg.study.order,
        "resamples": cfg.study.bootstrap_resamples,
        "model": str(cfg.model.kind),
    }
    report = render_report(summary, meta, [f"figures/{f}" for f in FIGURES])
    (study_dir / "report.md").write_text(report)
    return summary


def study_table(summary: dict[str, Any]) -> Table:
    table = Table(title=f"study {summary['study']['name']} · simulated participants", title_justify="left")
    for col in ("fw", "lap", "episodes", "one-shot", "no-improve", "end Likert", "gain", "regret"):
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


def _write_oracle(oracle: JsonlWriter, cfg: DictConfig, records: list[dict[str, Any]]) -> None:
    """Simulation only, after the fact: what each applied setting lost against the hidden optimum."""
    person = build_participant(cfg, build_world(cfg))
    for r in records:
        oracle.append(
            {
                "record_id": r["record_id"],
                "regret": person.regret(r["task"], Params.from_dict(r["params_after"])),
            }
        )


def _optimum(plan: Sequence[PlannedSession], configs: Sequence[DictConfig], fw: str) -> dict:
    out = {}
    for p, c in zip(plan, configs, strict=True):
        if p.framework == fw:
            for task, pref in c.user.preferences.items():
                out[(p.participant, task)] = (float(pref.scale_pct), float(pref.delay_s))
    return out


def _parent_tracker(cfg: DictConfig, study_dir: Path, launch_dir: Path) -> Any:
    from exorun.tracking.mlflow_tracker import MlflowTracker, NullTracker

    tracker = build_tracker(cfg, study_dir, launch_dir, live=True)
    if isinstance(tracker, NullTracker):
        return tracker
    tracker.tags = {"study": str(cfg.study.name), "seed": str(cfg.seed), "kind": "study"}
    tracker.artifacts = ("config.yaml", "summary.json", "report.md", "figures")
    assert isinstance(tracker, MlflowTracker)
    return tracker


def recompute_study(study_dir: Path) -> dict[str, Any]:
    """Rebuild summary.json, report.md and figures from the files a study left on disk."""
    cfg = OmegaConf.load(study_dir / "config.yaml")
    plan, configs, records = [], [], []
    for i, run_dir in enumerate(sorted(p for p in (study_dir / "sessions").iterdir() if p.is_dir())):
        scfg = OmegaConf.load(run_dir / "config.yaml")
        plan.append(
            PlannedSession(i, str(scfg.user.id), str(scfg.user.id), i, str(scfg.framework.name), int(scfg.seed))
        )
        configs.append(scfg)
        records += read_jsonl(run_dir / "interactions.jsonl")
    return write_study_outputs(study_dir, cfg, records, plan, configs)  # type: ignore[arg-type]
