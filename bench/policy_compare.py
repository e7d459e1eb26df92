"""Compare personalisation policies on simulated cohorts: what each costs the person per lap.

Runs `exorun protocol=pilot` once per seed (a cohort of simulated participants, every framework
on the same people with paired seeds) — or reads studies already run — and prints, per
framework and lap, with 95 % bootstrap intervals over (seed, participant) units:
episodes started, iterations per task, iterations to satisfaction per task and per episode
(an unsatisfied episode counted at 6, F3's cap), one-shot rates (per episode, the thesis's, and
per task: no episode needed or the first change satisfied), terminal Likert and regret; then
each framework's paired change against a reference (F3) and, for F4, its targets. Figures:
effort per lap, regret over interactions, and the settled settings' distance from each
simulated person's hidden preference.

Everything is SYNTHETIC (simulated participants). Evaluation seeds are 0–999 only; tuning uses
other seeds (`scripts/tune_f4.py`, seed 12000), so nothing evaluated here was tuned on.

    python3 bench/policy_compare.py --out /tmp/policies --seeds 0 1 2 --cohort 30 --laps 3
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from collections import defaultdict
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from exorun.metrics.effort import UNSATISFIED_COST, capped_iterations, lap_effort
from exorun.metrics.episodes import SATISFIED, Episode
from exorun.records.jsonl import read_jsonl
from exorun.records.validate import read_interactions

FRAMEWORKS = ("f1", "f2", "f2_loop", "f3", "random_mask", "f4", "f4_static")


@dataclass(frozen=True)
class Unit:
    """One simulated person in one seed's study, under one framework."""

    seed: int
    participant: str
    framework: str
    laps: dict[int, dict[str, Any]]  # lap → lap_effort + terminal Likert and regret lists
    regret_by_interaction: list[float]
    distance_by_task: list[tuple[float, float]]  # |setting a task ended with − hidden| (scale %, delay s)


def run_study(out: Path, seed: int, cohort: int, laps: int, frameworks: list[str], extra: list[str]) -> Path:
    study = out / f"seed-{seed}"
    if (study / "summary.json").exists():
        return study
    cmd = [
        "exorun", "protocol=policies", f"cohort={cohort}", f"seed={seed}", f"study.frameworks=[{','.join(frameworks)}]",
        f"track.laps={laps}", "tracking=none", "ui.progress=false", "study.bootstrap_resamples=100",
        f"hydra.run.dir={study}", *extra,
    ]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"study failed ({' '.join(cmd)}):\n{proc.stderr[-3000:]}")
    return study


def read_units(study: Path, seed: int) -> list[Unit]:
    regret = {o["record_id"]: float(o["regret"]) for o in read_jsonl(study / "oracle.jsonl")}
    units = []
    for session in sorted((study / "sessions").iterdir()):
        cfg = yaml.safe_load((session / "config.yaml").read_text())
        tasks = len(cfg["track"]["tasks"])
        records = read_interactions(session / "interactions.jsonl")
        hidden = cfg["user"]["preferences"]  # simulation only: scored after the fact
        episodes: dict[tuple[int, int, int], list] = defaultdict(list)
        for r in records:
            episodes[(r.lap, r.task_index, r.episode)].append(r)
        laps: dict[int, dict[str, Any]] = {}
        distance = []
        for lap in range(1, int(cfg["track"]["laps"]) + 1):
            eps = [sorted(v, key=lambda r: r.iteration) for k, v in sorted(episodes.items()) if k[0] == lap]
            effort = lap_effort([Episode(lap, e[0].task, tuple(r.likert for r in e)) for e in eps], tasks)
            effort["terminal_likert"] = [e[-1].likert for e in eps]
            effort["regret"] = [regret[e[-1].record_id] for e in eps if e[-1].record_id in regret]
            laps[lap] = effort
        for line in read_jsonl(session / "progress.jsonl"):  # the setting each task ended with
            pref, ended = hidden[line["task"]], line["params"]
            distance.append((abs(ended["scale_pct"] - pref["scale_pct"]), abs(ended["delay_s"] - pref["delay_s"])))
        units.append(
            Unit(
                seed,
                cfg["user"]["id"],
                cfg["framework"]["name"],
                laps,
                [regret[r.record_id] for r in records if r.record_id in regret],
                distance,
            )
        )
    return units


