"""The effect of asking back (issue 14, item 2): the same simulated cohort, with clarification
on and off, and what it does to the iterations an episode needs.

Both arms run exactly the same sessions: the cohort drawn by the study runner's population model
(`exorun protocol=pilot cohort=N`'s participants, `exorun.app.study.plan_sessions`), the same
frameworks and the same seeds. The simulated person's words and ratings are drawn per protocol
position, so the arms differ only where a question was asked (common random numbers). Sessions
run in-process with tracking off, each in its own directory under `--out`.

`model=rules` (the default interpreter) never sets `clarify` and reports full confidence, so with
it the two arms are identical by construction; the effect needs an interpreter that says when it
is unsure (`--model nlp`). With typed text (`asr=text`, the default) there are no ASR measures,
so only the interpreter's doubt triggers a question; pass `--override asr=whisper
--override participant.voice=espeak` for the ASR triggers too (much slower).

No threshold here or in `session.clarify` was set by looking at these outcomes: the ASR
thresholds are Whisper's own defaults for a doubtful decode and `min_confidence` is model=nlp's
own 0.4. Tune anything on `--seed 11000`; seed 0 is the evaluation seed, never tuned on.

    python3 bench/clarify_effect.py                          # rules: both arms the same
    python3 bench/clarify_effect.py --model nlp --cohort 30  # the effect
    python3 bench/clarify_effect.py --model nlp --frameworks f1,f2,f3 --cohort 12
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import exorun.app.cli  # noqa: F401  (registers the resolvers the config uses)
from exorun.app.config import SOURCE_CONF
from exorun.app.factory import build_components, session_spec
from exorun.app.study import plan_sessions, session_config
from exorun.errors import ExorunError
from exorun.metrics.episodes import SATISFIED
from exorun.records.interaction import Interaction
from exorun.session.session import Session

ARMS = ("off", "on")


@dataclass(frozen=True)
class ArmResult:
    arm: str
    iterations: int  # records: each a walked and rated setting
    clarified: int  # records with at least one question asked
    questions: int
    resolved: int  # clarified records the policy then stepped on
    episodes: int
    satisfied: int
    iterations_to_satisfaction: float | None  # mean over the satisfied episodes
    terminal_likert: float | None
    mean_iterations: float | None


def run_arm(arm: str, base: Sequence[str], frameworks: Sequence[str], seed: int, cohort: int, out: Path) -> list:
    """Every planned session of the cohort under `session.clarify.enabled` = (arm == "on")."""
    from hydra import compose, initialize_config_dir

    overrides = [*base, "tracking=none", f"session.clarify.enabled={'true' if arm == 'on' else 'false'}"]
    with initialize_config_dir(config_dir=str(SOURCE_CONF), version_base="1.3"):
        study_cfg = compose("config", overrides=[*overrides, "protocol=pilot", f"seed={seed}", f"cohort={cohort}"])
        study_cfg.study.frameworks = list(frameworks)
        plan = plan_sessions(study_cfg.study, seed, cohort)
        arm_dir = out / arm
        records: list[Interaction] = []
        for planned in plan:
            cfg = session_config(overrides, planned, study_cfg, arm_dir)  # validated there
            run_dir = arm_dir / "sessions" / f"{planned.index:03d}_{planned.participant}_{planned.framework}"
            parts = build_components(cfg, run_dir, arm_dir)
            records += Session(session_spec(cfg), parts, run_dir).run().records
    return records


def summarise(arm: str, records: Sequence[Interaction]) -> ArmResult:
    clarified = [r for r in records if r.clarifications]
    episodes: dict[tuple, list[Interaction]] = {}
    for r in records:
        episodes.setdefault((r.session_id, r.lap, r.task_index, r.episode), []).append(r)
    last = [max(recs, key=lambda r: r.iteration) for recs in episodes.values()]
    satisfied = [e for e in last if e.likert >= SATISFIED]
    return ArmResult(
        arm=arm,
        iterations=len(records),
        clarified=len(clarified),
        questions=sum(len(r.clarifications or ()) for r in records),
        resolved=sum(1 for r in clarified if r.decision.get("clarify") != "unresolved"),
        episodes=len(last),
        satisfied=len(satisfied),
        iterations_to_satisfaction=_mean([e.iteration for e in satisfied]),
        terminal_likert=_mean([e.likert for e in last]),
        mean_iterations=_mean([e.iteration for e in last]),
    )


def last_of_episodes(records: Sequence[Interaction]) -> dict[str, list[Interaction]]:
    """Each participant's episodes, as their last record (where the episode ended)."""
    episodes: dict[tuple, Interaction] = {}
    for r in records:
        key = (r.participant, r.session_id, r.lap, r.task_index, r.episode)
        if key not in episodes or r.iteration > episodes[key].iteration:
            episodes[key] = r
    out: dict[str, list[Interaction]] = {}
    for (participant, *_), r in sorted(episodes.items(), key=lambda kv: kv[0]):
        out.setdefault(participant, []).append(r)
    return out


