"""LinUCB's batch refit (per-arm products) against the scatter-and-one-product method it replaced."""

import numpy as np
import pytest

from exorun.bandit import LinUCB


def scatter_refit(X: np.ndarray, arms: np.ndarray, rewards: np.ndarray, n_arms: int, ridge: float):
    """The replaced method, kept verbatim as the reference: (A, b, θ) of every arm."""
    n, d = X.shape
    scattered = np.zeros((n, n_arms, d))
    scattered[np.arange(n), arms] = X
    flat = scattered.reshape(n, n_arms * d)
    A = (flat.T @ X).reshape(n_arms, d, d) + ridge * np.eye(d)[None]
    b = (flat.T @ rewards).reshape(n_arms, d)
    theta = np.einsum("aij,aj->ai", np.linalg.inv(A), b)
    return A, b, theta


@pytest.mark.parametrize(
    ("n_arms", "d", "n", "used_arms", "seed"),
    [
        (7, 16, 2000, 7, 0),
        (13, 16, 300, 9, 1),  # arms 9–12 have no rows
        (4, 5, 3, 2, 2),  # fewer rows than arms
        (5, 3, 0, 0, 3),  # no rows at all: the ridge prior
    ],
)
def test_refit_equals_the_scatter_method(n_arms: int, d: int, n: int, used_arms: int, seed: int):
    rng = np.random.default_rng(seed)
    X = rng.normal(0, 1, (n, d))
    arms = rng.integers(0, max(used_arms, 1), n)
    rewards = rng.uniform(-1, 1, n)
    ridge = 0.7
    A, b, theta = scatter_refit(X, arms, rewards, n_arms, ridge)
    bandit = LinUCB(n_arms, d, alpha=0.5, ridge=ridge).fit(X, arms, rewards)
    np.testing.assert_allclose(np.linalg.inv(bandit.A_inv), A, rtol=0, atol=1e-9)
    np.testing.assert_allclose(bandit.b, b, rtol=0, atol=1e-9)
    np.testing.assert_allclose(bandit.theta, theta, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(bandit.counts, np.bincount(arms, minlength=n_arms))
    for a in range(used_arms, n_arms):  # an arm without rows is exactly the prior
        np.testing.assert_array_equal(bandit.A_inv[a], np.eye(d) / ridge)
        np.testing.assert_array_equal(bandit.theta[a], np.zeros(d))


def test_refit_sums_equal_the_scatter_sums():
    from exorun.bandit.linucb import per_arm_sums

    rng = np.random.default_rng(4)
    X = (rng.random((500, 16)) < 0.3).astype(float)
    arms = rng.choice([0, 2, 5], 500)  # arms 1, 3, 4, 6 empty
    rewards = rng.uniform(-1, 1, 500)
    A, b, _ = scatter_refit(X, arms, rewards, 7, ridge=1.0)
    gram, sums = per_arm_sums(X, arms, rewards, np.bincount(arms, minlength=7))
    np.testing.assert_allclose(gram + np.eye(16)[None], A, rtol=0, atol=1e-9)
    np.testing.assert_allclose(sums, b, rtol=0, atol=1e-9)
