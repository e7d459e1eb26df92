"""Foundation benchmark (issue 2): bandit hot path vs a bare numpy Sherman–Morrison floor,
batch refit time, and default-session wall time with MLflow on and off, all in one run.

    python bench/bench_foundation.py            # or: make bench
"""

from __future__ import annotations

import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from exorun.bandit import LinUCB

N_ARMS, N_FEATURES, ALPHA = 7, 16, 0.6


class BareLinUCB:
    """The floor: textbook disjoint LinUCB in plain numpy with Sherman–Morrison updates."""

    def __init__(self, n_arms: int, d: int, alpha: float):
        self.A_inv = np.repeat(np.eye(d)[None], n_arms, axis=0)
        self.b = np.zeros((n_arms, d))
        self.alpha = alpha

    def select(self, x):
        theta = np.einsum("aij,aj->ai", self.A_inv, self.b)
        Ax = self.A_inv @ x
        return int(np.argmax(theta @ x + self.alpha * np.sqrt(Ax @ x)))

    def update(self, x, arm, r):
        Ax = self.A_inv[arm] @ x
        self.A_inv[arm] -= np.outer(Ax, Ax) / (1.0 + x @ Ax)
        self.b[arm] += r * x


def contexts(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    X = np.zeros((n, N_FEATURES))
    X[:, 0] = 1
    X[np.arange(n), 1 + rng.integers(0, 6, n)] = 1
    X[np.arange(n), 7 + rng.integers(0, 4, n)] = 1
    X[np.arange(n), 11 + rng.integers(0, 5, n)] = 1
    return X


def time_cycle(bandit, X, rewards, repeats: int = 5) -> float:
    """Median µs per select + update over `len(X)` decisions."""
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for x, r in zip(X, rewards, strict=True):
            arm = bandit.select(x)
            bandit.update(x, arm, r)
        runs.append((time.perf_counter() - t0) / len(X) * 1e6)
    return statistics.median(runs)


def time_select_update(bandit, X) -> tuple[float, float]:
    sel, upd = [], []
    for x in X:
        t0 = time.perf_counter()
        arm = bandit.select(x)
        t1 = time.perf_counter()
        bandit.update(x, arm, 0.5)
        upd.append(time.perf_counter() - t1)
        sel.append(t1 - t0)
    return statistics.median(sel) * 1e6, statistics.median(upd) * 1e6


def session_wall(args: list[str], repeats: int) -> tuple[list[float], list[float]]:
    """Wall seconds of `exorun` processes, and for background tracking how long after each
    exit its detached sync finished (waited for, so it never overlaps the next measurement)."""
    exe = [sys.executable, "-m", "exorun.app.cli"]
    walls, sync_after = [], []
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "PYTHONWARNINGS": "ignore"}
        uri = [f"tracking.uri=sqlite:///{tmp}/mlflow.db"] if "tracking=none" not in args else []
        warmup = [*exe, *uri, "track.laps=1", "tracking.mode=foreground"] if uri else [*exe, "track.laps=1", *args]
        subprocess.run(warmup, cwd=tmp, env=env, capture_output=True, check=True)
        for _ in range(repeats):  # database already created above: measure steady state
            t0 = time.perf_counter()
            out = subprocess.run(
                [*exe, *uri, "ui.progress=false", *args], cwd=tmp, env=env, capture_output=True, check=True, text=True
            ).stdout
            t_exit = time.perf_counter()
            walls.append(t_exit - t0)
            run_dir = Path(out.split("run directory:")[1].split()[0])
            if (run_dir / "mlflow.json").exists():
                while not (run_dir / "mlflow_sync.json").exists():  # background: wait for the sync
                    if time.perf_counter() - t_exit > 60:
                        raise RuntimeError(f"background MLflow sync of {run_dir} did not finish")
                    time.sleep(0.01)
                sync_after.append(time.perf_counter() - t_exit)
                if "(pid " in out:  # and for its process to exit, so it cannot overlap the next run
                    pid = out.split("(pid ")[1].split(")")[0]
                    while Path(f"/proc/{pid}").exists():
                        time.sleep(0.01)
    return walls, sync_after


def main() -> None:
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"python {platform.python_version()}, numpy {np.__version__}"
    )
    X = contexts(2000)
    rewards = np.random.default_rng(1).uniform(-1, 1, len(X))
    bare = time_cycle(BareLinUCB(N_ARMS, N_FEATURES, ALPHA), X, rewards)
    ours = time_cycle(LinUCB(N_ARMS, N_FEATURES, alpha=ALPHA), X, rewards)
    sel, upd = time_select_update(LinUCB(N_ARMS, N_FEATURES, alpha=ALPHA), X)
    print("\nbandit (7 arms, 16 features), median per decision")
    print(f"  bare numpy Sherman–Morrison select+update : {bare:8.1f} µs   (baseline)")
    print(f"  exorun LinUCB select+update               : {ours:8.1f} µs   ratio {ours / bare:.2f}× (target ≤ 3×)")
    print(f"    of which select {sel:.1f} µs, update {upd:.1f} µs")

    arms = np.random.default_rng(2).integers(0, N_ARMS, len(X))
    fit_times = []
    for _ in range(50):
        b = LinUCB(N_ARMS, N_FEATURES, alpha=ALPHA)
        t0 = time.perf_counter()
        b.fit(X, arms, rewards)
        fit_times.append(time.perf_counter() - t0)
    print(f"  batch refit from 2,000 interactions       : {statistics.median(fit_times) * 1e3:8.3f} ms (target ≤ 1 ms)")

    repeats = 5
    off, _ = session_wall(["tracking=none"], repeats)
    on, sync_after = session_wall([], repeats)
    fg, _ = session_wall(["tracking.mode=foreground"], repeats)
    m_off, m_on, m_fg = statistics.median(off), statistics.median(on), statistics.median(fg)
    print(f"\ndefault session (p1, F3, 2 laps × 5 tasks, hardware=sim), median of {repeats} processes")
    print(f"  MLflow off (tracking=none)                : {m_off:6.2f} s   (baseline)")
    print(f"  MLflow on, default tracking.mode=auto     : {m_on:6.2f} s   ratio {m_on / m_off:.2f}× (target ≤ 10 s)")
    print("    (→ background: a detached exorun-sync logs the run once the session has ended)")
    print(f"  MLflow share of the session wall time     : {(m_on - m_off) / m_on:6.1%}       (target ≤ 25 %)")
    print(f"    run complete in MLflow after exit       : {statistics.median(sync_after):6.2f} s   (median)")
    print(f"  MLflow on, tracking.mode=foreground       : {m_fg:6.2f} s   ratio {m_fg / m_off:.2f}×")
    print(f"    its MLflow share (≈1.2 s import a process): {(m_fg - m_off) / m_fg:6.1%}")


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    main()
