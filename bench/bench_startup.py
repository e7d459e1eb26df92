"""Start-up: what `exorun --help`, a rejected config (an unknown choice, a non-finite or an
out-of-range value, a value refused against another key) and `import exorun` cost through the
front door (exorun.app.entry, with exorun.app.precheck and exorun.app.composed) against the full
Hydra path it skips (`python -m exorun.app.cli …`, what every invocation paid before), measured in
the same run, interleaved, wall and CPU time.

A value refused against another key is judged on the composed config the front door keeps per set
of group choices: "warm" reads it from a cache filled before the timing, "cold" starts from an
empty cache every time (it composes the group choices once, as Hydra would but without importing
it: exorun.app.defaults_tree, then refuses). A valid session pays the check too: the last rows
time one whole session (`tracking=none`) through the front door with the cache warm and with it
off (`EXORUN_COMPOSE_CACHE=off`: composed afresh for the check).

    python3 bench/bench_startup.py --repeats 7
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from measure import interleaved, machine_line, median, pin_threads, record, spread, timed_process

CASES = {
    "exorun --help": ["--help"],
    "unknown choice (framework=f9)": ["framework=f9"],
    "non-finite (session.trial_walk_s=nan)": ["session.trial_walk_s=nan"],
    "out of range (bandit.alpha=-1)": ["bandit.alpha=-1"],
    "out of range (hardware=mock …torque_limit_nm=500)": ["hardware=mock", "hardware.safety.torque_limit_nm=500"],
    "out of range (model=nlp model.min_confidence=2)": ["model=nlp", "model.min_confidence=2"],
    "out of range (framework=f4 …max_iterations=0)": ["framework=f4", "framework.max_iterations=0"],
}
CROSS = {
    "cross-key (hardware=mock …watchdog_s=0.005)": ["hardware=mock", "hardware.safety.watchdog_s=0.005"],
    "cross-key (participant=human user=p1)": ["participant=human", "user=p1"],
}
SESSION = ["tracking=none", "ui.progress=false", "seed=1"]
IMPORTS = {"import exorun": "import exorun", "import exorun.app.cli": "import exorun.app.cli"}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    env = pin_threads(1)
    py = sys.executable
    quiet = {"capture_output": True, "timeout": 120}
    work = Path(tempfile.mkdtemp(prefix="bench-startup-"))
    warm = {**env, "EXORUN_COMPOSE_CACHE": str(work / "warm")}
    off = {**env, "EXORUN_COMPOSE_CACHE": "off"}
    cases: dict[tuple[str, str], tuple[list[str], dict[str, str]]] = {}
    for name, argv in CASES.items():
        cases[(name, "front door")] = ([py, "-m", "exorun.app.entry", *argv], warm)
        cases[(name, "hydra path")] = ([py, "-m", "exorun.app.cli", *argv], env)
    for name, argv in CROSS.items():
        subprocess.run([py, "-m", "exorun.app.entry", *argv], env={**os.environ, **warm}, **quiet)  # warms it
        cases[(name, "front door, warm")] = ([py, "-m", "exorun.app.entry", *argv], warm)
        cases[(name, "front door, cold")] = ([py, "-m", "exorun.app.entry", *argv], {})  # env set per run
        cases[(name, "hydra path")] = ([py, "-m", "exorun.app.cli", *argv], env)
    subprocess.run([py, "-m", "exorun.app.entry", *SESSION], env={**os.environ, **warm}, cwd=work, **quiet)
    cases[("valid session (seed=1)", "front door, warm")] = ([py, "-m", "exorun.app.entry", *SESSION], warm)
    cases[("valid session (seed=1)", "cache off")] = ([py, "-m", "exorun.app.entry", *SESSION], off)
    for name, code in IMPORTS.items():
        cases[("import", name)] = ([py, "-c", code], env)

    def run(cmd: list[str], run_env: dict[str, str]) -> object:
        if not run_env:  # cold: an empty cache of its own
            cold = work / f"cold-{os.urandom(4).hex()}"
            return timed_process(cmd, {**env, "EXORUN_COMPOSE_CACHE": str(cold)}, cwd=work, **quiet)
        return timed_process(cmd, run_env, cwd=work, **quiet)

    runs = {key: (lambda c=c, e=e: run(c, e)) for key, (c, e) in cases.items()}
    samples = interleaved(runs, args.repeats)  # a load spike hits both paths alike
    shutil.rmtree(work, ignore_errors=True)
    print(f"start-up, {args.repeats} interleaved repetitions, median (min–max); 1 BLAS thread")
    print(machine_line(threads=1))
    print(f"{'case':50} {'path':22} {'wall s':>22} {'CPU s':>8} {'vs base':>8}")
    names = [*CASES, *CROSS, "valid session (seed=1)", "import"]
    for name in names:
        paths = [p for (n, p) in cases if n == name]
        base = median([s.wall_s for s in samples[(name, paths[-1])]])
        for path in paths:
            walls = [s.wall_s for s in samples[(name, path)]]
            cpus = [s.cpu_s for s in samples[(name, path)]]
            print(f"{name:50} {path:22} {spread(walls):>22} {median(cpus):8.3f} {base / median(walls):7.2f}×")
        if name in CASES or name in CROSS:
            door = "front door" if name in CASES else "front door, warm"
            record(
                "startup",
                name,
                baseline="full Hydra path",
                baseline_value=base,
                value=median([s.wall_s for s in samples[(name, door)]]),
                unit="s",
                note="target ≤ 0.5 s" if name.startswith(("out of range", "exorun --help", "cross-key")) else "",
            )
        if name in CROSS:  # the first command line with these group choices composes them once
            record(
                "startup",
                name.replace("cross-key", "cross-key, cold cache"),
                baseline="full Hydra path",
                baseline_value=base,
                value=median([s.wall_s for s in samples[(name, "front door, cold")]]),
                unit="s",
                note="once per new set of group choices (then warm): composed without Hydra, then refused",
            )
    print("vs base: the last row's median wall time ÷ this row's (the Hydra path; cache off; exorun.app.cli's import)")


if __name__ == "__main__":
    main()
