"""Calibrate the simulated participant's population defaults to what the thesis reports.

Targets (*User Intent-Driven and Context-Aware Personalization for Assistive Exoskeletons*,
ch. 5): over F3's prompts, 54.8 % about scale, 33.7 % delay, 8.4 % both, 3 % ambiguous; in F3's
first lap, one-shot success 15 % and no-improvement 31 % of episodes.

Each candidate is a set of `user.*` overrides applied to every profile of a cohort drawn on
CALIBRATION seeds (default 5000; 24 participants, F3 only). Policy comparisons are made on
other seeds (the pilot's seed 0 and the cohort seeds 0–2), so no evaluation participant is used
here. The topic mix is the simulated person's own intent (the session's `oracle.jsonl`), not the
interpreter's reading, as the thesis counted what participants asked for.

The search is a coordinate descent over a few named knobs (each tried at its listed values, the
best kept, for `--rounds` rounds), evaluations cached. It prints every evaluation and the fit,
and writes `calibration.json` (all evaluations, the chosen overrides) to `--out`.

    python3 scripts/calibrate_participant.py --out /tmp/calib            # ≈ 10–20 min on 2 cores
    python3 scripts/calibrate_participant.py --only-baseline --out /tmp/c  # evaluate the defaults
"""

from __future__ import annotations

import argparse
import json
import subprocess
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

TARGETS = {"scale": 0.548, "delay": 0.337, "both": 0.084, "none": 0.03, "one_shot": 0.15, "no_improvement": 0.31}
# Squared errors are weighted by how precisely the thesis's cohort could measure each figure:
# the topic mix over 182 prompts is tighter than lap 1's rates over about 15 episodes.
WEIGHTS = {"scale": 1.0, "delay": 1.0, "both": 1.0, "none": 0.5, "one_shot": 0.5, "no_improvement": 0.5}
KNOBS: dict[str, list[float]] = {
    "user.speech.scale_salience": [0.15, 0.25, 0.4],
    "user.perception.delay_jnd_s": [0.02, 0.03, 0.04],
    "user.speech.p_both": [0.3, 0.5, 0.7, 0.9],
    "user.patience_iterations": [3, 4],
    "user.perception.contrast_gain": [0.1, 0.2, 0.3],
    "user.perception.noise_sd": [0.5, 0.7, 0.9],
    "user.perception.lapse_rate": [0.02, 0.04, 0.08],
    "user.speech.p_misattribution": [0.05, 0.08, 0.12],
    "user.speech.p_vague": [0.03, 0.045],
}


def evaluate(overrides: dict[str, float], out: Path, seed: int, cohort: int) -> dict[str, float]:
    """Run the calibration cohort under `overrides`; its marginals."""
    name = "_".join(f"{k.split('.')[-1]}-{v:g}" for k, v in sorted(overrides.items())) or "defaults"
    run_dir = out / "runs" / name
    if not (run_dir / "summary.json").exists():
        cmd = [
            "exorun", "protocol=pilot", f"cohort={cohort}", f"seed={seed}",
            "study.frameworks=[f3]", "tracking=none", "ui.progress=false", f"hydra.run.dir={run_dir}",
            *(f"{k}={v}" for k, v in overrides.items()),
        ]  # fmt: skip
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise SystemExit(f"calibration run failed ({' '.join(cmd)}):\n{proc.stderr[-2000:]}")
    return marginals(run_dir)


def marginals(study_dir: Path) -> dict[str, float]:
    topics: Counter[str] = Counter()
    for oracle in sorted((study_dir / "sessions").glob("*/oracle.jsonl")):
        for line in map(json.loads, oracle.read_text().splitlines()):
            if line.get("event") == "utterance":  # rating lines record what a walk felt like
                topics[line["intended"]["parameter"]] += 1
    total = sum(topics.values()) or 1
    lap1 = json.loads((study_dir / "summary.json").read_text())["frameworks"]["f3"]["lap_1"]
    return {
        **{t: topics[t] / total for t in ("scale", "delay", "both", "none")},
        "one_shot": lap1["one_shot_rate"],
        "no_improvement": lap1["no_improvement_rate"],
        "utterances": float(total),
        "episodes": float(lap1["episodes"]),
    }


def loss(m: dict[str, float]) -> float:
    return sum(WEIGHTS[k] * (m[k] - TARGETS[k]) ** 2 for k in TARGETS)


def line(overrides: dict[str, float], m: dict[str, float]) -> str:
    mix = " / ".join(f"{m[t]:.1%}" for t in ("scale", "delay", "both", "none"))
    knobs = " ".join(f"{k.split('.')[-1]}={v:g}" for k, v in sorted(overrides.items()))
    return (
        f"loss {loss(m):.4f} · mix {mix} · lap-1 one-shot {m['one_shot']:.0%} no-improvement "
        f"{m['no_improvement']:.0%} ({m['episodes']:.0f} episodes, {m['utterances']:.0f} prompts) · {knobs}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--seed", type=int, default=5000, help="calibration seed: never one that evaluates policies")
    ap.add_argument("--cohort", type=int, default=24)
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--only-baseline", action="store_true")
    ap.add_argument("--start", type=json.loads, default={}, help='overrides to start from, as JSON: {"user.x": 1}')
    args = ap.parse_args()
    if args.seed < 1000:
        raise SystemExit("--seed below 1000 would reuse evaluation participants (seeds 0–999 evaluate policies)")
    args.out.mkdir(parents=True, exist_ok=True)
    print(f"targets (thesis ch. 5): {TARGETS}")
    print(f"calibration cohort: {args.cohort} participants drawn on seed {args.seed}, F3 only (synthetic)")
    cache: dict[str, dict[str, float]] = {}

    def run(ov: dict[str, float]) -> dict[str, float]:
        key = json.dumps(ov, sort_keys=True)
        if key not in cache:
            cache[key] = evaluate(ov, args.out, args.seed, args.cohort)
            print(line(ov, cache[key]), flush=True)
        return cache[key]

    best: dict[str, float] = dict(args.start)
    best_m = run(best)
    if not args.only_baseline:
        for _ in range(args.rounds):
            for knob, values in KNOBS.items():
                candidates = [{**best, knob: v} for v in values]
                with ThreadPoolExecutor(max_workers=2) as pool:  # two cores: two cohorts at a time
                    results = list(pool.map(run, candidates))
                for ov, m in zip(candidates, results, strict=True):
                    if loss(m) < loss(best_m):
                        best, best_m = ov, m
    print("\nchosen:", line(best, best_m))
    report = {
        "targets": TARGETS,
        "weights": WEIGHTS,
        "seed": args.seed,
        "cohort": args.cohort,
        "chosen": best,
        "chosen_marginals": best_m,
        "evaluations": [{"overrides": json.loads(k), "marginals": m, "loss": loss(m)} for k, m in cache.items()],
    }
    (args.out / "calibration.json").write_text(json.dumps(report, indent=2))
    print(f"written: {args.out / 'calibration.json'}")


if __name__ == "__main__":
    main()
