"""Choose F4's exploration temperature (and its within-session forgetting) on TUNING participants.

Runs F4 on a cohort drawn on a tuning seed (default 12000: never an evaluation seed 0–999, nor
the participant calibration's 5000, F3's tuning 7000, the twin's 8000+/9000 or the clarify
tuning's 11000) for each candidate, through `bench/policy_compare.py --tuning`, and prints the
per-task iterations to satisfaction (unsatisfied episodes at 6) over all laps, the lap-1 and
lap-3 figures and the terminal Likert. The default in conf/framework/f4.yaml is the lowest
all-laps figure; ties go to the larger temperature (more exploration).

    python3 scripts/tune_f4.py --out /tmp/tune-f4
"""

from __future__ import annotations

import argparse
import itertools
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

TEMPERATURES = (0.1, 0.3, 0.6, 1.0)
PER_EPISODE = (1.0, 0.8)
BENCH = Path(__file__).resolve().parents[1] / "bench" / "policy_compare.py"
RESERVED = {5000, 7000, 9000, 11000}


def run(out: Path, seed: int, cohort: int, t: float, forget: float) -> dict:
    where = out / f"t{t:g}-e{forget:g}"
    cmd = [
        sys.executable, str(BENCH), "--out", str(where), "--seeds", str(seed), "--cohort", str(cohort),
        "--frameworks", "f4", "--tuning", "--resamples", "200",
        "--set", "framework=f4", "--set", f"framework.temperature={t}",
        "--set", f"framework.guards.per_episode={forget}",
    ]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"tuning run failed ({' '.join(cmd)}):\n{proc.stderr[-2000:]}")
    return json.loads((where / "policy_compare.json").read_text())["table"]["f4"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--seed", type=int, default=12000)
    ap.add_argument("--cohort", type=int, default=24)
    args = ap.parse_args()
    if args.seed < 1000 or args.seed in RESERVED or 8000 <= args.seed < 9000:
        raise SystemExit("--seed must be a tuning seed of its own: not 0–999 (evaluation) nor one reserved elsewhere")
    grid = list(itertools.product(TEMPERATURES, PER_EPISODE))
    with ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(lambda c: run(args.out, args.seed, args.cohort, *c), grid))
    print(f"F4 on {args.cohort} tuning participants (seed {args.seed}, synthetic), 3 laps")
    header = f"{'temperature':>11} {'per_episode':>11} {'iters→sat/task':>15} {'lap 1':>6} {'lap 3':>6}"
    print(f"{header} {'end Likert':>10}")
    for (t, e), r in sorted(zip(grid, results, strict=True), key=lambda x: x[1]["all"]["capped_per_task"][0]):
        print(
            f"{t:>11g} {e:>11g} {r['all']['capped_per_task'][0]:>15.3f} {r['lap_1']['capped_per_task'][0]:>6.2f} "
            f"{r['lap_3']['capped_per_task'][0]:>6.2f} {r['all']['terminal_likert'][0]:>10.2f}"
        )


if __name__ == "__main__":
    main()
