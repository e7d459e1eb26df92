"""`exorun-twin fit DIR... --out CONF_DIR`: a digital twin of each participant, fitted from the logs alone.

DIR is a study directory (`exorun protocol=…`), session directories, or any folder holding them.
Per participant (grouped by the records' `participant`) the rating model of the simulated
participant (`exorun.sim.rating`) is fitted by maximum likelihood to every rated iteration, every
task walked without an episode (its carried-over setting satisfied them) and every episode's start,
with Laplace and likelihood-ratio 95 % intervals (`exorun.sim.twin`, docs/twin.md). The result:

- `CONF_DIR/user/<prefix><participant>.yaml`, a simulated `user` profile (the keys of conf/user/p1.yaml),
  usable as `exorun --config-dir CONF_DIR user=<prefix><participant>`;
- `CONF_DIR/twin_fit.json` and `CONF_DIR/twin_report.md`: every parameter with its interval, what was
  fixed, the log-likelihood, and a posterior predictive check: the twins run the original study's
  protocol (frameworks, laps, order) as a study of their own (`--check-seed`), and each framework ×
  lap statistic (one-shot rate, no-improvement rate, terminal Likert) is compared with the
  original's participant-bootstrap 95 % CI (`--no-check` skips it).

The fitter never reads `oracle.jsonl` or the hidden `user.preferences/perception/speech` of a
session's config.yaml.

Exit status: 0 the twins were written (and the check ran); 2 nothing usable was read (no records,
a damaged file, an unknown --base), or the predictive check could not run — one line on stderr
says why and what to do, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import shlex
import shutil
import subprocess
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, NoReturn

import numpy as np
import yaml
from rich.console import Console
from rich.table import Table

from exorun.app.config import shipped_conf
from exorun.app.ui import progress_bar
from exorun.errors import ConfigError, ExorunError, RecordError
from exorun.records.jsonl import inspect_json
from exorun.reports.study_summary import episode_rows, summarize
from exorun.sim.twin import CORE_FREE, SPACES, FitOptions, ParticipantLog, Twin, load_logs, make_twin

CHECK_METRICS = ("one_shot_rate", "no_improvement_rate", "mean_terminal_likert")
CHECK_DIR = "predictive_check"
CHECK_MARKER = ".exorun-twin-check"
# Seeds of the predictive check's twin studies (8000 + 10·k): away from the seeds that compare policies
# (0–999), calibrate the participant (5000), tune policies (7000) and check recovery (9000+).
DEFAULT_CHECK_SEED = 8000
CHECK_SEED_STEP = 10
# Overrides of the original study a twin study does not take over: who takes part, the seeds,
# where it writes, what it logs; the protocol's shape is passed explicitly.
NOT_CARRIED = (
    "protocol",
    "cohort",
    "seed",
    "resume",
    "tracking",
    "user",
    "ui",
    "debug",
    "hydra",
    "store",
    "study.participants",
    "study.frameworks",
    "study.name",
    "study.order",
    "study.paired_seeds",
    "study.population",
    "track.laps",
)
OFFLINE_INTERPRETERS = ("rules", "noisy_rules")
EXORUN = (sys.executable, "-m", "exorun.app.cli")  # `exorun`, in this interpreter
MISS_CORPUS = 600  # utterances of the grammar per miss-rate estimate
ID = re.compile(r"[^A-Za-z0-9_]")


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (exit 2)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def main(argv: list[str] | None = None) -> int:
    parser = _Parser(prog="exorun-twin", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    fit = sub.add_parser(
        "fit",
        help="fit a twin of each participant found under DIR...",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    fit.add_argument("dirs", nargs="+", type=Path, metavar="DIR", help="study or session directories")
    fit.add_argument("--out", type=Path, required=True, metavar="CONF_DIR", help="config dir to write user/*.yaml to")
    fit.add_argument("--base", default="p1", help="profile whose fixed values the twin keeps (default p1)")
    fit.add_argument("--id-prefix", default="twin_", help="twin id = prefix + participant id (default twin_)")
    fit.add_argument("--no-check", action="store_true", help="skip the posterior predictive check")
    fit.add_argument("--check-seed", type=int, default=DEFAULT_CHECK_SEED, help="seed of the twin study")
    fit.add_argument("--check-reps", type=int, default=1, help="twin studies to run, seeds check-seed + 10·k")
    fit.add_argument("--ratings-only", action="store_true", help="leave the request directions out of the fit")
    fit.add_argument("--free", default="", help=f"more perception keys to fit, comma-separated: {', '.join(SPACES)}")
    fit.add_argument("--starts", type=int, default=2, help="optimizer starts per participant (default 2)")
    fit.add_argument("--prior-sd", type=float, default=0.7, help="weak prior on log-weights/noise; 0 = plain ML")
    fit.add_argument("--method", choices=("integrated", "joint"), default="integrated", help="see docs/twin.md")
    args = parser.parse_args(argv)
    os.umask(0o077)  # twins are derived from participant data: 0600
    console = Console(highlight=False, log_path=False, width=None if Console().is_terminal else 140)
    err = Console(stderr=True, highlight=False, soft_wrap=True)
    try:
        return fit_command(args, console)
    except ExorunError as exc:
        err.print(f"[bold red]exorun-twin: {type(exc).__name__}:[/] {_one_line(str(exc))}")
    except OSError as exc:
        where = exc.filename or args.out
        err.print(f"[bold red]exorun-twin: cannot read or write {where}:[/] {exc.strerror or exc}.")
    return 2


def fit_command(args: argparse.Namespace, console: Console) -> int:
    options = _options(args)
    base_name, base_user = load_base(args.base)
    if not re.fullmatch(r"[A-Za-z0-9_]*", args.id_prefix):
        raise ConfigError(f"--id-prefix {args.id_prefix!r}: use letters, digits and _ only (it names a config file).")
    logs = load_logs(args.dirs)
    out: Path = args.out
    (out / "user").mkdir(parents=True, exist_ok=True)
    miss = interpreter_miss_rates(logs, base_user)
    twins: dict[str, Twin] = {}
    with progress_bar(console, console.is_terminal) as progress:
        bar = progress.add_task("fitting", total=len(logs))
        for pid, log in logs.items():
            progress.update(bar, description=f"fitting {pid}")
            twins[pid] = make_twin(log, base_user, twin_id(args.id_prefix, pid), options, miss.get("rates"))
            progress.advance(bar)
    for pid, twin in twins.items():
        path = out / "user" / f"{twin.profile['id']}.yaml"
        path.write_text(_yaml_header(twin, base_name, logs[pid]) + yaml.safe_dump(twin.profile, sort_keys=False))
        console.log(f"{pid}: {twin.fit.n_rated} interactions → {path}")
    check = None
    if not args.no_check:
        check = predictive_check(out, args.dirs, logs, twins, args.check_seed, args.check_reps, console)
    meta = {
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "inputs": [str(d) for d in args.dirs],
        "base": base_name,
        "options": {
            "free": list(options.free),
            "requests": options.requests,
            "starts": options.starts,
            "prior_sd": options.prior_sd,
            "method": options.method,
        },
        "interpreter_miss_rates": miss,
        "synthetic": True,
    }
    fit_json = {
        **meta,
        "participants": {pid: _twin_json(t) for pid, t in twins.items()},
        "predictive_check": check,
    }
    (out / "twin_fit.json").write_text(json.dumps(fit_json, indent=2))
    (out / "twin_report.md").write_text(render_report(meta, twins, logs, check))
    console.print(summary_table(twins))
    if check is not None:
        console.print(check_table(check))
        console.print(
            f"predictive check: {check['within']} of {check['compared']} statistics inside the original's 95 % CI"
        )
    console.print(f"report: {out / 'twin_report.md'} · use: exorun --config-dir {out} user=<twin id>", soft_wrap=True)
    return 0


def _options(args: argparse.Namespace) -> FitOptions:
    extra = tuple(k.strip() for k in args.free.split(",") if k.strip())
    unknown = [k for k in extra if k not in SPACES]
    if unknown:
        raise ConfigError(
            f"--free {','.join(unknown)}: not a perception key the twin can fit; choose from {', '.join(SPACES)}."
        )
    if not 1 <= args.starts <= 100:
        raise ConfigError(f"--starts {args.starts}: pass 1 to 100 optimizer starts.")
    if not 1 <= args.check_reps <= 20:
        raise ConfigError(f"--check-reps {args.check_reps}: pass 1 to 20 twin studies.")
    if not (math.isfinite(args.prior_sd) and 0 <= args.prior_sd <= 10):
        raise ConfigError(f"--prior-sd {args.prior_sd}: pass a number from 0 (plain maximum likelihood) to 10.")
    free = tuple(dict.fromkeys((*CORE_FREE, *extra)))
    return FitOptions(
        free=free, requests=not args.ratings_only, starts=args.starts, prior_sd=args.prior_sd, method=args.method
    )


def twin_id(prefix: str, participant: str) -> str:
    return prefix + ID.sub("_", participant)


def load_base(name: str) -> tuple[str, dict[str, Any]]:
    """A shipped simulated profile (`p1`) or a path to one: its fixed values fill the twin."""
    users = shipped_conf() / "user"
    choices = sorted(p.name.removesuffix(".yaml") for p in users.iterdir() if p.name.endswith(".yaml"))
    path: Any = Path(name) if name.endswith((".yaml", ".yml")) and Path(name).is_file() else users / f"{name}.yaml"
    if not path.is_file():
        raise ConfigError(
            f"unknown --base {name!r}: choose a simulated profile "
            f"({', '.join(c for c in choices if c != 'human')}) or a path to one."
        )
    try:
        user = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise ConfigError(f"--base {name}: {path} is not valid YAML ({' '.join(str(exc).split())[:120]}).") from None
    missing = [
        k
        for k in ("preferences", "perception", "speech", "body", "patience_iterations")
        if not isinstance(user, dict) or k not in user
    ]
    if missing:
        raise ConfigError(
            f"--base {name}: {path} is not a simulated participant's profile (it lacks {', '.join(missing)})."
        )
    return name, user


# -- the interpreter, seen through the grammar ------------------------------------------------------


def interpreter_miss_rates(logs: Mapping[str, ParticipantLog], base_user: Mapping[str, Any]) -> dict[str, Any]:
    """How often the sessions' interpreter reads a clear request of the simulator's grammar as
    naming no parameter, per parameter (measured on a corpus of the grammar's own utterances, in
    the sessions' lexicon split and the base profile's style). The records see the person through
    this interpreter and the twin speaks through it again: `exorun.sim.twin.estimate_speech` uses
    it so the twin is not vague twice. Offline interpreters only (rules, noisy_rules); otherwise none."""
    from omegaconf import OmegaConf

    from exorun.app.factory import build_interpreter
    from exorun.interpret.base import InterpreterInput
    from exorun.sim.intent import SpeechSettings
    from exorun.sim.speech import composed_corpus
    from exorun.types import Params

    configs = [s.config for log in logs.values() for s in log.sessions if s.config.get("model")]
    if not configs:
        return {"rates": None, "note": "no session config names its interpreter: p_vague is the raw share"}
    cfg = configs[0]
    kind = str((cfg.get("model") or {}).get("kind"))
    if kind not in OFFLINE_INTERPRETERS:
        return {"rates": None, "note": f"interpreter {kind!r} is not offline: p_vague is the raw share"}
    split = str((cfg.get("participant") or {}).get("speech_split", "heldout"))
    split = split if split in ("dev", "heldout") else "heldout"
    try:
        interpreter = build_interpreter(
            OmegaConf.create({k: cfg.get(k) for k in ("model", "bandit", "hardware", "seed")})
        )
        style = SpeechSettings.load(dict(base_user["speech"])).style()
    except Exception as exc:  # an old or partial config: go on without the correction
        return {
            "rates": None,
            "note": f"could not build the interpreter ({type(exc).__name__}): p_vague is the raw share",
        }
    missed: dict[str, list[bool]] = {"scale": [], "delay": [], "both": []}
    for i, said in enumerate(composed_corpus(split, MISS_CORPUS, seed=0, style=style)):
        if said.intent.parameter == "none":
            continue
        out = interpreter.interpret(InterpreterInput(said.text, 0.0, None, Params(15.0, 0.15), key=f"twin/{i}"))
        missed[said.intent.parameter].append(out.interpretation.parameters_to_change == "none")
    rates = {k: round(float(np.mean(v)), 4) for k, v in missed.items() if v}
    return {"rates": rates, "interpreter": kind, "split": split, "utterances": sum(len(v) for v in missed.values())}


# -- the posterior predictive check ------------------------------------------------------------------


@dataclass(frozen=True)
class Original:
    """The study the twins replay: its shape and its statistics with their CIs."""

    frameworks: list[str]
    laps: int
    order: str
    paired_seeds: bool
    overrides: list[str]
    summary: dict[str, Any]
    source: str


def original_study(dirs: Sequence[Path], logs: Mapping[str, ParticipantLog]) -> Original:
    """One study directory: its config, overrides and summary.json; otherwise the sessions'
    frameworks and laps, with the statistics recomputed from their records (`summarize`)."""
    studies = [d for d in dirs if (d / "study.json").is_file() and (d / "config.yaml").is_file()]
    if len(dirs) == 1 and studies:
        d = studies[0]
        cfg = yaml.safe_load((d / "config.yaml").read_text(encoding="utf-8")) or {}
        study = cfg.get("study") or {}
        meta, _, _ = inspect_json(d / "study.json")
        summary, _, problem = inspect_json(d / "summary.json") if (d / "summary.json").exists() else (None, None, "x")
        frameworks = [str(f) for f in study.get("frameworks") or []]
        laps = int((cfg.get("track") or {}).get("laps") or 1)
        if problem is None and summary and "frameworks" in summary:
            return Original(
                frameworks,
                laps,
                str(study.get("order", "declared")),
                bool(study.get("paired_seeds", True)),
                list((meta or {}).get("overrides", [])),
                summary,
                f"{d / 'summary.json'}",
            )
        overrides = list((meta or {}).get("overrides", []))
        order, paired = str(study.get("order", "declared")), bool(study.get("paired_seeds", True))
    else:
        frameworks, laps, overrides, order, paired = [], 1, [], "declared", True
    records = [r for log in logs.values() for r in log.records]
    if not frameworks:
        frameworks = list(dict.fromkeys(s.framework for log in logs.values() for s in log.sessions if s.framework))
        laps = max([s.laps or 1 for log in logs.values() for s in log.sessions] + [r.lap for r in records] + [1])
    summary = summarize(episode_rows(records), frameworks, laps, 2000, 0)
    return Original(frameworks, laps, order, paired, overrides, summary, "recomputed from the records")


def predictive_check(
    out: Path,
    dirs: Sequence[Path],
    logs: Mapping[str, ParticipantLog],
    twins: Mapping[str, Twin],
    seed: int,
    reps: int,
    console: Console,
) -> dict[str, Any]:
    """Run the twins through the original protocol (`reps` studies) and compare the statistics."""
    original = original_study(dirs, logs)
    if not original.frameworks:
        raise RecordError(
            "the predictive check found no framework in the sessions: pass --no-check, or the study directory."
        )
    root = out / CHECK_DIR
    if root.exists():
        if not (root / CHECK_MARKER).exists():
            raise ConfigError(f"{root} exists and is not exorun-twin's: move it aside or pass another --out.")
        shutil.rmtree(root)
    root.mkdir(parents=True)
    (root / CHECK_MARKER).write_text("the twins' predictive-check studies (exorun-twin); safe to delete\n")
    ids = [t.profile["id"] for t in twins.values()]
    summaries, commands = [], []
    with progress_bar(console, console.is_terminal) as progress:
        bar = progress.add_task("predictive check", total=reps)
        for k in range(reps):
            run_dir = root / f"rep_{k + 1}"
            cmd = check_command(out, original, ids, seed + CHECK_SEED_STEP * k, run_dir)
            commands.append(shlex.join(cmd[len(EXORUN) :]))
            console.log(f"predictive check {k + 1}/{reps}: twin study, seed {seed + CHECK_SEED_STEP * k} → {run_dir}")
            done = subprocess.run(cmd, capture_output=True, text=True, cwd=str(root), check=False)
            if done.returncode != 0 or not (run_dir / "summary.json").is_file():
                said = (done.stderr or done.stdout).strip().splitlines()
                tail = _one_line(said[-1])[:300] if said else ""
                raise RecordError(
                    f"the predictive check's twin study failed (exit {done.returncode}: {tail}); the twin profiles "
                    f"in {out / 'user'} were written — rerun with --no-check, or run "
                    f"`exorun {shlex.join(cmd[len(EXORUN) :])}` to see why."
                )
            summaries.append(json.loads((run_dir / "summary.json").read_text()))
            progress.advance(bar)
    return compare(original, summaries, commands)


def check_command(out: Path, original: Original, ids: Sequence[str], seed: int, run_dir: Path) -> list[str]:
    carried = [o for o in original.overrides if not _drop(o)]
    protocol = next((o.split("=", 1)[1] for o in original.overrides if _key(o) == "protocol"), "pilot")
    return [
        *EXORUN,
        "--config-dir",
        str(out.resolve()),
        f"protocol={protocol}",
        *carried,
        f"study.participants=[{','.join(ids)}]",
        f"study.frameworks=[{','.join(original.frameworks)}]",
        f"study.order={original.order}",
        f"study.paired_seeds={str(original.paired_seeds).lower()}",
        "study.name=twin_check",
        f"track.laps={original.laps}",
        "cohort=null",
        f"seed={seed}",
        "tracking=none",
        f"hydra.run.dir={run_dir.resolve()}",
    ]


def _key(override: str) -> str:
    return override.split("=", 1)[0].lstrip("+~")


def _drop(override: str) -> bool:
    key = _key(override)
    return any(key == k or key.startswith(k + ".") for k in NOT_CARRIED)


def compare(original: Original, twin_summaries: Sequence[Mapping[str, Any]], commands: Sequence[str]) -> dict[str, Any]:
    rows = []
    for fw in original.frameworks:
        for lap in range(1, original.laps + 1):
            key = f"lap_{lap}"
            orig = ((original.summary.get("frameworks") or {}).get(fw) or {}).get(key) or {}
            for metric in CHECK_METRICS:
                values = [
                    v
                    for s in twin_summaries
                    if (v := (((s.get("frameworks") or {}).get(fw) or {}).get(key) or {}).get(metric)) is not None
                ]
                ci = (orig.get("ci95") or {}).get(metric)
                value = float(np.mean(values)) if values else None
                within = None if ci is None or value is None else bool(ci[0] - 1e-9 <= value <= ci[1] + 1e-9)
                rows.append(
                    {
                        "framework": fw,
                        "lap": lap,
                        "metric": metric,
                        "original": orig.get(metric),
                        "original_ci95": ci,
                        "twin": value,
                        "twin_reps": values,
                        "within": within,
                    }
                )
    compared = [r for r in rows if r["within"] is not None]
    return {
        "original": original.source,
        "frameworks": original.frameworks,
        "laps": original.laps,
        "reps": len(twin_summaries),
        "commands": list(commands),
        "rows": rows,
        "compared": len(compared),
        "within": sum(r["within"] for r in compared),
    }


# -- output ------------------------------------------------------------------------------------------


def _twin_json(t: Twin) -> dict[str, Any]:
    return {
        "twin_id": t.profile["id"],
        "sessions": t.sessions,
        "fit": t.fit.to_dict(),
        "speech": {"values": t.speech.values, "estimated": t.speech.estimated, "counts": t.speech.counts},
        "body": t.body,
        "body_estimated": t.body_estimated,
        "patience_iterations": t.patience,
        "patience_estimated": t.patience_estimated,
    }


def _yaml_header(t: Twin, base: str, log: ParticipantLog) -> str:
    f = t.fit
    fixed = [k for k, e in f.perception.items() if not e.fitted]
    return (
        f"# Digital twin {t.profile['id']} — SYNTHETIC: fitted by exorun-twin to the logs of participant "
        f"{f.participant}\n# ({f.n_rated} rated interactions, {f.n_satisfied} tasks without an episode, "
        f"{f.n_unsatisfied} episode starts,\n"
        f"# {f.n_requests} request directions; {t.sessions} session(s)). Log-likelihood {f.loglik:.2f}.\n"
        f"# Fitted: preferences per task, {', '.join(k for k, e in f.perception.items() if e.fitted)}.\n"
        f"# Fixed at base profile {base}: {', '.join(fixed)}.\n"
        "# Intervals and the predictive check: twin_report.md beside user/.\n"
        "# Use: exorun --config-dir <this dir's parent> "
        f"user={t.profile['id']}\n"
    )


def _fmt(v: float | None, digits: int = 3) -> str:
    return "—" if v is None else f"{v:.{digits}g}" if abs(v) < 1e-3 and v != 0 else f"{v:.{digits}f}"


def render_report(
    meta: Mapping[str, Any],
    twins: Mapping[str, Twin],
    logs: Mapping[str, ParticipantLog],
    check: Mapping[str, Any] | None,
) -> str:
    lines = [
        "# Digital twins (exorun-twin)",
        "",
        "Fitted digital twins — **synthetic** participants fitted to logs, not measured people. Model: the",
        "simulated participant's rating model (*User Intent-Driven and Context-Aware Personalization for",
        "Assistive Exoskeletons*, ch. 5–6: JNDs, asymmetric dislike, contrast, noise, lapses, fatigue);",
        "see docs/twin.md.",
        "",
        f"- inputs: {', '.join(meta['inputs'])}",
        f"- base profile (fixed values): `{meta['base']}`",
        f"- fitted perception keys: {', '.join(meta['options']['free'])}; request directions used: "
        f"{'yes' if meta['options']['requests'] else 'no'}; prior SD (log scale): {meta['options']['prior_sd']}",
        f"- method: {meta['options']['method']} — "
        + (
            "the shared parameters by maximum likelihood with each task's preference integrated over the "
            "envelope; each preference the mode of its grid posterior, its 95 % interval the posterior's "
            "equal-tailed one widened by the base day-to-day drift / √sessions"
            if meta["options"]["method"] == "integrated"
            else "every parameter maximised together, a day shift per session as a random effect"
        ),
        "- intervals of the shared parameters: 95 %, the wider of the Laplace (numerical Hessian) and the "
        "likelihood-ratio interval",
        f"- created: {meta['created']}",
        "",
    ]
    miss = meta.get("interpreter_miss_rates") or {}
    if miss.get("rates"):
        rates = ", ".join(f"{k} {v:.0%}" for k, v in miss["rates"].items())
        lines += [
            f"Interpreter misses on the grammar ({miss['interpreter']}, {miss['split']} split, {miss['utterances']} "
            f"utterances): {rates} — p_vague and the mention ratio are corrected for them.",
            "",
        ]
    elif miss.get("note"):
        lines += [f"Interpreter misses: {miss['note']}.", ""]
    for pid, t in twins.items():
        f = t.fit
        lines += [
            f"## {pid} → `{t.profile['id']}`",
            "",
            f"{t.sessions} session(s): **{f.n_rated} rated interactions**, {f.n_satisfied} tasks without an episode "
            f"(censored: rating ≥ 5), {f.n_unsatisfied} episode starts (rating < 5), "
            f"{f.n_requests} request directions. "
            f"Log-likelihood {f.loglik:.2f} (ratings alone {f.loglik_ratings:.2f}); "
            f"optimum reached from ≥ 2 of {f.starts} starts: {'yes' if f.converged else 'no'}; "
            f"Hessian positive definite: {'yes' if f.hessian_ok else 'no'}.",
            "",
            "| parameter | estimate | 95 % interval | |",
            "|---|---:|---:|---|",
        ]
        for task, p in f.preferences.items():
            for key, e in p.items():
                lines.append(_param_row(f"{task}.{key}", e))
        for key, e in f.perception.items():
            if e.fitted:
                lines.append(_param_row(key, e))
        if f.n_requests:
            for key, e in f.reliability.items():
                lines.append(_param_row(f"request reliability ({key})", e))
        fixed = [f"`{k}` {e.value:g}" for k, e in f.perception.items() if not e.fitted]
        lines += ["", f"Fixed at the base profile: {', '.join(fixed)}.", ""]
        if t.speech.estimated:
            lines += ["| speech | value | how |", "|---|---:|---|"]
            lines += [f"| `{k}` | {t.speech.values[k]:.3f} | {how} |" for k, how in t.speech.estimated.items()]
            lines.append("")
        copied = [k for k in t.speech.values if k not in t.speech.estimated]
        lines += [f"Speech copied from the base: {', '.join(copied)}.", ""]
        body = t.body
        lean = ", ".join(f"{k} {v:+.1f}°" for k, v in (body.get("task_lean_deg") or {}).items())
        lines += [
            f"Body: resting tilt {body.get('resting_tilt_deg', 0):+.2f}° "
            f"({t.body_estimated.get('resting_tilt_deg', 'base')}); task lean {lean} (mean relative pelvis pitch "
            f"per task where episodes were recorded, else base). Patience: {t.patience} iterations "
            f"({t.patience_estimated or 'base'}).",
            "",
        ]
    if check is None:
        lines += ["## Posterior predictive check", "", "Skipped (`--no-check`).", ""]
        return "\n".join(lines)
    lines += [
        "## Posterior predictive check",
        "",
        f"The twins ran the original protocol ({', '.join(check['frameworks'])} × {check['laps']} lap(s)) as "
        f"{check['reps']} study/studies of their own (plug-in: the fitted values, not draws). Each twin value is "
        f"compared with the original's participant-bootstrap 95 % CI ({check['original']}).",
        "",
        "| framework | lap | statistic | original | original 95 % CI | twin | inside |",
        "|---|---:|---|---:|---:|---:|:---:|",
    ]
    for r in check["rows"]:
        ci = "—" if r["original_ci95"] is None else f"[{r['original_ci95'][0]:.2f}, {r['original_ci95'][1]:.2f}]"
        inside = {True: "yes", False: "**no**", None: "n/a"}[r["within"]]
        lines.append(
            f"| {r['framework'].upper()} | {r['lap']} | {r['metric']} | {_fmt(r['original'], 2)} | {ci} | "
            f"{_fmt(r['twin'], 2)} | {inside} |"
        )
    lines += [
        "",
        f"**{check['within']} of {check['compared']}** statistics lie inside the original's 95 % CI. That CI "
        "resamples participants only (three people: ten distinct resamples), not the randomness of the episodes "
        "themselves, so even a fresh study of the very same simulated people lands inside it only about half the "
        "time on the pilot (docs/twin.md): read a **no** as a place to look, not as a rejection; `--check-reps` "
        "averages the twin's side over more studies.",
        "",
        "Commands: " + "; ".join(f"`exorun {c}`" for c in check["commands"]),
        "",
    ]
    return "\n".join(lines)


def _param_row(name: str, e: Any) -> str:
    note = "at a bound" if e.at_bound else ""
    return f"| `{name}` | {_fmt(e.value)} | [{_fmt(e.lo)}, {_fmt(e.hi)}] | {note} |"


def summary_table(twins: Mapping[str, Twin]) -> Table:
    table = Table(title="digital twins (synthetic)", title_justify="left")
    for col in ("participant", "twin", "interactions", "loglik", "scale w", "delay w", "noise"):
        table.add_column(col, justify="right")
    for pid, t in twins.items():
        p = t.fit.perception
        table.add_row(
            pid,
            t.profile["id"],
            str(t.fit.n_rated),
            f"{t.fit.loglik:.1f}",
            _interval(p["scale_weight_per_pct"]),
            _interval(p["delay_weight_per_s"]),
            _interval(p["noise_sd"]),
        )
    return table


def _interval(e: Any) -> str:
    return f"{e.value:.3g} [{e.lo:.3g}, {e.hi:.3g}]" if e.fitted else f"{e.value:.3g} (fixed)"


def check_table(check: Mapping[str, Any]) -> Table:
    table = Table(title="posterior predictive check", title_justify="left")
    for col in ("fw", "lap", "statistic", "original", "95 % CI", "twin", "inside"):
        table.add_column(col, justify="right")
    for r in check["rows"]:
        ci = "—" if r["original_ci95"] is None else f"[{r['original_ci95'][0]:.2f}, {r['original_ci95'][1]:.2f}]"
        table.add_row(
            r["framework"].upper(),
            str(r["lap"]),
            r["metric"],
            _fmt(r["original"], 2),
            ci,
            _fmt(r["twin"], 2),
            {True: "yes", False: "no", None: "n/a"}[r["within"]],
        )
    return table


def _one_line(text: str) -> str:
    return " ".join(text.split())


if __name__ == "__main__":
    sys.exit(main())
