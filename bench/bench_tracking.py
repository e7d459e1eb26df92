"""MLflow tracking of the default session (`exorun`: p1, F3, 2 laps × 5 tasks, hardware=sim):
what logging it costs in wall time and in CPU time, the background sync's CPU included, and how
long after `exorun` returns the run is complete in MLflow.

    tracking=none          no MLflow (the baseline for the session's own cost)
    one sync per session   before: the session starts a sync process that imports mlflow, logs
                           this one run and exits (the sync worker with EXORUN_SYNC_IDLE_S=0 does
                           exactly that)
    sync worker            after, the default: the session hands its run to the store's live sync
                           worker (exorun/tracking/worker.py), which imported mlflow once
    foreground             logged in-process by a worker thread (tracking.mode=foreground)

Each variant logs to a SQLite store of its own (created before measuring, as a store in use
is); the sync worker is started by one warm-up session, whose cost (the worker's start-up) is
printed apart. Whole `exorun` processes, interleaved repetitions (order rotated each round),
wall time and CPU time (user + system). The sync is detached, so the session's rusage never
sees it; it is counted two ways, side by side:

  - recorded: every sync writes its own CPU seconds (RUSAGE_SELF since the previous run it
    logged, or since it started) into the run's `mlflow_sync.json`; the bench waits for that
    file. This is the figure exorun shows.
  - reaped: the bench is a child subreaper (prctl PR_SET_CHILD_SUBREAPER), so a detached sync
    whose session has exited becomes its child: it waits for the sync to exit and reads all of
    its CPU from RUSAGE_CHILDREN, the interpreter's teardown included. Per run for one sync per
    session; for the sync worker, its whole life (stopped with SIGTERM at the end) over the
    runs it logged.

`--before REF` adds exorun as of git commit REF (`git archive`d into the temporary directory, run
with PYTHONPATH pointing there) in background mode: the code before a change, in the same run.
Its sync records nothing, so its sync CPU is the reaped figure.

"in MLflow after exit": from the session's exit to `mlflow_sync.json` (0 for foreground: complete
before exit). Median (min–max); the load is printed with the figures.

    python3 bench/bench_tracking.py               # 5 repetitions
    python3 bench/bench_tracking.py --repeats 3 --before HEAD
"""

from __future__ import annotations

import argparse
import ctypes
import io
import json
import os
import re
import resource
import signal
import subprocess
import sys
import tarfile
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import measure

BENCH = "tracking"
EXORUN = [sys.executable, "-m", "exorun.app.cli", "ui.progress=false"]
VARIANTS: dict[str, tuple[list[str], str]] = {  # name → (overrides, EXORUN_SYNC_IDLE_S)
    "tracking=none": (["tracking=none"], "0"),
    "one sync per session": (["tracking.mode=background"], "0"),
    "sync worker": (["tracking.mode=background"], "600"),
    "foreground": (["tracking.mode=foreground"], "0"),
}
BEFORE, AFTER = "one sync per session", "sync worker"


@dataclass(frozen=True)
class Run:
    wall_s: float
    session_cpu_s: float
    sync_cpu_s: float  # recorded by the sync in mlflow_sync.json
    reaped_sync_cpu_s: float | None  # all of the sync process's CPU, when it exited after this run
    in_mlflow_after_s: float

    @property
    def cpu_s(self) -> float:
        """The session's and its sync's: all of the sync's CPU where it was reaped, else what it recorded."""
        return self.session_cpu_s + (self.reaped_sync_cpu_s if self.reaped_sync_cpu_s is not None else self.sync_cpu_s)


def children_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def become_subreaper() -> None:
    """Orphaned descendants (a detached sync, once its session has exited) become our children."""
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(36, 1, 0, 0, 0) != 0:  # PR_SET_CHILD_SUBREAPER
        raise OSError(ctypes.get_errno(), "prctl(PR_SET_CHILD_SUBREAPER) failed")


def sync_pid(stdout: str) -> int | None:
    found = re.search(r"\(pid (\d+)\)", stdout)
    return int(found[1]) if found else None


