"""Sweeps: sessions per minute of `exorun -m user=p1,p2,p3 seed='range(K)'` (36 short simulated
sessions by default: track.laps=1, tracking=none), today's path against exorun's.

    today                  Hydra's own up-front check (every job composed twice in the sweep's process:
                           EXORUN_SWEEP_FULL_CHECK=1, also no composition caches), basic launcher
    today, joblib ×2       the same on hydra/launcher=joblib, n_jobs=2
    exorun, basic          exorun's check and composition caches (exorun/app/sweep_check.py), basic launcher
    exorun, pool ×1 / ×2   the same on hydra/launcher=pool (exorun/app/launcher.py), 1 and 2 workers

Whole `exorun -m` processes, start-up included (with 36 sessions the pool's start is amortised as
in a real sweep; pass --sessions to change it), interleaved repetitions (the order rotated each
round), wall and CPU time (the sweep's process and every process it waited for, workers included),
the load printed with every figure, and every job's summary compared across the variants: the
speed-up counts only if the results are identical. Beside every round it also measures how much
of the two cores is free, twice: two counting loops against one (2.00 on an idle machine), and two
of the sweep's own sessions side by side against one alone, which also counts what the two cores
share (caches, a host's other tenants): that, not the launcher, caps what two workers can gain. Each
run's "jobs running" time (the first job's start to the last job's end, from the jobs' own files)
parts the launcher's work from the sweep's fixed start-up and exit, which no launcher changes. Headline
rows (bench/table.py): the pool with two workers against today, two workers against one, and two
workers against one while the jobs run.

    python3 bench/bench_sweep.py                  # 36 sessions, 2 repetitions, all but joblib
    python3 bench/bench_sweep.py --sessions 24 --repeats 3
    python3 bench/bench_sweep.py --variants today "today, joblib ×2" "exorun, pool ×2"
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import measure

BENCH = "sweep"
FIXED = ["tracking=none", "track.laps=1", "ui.progress=false"]
POOL = ["hydra/launcher=pool"]
VARIANTS: dict[str, tuple[str, list[str]]] = {  # name → (EXORUN_SWEEP_FULL_CHECK, launcher overrides)
    "today": ("1", []),
    "today, joblib ×2": ("1", ["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"]),
    "exorun, basic": ("0", []),
    "exorun, pool ×1": ("0", [*POOL, "hydra.launcher.n_jobs=1"]),
    "exorun, pool ×2": ("0", [*POOL, "hydra.launcher.n_jobs=2"]),
}


def job_results(sweep: Path) -> dict[str, dict]:
    """Each job's summary, less its session id (which names the moment it started)."""
    out = {}
    for path in sorted(sweep.glob("*/summary.json")):
        summary = json.loads(path.read_text(encoding="utf-8"))
        summary.pop("session_id", None)
        out[path.parent.name] = summary
    return out


def jobs_span(sweep: Path) -> float:
    """Seconds from the first job's start (its `.hydra/config.yaml`, written as it begins) to the
    last job's end (its summary.json): the sweep less its fixed start-up and exit."""
    starts = [p.stat().st_mtime for p in sweep.glob("*/.hydra/config.yaml")]
    ends = [p.stat().st_mtime for p in sweep.glob("*/summary.json")]
    return max(ends) - min(starts)


