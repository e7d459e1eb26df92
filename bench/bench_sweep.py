"""Sweeps: sessions per minute of `exorun -m user=p1,p2,p3 seed=0..3` (12 short simulated sessions),
with Hydra's own up-front check (every job composed twice: EXORUN_SWEEP_FULL_CHECK=1, the path
before exorun.app.sweep_check) against exorun's (the first job composed, every config file read
once per process), on the basic launcher and on joblib with two workers; interleaved repetitions,
wall and CPU time, and every job's summary compared across the variants (identical results).

    python3 bench/bench_sweep.py --repeats 2
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

JOBS = ["user=p1,p2,p3", "seed=0,1,2,3", "tracking=none", "track.laps=1", "ui.progress=false"]
VARIANTS = {
    "today: full check, basic launcher": ("1", []),
    "exorun check, basic launcher": ("0", []),
    "today: full check, joblib ×2": ("1", ["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"]),
    "exorun check, joblib ×2": ("0", ["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"]),
}


def _run(full: str, extra: list[str], out: Path) -> tuple[float, float]:
    env = {**os.environ, "EXORUN_SWEEP_FULL_CHECK": full, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "exorun.app.entry", "-m", *JOBS, *extra, f"hydra.sweep.dir={out}"]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"sweep failed: {' '.join(cmd)}\n{proc.stderr[-2000:]}")
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def _results(sweep: Path) -> dict[str, object]:
    return {
        d.name: json.loads((d / "summary.json").read_text())["laps"]
        for d in sorted(sweep.iterdir())
        if (d / "summary.json").exists()
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()
    times: dict[str, list[tuple[float, float]]] = {k: [] for k in VARIANTS}
    results: dict[str, dict[str, object]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(args.repeats):
            for name, (full, extra) in VARIANTS.items():
                out = Path(tmp) / f"{rep}_{len(results)}_{abs(hash(name))}"
                times[name].append(_run(full, extra, out))
                results.setdefault(name, _results(out))
    jobs = len(next(iter(results.values())))
    base = statistics.median(w for w, _ in times["today: full check, basic launcher"])
    print(f"sweep of {jobs} simulated sessions (track.laps=1, tracking=none), {args.repeats} interleaved repetitions")
    print(
        f"machine: {os.cpu_count()} cores, load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}; 1 BLAS thread"
    )
    print(f"{'variant':38} {'wall s':>18} {'CPU s':>8} {'sessions/min':>13} {'vs today':>9}")
    for name, ts in times.items():
        walls = [w for w, _ in ts]
        med = statistics.median(walls)
        cpu = statistics.median(c for _, c in ts)
        spread = f"({min(walls):.2f}–{max(walls):.2f})"
        print(f"{name:38} {med:7.2f} {spread} {cpu:8.2f} {60 * jobs / med:13.1f} {base / med:8.2f}×")
    same = all(r == results["today: full check, basic launcher"] for r in results.values())
    print(f"every job's per-lap summary identical across the variants: {same}")


if __name__ == "__main__":
    main()
