"""Foundation benchmark (issue 2): bandit hot path vs a bare numpy Sherman–Morrison floor
doing the same work (θ cached per arm, updated on learn; the old floor that recomputed θ on every
select beside it), batch refit against the method it replaced and an einsum at 1 and 2 BLAS
threads, all in one run. (A default session with MLflow on and off: bench/bench_tracking.py.)

The bandit and refit parts run under threadpoolctl's limit for their own block only (the session
processes below keep their defaults), interleaved repetitions, wall and CPU time, median (min–max).

    python bench/bench_foundation.py            # or: make bench
"""

from __future__ import annotations

import os
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from exorun.bandit import LinUCB

sys.path.insert(0, str(Path(__file__).resolve().parent))
import measure

N_ARMS, N_FEATURES, ALPHA = 7, 16, 0.6
N_DECISIONS, REPEATS = 2000, 21


class BareLinUCB:
    """The old floor: textbook disjoint LinUCB in plain numpy with Sherman–Morrison updates,
    recomputing every arm's θ = A⁻¹b on each select (work exorun does not do: it caches θ)."""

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


class CachedBareLinUCB(BareLinUCB):
    """The floor: the same work as exorun's LinUCB in the fewest numpy calls: θ cached per arm,
    recomputed for the learning arm only."""

    def __init__(self, n_arms: int, d: int, alpha: float):
        super().__init__(n_arms, d, alpha)
        self.theta = np.zeros((n_arms, d))

    def select(self, x):
        Ax = self.A_inv @ x
        return int(np.argmax(self.theta @ x + self.alpha * np.sqrt(Ax @ x)))

    def update(self, x, arm, r):
        super().update(x, arm, r)
        self.theta[arm] = self.A_inv[arm] @ self.b[arm]