def case(
    full: str, launcher: list[str], seeds: int, tmp: Path, results: list[dict[str, dict]], spans: list[float]
) -> Callable[[], measure.Sample]:
    env = {"EXORUN_SWEEP_FULL_CHECK": full, "PYTHONWARNINGS": "ignore", **{v: "1" for v in measure.THREAD_VARS}}

    def run() -> measure.Sample:
        sweep = tmp / f"sweep{len(list(tmp.iterdir()))}"
        cmd = [sys.executable, "-m", "exorun.app.entry", "-m", "user=p1,p2,p3", f"seed=range({seeds})"]
        cmd += [*FIXED, *launcher, f"hydra.sweep.dir={sweep}"]
        sample = measure.timed_process(cmd, env=env, cwd=tmp, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        got = job_results(sweep)
        if len(got) != 3 * seeds:
            raise SystemExit(f"the sweep ran {len(got)} of {3 * seeds} jobs; run it to see why: {' '.join(cmd)}")
        results.append(got)
        spans.append(jobs_span(sweep))
        shutil.rmtree(sweep)
        return sample

    return run


def _spin(n: int = 3_000_000) -> int:
    total = 0
    for i in range(n):
        total += i * i
    return total


def headroom() -> float:
    """How much of two cores is free now: the work of two CPU-bound processes side by side against
    one alone, 2.0 on two idle cores. The other tenants of a shared machine set the ceiling of any
    two-worker figure measured beside it, so it is measured beside every round."""
    start = time.perf_counter()
    _spin()
    alone = time.perf_counter() - start
    start = time.perf_counter()
    with multiprocessing.get_context("fork").Pool(2) as pool:
        pool.map(_spin, [3_000_000] * 2)
    return 2 * alone / (time.perf_counter() - start)


def session_headroom(tmp: Path) -> float:
    """The same probe with the sweep's own work: one simulated session (the sweep's settings, in a
    process of its own) alone, then two side by side. Sessions read and write memory far more than
    a counting loop, so where the two cores share caches or a host's other tenants are busy, two of
    them run slower each than one alone: this is the ceiling two workers can reach, measured."""
    env = {**os.environ, "PYTHONWARNINGS": "ignore", **{v: "1" for v in measure.THREAD_VARS}}

    def session(i: int) -> subprocess.Popen:
        cmd = [sys.executable, "-m", "exorun.app.cli", *FIXED, "seed=99", f"hydra.run.dir={tmp}/probe{i}"]
        return subprocess.Popen(cmd, env=env, cwd=tmp, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    start = time.perf_counter()
    session(0).wait()
    alone = time.perf_counter() - start
    start = time.perf_counter()
    for proc in [session(1), session(2)]:
        proc.wait()
    both = time.perf_counter() - start
    for i in range(3):
        shutil.rmtree(tmp / f"probe{i}", ignore_errors=True)
    return 2 * alone / both


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sessions", type=int, default=36, help="jobs in the sweep (a multiple of 3: p1, p2, p3)")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument(
        "--variants",
        nargs="*",
        default=[v for v in VARIANTS if "joblib" not in v],  # joblib's: the slowest run, in no headline row
        choices=list(VARIANTS),
        metavar="NAME",
        help=f"of: {'; '.join(VARIANTS)}",
    )
    args = ap.parse_args()
    seeds = max(1, args.sessions // 3)
    jobs = 3 * seeds
    names = list(dict.fromkeys(["today", *args.variants]))  # today is every row's baseline
    results: dict[str, list[dict[str, dict]]] = {name: [] for name in names}
    spans: dict[str, list[float]] = {name: [] for name in names}
    print(f"sweep of {jobs} simulated sessions (user=p1,p2,p3 × {seeds} seeds, {' '.join(FIXED)}), whole processes")
    print(measure.machine_line(threads=1), f"(every process: {'/'.join(measure.THREAD_VARS)}=1)")
    room: list[float] = []
    room_sessions: list[float] = []

    def probe(tmp: Path) -> measure.Sample:
        room.append(headroom())
        room_sessions.append(session_headroom(tmp))
        return measure.Sample(0.0, 0.0)

    with tempfile.TemporaryDirectory(prefix="exorun-bench-sweep-") as tmp:
        cases = {name: case(*VARIANTS[name], seeds, Path(tmp), results[name], spans[name]) for name in names}
        got = measure.interleaved({**cases, "headroom": lambda: probe(Path(tmp))}, args.repeats)
    got.pop("headroom")
    print(f"{args.repeats} interleaved repetitions; median (min–max)")
    print(measure.machine_line(threads=1))
    print(
        f"free parallelism beside the runs (two CPU-bound processes against one; 2.00 on two idle cores): "
        f"{measure.spread(room, fmt='.2f')}; with the sweep's own work (two sessions side by side against one): "
        f"{measure.spread(room_sessions, fmt='.2f')}"
    )
    base = measure.median([s.wall_s for s in got["today"]])
    print(f"{'variant':20} {'wall s':>22} {'CPU s':>22} {'jobs running s':>22} {'sessions/min':>13} {'vs today':>9}")
    for name, samples in got.items():
        wall = measure.median([s.wall_s for s in samples])
        walls = measure.spread([s.wall_s for s in samples], fmt=".2f")
        cpus = measure.spread([s.cpu_s for s in samples], fmt=".2f")
        running = measure.spread(spans[name], fmt=".2f")
        print(f"{name:20} {walls:>22} {cpus:>22} {running:>22} {60 * jobs / wall:13.1f} {base / wall:8.2f}×")
    print("jobs running: the first job's start to the last one's end; the rest of the wall time is the sweep's")
    print("fixed start-up (interpreter, imports, Hydra composing the sweep) and exit, the same for any launcher")
    if {"exorun, pool ×1", "exorun, pool ×2"} <= set(got):
        one, two = (measure.median(spans[v]) for v in ("exorun, pool ×1", "exorun, pool ×2"))
        fixed = measure.median([s.wall_s for s in got["exorun, pool ×2"]]) - two
        print(f"two workers against one while the jobs run: {one / two:.2f}× (fixed part, two workers: {fixed:.2f} s)")
    reference = results["today"][0]
    same = all(r == reference for runs in results.values() for r in runs)
    print(f"every job's summary identical across the variants and repetitions: {same}")
    if not same:
        raise SystemExit("the variants' results differ: no speed-up counts")
    per_min = {name: 60 * jobs / measure.median([s.wall_s for s in samples]) for name, samples in got.items()}
    note = (
        f"{jobs} sessions, median of {args.repeats} interleaved; free parallelism {measure.median(room):.2f} of 2, "
        f"{measure.median(room_sessions):.2f} with sessions"
    )
    headlines = [
        ("today", "vs today", "today (Hydra's check, basic launcher)"),
        ("exorun, pool ×1", "vs ×1", "pool, 1 worker"),
    ]
    for variant, versus, label in headlines:
        if "exorun, pool ×2" in per_min and variant in per_min:
            measure.record(
                BENCH,
                f"exorun -m, {jobs} sessions: pool ×2 {versus}",
                baseline=label,
                baseline_value=per_min[variant],
                value=per_min["exorun, pool ×2"],
                unit="sessions/min",
                higher_is_better=True,
                note=note,
            )
    if {"exorun, pool ×1", "exorun, pool ×2"} <= set(got):
        measure.record(
            BENCH,
            f"exorun -m, {jobs} sessions: pool ×2 vs ×1, while jobs run",
            baseline="pool, 1 worker",
            baseline_value=60 * jobs / measure.median(spans["exorun, pool ×1"]),
            value=60 * jobs / measure.median(spans["exorun, pool ×2"]),
            unit="sessions/min",
            higher_is_better=True,
            note=note + "; first job's start to last job's end (no start-up or exit)",
        )
    print(measure.machine_line(threads=1))


if __name__ == "__main__":
    main()