# -- statistics over units ---------------------------------------------------------------------------

STATS = (
    ("episodes_started", "episodes/lap", lambda lap: lap["episodes_started"], "{:.2f}"),
    ("iterations_per_task", "iters/task", lambda lap: lap["iterations"] / lap["tasks"], "{:.2f}"),
    ("capped_per_task", "iters→sat/task", lambda lap: lap["capped_iterations"] / lap["tasks"], "{:.2f}"),
    ("task_one_shot", "task 1-shot", lambda lap: lap["task_one_shot_rate"], "{:.0%}"),
)
POOLED = (  # pooled over episodes, not per unit
    ("capped_per_episode", "iters→sat/ep", lambda laps: [c for lap in laps for c in lap["capped"]], "{:.2f}"),
    ("episode_one_shot", "ep 1-shot", lambda laps: [c for lap in laps for c in lap["first_ok"]], "{:.0%}"),
    ("terminal_likert", "end Likert", lambda laps: [c for lap in laps for c in lap["terminal_likert"]], "{:.2f}"),
    ("regret", "regret", lambda laps: [c for lap in laps for c in lap["regret"]], "{:.2f}"),
)


def _unit_laps(units: list[Unit], lap: int | None) -> list[list[dict[str, Any]]]:
    return [[v for k, v in u.laps.items() if lap is None or k == lap] for u in units]


def bootstrap(per_unit: list[list[float]], pooled: bool, resamples: int, seed: int) -> tuple[float, float, float]:
    """Mean (pooled over items, or of unit means) with a unit-resampling 95 % CI."""
    rng = np.random.default_rng(seed)
    n = len(per_unit)

    def stat(idx: np.ndarray) -> float:
        if pooled:
            items = [x for i in idx for x in per_unit[i]]
            return float(np.mean(items)) if items else float("nan")
        return float(np.mean([np.mean(per_unit[i]) for i in idx if per_unit[i]]))

    est = stat(np.arange(n))
    boots = [stat(rng.integers(0, n, n)) for _ in range(resamples)]
    lo, hi = np.nanpercentile(boots, [2.5, 97.5])
    return est, float(lo), float(hi)


def table(by_fw: dict[str, list[Unit]], laps: int, resamples: int) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for fw, units in by_fw.items():
        out[fw] = {}
        for lap in [*range(1, laps + 1), None]:
            row = {}
            unit_laps = _unit_laps(units, lap)
            for key, _, get, _ in STATS:
                row[key] = bootstrap([[get(x) for x in ul] for ul in unit_laps], False, resamples, 0)
            for key, _, get, _ in POOLED:
                values = [get(ul) for ul in unit_laps]
                row[key] = bootstrap(values, True, resamples, 0) if any(values) else (None, None, None)
            out[fw]["all" if lap is None else f"lap_{lap}"] = row
    return out


def paired_change(
    by_fw: dict[str, list[Unit]], fw: str, ref: str, key: str, lap: int | None, resamples: int
) -> tuple[float, float, float]:
    """(fw − ref) / ref over the same (seed, participant) units, with a paired bootstrap CI: for a
    per-unit statistic the mean of unit means, for a pooled one the mean over the units' items."""
    a = {(u.seed, u.participant): u for u in by_fw[ref]}
    b = {(u.seed, u.participant): u for u in by_fw[fw]}
    keys = sorted(set(a) & set(b))
    per_unit = dict((k, g) for k, _, g, _ in STATS)
    pooled = dict((k, g) for k, _, g, _ in POOLED)

    def items(unit: Unit) -> list[float]:
        laps = [v for k, v in unit.laps.items() if lap is None or k == lap]
        if key in per_unit:
            return [float(np.mean([per_unit[key](v) for v in laps]))]
        return [float(x) for x in pooled[key](laps)]

    ia = [items(a[k]) for k in keys]
    ib = [items(b[k]) for k in keys]

    def change(idx: np.ndarray) -> float:
        xa = [x for i in idx for x in ia[i]]
        xb = [x for i in idx for x in ib[i]]
        return (np.mean(xb) - np.mean(xa)) / np.mean(xa) if xa and xb else float("nan")

    rng = np.random.default_rng(0)
    boots = [change(rng.integers(0, len(keys), len(keys))) for _ in range(resamples)]
    lo, hi = np.nanpercentile(boots, [2.5, 97.5])
    return float(change(np.arange(len(keys)))), float(lo), float(hi)