def contexts(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    X = np.zeros((n, N_FEATURES))
    X[:, 0] = 1
    X[np.arange(n), 1 + rng.integers(0, 6, n)] = 1
    X[np.arange(n), 7 + rng.integers(0, 4, n)] = 1
    X[np.arange(n), 11 + rng.integers(0, 5, n)] = 1
    return X


def decisions(make: Callable[[], object], X: np.ndarray, rewards: np.ndarray) -> Callable[[], measure.Sample]:
    """One repetition: a fresh bandit walks every context (select, then learn its reward);
    wall and CPU per decision."""

    def run() -> measure.Sample:
        bandit = make()

        def walk() -> None:
            for x, r in zip(X, rewards, strict=True):
                bandit.update(x, bandit.select(x), r)

        s = measure.timed(walk)
        return measure.Sample(s.wall_s / len(X), s.cpu_s / len(X))

    return run


def scatter_refit(X: np.ndarray, arms: np.ndarray, rewards: np.ndarray) -> tuple[np.ndarray, ...]:
    """exorun's refit before issue 18: each row scattered into its arm's block of an (n, arms·d)
    matrix, then one BLAS product for every arm's XᵀX (n_arms times the multiply-adds, on zeros)."""
    n, d = X.shape
    scattered = np.zeros((n, N_ARMS, d))
    scattered[np.arange(n), arms] = X
    flat = scattered.reshape(n, N_ARMS * d)
    A_inv = np.linalg.inv((flat.T @ X).reshape(N_ARMS, d, d) + np.eye(d)[None])
    b = (flat.T @ rewards).reshape(N_ARMS, d)
    return A_inv, b, np.einsum("aij,aj->ai", A_inv, b)


def einsum_refit(X: np.ndarray, arms: np.ndarray, rewards: np.ndarray) -> tuple[np.ndarray, ...]:
    """The same sums as one einsum over a one-hot arm matrix (the comparison the old comment made)."""
    onehot = np.eye(N_ARMS)[arms]
    A_inv = np.linalg.inv(np.einsum("na,ni,nj->aij", onehot, X, X) + np.eye(X.shape[1])[None])
    b = np.einsum("na,ni,n->ai", onehot, X, rewards)
    return A_inv, b, np.einsum("aij,aj->ai", A_inv, b)


def exorun_refit(X: np.ndarray, arms: np.ndarray, rewards: np.ndarray) -> tuple[np.ndarray, ...]:
    bandit = LinUCB(N_ARMS, N_FEATURES, alpha=ALPHA).fit(X, arms, rewards)
    return bandit.A_inv, bandit.b, bandit.theta


def refits(fn: Callable[..., object], X, arms, rewards, per_block: int) -> Callable[[], measure.Sample]:
    """One repetition: `per_block` refits; wall and CPU per refit."""

    def run() -> measure.Sample:
        s = measure.timed(lambda: [fn(X, arms, rewards) for _ in range(per_block)])
        return measure.Sample(s.wall_s / per_block, s.cpu_s / per_block)

    return run


def row(label: str, samples: list[measure.Sample], note: str = "") -> str:
    wall, cpu = (measure.spread([getattr(s, k) for s in samples], 1e6, ".1f") for k in ("wall_s", "cpu_s"))
    return f"  {label:46s}: wall {wall:24}  CPU {cpu:24}  {note}"


def times_faster(base: float, value: float) -> str:
    return f"{base / value:.2f}× faster" if value <= base else f"{value / base:.1f}× slower"


def bandit_bench() -> None:
    X = contexts(N_DECISIONS)
    rewards = np.random.default_rng(1).uniform(-1, 1, len(X))
    old, floor, ours = "bare numpy, θ recomputed per select", "bare numpy, θ cached per arm", "exorun LinUCB"
    cases = {
        old: decisions(lambda: BareLinUCB(N_ARMS, N_FEATURES, ALPHA), X, rewards),
        floor: decisions(lambda: CachedBareLinUCB(N_ARMS, N_FEATURES, ALPHA), X, rewards),
        ours: decisions(lambda: LinUCB(N_ARMS, N_FEATURES, alpha=ALPHA), X, rewards),
    }
    with threadpool_limits(1):  # a decision is one thread's work; the sessions below keep their defaults
        print(f"\n{measure.machine_line(threads=1)}")
        got = measure.interleaved(cases, REPEATS)
        sel, upd = time_select_update(LinUCB(N_ARMS, N_FEATURES, alpha=ALPHA), X)
    med = {name: measure.median([s.wall_s for s in samples]) for name, samples in got.items()}
    print(
        f"bandit ({N_ARMS} arms, {N_FEATURES} features), per decision (select + update, {N_DECISIONS} decisions), "
        f"µs: median (min–max) of {REPEATS} interleaved repetitions, 1 BLAS thread"
    )
    print(row(f"old floor: {old}", got[old], f"exorun at {med[ours] / med[old]:.2f}× its time (before)"))
    print(row(f"floor: {floor}", got[floor], "(baseline)"))
    print(row(ours, got[ours], f"ratio {med[ours] / med[floor]:.2f}× the floor's time (target ≤ 3×)"))
    print(f"    of which select {sel:.1f} µs, update {upd:.1f} µs (median per call)")
    print(f"  {measure.machine_line()}")
    for base, case, note in (
        (floor, "LinUCB select+update", "same work: θ cached in both; 1 BLAS thread; target ≤ 3× the floor's time"),
        (old, "LinUCB select+update, old floor", "the old floor recomputes every θ each select: not the same work"),
    ):
        measure.record(
            "foundation", case, baseline=base, baseline_value=med[base], value=med[ours], unit="s", note=note
        )  # fmt: skip


def refit_bench() -> None:
    X = contexts(N_DECISIONS)
    rewards = np.random.default_rng(1).uniform(-1, 1, len(X))
    arms = np.random.default_rng(2).integers(0, N_ARMS, len(X))
    methods = {
        "scatter + one product (exorun before)": (scatter_refit, 10),
        "one-hot einsum": (einsum_refit, 2),
        "per-arm Xaᵀ Xa (exorun now)": (exorun_refit, 10),
    }
    results = [fn(X, arms, rewards) for fn, _ in methods.values()]
    gap = max(np.abs(r - q).max() for res in results[1:] for r, q in zip(res, results[0], strict=True))
    cases = {name: refits(fn, X, arms, rewards, per_block) for name, (fn, per_block) in methods.items()}
    before, now = "scatter + one product (exorun before)", "per-arm Xaᵀ Xa (exorun now)"
    print(
        f"\nbatch refit from {N_DECISIONS:,} interactions (A⁻¹, b, θ of {N_ARMS} arms; the three agree to "
        f"{gap:.1e}), µs: median (min–max) of 11 interleaved repetitions (target ≤ 1 ms)"
    )
    # One thread count at a time, 1 first: OpenBLAS's idle workers spin for a while after a
    # threaded product, and that CPU would land on whichever case ran next.
    for t in (1, 2):
        with threadpool_limits(t):
            print(f"  {measure.machine_line(threads=t)}")
            got = measure.interleaved(cases, 11)
        base = measure.median([s.wall_s for s in got[before]])
        for name in methods:
            m = measure.median([s.wall_s for s in got[name]])
            print(row(name, got[name], "(baseline)" if name == before else times_faster(base, m)))
        measure.record(
            "foundation", f"batch refit, {t} BLAS thread{'s' * (t > 1)}", baseline="scatter + one product (before)",
            baseline_value=base, value=measure.median([s.wall_s for s in got[now]]), unit="s",
            note="target ≤ 1 ms" if t == 1 else "OpenBLAS may spread the one big product over 2 threads",
        )  # fmt: skip
    print(f"  {measure.machine_line()}")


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


def main() -> None:
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"python {platform.python_version()}, numpy {np.__version__}"
    )
    bandit_bench()
    refit_bench()


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    main()
