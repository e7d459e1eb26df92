"""Start-up: what `exorun --help`, a rejected config and `import exorun` cost, through the front door
(exorun.app.entry) against the full Hydra path it skips (`python -m exorun.app.cli …`, what every
invocation paid before), measured in the same run, interleaved, wall and CPU time.

    python3 bench/bench_startup.py --repeats 7
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import time

CASES = {
    "exorun --help": ["--help"],
    "rejected choice (framework=f9)": ["framework=f9"],
    "rejected value (session.trial_walk_s=nan)": ["session.trial_walk_s=nan"],
}


def _timed(cmd: list[str]) -> tuple[float, float]:
    """(wall s, CPU s of the child: user + system)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(cmd, capture_output=True, text=True, timeout=120, env={**os.environ, "OMP_NUM_THREADS": "1"})
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    py = sys.executable
    rows: dict[tuple[str, str], list[tuple[float, float]]] = {}
    for _ in range(args.repeats):  # interleaved: a load spike hits both paths alike
        for name, argv in CASES.items():
            for path, cmd in (
                ("front door", [py, "-m", "exorun.app.entry", *argv]),
                ("hydra path", [py, "-m", "exorun.app.cli", *argv]),
            ):
                rows.setdefault((name, path), []).append(_timed(cmd))
        for path, code in (("import exorun", "import exorun"), ("import exorun.app.cli", "import exorun.app.cli")):
            rows.setdefault(("import", path), []).append(_timed([py, "-c", code]))
    print(f"start-up, {args.repeats} interleaved repetitions, median (min–max); 1 BLAS thread")
    print(f"machine: {os.cpu_count()} cores, load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"{'case':44} {'path':22} {'wall s':>20} {'CPU s':>8} {'ratio':>8}")
    for name in [*CASES, "import"]:
        paths = [p for (n, p) in rows if n == name]
        base = statistics.median(w for w, _ in rows[(name, paths[-1])])
        for path in paths:
            walls = [w for w, _ in rows[(name, path)]]
            cpus = [c for _, c in rows[(name, path)]]
            med = statistics.median(walls)
            print(
                f"{name:44} {path:22} {med:7.3f} ({min(walls):.3f}–{max(walls):.3f}) "
                f"{statistics.median(cpus):8.3f} {med / base:7.2f}×"
            )
    print("ratio: against the last row of each case (the path the front door skips; import: exorun.app.cli)")


if __name__ == "__main__":
    main()