# Per-participant statistics of their episodes (last records), compared on − off.
PAIRED: tuple[tuple[str, Any], ...] = (
    ("iterations per episode", lambda eps: _mean([e.iteration for e in eps])),
    ("satisfied rate", lambda eps: _mean([1.0 if e.likert >= SATISFIED else 0.0 for e in eps])),
    ("terminal rating (Likert)", lambda eps: _mean([e.likert for e in eps])),
)


def paired(off: Sequence[Interaction], on: Sequence[Interaction]) -> list[dict[str, Any]]:
    """on − off per statistic, participants as the unit: a participant-bootstrap 95 % CI and the
    exact sign-flip test of the per-participant differences (the same participants in both arms)."""
    from exorun.metrics.stats import paired_difference_ci, paired_sign_flip_test

    a, b = last_of_episodes(off), last_of_episodes(on)
    people = sorted(set(a) & set(b))
    pairs = [(a[p], b[p]) for p in people]
    rows = []
    for name, statistic in PAIRED:
        estimate, lo, hi = paired_difference_ci(pairs, statistic)
        diffs = [
            sb - sa for sa, sb in ((statistic(x), statistic(y)) for x, y in pairs) if sa is not None and sb is not None
        ]
        test = paired_sign_flip_test(diffs)
        rows.append(
            {
                "statistic": name,
                "participants": len(people),
                "difference": estimate,
                "ci95": [lo, hi],
                "p_value": test.p_value,
                "effect_size_dz": test.effect_size_dz,
            }
        )
    return rows


def paired_table(rows: Sequence[dict[str, Any]]) -> str:
    lines = [f"paired by participant (n = {rows[0]['participants'] if rows else 0}), on − off:"]
    for r in rows:
        lo, hi = r["ci95"]
        ci = "" if lo is None else f" [{lo:+.3f}, {hi:+.3f}]"
        dz = "—" if r["effect_size_dz"] is None else f"{r['effect_size_dz']:+.2f}"
        p = "—" if r["p_value"] is None else f"{r['p_value']:.3f}"
        lines.append(f"  {r['statistic']:<26} {_fmt(r['difference'], '{:+.3f}')}{ci}  p = {p}  d_z = {dz}")
    return "\n".join(lines)


def _mean(values: Sequence[float]) -> float | None:
    return sum(values) / len(values) if values else None


def _fmt(value: float | None, spec: str = "{:.2f}") -> str:
    return "—" if value is None else spec.format(value)


