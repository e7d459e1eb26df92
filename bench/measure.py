"""What every benchmark here shares, so that each one measures the same way: the machine and its
load printed with the figures, thread pools pinned and stated, baseline and subject interleaved
over repetitions, wall time beside CPU time, the median with its spread, and one headline row per
comparison written for `bench/table.py` (the table `make bench` ends with).

A benchmark is honest only if its baseline does the same work as its subject, under the same
threads, at the same moment of the machine's load; these helpers make the last two the default.
"""

from __future__ import annotations

import json
import os
import platform
import resource
import statistics
import subprocess
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

RESULTS = Path(os.environ.get("EXORUN_BENCH_RESULTS", Path(__file__).resolve().parent / "out" / "results.jsonl"))
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@dataclass(frozen=True)
class Sample:
    wall_s: float
    cpu_s: float


def load_average() -> tuple[float, float, float]:
    return os.getloadavg()


def machine_line(threads: int | None = None) -> str:
    """One line to print above any figure: the figures mean little without it."""
    one, five, _ = load_average()
    pinned = f", thread pools pinned to {threads}" if threads is not None else ""
    return (
        f"machine: {platform.machine()} {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"load average {one:.2f} (1 min) {five:.2f} (5 min){pinned}{bytecode_note()}"
    )


def bytecode_note() -> str:
    """Start-up figures include compiling exorun's modules in every process when their bytecode is
    not cached (a checkout run with PYTHONDONTWRITEBYTECODE=1): said, as it changes them."""
    import importlib.util

    spec = importlib.util.find_spec("exorun.app.cli")
    if spec is None or spec.origin is None:
        return ""
    cached = os.path.exists(importlib.util.cache_from_source(spec.origin))
    return "" if cached else "; exorun's bytecode NOT cached (every process compiles it)"


def pin_threads(n: int = 1) -> dict[str, str]:
    """Pin BLAS/OpenMP (and torch, if imported) to n threads in this process, and return the
    environment a child process should get for the same. Env vars alone do not reach a pool
    numpy has already started, hence threadpoolctl."""
    env = {var: str(n) for var in THREAD_VARS}
    os.environ.update(env)
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(n)
    except ImportError:  # pragma: no cover - threadpoolctl ships with the project's dependencies
        pass
    import sys

    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(n)
    return env


def timed(fn: Callable[[], object]) -> Sample:
    """Wall and this process's CPU time (all its threads) of one call."""
    cpu0, wall0 = time.process_time(), time.perf_counter()
    fn()
    return Sample(time.perf_counter() - wall0, time.process_time() - cpu0)


def timed_process(cmd: Sequence[str], env: Mapping[str, str] | None = None, **kwargs: object) -> Sample:
    """Wall and CPU time (user + system of the child and its waited-for children) of a command."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    wall0 = time.perf_counter()
    subprocess.run(list(cmd), env={**os.environ, **(env or {})}, check=False, **kwargs)  # type: ignore[call-overload]
    wall = time.perf_counter() - wall0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return Sample(wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime))


def interleaved(cases: Mapping[str, Callable[[], Sample]], repeats: int) -> dict[str, list[Sample]]:
    """Run every case once per round, `repeats` rounds, the order rotated each round, so that a
    load spike or a warming cache falls on baseline and subject alike."""
    names = list(cases)
    out: dict[str, list[Sample]] = {name: [] for name in names}
    for r in range(repeats):
        for name in names[r % len(names) :] + names[: r % len(names)]:
            out[name].append(cases[name]())
    return out


def median(values: Sequence[float]) -> float:
    return statistics.median(values)


def spread(values: Sequence[float], scale: float = 1.0, fmt: str = ".3f") -> str:
    """'median (min–max)' of the values times scale."""
    v = [x * scale for x in values]
    return f"{statistics.median(v):{fmt}} ({min(v):{fmt}}–{max(v):{fmt}})"


def record(
    bench: str,
    case: str,
    *,
    baseline: str,
    baseline_value: float,
    value: float,
    unit: str,
    higher_is_better: bool = False,
    note: str = "",
) -> None:
    """Append one headline comparison for bench/table.py. `ratio` is always 'how many times better
    the subject is than the baseline', so > 1 is an improvement whichever way the unit runs."""
    if not (value and baseline_value):
        ratio = 0.0
    else:
        ratio = value / baseline_value if higher_is_better else baseline_value / value
    row = {
        "bench": bench,
        "case": case,
        "baseline": baseline,
        "baseline_value": baseline_value,
        "value": value,
        "unit": unit,
        "ratio": ratio,
        "note": note,
        "load_1min": round(load_average()[0], 2),
        "cores": os.cpu_count(),
        "time": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    with RESULTS.open("a", encoding="utf-8") as fh:
        fh.write(json.dumps(row) + "\n")