def session(cwd: Path, overrides: list[str], env: dict[str, str], reap: bool = False) -> tuple[Run, str]:
    """One `exorun` process, then its run's sync, waited for. `reap`: the sync process exits after
    this run; wait for it and read all of its CPU. Returns the figures and exorun's stdout."""
    cpu0 = children_cpu()
    t0 = time.perf_counter()
    proc = subprocess.run([*EXORUN, *overrides], cwd=cwd, env=env, capture_output=True, text=True, check=False)
    t_exit = time.perf_counter()
    cpu_session = children_cpu()
    if proc.returncode != 0:
        raise RuntimeError(f"exorun {overrides} failed:\n{proc.stdout}\n{proc.stderr}")
    run_dir = Path(proc.stdout.split("run directory:")[1].split()[0])
    tracked = (run_dir / "mlflow.json").exists()
    marker = run_dir / "mlflow_sync.json"
    while tracked and not marker.exists():
        if time.perf_counter() - t_exit > 300:
            raise RuntimeError(f"the MLflow sync of {run_dir} did not finish: {run_dir / 'mlflow_sync.log'}")
        time.sleep(0.005)
    in_mlflow = time.perf_counter() - t_exit if tracked else 0.0
    sync = json.loads(marker.read_text()).get("sync", {}) if tracked else {}
    reaped = None
    if reap and (pid := sync_pid(proc.stdout)) is not None:
        os.waitpid(pid, 0)  # ours since its session exited; it cannot overlap the next measurement
        reaped = children_cpu() - cpu_session
    return Run(t_exit - t0, cpu_session - cpu0, float(sync.get("cpu_s", 0.0)), reaped, in_mlflow), proc.stdout


