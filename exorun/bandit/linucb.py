"""Disjoint LinUCB (Li et al., 2010) with an allocation-light Sherman–Morrison hot path.

Each arm a keeps A_a = ridge·I + Σ x xᵀ and b_a = Σ r x. We store A_a⁻¹ and θ_a = A_a⁻¹ b_a
directly so `scores` is two small matrix products and `update` is one rank-1 correction,
instead of re-inverting (MABWiser re-inverts and deep-copies on every partial fit).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


class LinUCB:
    """Disjoint LinUCB over `n_arms` arms and `n_features`-dimensional contexts."""

    def __init__(self, n_arms: int, n_features: int, alpha: float = 1.0, ridge: float = 1.0):
        if n_arms < 1:
            raise ValueError(f"n_arms must be >= 1, got {n_arms}")
        if n_features < 1:
            raise ValueError(f"n_features must be >= 1, got {n_features}")
        if alpha < 0:
            raise ValueError(f"alpha must be >= 0, got {alpha}")
        if ridge <= 0:
            raise ValueError(f"ridge must be > 0, got {ridge}")
        self.n_arms = n_arms
        self.n_features = n_features
        self.alpha = float(alpha)
        self.ridge = float(ridge)
        self.reset()

    def reset(self) -> None:
        """Forget everything: every arm back to the ridge prior."""
        d = self.n_features
        self.A_inv: Array = np.repeat(np.eye(d)[None] / self.ridge, self.n_arms, axis=0)
        self.b: Array = np.zeros((self.n_arms, d))
        self.theta: Array = np.zeros((self.n_arms, d))
        self.counts = np.zeros(self.n_arms, dtype=np.int64)

    def fit(self, X: ArrayLike, arms: ArrayLike, rewards: ArrayLike) -> LinUCB:
        """Batch refit from a whole history (replaces the current state)."""
        X = np.asarray(X, dtype=np.float64).reshape(-1, self.n_features)
        arms = np.asarray(arms, dtype=np.int64).reshape(-1)
        rewards = np.asarray(rewards, dtype=np.float64).reshape(-1)
        if not (len(X) == len(arms) == len(rewards)):
            raise ValueError("X, arms and rewards must have the same length")
        if len(arms) and (arms.min() < 0 or arms.max() >= self.n_arms):
            raise ValueError(f"arm indices must lie in [0, {self.n_arms})")
        d = self.n_features
        self.counts = np.bincount(arms, minlength=self.n_arms).astype(np.int64)
        gram, self.b = per_arm_sums(X, arms, rewards, self.counts)
        self.A_inv = np.linalg.inv(gram + self.ridge * np.eye(d)[None])
        self.theta = np.einsum("aij,aj->ai", self.A_inv, self.b)
        return self

    def update(self, x: ArrayLike, arm: int, reward: float) -> None:
        """One observation: rank-1 Sherman–Morrison update of arm `arm`."""
        x = np.asarray(x, dtype=np.float64)
        Ainv = self.A_inv[arm]
        Ax = Ainv @ x
        Ainv -= np.outer(Ax, Ax) / (1.0 + x @ Ax)
        self.b[arm] += reward * x
        self.theta[arm] = Ainv @ self.b[arm]
        self.counts[arm] += 1

    def scores(self, x: ArrayLike) -> Array:
        """Upper confidence bound of every arm for context `x`."""
        x = np.asarray(x, dtype=np.float64)
        Ax = self.A_inv @ x
        width = np.sqrt(np.maximum(Ax @ x, 0.0))
        return self.theta @ x + self.alpha * width

    def select(self, x: ArrayLike, mask: ArrayLike | None = None) -> int:
        """Arm with the highest UCB among those allowed by `mask` (ties → lowest index)."""
        s = self.scores(x)
        if mask is not None:
            allowed = np.asarray(mask, dtype=bool)
            if allowed.shape != (self.n_arms,):
                raise ValueError(f"mask must have shape ({self.n_arms},)")
            if not allowed.any():
                raise ValueError("mask excludes every arm")
            s = np.where(allowed, s, -np.inf)
        return int(np.argmax(s))


def per_arm_sums(X: Array, arms: NDArray[np.int64], rewards: Array, counts: NDArray[np.int64]) -> tuple[Array, Array]:
    """(Σ x xᵀ, Σ r x) of each arm's rows: (n_arms, d, d), (n_arms, d); zeros for an arm without rows.

    One product per arm over its own rows (sorted so each arm's rows are contiguous, the reward
    as an extra column so XᵀX and Xᵀr come out of the same product). This does n·d² multiply-adds;
    the earlier scatter into an (n, arms·d) matrix did n_arms times that, mostly on zeros: 1.3–2.6×
    slower on one thread, and, being one large product that OpenBLAS spreads over its threads,
    5–25 ms against ≈ 1 ms on two threads of a loaded 2-core machine (bench/bench_foundation.py).
    """
    d = X.shape[1]
    rows = np.empty((len(arms), d + 1))
    order = np.argsort(arms, kind="stable")
    rows[:, :d] = X[order]
    rows[:, d] = rewards[order]
    sums = np.empty((len(counts), d, d + 1))
    ends = np.cumsum(counts)
    for a, (lo, hi) in enumerate(zip(ends - counts, ends, strict=True)):
        np.dot(rows[lo:hi, :d].T, rows[lo:hi], out=sums[a])
    return np.ascontiguousarray(sums[:, :, :d]), np.ascontiguousarray(sums[:, :, d])
