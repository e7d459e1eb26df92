"""A study written in the protocol language (`study.sessions`, docs/protocols.md): its schedule,
the dry run that prints it, and the steps that are not session runs (breaks, questionnaires).

The run blocks of the schedule are ordinary sessions: `exorun.app.study` runs them as it runs the
flat form's (`study.frameworks`), each in its own run directory under `sessions/`. What this
module adds is kept in the study directory beside them: `schedule.json` (the whole schedule, as
planned when the study began), `steps.jsonl` (one line per finished break or questionnaire step,
so a resume skips it) and `answers.jsonl` (the questionnaire answers, one line per participant, block and
questionnaire).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf, open_dict
from omegaconf.errors import OmegaConfBaseException
from rich.console import Console
from rich.table import Table

from exorun.protocol.errors import ProtocolError
from exorun.protocol.parse import POPULATION_KEYS, Known, check_keys, parse_protocol
from exorun.protocol.questionnaires import Questionnaire
from exorun.protocol.schedule import Step, balance_note, build_schedule
from exorun.protocol.spec import Protocol
from exorun.records.interaction import Interaction
from exorun.records.jsonl import JsonlWriter, read_jsonl
from exorun.records.validate import check_answer, check_step

SCHEDULE_FILE = "schedule.json"
STEPS_FILE = "steps.jsonl"
ANSWERS_FILE = "answers.jsonl"
# The population a cohort is drawn from when the protocol names none: the pilot's (docs/config.md).
DEFAULT_POPULATION = {
    "profiles": ["p1", "p2", "p3"],
    "scale_sd_pct": 3.0,
    "delay_sd_s": 0.03,
    "tilt_sd_deg": 2.0,
    "weight_cv": 0.15,
}
DEFAULT_RESAMPLES = 2000
# What `study.analysis.figures` may choose, one per file of exorun.app.study.FIGURES.
FIGURE_NAMES = ("satisfaction", "outcomes", "settled", "comparison", "trajectories", "regret", "convergence")


PACKAGE_LINE = "# @package _global_"


def with_package_line(text: str) -> str:
    """A protocol file's text as Hydra reads a protocol, at the top level of the config: a file
    that forgot the package line gets it (else its `study:` would land under `protocol.study`)."""
    return text if "@package _global_" in text.split("\n", 1)[0] else f"{PACKAGE_LINE}\n{text}"


def shipped_protocol(name: str) -> Path:
    """The YAML file of a protocol of protocols/ (the wheel's exorun/conf/protocol, or a checkout's)."""
    from exorun.app.config import SOURCE_CONF, conf_is_packaged

    if conf_is_packaged():
        import importlib.resources

        return Path(str(importlib.resources.files("exorun.conf") / "protocol" / f"{name}.yaml"))
    return SOURCE_CONF / "protocol" / f"{name}.yaml"


def is_protocol(study: Any) -> bool:
    """The protocol language (sessions and blocks) rather than the flat form (`frameworks`)."""
    return OmegaConf.is_dict(study) and "sessions" in study


def fill_defaults(cfg: DictConfig) -> None:
    """The keys a protocol may leave out, written into the study's config (so a resume plans
    from exactly what the study began with)."""
    population = cfg.study.get("population")
    if population is not None and not OmegaConf.is_dict(population):
        raise ProtocolError("study.population", f"= {population!r} must be a mapping", "e.g. {profiles: [p1, p2]}.")
    if population is not None:  # the parser's rule, before the defaults fill the keys left out
        check_keys(OmegaConf.to_container(population), "study.population", POPULATION_KEYS)
    with open_dict(cfg):
        # keys left out take the pilot's values (a lab may give only its profiles)
        cfg.study.population = {**DEFAULT_POPULATION, **(OmegaConf.to_container(population) if population else {})}
        if cfg.study.get("bootstrap_resamples") is None:
            cfg.study.bootstrap_resamples = DEFAULT_RESAMPLES


def load_protocol(cfg: DictConfig, source: str, options: Callable[[str], Sequence[str]]) -> Protocol:
    """The study's protocol, or ProtocolError naming `source` (the protocol file or the study's
    config.yaml), the key path and what is allowed."""
    from exorun.reports.study_summary import STATISTICS

    try:
        study = OmegaConf.to_container(cfg.study, resolve=True)
    except OmegaConfBaseException as exc:  # `${…}` that does not resolve, anywhere under study:
        first = " ".join(str(exc).split("\n")[0].split())
        raise ProtocolError(
            "study", f"holds a value that does not resolve ({first})", "Write plain values in a protocol."
        ).in_file(source) from None
    assert isinstance(study, dict)
    cohort = None if cfg.get("cohort") is None else int(cfg.cohort)
    known = Known(options=options, metrics=tuple(STATISTICS), figures=FIGURE_NAMES)
    try:
        protocol = parse_protocol(study, known, cohort)
    except ProtocolError as exc:
        raise exc.in_file(source) from None
    return dataclasses.replace(protocol, source=source)


def schedule_of(cfg: DictConfig, protocol: Protocol) -> list[Step]:
    return build_schedule(protocol, int(cfg.seed), list(cfg.study.population.profiles))


def schedule_table(protocol: Protocol, steps: Sequence[Step], limit: int = 60) -> Table:
    """The schedule as a person checks it before a study: participant × session × block."""
    synthetic = "simulated participants" if not protocol.human else "real participants"
    table = Table(title=f"schedule · study {protocol.name} · {len(steps)} steps · {synthetic}", title_justify="left")
    extra = {s.index: _extra_overrides(s) for s in steps}
    columns = ["#", "participant", "session", "day", "block", "what", "condition", "seed", "laps"]
    if any(extra.values()):
        columns.append("overrides")
    for col in columns:
        table.add_column(col, justify="left" if col in ("participant", "what", "condition", "overrides") else "right")
    for s in steps[:limit]:
        row = [
            str(s.index + 1),
            s.participant,
            str(s.session),
            str(s.day),
            str(s.block),
            _what(s),
            " · ".join(v for _, v in s.condition) or "—",
            "" if s.seed is None else str(s.seed),
            "" if s.laps is None else str(s.laps),
        ]
        table.add_row(*row, *([extra[s.index]] if len(columns) > len(row) else []))
    if len(steps) > limit:
        table.add_row("…", f"{len(steps) - limit} more", *[""] * (len(columns) - 2))
    return table


def _extra_overrides(s: Step) -> str:
    """The overrides the other columns do not already show (track, laps, the condition's levels)."""
    if s.kind != "run":
        return ""
    shown = {v for _, v in s.condition}
    return " ".join(
        o for o in s.overrides if not o.startswith(("track.laps=", "track=")) and o.partition("=")[2] not in shown
    )


def _what(s: Step) -> str:
    if s.kind == "run":
        return f"{'calibrate + ' if s.calibrate else ''}run {s.framework or ''}".rstrip()
    if s.kind == "break":
        return "break (operator)" if s.until_operator else f"break {s.break_s:g} s"
    return "ask " + ", ".join(s.questionnaires)


def print_dry_run(console: Console, protocol: Protocol, steps: Sequence[Step]) -> None:
    # Rich wraps a table to the terminal (80 columns when piped): a schedule is read row by row.
    wide = Console(width=max(console.width, 150), file=console.file, highlight=False)
    wide.print(schedule_table(protocol, steps, limit=10_000))
    runs = sum(s.kind == "run" for s in steps)
    console.print(
        f"dry run: {len(steps)} steps ({runs} session runs) for {len({s.participant for s in steps})} participants, "
        "every session config composed and validated; nothing was run or written.",
        soft_wrap=True,
    )
    note = balance_note(protocol)
    if note:
        console.print(f"[yellow]note: {note}[/]", soft_wrap=True)


def print_flat_dry_run(console: Console, name: str, plan: Sequence[Any], configs: Sequence[DictConfig]) -> None:
    """The flat form's plan (`study.frameworks`): participant × day × framework, with seeds and laps."""
    table = Table(title=f"schedule · study {name} · {len(plan)} sessions (flat form)", title_justify="left")
    for col in ("#", "participant", "day", "framework", "seed", "laps"):
        table.add_column(col, justify="left" if col in ("participant", "framework") else "right")
    for p, c in zip(plan, configs, strict=True):
        table.add_row(str(p.index + 1), p.participant, str(p.day), p.framework, str(p.seed), str(c.track.laps))
    wide = Console(width=max(console.width, 110), file=console.file, highlight=False)
    wide.print(table)
    console.print(
        f"dry run: {len(plan)} sessions, every session config composed and validated; nothing was run or written.",
        soft_wrap=True,
    )


def schedule_record(steps: Sequence[Step]) -> list[dict[str, Any]]:
    """schedule.json's rows (the order rule's result, stored with the study)."""
    return [
        {
            "index": s.index,
            "kind": s.kind,
            "participant": s.participant,
            "session": s.session,
            "day": s.day,
            "block": s.block,
            "condition": dict(s.condition),
            "label": s.label or None,
            "framework": s.framework,
            "seed": s.seed,
            "laps": s.laps,
            "lap_offset": s.lap_offset if s.kind == "run" else None,
            "overrides": list(s.overrides),
            "calibrate": s.calibrate,
            "questionnaires": list(s.questionnaires),
            "break_s": s.break_s,
            "until_operator": s.until_operator,
            "name": s.name,
        }
        for s in steps
    ]


# -- steps that are not runs ------------------------------------------------------------------


def finished_steps(study_dir: Path) -> set[int]:
    return {int(line["index"]) for line in read_jsonl(study_dir / STEPS_FILE, check=check_step)}


def answered(study_dir: Path) -> set[tuple[int, str]]:
    """(step, questionnaire) already answered: a resume asks only the rest of a step."""
    return {(int(a["step"]), str(a["questionnaire"])) for a in read_jsonl(study_dir / ANSWERS_FILE, check=check_answer)}


def take_break(step: Step, human: bool, console: Console, ask: Callable[[str], str] = input) -> dict[str, Any]:
    """A real participant rests: a countdown, or until the operator presses Enter. A simulated one
    does not wait (its break is recorded, not slept: a simulated person does not tire of waiting)."""
    if not human:
        return {"planned_s": step.break_s, "waited_s": 0.0, "mode": "simulated (not waited)"}
    start = time.monotonic()
    if step.until_operator:
        ask(f"break for {step.participant}: press Enter when the participant is ready to continue > ")
    else:
        end = start + float(step.break_s or 0.0)
        with console.status(f"break for {step.participant}") as status:
            while (left := end - time.monotonic()) > 0:
                status.update(
                    f"break for {step.participant}: {left:4.0f} s left (ctrl-C stops the study; resume later)"
                )
                time.sleep(min(1.0, left))
    return {
        "planned_s": step.break_s,
        "waited_s": round(time.monotonic() - start, 1),
        "mode": "operator" if step.until_operator else "timed",
    }


def step_line(step: Step, extra: dict[str, Any]) -> dict[str, Any]:
    return {
        "index": step.index,
        "kind": step.kind,
        "participant": step.participant,
        "session": step.session,
        "block": step.block,
        "finished": datetime.now(UTC).isoformat(timespec="seconds"),
        **extra,
    }


def ask_questionnaires(
    study_dir: Path,
    step: Step,
    protocol: Protocol,
    records: Sequence[Interaction],
    answer: Callable[[Questionnaire], tuple[dict[str, Any], str]],
) -> list[dict[str, Any]]:
    """Every questionnaire of the step not answered yet, each line durable before the next is
    asked. `answer(q)` gives (answers, respondent): the simulated person's or the console's."""
    done = answered(study_dir)
    lines = []
    with JsonlWriter(study_dir / ANSWERS_FILE) as out:
        for name in step.questionnaires:
            if (step.index, name) in done:
                continue
            q = protocol.questionnaires[name]
            answers, respondent = answer(q)
            q.check(answers)
            line = {
                "step": step.index,
                "questionnaire": name,
                "participant": step.participant,
                "session": step.session,
                "day": step.day,
                "block": step.block,
                "condition": dict(step.condition),
                "label": step.label or None,
                "answers": answers,
                "score": q.score_of(answers),
                "score_name": q.score_name,
                "records": len(records),
                "respondent": respondent,
                "synthetic": respondent == "simulated",
                "timestamp": datetime.now(UTC).isoformat(timespec="seconds"),
            }
            out.append(line)
            lines.append(line)
    return lines
