"""Start-up: what `exorun --help`, a rejected config (an unknown choice, a non-finite or an
out-of-range value) and `import exorun` cost through the front door (exorun.app.entry, with
exorun.app.precheck) against the full Hydra path it skips (`python -m exorun.app.cli …`, what
every invocation paid before), measured in the same run, interleaved, wall and CPU time.

    python3 bench/bench_startup.py --repeats 7
"""

from __future__ import annotations

import argparse
import sys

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
IMPORTS = {"import exorun": "import exorun", "import exorun.app.cli": "import exorun.app.cli"}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    env = pin_threads(1)
    py = sys.executable
    quiet = {"capture_output": True, "timeout": 120}
    cases = {}
    for name, argv in CASES.items():
        cases[(name, "front door")] = [py, "-m", "exorun.app.entry", *argv]
        cases[(name, "hydra path")] = [py, "-m", "exorun.app.cli", *argv]
    for name, code in IMPORTS.items():
        cases[("import", name)] = [py, "-c", code]
    runs = {key: (lambda cmd=cmd: timed_process(cmd, env, **quiet)) for key, cmd in cases.items()}
    samples = interleaved(runs, args.repeats)  # a load spike hits both paths alike
    print(f"start-up, {args.repeats} interleaved repetitions, median (min–max); 1 BLAS thread")
    print(machine_line(threads=1))
    print(f"{'case':50} {'path':22} {'wall s':>22} {'CPU s':>8} {'vs hydra':>9}")
    for name in [*CASES, "import"]:
        paths = [p for (n, p) in cases if n == name]
        base = median([s.wall_s for s in samples[(name, paths[-1])]])
        for path in paths:
            walls = [s.wall_s for s in samples[(name, path)]]
            cpus = [s.cpu_s for s in samples[(name, path)]]
            print(f"{name:50} {path:22} {spread(walls):>22} {median(cpus):8.3f} {base / median(walls):8.2f}×")
        if name != "import":
            record(
                "startup",
                name,
                baseline="full Hydra path",
                baseline_value=base,
                value=median([s.wall_s for s in samples[(name, "front door")]]),
                unit="s",
                note="target ≤ 0.5 s" if name.startswith(("out of range", "exorun --help")) else "",
            )
    print("vs hydra: the Hydra path's median wall time ÷ this row's (import: ÷ exorun.app.cli's)")


if __name__ == "__main__":
    main()