def _fmt(fmt: str, v: tuple) -> str:
    est, lo, hi = v
    if est is None or not np.isfinite(est):
        return "—"
    return f"{fmt.format(est)} [{fmt.format(lo)}, {fmt.format(hi)}]"


def print_table(result: dict[str, Any], laps: int) -> None:
    cols = [*STATS, *POOLED]
    print(f"{'fw':>11} {'lap':>4} " + " ".join(f"{c[1]:>22}" for c in cols))
    for fw, per_lap in result.items():
        for lap in [*range(1, laps + 1), None]:
            row = per_lap["all" if lap is None else f"lap_{lap}"]
            cells = " ".join(f"{_fmt(c[3], row[c[0]]):>22}" for c in cols)
            print(f"{fw:>11} {('all' if lap is None else lap):>4} {cells}")


# -- figures -----------------------------------------------------------------------------------------


def figures(by_fw: dict[str, list[Unit]], result: dict[str, Any], laps: int, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    paths = []
    fws = list(by_fw)
    colors = {fw: plt.cm.tab10(i % 10) for i, fw in enumerate(fws)}
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), sharex=True)
    for ax, (key, label) in zip(
        axes, (("episodes_started", "episodes started per lap (of 5 tasks)"),
               ("capped_per_task", "iterations to satisfaction per task"),
               ("task_one_shot", "tasks satisfied without a second try")), strict=True,
    ):  # fmt: skip
        for i, fw in enumerate(fws):
            xs = np.arange(1, laps + 1) + (i - len(fws) / 2) * 0.1
            est = [result[fw][f"lap_{lap}"][key] for lap in range(1, laps + 1)]
            ax.errorbar(
                xs, [e[0] for e in est], yerr=[[e[0] - e[1] for e in est], [e[2] - e[0] for e in est]],
                marker="o", capsize=3, color=colors[fw], label=fw,
            )  # fmt: skip
        ax.set_title(label, fontsize=10)
        ax.set_xlabel("lap")
        ax.set_xticks(range(1, laps + 1))
        ax.grid(alpha=0.3)
    axes[2].set_ylim(0, 1.02)
    axes[0].set_ylim(bottom=0)
    axes[1].set_ylim(bottom=0)
    axes[0].legend(fontsize=8, ncol=2)
    fig.suptitle("Effort per lap, mean and 95 % CI over (seed, participant) — synthetic participants", fontsize=10)
    fig.tight_layout()
    paths += save_figure(fig, out / "effort_per_lap")

    fig, ax = plt.subplots(figsize=(7, 4.2))
    for fw in fws:
        xs, ys = mean_curve([u.regret_by_interaction for u in by_fw[fw]], np.mean)
        ax.plot(xs, ys, color=colors[fw], label=fw)
    ax.set_xlabel("interaction (rated change) within the session")
    ax.set_ylabel("regret, Likert points (simulator)")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Regret over interactions (mean over people who got that far) — synthetic", fontsize=10)
    fig.tight_layout()
    paths += save_figure(fig, out / "regret_over_interactions")

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    for fw in [f for f in fws if f in ("f3", "f4", "f2_loop")]:
        for k, ax in enumerate(axes):
            series = [[d[k] for d in u.distance_by_task] for u in by_fw[fw]]
            for s in series[:30]:
                ax.plot(range(1, len(s) + 1), s, color=colors[fw], alpha=0.08, lw=0.8)
            xs, ys = mean_curve(series, np.median)
            ax.plot(xs, ys, color=colors[fw], lw=2.2, label=f"{fw} (median)")
    axes[0].set_ylabel("|settled scale − hidden preference|, %")
    axes[1].set_ylabel("|settled delay − hidden preference|, s")
    for ax in axes:
        ax.set_xlabel("task walked (in session order; 5 per lap)")
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(
        "The setting each task ended with against the simulated person's hidden preference (thin: one person)",
        fontsize=10,
    )
    fig.tight_layout()
    paths += save_figure(fig, out / "convergence")
    plt.close("all")
    return paths


