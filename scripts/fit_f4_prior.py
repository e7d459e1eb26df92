"""Fit F4's population prior (`framework.prior` in conf/framework/f4.yaml) from a study's logs.

A lab starts a new participant from what earlier participants settled on. This reads only what
a lab has — each session's `interactions.jsonl` and the framework it ran (never the simulator's
oracle or hidden preferences) — and takes, per participant and task, the setting of the last
episode that ended satisfied (rating ≥ 5). Then, per parameter, a two-level Gaussian model:
a task's population mean (mean over participants), a person's offset (their mean deviation over
tasks: `person_sd`) and what is left (`task_sd`). It prints the YAML block to paste.

Run it on TUNING logs only (cohort seed 12000, F3), never on the seeds that evaluate policies:

    exorun protocol=pilot cohort=24 seed=12000 'study.frameworks=[f3]' track.laps=3 tracking=none \
        hydra.run.dir=/tmp/tune-f3
    python3 scripts/fit_f4_prior.py /tmp/tune-f3 --framework f3
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path

import numpy as np

from exorun.records.validate import read_interactions

TASKS = ("level_ground_walking", "ramp_ascent", "ramp_descent", "stair_ascent", "stair_descent")


def settled(study: Path, framework: str) -> dict[tuple[str, str], tuple[float, float]]:
    """(participant, task) → the terminal (scale %, delay s) of the last satisfied episode."""
    out: dict[tuple[str, str], tuple[float, float]] = {}
    for session in sorted((study / "sessions").iterdir()):
        for r in read_interactions(session / "interactions.jsonl"):  # the records alone
            if r.framework == framework and r.episode_end == "satisfied":
                out[(r.participant, r.task)] = (r.params_after.scale_pct, r.params_after.delay_s)
    return out


def fit(points: dict[tuple[str, str], tuple[float, float]]) -> dict[str, dict]:
    people = sorted({p for p, _ in points})
    result: dict[str, dict] = {}
    for k, name in enumerate(("scale", "delay")):
        by_task = {t: [v[k] for (p, tt), v in points.items() if tt == t] for t in TASKS}
        missing = [t for t, v in by_task.items() if not v]
        if missing:
            raise SystemExit(f"no satisfied episode for {', '.join(missing)}: run more participants or laps")
        mean = {t: float(np.mean(v)) for t, v in by_task.items()}
        offsets = defaultdict(list)
        for (p, t), v in points.items():
            offsets[p].append(v[k] - mean[t])
        u = {p: float(np.mean(offsets[p])) for p in people}
        residual = [v[k] - mean[t] - u[p] for (p, t), v in points.items()]
        result[name] = {
            "mean": mean,
            "person_sd": float(np.std(list(u.values()), ddof=1)),
            "task_sd": float(np.std(residual, ddof=1)),
            "n": len(points),
            "people": len(people),
        }
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("study", type=Path)
    ap.add_argument("--framework", default="f3")
    args = ap.parse_args()
    points = settled(args.study, args.framework)
    f = fit(points)
    s, d = f["scale"], f["delay"]
    print(f"# fitted from {s['n']} settled (participant, task) settings of {s['people']} people, {args.framework} logs")
    print("prior:")
    print("  scale_pct: {" + ", ".join(f"{t}: {s['mean'][t]:.1f}" for t in TASKS) + "}")
    print("  delay_s: {" + ", ".join(f"{t}: {d['mean'][t]:.3f}" for t in TASKS) + "}")
    print(f"  person_sd_pct: {s['person_sd']:.1f}")
    print(f"  task_sd_pct: {s['task_sd']:.1f}")
    print(f"  person_sd_s: {d['person_sd']:.3f}")
    print(f"  task_sd_s: {d['task_sd']:.3f}")


if __name__ == "__main__":
    main()
