"""Off-policy evaluation: how another policy would have done, estimated from logged decisions.

Per logged decision i (pure numpy, one array entry each):

- μ_i — the logging policy's propensity: the probability with which it chose the logged action
  (the record's `decision.propensity`), in (0, 1];
- π_i — the target policy's probability of that same action in the same situation, in [0, 1];
- r_i — the reward observed for it;
- q̂_i — (doubly robust only) a reward model's prediction for the logged action;
- v̂_i — (doubly robust only) the reward model's expectation under the target policy,
  Σ_a π(a | x_i) q̂(x_i, a) (for a deterministic target: q̂ at its proposal).

With the importance weights w_i = π_i / μ_i and n decisions:

    IPS   = (1/n) Σ w_i r_i                          (inverse propensity scoring; unbiased)
    SNIPS = Σ w_i r_i / Σ w_i                        (self-normalised; consistent, small bias,
                                                      never outside the rewards' range)
    DR    = (1/n) Σ [ v̂_i + w_i (r_i − q̂_i) ]        (doubly robust; unbiased when the propensities
                                                      are right, whatever the reward model; lower
                                                      variance the better the model)
    ESS   = (Σ w_i)² / Σ w_i²                        (Kish's effective sample size of the weights:
                                                      n when every weight is equal, ≈ 1 when one
                                                      decision carries the estimate)

Assumptions: the logged propensities are the true probabilities of the logged actions given
everything the logging policy conditioned on; every action the target can take had μ > 0
(support) — where it had not, IPS/DR are biased and nothing in the log can show it; the
contexts and rewards do not depend on which policy is evaluated (see docs/ope.md for what a
learning policy's replay changes about that).

The 95 % intervals are participant-cluster bootstraps (`exorun.metrics.stats.cluster_bootstrap_ci`):
decisions of one person are not independent, so whole participants are resampled. Inputs that are
not finite, a μ ≤ 0 (or > 1), or a π outside [0, 1] are refused with a ValueError naming them.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from exorun.metrics.stats import cluster_bootstrap_ci

ESTIMATORS = ("ips", "snips", "dr")


def _array(name: str, values: ArrayLike) -> NDArray[np.float64]:
    try:
        a = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numbers, got {values!r}") from None
    if a.ndim != 1:
        raise ValueError(f"{name} must be a flat sequence of numbers (one per decision), got shape {a.shape}")
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        raise ValueError(f"{name} has {bad.size} non-finite value(s) (NaN or ±inf), first at decision {bad[0]}")
    return a


def check_inputs(
    mu: ArrayLike, pi: ArrayLike, reward: ArrayLike, *more: tuple[str, ArrayLike]
) -> tuple[NDArray[np.float64], ...]:
    """The per-decision arrays as float arrays, or ValueError naming what is wrong: different
    lengths, no decision, a non-finite value, μ ≤ 0 or > 1, π outside [0, 1]."""
    arrays = [_array("mu (logged propensity)", mu), _array("pi (target probability)", pi), _array("reward", reward)]
    arrays += [_array(name, values) for name, values in more]
    n = len(arrays[0])
    if n == 0:
        raise ValueError("no decisions: off-policy evaluation needs at least one logged decision")
    if any(len(a) != n for a in arrays):
        raise ValueError(f"the per-decision arrays differ in length: {[len(a) for a in arrays]}")
    mu_a, pi_a = arrays[0], arrays[1]
    if np.any(mu_a <= 0.0) or np.any(mu_a > 1.0):
        i = int(np.flatnonzero((mu_a <= 0.0) | (mu_a > 1.0))[0])
        raise ValueError(
            f"logged propensity mu = {float(mu_a[i])!r} at decision {i}: a logged action was chosen, so its "
            "probability lies in (0, 1]; a propensity ≤ 0 means the log or the logging policy is wrong"
        )
    if np.any(pi_a < 0.0) or np.any(pi_a > 1.0):
        i = int(np.flatnonzero((pi_a < 0.0) | (pi_a > 1.0))[0])
        raise ValueError(f"target probability pi = {float(pi_a[i])!r} at decision {i} is not a probability in [0, 1]")
    return tuple(arrays)


def importance_weights(mu: ArrayLike, pi: ArrayLike) -> NDArray[np.float64]:
    """w_i = π_i / μ_i (checked)."""
    m, p, _ = check_inputs(mu, pi, np.zeros(len(np.atleast_1d(mu))))
    return p / m


def effective_sample_size(weights: ArrayLike) -> float:
    """(Σ w)² / Σ w²; 0 when every weight is 0 (the target never takes a logged action)."""
    w = _array("weights", weights)
    if np.any(w < 0):
        raise ValueError("importance weights are never negative")
    sq = float(np.sum(w * w))
    return 0.0 if sq == 0.0 else float(np.sum(w)) ** 2 / sq


def ips(mu: ArrayLike, pi: ArrayLike, reward: ArrayLike) -> float:
    """Inverse propensity scoring: (1/n) Σ (π_i/μ_i) r_i."""
    m, p, r = check_inputs(mu, pi, reward)
    return float(np.mean(p / m * r))


def snips(mu: ArrayLike, pi: ArrayLike, reward: ArrayLike) -> float | None:
    """Self-normalised IPS: Σ w_i r_i / Σ w_i; None when Σ w = 0 (no logged action is the target's)."""
    m, p, r = check_inputs(mu, pi, reward)
    w = p / m
    total = float(np.sum(w))
    return None if total == 0.0 else float(np.sum(w * r)) / total


def doubly_robust(mu: ArrayLike, pi: ArrayLike, reward: ArrayLike, q_logged: ArrayLike, v_target: ArrayLike) -> float:
    """Doubly robust: (1/n) Σ [v̂_i + (π_i/μ_i)(r_i − q̂_i)]."""
    m, p, r, q, v = check_inputs(
        mu,
        pi,
        reward,
        ("q_logged (reward model, logged action)", q_logged),
        ("v_target (reward model under the target)", v_target),
    )
    return float(np.mean(v + p / m * (r - q)))


@dataclass(frozen=True)
class Estimate:
    """One estimator's value, its participant-bootstrap 95 % CI (None with fewer than two
    participants or when undefined), the weights' ESS and the number of decisions."""

    estimator: str
    value: float | None
    low: float | None
    high: float | None
    ess: float
    n: int

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _statistic(name: str):
    def stat(items: list[tuple[float, float, float, float]]) -> float | None:
        if not items:
            return None
        a = np.asarray(items, dtype=float)
        w, r, q, v = a[:, 0], a[:, 1], a[:, 2], a[:, 3]
        if name == "ips":
            return float(np.mean(w * r))
        if name == "snips":
            total = float(np.sum(w))
            return None if total == 0.0 else float(np.sum(w * r)) / total
        if name == "dr":
            return float(np.mean(v + w * (r - q)))
        if name == "on_policy":
            return float(np.mean(r))
        raise ValueError(f"unknown estimator {name!r}")

    return stat


def estimate_all(
    mu: ArrayLike,
    pi: ArrayLike,
    reward: ArrayLike,
    clusters: Sequence[Hashable] | None = None,
    q_logged: ArrayLike | None = None,
    v_target: ArrayLike | None = None,
    resamples: int = 2000,
    seed: int = 0,
    level: float = 0.95,
) -> dict[str, Estimate]:
    """IPS, SNIPS and (given q̂ and v̂) DR with cluster-bootstrap CIs, and `on_policy`: the plain
    mean of the logged rewards (the logging policy's own average, for comparison; ESS = n).

    `clusters`: one label per decision (the participant); None: each decision its own cluster."""
    more = [] if q_logged is None or v_target is None else [("q_logged", q_logged), ("v_target", v_target)]
    if (q_logged is None) != (v_target is None):
        raise ValueError("doubly robust needs both q_logged and v_target (or neither)")
    arrays = check_inputs(mu, pi, reward, *more)
    m, p, r = arrays[:3]
    n = len(m)
    q, v = (arrays[3], arrays[4]) if more else (np.zeros(n), np.zeros(n))
    labels = list(range(n)) if clusters is None else list(clusters)
    if len(labels) != n:
        raise ValueError(f"clusters has {len(labels)} labels for {n} decisions")
    w = p / m
    grouped: dict[Hashable, list[tuple[float, float, float, float]]] = {}
    for label, item in zip(labels, zip(w, r, q, v, strict=True), strict=True):
        grouped.setdefault(label, []).append(tuple(float(x) for x in item))
    groups = list(grouped.values())
    ess = effective_sample_size(w)
    out: dict[str, Estimate] = {}
    names = ["ips", "snips", *(["dr"] if more else []), "on_policy"]
    for name in names:
        value, lo, hi = cluster_bootstrap_ci(groups, _statistic(name), resamples=resamples, seed=seed, level=level)
        out[name] = Estimate(name, value, lo, hi, float(n) if name == "on_policy" else ess, n)
    return out
