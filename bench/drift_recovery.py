"""Does a policy keep up when preferences move? Regret per task walked across the days of a
drift study (`protocols/drift.yaml`: a change point on day 3), per framework.

Runs `exorun protocol=drift` (or reads a study already run) and scores, after the fact and in
simulation only, the setting each task ENDED with against the simulated person's hidden
preference of that day (`SimulatedParticipant.regret`: Likert points lost) — tasks that needed no
episode count too, so pre-emption is judged by what the person walked. Prints, per framework, the
mean regret per task over the last lap before the change and over each task after it, and
"recovered after": the number of episodes (started after the change) until a person's task regret
is back within 0.5 Likert points of their own level before the change (median over people).
Everything is SYNTHETIC.

    python3 bench/drift_recovery.py --out /tmp/drift --cohort 30 --seed 0
"""

from __future__ import annotations

import argparse
import json
import subprocess
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import OmegaConf
from policy_compare import save_figure  # bench/ is the script's directory

from exorun.app.factory import build_participant, build_world
from exorun.records.jsonl import read_jsonl
from exorun.types import Params

MARGIN = 0.5  # Likert points: "back to the level before the change"


def run(out: Path, cohort: int, seed: int, frameworks: list[str], extra: list[str]) -> Path:
    if (out / "summary.json").exists():
        return out
    cmd = [
        "exorun", "protocol=drift", f"cohort={cohort}", f"seed={seed}",
        f"study.conditions.framework=[{','.join(frameworks)}]",
        "tracking=none", "ui.progress=false", "study.bootstrap_resamples=100", f"hydra.run.dir={out}", *extra,
    ]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"drift study failed ({' '.join(cmd)}):\n{proc.stderr[-3000:]}")
    return out


def task_regrets(study: Path) -> dict[tuple[str, str], list[dict[str, Any]]]:
    """(framework, participant) → one row per task walked, in order: day, lap, regret, episode started."""
    out: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for session in sorted((study / "sessions").iterdir(), key=lambda p: (_day(p), p.name)):
        cfg = OmegaConf.load(session / "config.yaml")
        person = build_participant(cfg, build_world(cfg))
        day = int(cfg.user.get("day", 1))
        previous_episode = 0
        for line in read_jsonl(session / "progress.jsonl"):
            started = line["episode"] > previous_episode
            previous_episode = line["episode"]
            label = f"L{line['lap']}/T{line['task_index']}/I1"
            regret = person.regret(line["task"], Params.from_dict(line["params"]), label)
            out[(str(cfg.framework.name), str(cfg.user.id))].append(
                {"day": day, "lap": line["lap"], "regret": regret, "started": started}
            )
    return out


def _day(session: Path) -> int:
    tail = session.name.rsplit("_d", 1)
    return int(tail[1]) if len(tail) == 2 and tail[1].isdigit() else 1


def summarise(rows: dict[tuple[str, str], list[dict[str, Any]]], change_day: int) -> dict[str, Any]:
    result: dict[str, Any] = {}
    for fw in sorted({fw for fw, _ in rows}):
        people = [p for f, p in rows if f == fw]
        before, after, recovered, later_days = [], [], [], []
        for p in people:
            seq = rows[(fw, p)]
            pre = [r for r in seq if r["day"] == change_day - 1]
            last_lap = max(r["lap"] for r in pre)
            level = float(np.mean([r["regret"] for r in pre if r["lap"] == last_lap]))
            post = [r for r in seq if r["day"] >= change_day]
            later_days += [r["regret"] for r in seq if r["day"] >= 2]
            before.append(level)
            after.append([r["regret"] for r in post])
            episodes = 0
            for r in post:
                episodes += r["started"]
                if r["regret"] <= level + MARGIN:
                    recovered.append(episodes)
                    break
            else:
                recovered.append(None)
        n = min(len(a) for a in after)
        curve = [float(np.mean([a[k] for a in after])) for k in range(n)]
        done = [r for r in recovered if r is not None]
        result[fw] = {
            "people": len(people),
            "regret_before": float(np.mean(before)),
            "regret_after_by_task": curve,
            "regret_after_mean_10_tasks": float(np.mean(curve[:10])),
            "regret_after_day_1": float(np.mean(later_days)),  # every task from day 2 on: what tuning minimises
            "recovered_after_episodes_median": float(np.median(done)) if done else None,
            "recovered_share": len(done) / len(recovered),
            "recovered_within_two_episodes": sum(1 for r in done if r <= 2) / len(recovered),
        }
    return result


def figure(result: dict[str, Any], out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.2))
    for i, (fw, r) in enumerate(result.items()):
        color = plt.cm.tab10(i)
        ax.plot(
            range(1, len(r["regret_after_by_task"]) + 1), r["regret_after_by_task"], marker="o", color=color, label=fw
        )
        ax.axhline(r["regret_before"], color=color, ls="--", lw=1)
    ax.set_xlabel("task walked after the change point (day 3 on)")
    ax.set_ylabel("regret per task, Likert points (simulator)")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("After a change in preference (dashed: each policy's level before it) — synthetic", fontsize=10)
    fig.tight_layout()
    png = save_figure(fig, out / "drift_recovery")[0]
    plt.close(fig)
    return png


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--cohort", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--frameworks", nargs="+", default=["f3", "random_mask", "f4", "f4_static"])
    ap.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="an exorun override for the study (repeatable)",
    )
    ap.add_argument("--tuning", action="store_true", help="allow a seed ≥ 1000 (tuning cohorts only)")
    args = ap.parse_args()
    if (args.seed >= 1000) != args.tuning:
        raise SystemExit("evaluation seeds are 0–999; a tuning seed (≥ 1000) needs --tuning, and --tuning needs one")
    study = run(args.out, args.cohort, args.seed, args.frameworks, args.overrides)
    cfg = OmegaConf.load(study / "config.yaml")
    change_day = int(cfg.user.perception.shift_day)
    result = summarise(task_regrets(study), change_day)
    p = cfg.user.perception
    print(
        f"drift study: {args.cohort} simulated participants, seed {args.seed}, change point on day {change_day} "
        f"({p.shift_scale_pct:+g} %, {p.shift_delay_s:+g} s); SYNTHETIC"
    )
    print(
        f"{'fw':>11} {'regret before':>13}  regret per task after the change (first 10) (mean) recovered after (median)"
    )
    for fw, r in result.items():
        curve = (
            " ".join(f"{v:4.2f}" for v in r["regret_after_by_task"][:10]) + f" ({r['regret_after_mean_10_tasks']:.2f})"
        )
        med = r["recovered_after_episodes_median"]
        print(
            f"{fw:>11} {r['regret_before']:>13.2f}  {curve}   {'—' if med is None else f'{med:g}'} episodes "
            f"({r['recovered_share']:.0%} recovered; {r['recovered_within_two_episodes']:.0%} within two)"
        )
    (args.out / "drift_recovery.json").write_text(json.dumps(result, indent=1))
    print(f"figure: {figure(result, args.out / 'figures')}")


if __name__ == "__main__":
    main()
