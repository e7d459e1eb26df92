import numpy as np
import pytest

from exorun.bandit import LinUCB
from exorun.bandit.arms import ArmGrid


def test_known_small_case():
    # One arm, 1-d context x = 1, ridge 1: A = 1 + n, b = Σr, θ = b / A, width = 1/sqrt(A).
    b = LinUCB(1, 1, alpha=2.0, ridge=1.0)
    for r in (1.0, 0.5, -0.5):
        b.update([1.0], 0, r)
    A = 1 + 3
    expected = (1.0 / A) + 2.0 * (1 / np.sqrt(A))
    assert b.scores([1.0])[0] == pytest.approx(expected, abs=1e-12)


def test_cold_bandit_scores_are_the_prior_width():
    b = LinUCB(3, 4, alpha=0.5, ridge=2.0)
    x = np.array([1.0, 0, 1, 0])
    np.testing.assert_allclose(b.scores(x), 0.5 * np.sqrt(x @ x / 2.0))


def test_learns_the_better_arm():
    rng = np.random.default_rng(0)
    b = LinUCB(3, 2, alpha=0.1)
    x = np.array([1.0, 1.0])
    for _ in range(200):
        arm = int(rng.integers(3))
        b.update(x, arm, [-1.0, 0.8, 0.0][arm] + rng.normal(0, 0.1))
    assert b.select(x) == 1


def test_mask_restricts_selection():
    b = LinUCB(4, 1, alpha=0.0)
    b.update([1.0], 3, 1.0)
    assert b.select([1.0]) == 3
    assert b.select([1.0], mask=[True, True, False, False]) in (0, 1)
    with pytest.raises(ValueError, match="every arm"):
        b.select([1.0], mask=[False] * 4)


def test_batch_refit_equals_incremental_updates():
    rng = np.random.default_rng(42)
    n_arms, d, n = 7, 16, 2000
    X = (rng.random((n, d)) < 0.3).astype(float)
    X[:, 0] = 1.0
    arms = rng.integers(0, n_arms, n)
    rewards = rng.uniform(-1, 1, n)
    inc = LinUCB(n_arms, d, alpha=0.7, ridge=1.0)
    for x, a, r in zip(X, arms, rewards, strict=True):
        inc.update(x, int(a), float(r))
    batch = LinUCB(n_arms, d, alpha=0.7, ridge=1.0).fit(X, arms, rewards)
    for x in X[:50]:
        np.testing.assert_allclose(inc.scores(x), batch.scores(x), rtol=0, atol=1e-9)
    np.testing.assert_array_equal(inc.counts, batch.counts)


@pytest.mark.parametrize("kwargs", [{"n_arms": 0}, {"n_features": 0}, {"alpha": -1}, {"ridge": 0}])
def test_rejects_bad_parameters(kwargs):
    args = {"n_arms": 2, "n_features": 2, **kwargs}
    with pytest.raises(ValueError):
        LinUCB(**args)


def test_direction_masks():
    g = ArmGrid(0.0, 30.0, 7)  # 0, 5, ..., 30
    assert g.direction_mask("increase", 15.0, "inclusive").tolist() == [0, 0, 0, 1, 1, 1, 1]
    assert g.direction_mask("increase", 15.0, "strict").tolist() == [0, 0, 0, 0, 1, 1, 1]
    assert g.direction_mask("decrease", 15.0, "strict").tolist() == [1, 1, 1, 0, 0, 0, 0]
    assert g.direction_mask("decrease", 12.0, "strict").tolist() == [1, 1, 1, 0, 0, 0, 0]
    assert g.direction_mask("increase", 15.0, "off").all()
    assert g.direction_mask("none", 15.0, "strict").all()
    # At the end of the range a request cannot leave it: only the nearest arm remains.
    assert g.direction_mask("increase", 30.0, "strict").tolist() == [0, 0, 0, 0, 0, 0, 1]