def mean_curve(series: list[list[float]], stat: Any) -> tuple[list[int], list[float]]:
    """`stat` at each position over the series that got that far, where at least a quarter (and 3) did."""
    n = max(len(x) for x in series)
    xs = [i for i in range(n) if sum(len(x) > i for x in series) >= max(3, len(series) // 4)]
    return [i + 1 for i in xs], [float(stat([x[i] for x in series if len(x) > i])) for i in xs]


def save_figure(fig: Any, stem: Path) -> list[Path]:
    """A figure as 150 dpi PNG and as SVG (vector), beside each other."""
    stem.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(stem.with_suffix(".png"), dpi=150)
    fig.savefig(stem.with_suffix(".svg"))
    return [stem.with_suffix(".png"), stem.with_suffix(".svg")]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--cohort", type=int, default=30)
    ap.add_argument("--laps", type=int, default=3)
    ap.add_argument("--frameworks", nargs="+", default=list(FRAMEWORKS))
    ap.add_argument("--reference", default="f3")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--resamples", type=int, default=1000)
    ap.add_argument("--tuning", action="store_true", help="allow seeds ≥ 1000 (tuning cohorts only)")
    ap.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="an exorun override for every study (repeatable), e.g. --set model=nlp",
    )
    args = ap.parse_args()
    if not args.tuning and any(s >= 1000 for s in args.seeds):
        raise SystemExit("evaluation seeds are 0–999; pass --tuning to run a tuning cohort")
    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        studies = list(
            pool.map(
                lambda s: run_study(args.out, s, args.cohort, args.laps, args.frameworks, args.overrides), args.seeds
            )
        )
    by_fw: dict[str, list[Unit]] = defaultdict(list)
    for seed, study in zip(args.seeds, studies, strict=True):
        for u in read_units(study, seed):
            for lap in u.laps.values():
                lap["capped"] = []
                lap["first_ok"] = []
            by_fw[u.framework].append(u)
    # per-episode lists for the pooled statistics
    for seed, study in zip(args.seeds, studies, strict=True):
        _pooled_lists(study, seed, by_fw)
    by_fw = {fw: by_fw[fw] for fw in args.frameworks if fw in by_fw}
    result = table(by_fw, args.laps, args.resamples)
    n_units = len(next(iter(by_fw.values())))
    print(
        f"policies on {args.cohort} simulated participants × seeds {args.seeds} ({n_units} units per framework), "
        f"{args.laps} laps × 5 tasks; SYNTHETIC. Unsatisfied episodes count {UNSATISFIED_COST} iterations."
    )
    print_table(result, args.laps)
    changes: dict[str, Any] = {}
    if args.reference in by_fw:
        print(f"\npaired change against {args.reference} (same seeds and participants), 95 % CI")
        for fw in by_fw:
            if fw == args.reference:
                continue
            changes[fw] = {}
            for key in ("capped_per_task", "episodes_started", "iterations_per_task", "capped_per_episode"):
                for lap in [*range(1, args.laps + 1), None]:
                    changes[fw][f"{key}/{'all' if lap is None else f'lap_{lap}'}"] = paired_change(
                        by_fw, fw, args.reference, key, lap, args.resamples
                    )
            cells = "  ".join(
                f"{k}: {_fmt('{:+.0%}', v)}" for k, v in changes[fw].items() if k.startswith("capped_per_task")
            )
            print(f"{fw:>11}  {cells}")
    if "f4" in by_fw and args.reference in by_fw:
        targets(result, changes, args.laps, args.reference)
    (args.out / "policy_compare.json").write_text(
        json.dumps(
            {"seeds": args.seeds, "cohort": args.cohort, "laps": args.laps, "table": result, "changes": changes},
            indent=1,
            default=float,
        )
    )
    paths = figures(by_fw, result, args.laps, args.out / "figures")
    print("\nfigures: " + ", ".join(str(p) for p in paths if p.suffix == ".png"))


def _pooled_lists(study: Path, seed: int, by_fw: dict[str, list[Unit]]) -> None:
    index = {(u.seed, u.participant, u.framework): u for units in by_fw.values() for u in units}
    for session in sorted((study / "sessions").iterdir()):
        cfg = yaml.safe_load((session / "config.yaml").read_text())
        unit = index[(seed, cfg["user"]["id"], cfg["framework"]["name"])]
        grouped: dict[tuple[int, int, int], list] = defaultdict(list)
        for r in read_interactions(session / "interactions.jsonl"):
            grouped[(r.lap, r.task_index, r.episode)].append(r)
        for (lap, _, _), recs in sorted(grouped.items()):
            recs.sort(key=lambda r: r.iteration)
            e = Episode(lap, recs[0].task, tuple(r.likert for r in recs))
            unit.laps[lap]["capped"].append(capped_iterations(e))
            unit.laps[lap]["first_ok"].append(float(e.ratings[0] >= SATISFIED))


def targets(result: dict[str, Any], changes: dict[str, Any], laps: int, ref: str) -> None:
    f4 = result["f4"]
    ch = changes["f4"]
    print("\nF4 targets (against " + ref + " on the same participants and seeds)")
    rows = [
        ("≥ 40 % fewer iterations to satisfaction per task, all laps", ch["capped_per_task/all"][0] <= -0.40,
         _fmt("{:+.0%}", ch["capped_per_task/all"])),
        ("≥ 40 % fewer iterations to satisfaction per started episode, all laps",
         ch["capped_per_episode/all"][0] <= -0.40, _fmt("{:+.0%}", ch["capped_per_episode/all"])),
        ("lap-2 one-shot ≥ 85 % (per task)", f4["lap_2"]["task_one_shot"][0] >= 0.85,
         _fmt("{:.0%}", f4["lap_2"]["task_one_shot"])),
        ("lap-2 one-shot ≥ 85 % (per started episode, the thesis's)",
         (f4["lap_2"]["episode_one_shot"][0] or 0) >= 0.85, _fmt("{:.0%}", f4["lap_2"]["episode_one_shot"])),
    ]  # fmt: skip
    if laps >= 3:
        rows.append(("≥ 50 % fewer episodes started in lap 3", ch["episodes_started/lap_3"][0] <= -0.50,
                     _fmt("{:+.0%}", ch["episodes_started/lap_3"])))  # fmt: skip
    worse = [lap for lap in range(1, laps + 1) if ch[f"capped_per_task/lap_{lap}"][1] > 0]
    rows.append(("no worse than " + ref + " at any lap (CI of the change not above 0)", not worse,
                 "worse at laps " + ", ".join(map(str, worse)) if worse else "every lap"))  # fmt: skip
    if "f2_loop" in changes:
        a = result["f4"]["all"]["capped_per_task"][0]
        b = result["f2_loop"]["all"]["capped_per_task"][0]
        rows.append(("ahead of f2_loop (iterations to satisfaction per task)", a < b, f"{a:.2f} vs {b:.2f}"))
    for label, ok, value in rows:
        print(f"  {'met    ' if ok else 'NOT met'}  {label}: {value}")


if __name__ == "__main__":
    sys.exit(main())
