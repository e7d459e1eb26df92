"""Choose F3's default exploration `bandit.alpha` on TUNING participants only.

Runs F3 on a cohort drawn on a tuning seed (default 7000: never a seed that evaluates policies,
which are 0–999, nor the participant calibration's 5000) for each candidate alpha and prints the
study's own F3 numbers over both laps, so the default is not chosen on the participants that
compare the frameworks.

    python3 scripts/tune_bandit_alpha.py --out /tmp/alpha
"""

from __future__ import annotations

import argparse
import json
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ALPHAS = (0.05, 0.1, 0.25, 0.5, 1.0)


def run(alpha: float, out: Path, seed: int, cohort: int) -> dict:
    run_dir = out / f"alpha-{alpha:g}"
    if not (run_dir / "summary.json").exists():
        cmd = [
            "exorun", "protocol=pilot", f"cohort={cohort}", f"seed={seed}", "study.frameworks=[f3]",
            f"bandit.alpha={alpha}", "tracking=none", "ui.progress=false", f"hydra.run.dir={run_dir}",
        ]  # fmt: skip
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise SystemExit(f"tuning run failed ({' '.join(cmd)}):\n{proc.stderr[-2000:]}")
    return json.loads((run_dir / "summary.json").read_text())["frameworks"]["f3"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--seed", type=int, default=7000)
    ap.add_argument("--cohort", type=int, default=24)
    args = ap.parse_args()
    if args.seed < 1000 or args.seed == 5000:
        raise SystemExit("--seed must be a tuning seed: not 0–999 (evaluation) nor 5000 (participant calibration)")
    with ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(lambda a: run(a, args.out, args.seed, args.cohort), ALPHAS))
    print(f"F3 on {args.cohort} tuning participants (seed {args.seed}, synthetic), both laps pooled")
    header = ("alpha", "terminal Likert", "regret", "one-shot", "satisfied", "lap-2 one-shot")
    print(" ".join(f"{h:>{w}}" for h, w in zip(header, (6, 16, 7, 9, 10, 15), strict=True)))
    for alpha, f3 in zip(ALPHAS, results, strict=True):
        a, lap2 = f3["all"], f3["lap_2"]
        print(
            f"{alpha:>6g} {a['mean_terminal_likert']:>16.2f} {a['regret']:>7.2f} {a['one_shot_rate']:>9.0%} "
            f"{a['satisfied_rate']:>10.0%} {lap2['one_shot_rate']:>15.0%}"
        )


if __name__ == "__main__":
    main()