def checkout(ref: str, into: Path) -> Path:
    """The source tree of commit `ref` of this repository, unpacked under `into`."""
    repo = Path(__file__).resolve().parent.parent
    tar = subprocess.run(["git", "-C", str(repo), "archive", "--format=tar", ref], capture_output=True, check=True)
    tree = into / "before"
    with tarfile.open(fileobj=io.BytesIO(tar.stdout)) as archive:
        archive.extractall(tree, filter="data")
    return tree


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--before", metavar="REF", help="also measure exorun as of this git commit (background mode)")
    args = ap.parse_args()
    become_subreaper()
    child_env = measure.pin_threads(1)
    print(measure.machine_line(threads=1))
    variants = dict(VARIANTS)
    if args.before:
        variants[f"exorun at {args.before}"] = (["tracking.mode=background"], "0")
    runs: dict[str, list[Run]] = {name: [] for name in variants}
    with tempfile.TemporaryDirectory() as tmp:
        dirs, envs = {}, {}
        for i, (name, (_, idle)) in enumerate(variants.items()):
            dirs[name] = Path(tmp) / f"v{i}"
            dirs[name].mkdir()
            envs[name] = {**os.environ, **child_env, "PYTHONWARNINGS": "ignore", "EXORUN_SYNC_IDLE_S": idle}
            if name.startswith("exorun at "):
                envs[name]["PYTHONPATH"] = str(checkout(args.before, Path(tmp)))
            if name != "tracking=none":  # the store exists before anything is measured
                session(dirs[name], ["track.laps=1", "tracking.mode=foreground"], envs[name])
        # The worker's start-up is charged to the first run it logs: paid once per idle period.
        warm_up, out = session(dirs[AFTER], VARIANTS[AFTER][0], envs[AFTER])
        worker = sync_pid(out)
        assert worker is not None, out
        worker_cpu0 = children_cpu()

        def case(name: str) -> measure.Sample:
            reap = name == BEFORE or name.startswith("exorun at ")
            run, stdout = session(dirs[name], variants[name][0], envs[name], reap=reap)
            if name == AFTER:
                assert sync_pid(stdout) == worker, f"the run went to another worker than {worker}: {stdout}"
            runs[name].append(run)
            return measure.Sample(run.wall_s, run.cpu_s)

        measure.interleaved({name: (lambda n=name: case(n)) for name in variants}, args.repeats)
        os.kill(worker, signal.SIGTERM)  # it stops between runs, writes its figures and exits
        os.waitpid(worker, 0)
        # Every other child was waited for inside this window: what is left is the worker's whole life.
        others = sum(r.session_cpu_s + (r.reaped_sync_cpu_s or 0.0) for rs in runs.values() for r in rs)
        worker_cpu = children_cpu() - worker_cpu0 - others
        figures = json.loads((dirs[AFTER] / "outputs" / "mlflow.db.sync" / "worker.json").read_text())

    print(measure.machine_line(threads=1))
    print(f"\ndefault session (p1, F3, 2 laps × 5 tasks, hardware=sim), {args.repeats} interleaved repetitions,")
    print("median (min–max) in seconds; CPU in all = the session's + its sync's (reaped where reaped, else recorded)")
    head = ("", "wall", "session CPU", "sync CPU", "CPU in all", "sync CPU, reaped", "in MLflow after exit")
    rows = [
        (
            name,
            measure.spread([r.wall_s for r in rs], fmt=".2f"),
            measure.spread([r.session_cpu_s for r in rs], fmt=".2f"),
            measure.spread([r.sync_cpu_s for r in rs], fmt=".2f"),
            measure.spread([r.cpu_s for r in rs], fmt=".2f"),
            measure.spread([r.reaped_sync_cpu_s or 0.0 for r in rs], fmt=".2f") if rs[0].reaped_sync_cpu_s else "",
            measure.spread([r.in_mlflow_after_s for r in rs], fmt=".2f"),
        )
        for name, rs in runs.items()
    ]
    widths = [max(len(str(x)) for x in col) for col in zip(head, *rows, strict=True)]
    for row in (head, *rows):
        print("  " + "  ".join(f"{cell:<{w}}" for cell, w in zip(row, widths, strict=True)))
    served = int(figures["runs"])
    recorded = warm_up.sync_cpu_s + sum(r.sync_cpu_s for r in runs[AFTER])
    print(
        f"  sync worker start-up, charged to its first run (the warm-up): {warm_up.sync_cpu_s:.2f} s CPU, in MLflow "
        f"{warm_up.in_mlflow_after_s:.2f} s after exit"
    )
    print(
        f"  sync worker, its whole life reaped: {worker_cpu:.2f} s CPU for {served} runs ({worker_cpu / served:.2f} s "
        f"a run, start-up, idle time and exit included); recorded in their mlflow_sync.json: {recorded:.2f} s"
    )

    def med(name: str, attr: str) -> float:
        return measure.median([getattr(r, attr) for r in runs[name]])

    none_wall, none_cpu = med("tracking=none", "wall_s"), med("tracking=none", "cpu_s")
    for name in (*(n for n in variants if n.startswith("exorun at ")), BEFORE, AFTER, "foreground"):
        wall, cpu = med(name, "wall_s"), med(name, "cpu_s")
        print(
            f"  {name:<20}: MLflow's share of the session's wall {(wall - none_wall) / wall:6.1%}, "
            f"of its CPU (sync included) {(cpu - none_cpu) / cpu:6.1%}"
        )
    print(measure.machine_line(threads=1))

    # The before: the old code itself where measured, else the same one-process-per-run path today.
    before = f"exorun at {args.before}" if args.before else BEFORE
    sync_before = measure.median([r.cpu_s - r.session_cpu_s for r in runs[before]])
    measure.record(
        BENCH,
        "default session: CPU incl. its MLflow sync",
        baseline=f"{before} (before)",
        baseline_value=med(before, "cpu_s"),
        value=med(AFTER, "cpu_s"),
        unit="s",
        note=f"the sync alone: {sync_before:.2f} s → {med(AFTER, 'sync_cpu_s'):.2f} s CPU a run",
    )
    measure.record(
        BENCH,
        "default session: run complete in MLflow after exit",
        baseline=f"{before} (before)",
        baseline_value=med(before, "in_mlflow_after_s"),
        value=med(AFTER, "in_mlflow_after_s"),
        unit="s",
    )
    measure.record(
        BENCH,
        "default session: CPU with MLflow (sync worker)",
        baseline="tracking=none",
        baseline_value=none_cpu,
        value=med(AFTER, "cpu_s"),
        unit="s",
    )
    measure.record(
        BENCH,
        "default session: wall with MLflow (sync worker)",
        baseline="tracking=none",
        baseline_value=none_wall,
        value=med(AFTER, "wall_s"),
        unit="s",
    )


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    main()
