"""Study and sweep benchmark (issue 3), one run: wall time of the full pilot reproduction and
sessions per minute of the issue's 135-job sweep, basic vs joblib launcher, MLflow on/off.

    python bench/bench_studies.py [--jobs-seeds 5]      # or: make bench
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time

SWEEP = ["framework=f3", "bandit.scale_arms=4,7,13", "bandit.delay_arms=4,7,13", "user=p1,p2,p3"]


def run(args: list[str], cwd: str) -> float:
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "exorun.app.cli", *args],
        cwd=cwd,
        env=env,
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, default=5, help="seeds per sweep configuration (issue: 5)")
    args = parser.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}")
    with tempfile.TemporaryDirectory() as tmp:
        uri = f"tracking.uri=sqlite:///{tmp}/mlflow.db"
        run(["track.laps=1", uri], tmp)  # create the database once: measure steady state
        pilot_off = run(["protocol=pilot", "tracking=none"], tmp)
        pilot_on = run(["protocol=pilot", uri], tmp)
        print("\npilot reproduction (3 participants × F1, F2, F3 × 2 laps = 9 sessions, report + 4 figures)")
        print(f"  MLflow off                     : {pilot_off:6.2f} s   (baseline)")
        print(
            f"  MLflow on (parent + 9 children): {pilot_on:6.2f} s   ratio {pilot_on / pilot_off:.2f}× "
            f"(target ≤ 30 s), MLflow share {(pilot_on - pilot_off) / pilot_on:.0%}"
        )

        n = 27 * args.seeds
        sweep = ["-m", *SWEEP, f"seed=range({args.seeds})"]
        results = {}
        for name, extra in (
            ("basic launcher, MLflow off", ["tracking=none"]),
            (
                "joblib n_jobs=2, MLflow off",
                ["hydra/launcher=joblib", "hydra.launcher.n_jobs=2", "tracking=none"],
            ),
            ("joblib n_jobs=2, MLflow on", ["hydra/launcher=joblib", "hydra.launcher.n_jobs=2", uri]),
        ):
            results[name] = run([*sweep, *extra], tmp)
        base = results["basic launcher, MLflow off"]
        print(f"\nsweep of {n} sessions ({' '.join(SWEEP)} seed=range({args.seeds}))")
        for name, wall in results.items():
            print(
                f"  {name:30s}: {wall:6.1f} s  {n / wall * 60:6.0f} sessions/min  speed-up vs basic {base / wall:.2f}×"
            )
        on, off = results["joblib n_jobs=2, MLflow on"], results["joblib n_jobs=2, MLflow off"]
        print(f"  MLflow share with joblib        : {(on - off) / on:.0%}   (target ≥ 60 sessions/min with joblib)")


if __name__ == "__main__":
    main()
