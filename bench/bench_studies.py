"""Study and sweep benchmark (issue 3), one run: wall and CPU time of the full pilot reproduction
with MLflow on and off, and sessions per minute of the issue's sweep with the basic and the
joblib launcher, MLflow on and off.

Every variant is a fresh `exorun` process, run `--repeats` times with the variants interleaved
(order rotated each round), so a load spike falls on all of them alike; each run is checked to
have produced its outputs. Every process gets OMP/OPENBLAS/MKL_NUM_THREADS=1 (what exorun's own
study and sweep workers set anyway), so no variant's BLAS pool competes with a second worker.
Wall and CPU time (the process and the workers it waited for), median (min–max); the machine's
load before and after. The MLflow database is created before the first
measured run (steady state) and grows over the repetitions, for every MLflow-on variant alike.

    python bench/bench_studies.py               # a 27-session sweep (1 seed), 3 repetitions: ≈ 3–4 min, 2 quiet cores
    python bench/bench_studies.py --seeds 5     # the issue's 135-session sweep (the sweep part ≈ 5× longer)
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import measure

SWEEP = ["framework=f3", "bandit.scale_arms=4,7,13", "bandit.delay_arms=4,7,13", "user=p1,p2,p3"]
CONFIGURATIONS = 27  # 3 × 3 × 3 of SWEEP
JOBLIB = ["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"]
ENV = {"PYTHONWARNINGS": "ignore", **{var: "1" for var in measure.THREAD_VARS}}


def exorun(tag: str, args: list[str], cwd: Path, done: Callable[[Path], bool]) -> Callable[[], measure.Sample]:
    """One repetition: `exorun *args` into a new output directory; raises unless `done(dir)`."""
    count = 0

    def run() -> measure.Sample:
        nonlocal count
        count += 1
        out = cwd / f"{tag}-{count}"
        key = "hydra.sweep.dir" if "-m" in args else "hydra.run.dir"
        cmd = [sys.executable, "-m", "exorun.app.cli", *args, f"{key}={out}"]
        sample = measure.timed_process(cmd, env=ENV, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        if not done(out):
            raise RuntimeError(f"`{' '.join(cmd[2:])}` did not finish (see {out})")
        return sample

    return run


def study_done(out: Path) -> bool:
    return (out / "report.md").is_file() and (out / "summary.json").is_file()


def sweep_done(jobs: int) -> Callable[[Path], bool]:
    def done(out: Path) -> bool:
        summary = out / "sweep_summary.json"
        return summary.is_file() and json.loads(summary.read_text(encoding="utf-8"))["jobs"] == jobs

    return done


def line(name: str, samples: list[measure.Sample], note: str = "") -> str:
    wall = measure.spread([s.wall_s for s in samples], fmt=".2f")
    cpu = measure.spread([s.cpu_s for s in samples], fmt=".2f")
    return f"  {name:30s}: wall {wall:22s} s  CPU {cpu:22s} s  {note}"


def wall(samples: list[measure.Sample]) -> float:
    return measure.median([s.wall_s for s in samples])


def pilot(tmp: Path, uri: str, repeats: int) -> None:
    off, on = "MLflow off", "MLflow on (parent + 9 runs)"
    cases = {
        off: exorun("pilot-off", ["protocol=pilot", "tracking=none"], tmp, study_done),
        on: exorun("pilot-on", ["protocol=pilot", uri], tmp, study_done),
    }
    print(f"\n{measure.machine_line()}")
    got = measure.interleaved(cases, repeats)
    print(
        f"pilot reproduction (3 participants × F1, F2, F3 × 2 laps = 9 sessions, report + figures), "
        f"{repeats} interleaved repetitions: median (min–max)"
    )
    m_off, m_on = wall(got[off]), wall(got[on])
    print(line(off, got[off], "(baseline)"))
    print(line(on, got[on], f"ratio {m_on / m_off:.2f}× (target ≤ 30 s), MLflow share {(m_on - m_off) / m_on:.0%}"))
    print(f"  {measure.machine_line()}")
    measure.record(
        "studies", "pilot reproduction, MLflow on", baseline="MLflow off", baseline_value=m_off, value=m_on,
        unit="s", note="'better by' < 1 is logging's cost; target ≤ 30 s",
    )  # fmt: skip


def sweep(tmp: Path, uri: str, repeats: int, seeds: int) -> None:
    jobs = CONFIGURATIONS * seeds
    args = ["-m", *SWEEP, f"seed=range({seeds})"]
    variants = {
        "basic launcher, MLflow off": ("basic-off", ["tracking=none"]),
        "joblib n_jobs=2, MLflow off": ("joblib-off", [*JOBLIB, "tracking=none"]),
        "joblib n_jobs=2, MLflow on": ("joblib-on", [*JOBLIB, uri]),
    }
    cases = {name: exorun(tag, [*args, *extra], tmp, sweep_done(jobs)) for name, (tag, extra) in variants.items()}
    print(f"\n{measure.machine_line()}")
    got = measure.interleaved(cases, repeats)
    print(
        f"sweep of {jobs} sessions ({' '.join(SWEEP)} seed=range({seeds})), {repeats} interleaved repetitions: "
        "median (min–max)"
    )
    base = wall(got["basic launcher, MLflow off"])
    for name, samples in got.items():
        w = wall(samples)
        print(line(name, samples, f"{jobs / w * 60:4.0f} sessions/min  speed-up vs basic {base / w:.2f}×"))
    on, off = wall(got["joblib n_jobs=2, MLflow on"]), wall(got["joblib n_jobs=2, MLflow off"])
    print(f"  MLflow share with joblib      : {(on - off) / on:.0%}   (target ≥ 60 sessions/min with joblib)")
    print(f"  {measure.machine_line()}")
    for name, baseline in (
        ("joblib n_jobs=2, MLflow off", "basic launcher, MLflow off"),
        ("joblib n_jobs=2, MLflow on", "joblib n_jobs=2, MLflow off"),
    ):
        measure.record(
            "studies", f"{jobs}-session sweep, {name}", baseline=baseline, unit="sessions/min",
            baseline_value=jobs / wall(got[baseline]) * 60, value=jobs / wall(got[name]) * 60, higher_is_better=True,
            note="target ≥ 60 sessions/min with joblib" if "on" in name else "",
        )  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=1, help="seeds per sweep configuration (the issue: 5)")
    parser.add_argument("--repeats", type=int, default=3, help="interleaved repetitions per variant (≥ 3)")
    args = parser.parse_args()
    print(measure.machine_line(threads=1), "(every exorun process: OMP/OPENBLAS/MKL_NUM_THREADS=1)")
    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        uri = f"tracking.uri=sqlite:///{tmp}/mlflow.db"
        exorun("create-db", ["track.laps=1", uri], tmp, lambda out: (out / "summary.json").is_file())()  # once
        pilot(tmp, uri, args.repeats)
        sweep(tmp, uri, args.repeats, args.seeds)


if __name__ == "__main__":
    main()