def table(results: Sequence[ArmResult]) -> str:
    rows = [
        ("clarification rate per iteration", lambda a: _fmt(_ratio(a.clarified, a.iterations), "{:.1%}")),
        ("questions asked", lambda a: str(a.questions)),
        ("resolved share", lambda a: _fmt(_ratio(a.resolved, a.clarified), "{:.1%}")),
        ("iterations (walked and rated)", lambda a: str(a.iterations)),
        ("episodes", lambda a: str(a.episodes)),
        ("iterations to satisfaction", lambda a: _fmt(a.iterations_to_satisfaction)),
        ("satisfied rate", lambda a: _fmt(_ratio(a.satisfied, a.episodes), "{:.1%}")),
        ("terminal rating (mean Likert)", lambda a: _fmt(a.terminal_likert)),
        ("iterations per episode", lambda a: _fmt(a.mean_iterations)),
    ]
    width = max(len(name) for name, _ in rows)
    lines = [f"{'clarification':<{width}}  " + "  ".join(f"{a.arm:>8}" for a in results)]
    lines += [f"{name:<{width}}  " + "  ".join(f"{cell(a):>8}" for a in results) for name, cell in rows]
    return "\n".join(lines)


def _ratio(part: int, whole: int) -> float | None:
    return part / whole if whole else None


def figure(results: Sequence[ArmResult], path: Path, title: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")  # files only, no display
    import matplotlib.pyplot as plt

    panels = [
        ("iterations to satisfaction", [a.iterations_to_satisfaction for a in results]),
        ("satisfied rate %", [100 * (_ratio(a.satisfied, a.episodes) or 0.0) for a in results]),
        ("terminal rating (Likert)", [a.terminal_likert for a in results]),
        ("clarified iterations %", [100 * (_ratio(a.clarified, a.iterations) or 0.0) for a in results]),
    ]
    fig, axes = plt.subplots(1, len(panels), figsize=(13, 3.4))
    for ax, (label, values) in zip(axes, panels, strict=True):
        ax.bar([f"asking {a.arm}" for a in results], [0.0 if v is None else v for v in values], color=["0.6", "C0"])
        ax.set_title(label)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="rules", help="the interpreter (conf/model/<name>.yaml): rules, nlp, ...")
    ap.add_argument("--cohort", type=int, default=30, help="simulated participants drawn (>= 2)")
    ap.add_argument("--seed", type=int, default=0, help="0: the evaluation seed; tune on 11000")
    ap.add_argument("--frameworks", default="f3", help="comma-separated, e.g. f1,f2,f3")
    ap.add_argument("--laps", type=int, default=2)
    ap.add_argument("--override", action="append", default=[], help="another config override (repeatable)")
    ap.add_argument("--out", type=Path, default=None, help="where the sessions, table and figure go")
    args = ap.parse_args(argv)
    if not (conf := SOURCE_CONF / "model" / f"{args.model}.yaml").exists():
        print(f"no interpreter config {conf.relative_to(SOURCE_CONF.parent)}: pass --model rules or another")
        return 2
    frameworks = [f.strip() for f in args.frameworks.split(",") if f.strip()]
    base = [f"model={args.model}", f"track.laps={args.laps}", *args.override]
    out = args.out or Path(tempfile.mkdtemp(prefix="clarify_effect_"))
    for arm in ARMS:  # a rerun into the same folder starts afresh, never resumes an old arm
        shutil.rmtree(out / arm, ignore_errors=True)
    try:
        records = {arm: run_arm(arm, base, frameworks, args.seed, args.cohort, out) for arm in ARMS}
    except ExorunError as exc:
        print(f"clarify_effect: {exc}")
        return 2
    results = [summarise(arm, records[arm]) for arm in ARMS]
    comparison = paired(records["off"], records["on"])
    title = f"model={args.model} · {','.join(frameworks)} · cohort {args.cohort} · seed {args.seed} · simulated"
    print(title)
    print(table(results))
    print(paired_table(comparison))
    summary = {"arms": _jsonable(results), "paired": comparison}
    (out / "clarify_effect.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(f"figure: {figure(results, out / 'clarify_effect.png', title)}")
    return 0


def _jsonable(results: Sequence[ArmResult]) -> list[dict[str, Any]]:
    return [dict(r.__dict__) for r in results]


if __name__ == "__main__":
    raise SystemExit(main())
