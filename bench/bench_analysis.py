"""Study analysis benchmark: `summarize` (vectorised participant bootstrap) against the
per-resample loops it replaced (`_reference_summarize`), on synthetic episode rows of the pilot's
design (F1–F3 × 2 laps × 5 tasks, one episode per task of 1–6 iterations) for each cohort size.
Repetitions alternate the two (reference first on even ones), wall and CPU time each; the two
summaries must agree (bit for bit but for regret's float sums, ≤ 1e-12).

    python bench/bench_analysis.py                      # cohorts 3, 30, 100 × 3 (≈ 15 min on 2 cores)
    python bench/bench_analysis.py --cohorts 3 30 --repeats 5
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import random
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

# One BLAS/OpenMP thread, set before numpy loads (the exorun imports below): the matrix products
# then measure the same on any machine, and a shared one is not oversubscribed.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"
assert "numpy" not in sys.modules, "numpy was imported before its thread count was pinned"

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import measure  # noqa: E402  (bench/measure.py: the headline row for bench/table.py)

from exorun.metrics import stats  # noqa: E402
from exorun.reports.study_summary import EpisodeRow, _reference_summarize, summarize  # noqa: E402

FRAMEWORKS = ["f1", "f2", "f3"]
LAPS, TASKS = 2, 5
FLOAT_SUMS = {"regret"}  # summed in another order: equal to rounding only
TOLERANCE = 1e-12


def synthetic_rows(cohort: int, seed: int = 0) -> list[EpisodeRow]:
    rnd = random.Random(seed)
    rows = []
    for k in range(cohort):
        for fw in FRAMEWORKS:
            for lap in range(1, LAPS + 1):
                for task in range(TASKS):
                    n = rnd.randint(1, 6)
                    params = tuple(
                        (rnd.choice([10.0, 12.5, 15.0, 20.0]), rnd.choice([0.1, 0.2, 0.3])) for _ in range(n)
                    )
                    rows.append(
                        EpisodeRow(
                            participant=f"c{k:03d}",
                            framework=fw,
                            lap=lap,
                            task=f"t{task}",
                            ratings=tuple(rnd.randint(1, 7) for _ in range(n)),
                            freezes=rnd.randint(0, n),
                            freeze_known=True,
                            params=params,
                            terminal_params=params[-1],
                            terminal_regret=rnd.random() * 3,
                        )
                    )
    return rows


def fast(rows: list[EpisodeRow], resamples: int) -> dict[str, Any]:
    # A study summarises once per process: time the draws too, not a warm cache.
    for cached in (stats._resample_picks, stats._resample_counts, stats._all_sign_flips, stats._random_sign_flips):
        cached.cache_clear()
    return summarize(rows, FRAMEWORKS, LAPS, resamples, 0)


def reference(rows: list[EpisodeRow], resamples: int) -> dict[str, Any]:
    return _reference_summarize(rows, FRAMEWORKS, LAPS, resamples, 0)


def timed(
    fn: Callable[[list[EpisodeRow], int], dict[str, Any]], rows: list[EpisodeRow], resamples: int
) -> tuple[float, float, dict[str, Any]]:
    wall, cpu = time.perf_counter(), time.process_time()
    out = fn(rows, resamples)
    return time.perf_counter() - wall, time.process_time() - cpu, out


def differences(new: Any, old: Any, key: str = "") -> tuple[float, int]:
    """(largest |new − old|, how many numbers differ at all); raises where they disagree beyond
    rounding (or anywhere outside regret)."""
    if isinstance(old, dict):
        assert new.keys() == old.keys(), key
        found = [differences(new[k], v, k if k in FLOAT_SUMS else key) for k, v in old.items()]
    elif isinstance(old, list):
        assert len(new) == len(old), key
        found = [differences(a, b, key) for a, b in zip(new, old, strict=True)]
    elif isinstance(old, float) and isinstance(new, float) and not math.isnan(old):
        gap = abs(new - old)
        assert gap <= (TOLERANCE if key in FLOAT_SUMS else 0.0), (key, new, old)
        return gap, int(gap > 0)
    else:
        assert new == old or (old != old and new != new), (key, new, old)  # NaN equals NaN here
        return 0.0, 0
    return max([g for g, _ in found] or [0.0]), sum(c for _, c in found)


def spread(values: list[float]) -> str:
    return f"{statistics.median(values):8.3f} ({min(values):.3f}–{max(values):.3f})"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cohorts", type=int, nargs="+", default=[3, 30, 100])
    ap.add_argument("--repeats", type=int, default=3, help="interleaved repetitions per cohort")
    ap.add_argument("--resamples", type=int, default=2000, help="bootstrap resamples (the protocols' 2000)")
    args = ap.parse_args()
    threads = ", ".join(f"{v}={os.environ[v]}" for v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"))
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}; {threads}")
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"{args.resamples} resamples, {args.repeats} interleaved repetitions; times in s: median (min–max)\n")
    header = (
        f"{'cohort':>6} {'rows':>6} | {'reference wall':>24} {'reference CPU':>24} | "
        f"{'vectorised wall':>24} {'vectorised CPU':>24} | {'CPU ratio':>9} {'wall ratio':>10} | max |Δ| (n≠)"
    )
    print(header)
    print("-" * len(header))
    for cohort in args.cohorts:
        rows = synthetic_rows(cohort)
        times: dict[str, tuple[list[float], list[float]]] = {"reference": ([], []), "fast": ([], [])}
        gap, differing = 0.0, 0
        for rep in range(args.repeats):
            order = ("reference", "fast") if rep % 2 == 0 else ("fast", "reference")
            out = {}
            for name in order:
                fn = reference if name == "reference" else fast
                wall, cpu, out[name] = timed(fn, rows, args.resamples)
                times[name][0].append(wall)
                times[name][1].append(cpu)
            g, d = differences(out["fast"], out["reference"])
            gap, differing = max(gap, g), max(differing, d)
        (rw, rc), (fw, fc) = times["reference"], times["fast"]
        cpu_ratio, wall_ratio = (
            statistics.median(rc) / statistics.median(fc),
            statistics.median(rw) / statistics.median(fw),
        )
        print(
            f"{cohort:6d} {len(rows):6d} | {spread(rw):>24} {spread(rc):>24} | {spread(fw):>24} {spread(fc):>24} | "
            f"{cpu_ratio:8.0f}× {wall_ratio:9.0f}× | "
            f"{gap:.1e} ({differing})",
            flush=True,
        )
        measure.record(
            "analysis",
            f"study summary, cohort {cohort} (CPU)",
            baseline="the reference loops it replaced",
            baseline_value=statistics.median(rc),
            value=statistics.median(fc),
            unit="s",
            note=f"identical numbers except regret, within {gap:.1e}; 1 thread",
        )
    print(f"\nload average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print("Δ: largest difference between the two summaries (regret only; every other number is identical), n≠ how many")


if __name__ == "__main__":
    main()
