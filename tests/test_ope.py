"""Off-policy estimators (exorun.metrics.ope) on synthetic logs with known values, and the
propensities the frameworks record (F1/F2, F3, random_mask)."""

from __future__ import annotations

import numpy as np
import pytest

from exorun.metrics import ope

# A contextual bandit: 3 contexts (probabilities P_X), 4 actions, known mean rewards.
P_X = np.array([0.5, 0.3, 0.2])
MEANS = np.array(
    [
        [0.2, -0.5, 0.8, 0.0],
        [-0.3, 0.6, 0.1, -0.8],
        [0.9, 0.0, -0.6, 0.3],
    ]
)
NOISE_SD = 0.5
# The logging policy: stochastic, every action has support, and it favours actions the target
# avoids (so an unweighted average is far from the target's value).
LOGGING = np.array(
    [
        [0.40, 0.35, 0.10, 0.15],
        [0.50, 0.10, 0.20, 0.20],
        [0.10, 0.30, 0.40, 0.20],
    ]
)
# The target policy: a different stochastic one.
TARGET = np.array(
    [
        [0.10, 0.10, 0.70, 0.10],
        [0.10, 0.60, 0.20, 0.10],
        [0.60, 0.10, 0.10, 0.20],
    ]
)
TRUE_VALUE = float(np.sum(P_X[:, None] * TARGET * MEANS))
LOGGING_VALUE = float(np.sum(P_X[:, None] * LOGGING * MEANS))
LOGS, N = 3000, 150


def draw_logs(seed: int = 0, logs: int = LOGS, n: int = N):
    """`logs` independent logs of n decisions: context, action, μ, π, reward (each (logs, n))."""
    rng = np.random.default_rng(seed)
    x = rng.choice(3, size=(logs, n), p=P_X)
    u = rng.random((logs, n))
    a = (u[..., None] > np.cumsum(LOGGING[x], axis=-1)).sum(axis=-1)
    mu, pi = LOGGING[x, a], TARGET[x, a]
    r = MEANS[x, a] + rng.normal(0.0, NOISE_SD, (logs, n))
    return x, a, mu, pi, r


def per_log(fn, *arrays):
    return np.array([fn(*(arr[k] for arr in arrays)) for k in range(arrays[0].shape[0])])


def within_mc_error(estimates: np.ndarray, value: float, z: float = 4.0) -> bool:
    se = estimates.std(ddof=1) / np.sqrt(len(estimates))
    return abs(estimates.mean() - value) <= z * se


@pytest.fixture(scope="module")
def logs():
    return draw_logs()


def test_the_synthetic_values_differ():
    # the check below would prove nothing if the logging policy already had the target's value
    assert abs(TRUE_VALUE - LOGGING_VALUE) > 0.3


def test_ips_is_unbiased_and_the_naive_average_is_not(logs):
    _, _, mu, pi, r = logs
    est = per_log(ope.ips, mu, pi, r)
    assert within_mc_error(est, TRUE_VALUE)
    naive = r.mean(axis=1)  # the logged rewards' average: the logging policy's value, not the target's
    assert not within_mc_error(naive, TRUE_VALUE)
    assert within_mc_error(naive, LOGGING_VALUE)


def test_dropping_the_importance_weights_is_biased(logs):
    _, _, mu, pi, r = logs
    # the weights with μ dropped (π alone) and with the propensities taken as uniform: both wrong
    assert not within_mc_error(per_log(lambda p, rr: float(np.mean(p * rr)), pi, r), TRUE_VALUE)
    uniform = np.full_like(mu, 0.25)
    assert not within_mc_error(per_log(ope.ips, uniform, pi, r), TRUE_VALUE)


def test_snips_is_consistent(logs):
    _, _, mu, pi, r = logs
    est = per_log(ope.snips, mu, pi, r)
    assert abs(est.mean() - TRUE_VALUE) < 0.02  # small-sample bias only
    _, _, mu_l, pi_l, r_l = draw_logs(seed=1, logs=5, n=40_000)
    big = per_log(ope.snips, mu_l, pi_l, r_l)
    assert np.all(np.abs(big - TRUE_VALUE) < 0.02)


def test_dr_is_unbiased_with_a_wrong_model_and_tighter_with_a_good_one(logs):
    x, a, mu, pi, r = logs
    expected_under_target = (TARGET * MEANS).sum(axis=1)  # Σ_a π(a|x) m(x, a)
    # a good model: the true means
    good = per_log(ope.doubly_robust, mu, pi, r, MEANS[x, a], expected_under_target[x])
    # a wrong model: everything predicted +0.7 and the actions' means shuffled
    wrong_q = np.roll(MEANS, 1, axis=1) + 0.7
    wrong = per_log(ope.doubly_robust, mu, pi, r, wrong_q[x, a], (TARGET * wrong_q).sum(axis=1)[x])
    assert within_mc_error(good, TRUE_VALUE)
    assert within_mc_error(wrong, TRUE_VALUE)
    # and the reward model alone (the "direct method") with the wrong model is biased: DR corrects it
    assert not within_mc_error((TARGET * wrong_q).sum(axis=1)[x].mean(axis=1), TRUE_VALUE)
    ips = per_log(ope.ips, mu, pi, r)
    assert good.var() < 0.5 * ips.var()
    assert good.var() < wrong.var()


def test_estimate_all_table_and_cluster_bootstrap(logs):
    x, a, mu, pi, r = logs
    clusters = [f"p{i % 6}" for i in range(N)]
    out = ope.estimate_all(
        mu[0], pi[0], r[0], clusters, MEANS[x[0], a[0]], (TARGET * MEANS).sum(axis=1)[x[0]], resamples=300
    )
    assert set(out) == {"ips", "snips", "dr", "on_policy"}
    for e in out.values():
        assert e.low is not None and e.low <= e.value <= e.high and e.n == N
    w = pi[0] / mu[0]
    assert out["ips"].ess == pytest.approx(w.sum() ** 2 / (w * w).sum()) and out["ips"].ess < N
    assert out["on_policy"].value == pytest.approx(r[0].mean()) and out["on_policy"].ess == N
    assert out["ips"].value == pytest.approx(ope.ips(mu[0], pi[0], r[0]))
    # one participant: no interval (a bootstrap of one cluster says nothing)
    single = ope.estimate_all(mu[0], pi[0], r[0], ["p1"] * N, resamples=100)
    assert single["ips"].low is None and "dr" not in single


def test_effective_sample_size():
    assert ope.effective_sample_size([1, 1, 1, 1]) == pytest.approx(4)
    assert ope.effective_sample_size([4, 0, 0, 0]) == pytest.approx(1)
    assert ope.effective_sample_size([0, 0]) == 0.0
    assert ope.snips([0.5, 0.5], [0.0, 0.0], [1.0, 1.0]) is None


@pytest.mark.parametrize(
    ("mu", "pi", "r", "words"),
    [
        ([0.5, 0.0], [0.5, 0.5], [1.0, 1.0], "propensity mu = 0.0"),
        ([0.5, -0.1], [0.5, 0.5], [1.0, 1.0], "propensity mu = -0.1"),
        ([0.5, 1.5], [0.5, 0.5], [1.0, 1.0], "propensity mu = 1.5"),
        ([0.5, 0.5], [0.5, 1.2], [1.0, 1.0], "target probability pi = 1.2"),
        ([0.5, 0.5], [-0.2, 0.5], [1.0, 1.0], "target probability pi = -0.2"),
        ([0.5, float("nan")], [0.5, 0.5], [1.0, 1.0], "mu (logged propensity) has 1 non-finite"),
        ([0.5, 0.5], [0.5, 0.5], [1.0, float("inf")], "reward has 1 non-finite"),
        ([0.5, 0.5], [0.5], [1.0, 1.0], "differ in length"),
        ([], [], [], "no decisions"),
    ],
)
def test_refusals(mu, pi, r, words):
    for fn in (ope.ips, ope.snips):
        with pytest.raises(ValueError, match=words.replace("(", r"\(").replace(")", r"\)")):
            fn(mu, pi, r)


def test_dr_refuses_a_non_finite_reward_model():
    with pytest.raises(ValueError, match="q_logged"):
        ope.doubly_robust([0.5], [0.5], [1.0], [float("nan")], [0.0])
    with pytest.raises(ValueError, match="both q_logged and v_target"):
        ope.estimate_all([0.5], [0.5], [1.0], q_logged=[0.0])


# -- the propensities the frameworks record ------------------------------------------------------


def _f3(cls=None, **kw):
    from exorun.bandit.arms import ArmGrid
    from exorun.bandit.context import ContextEncoder
    from exorun.frameworks.f3 import F3Policy

    args = dict(
        scale_grid=ArmGrid(0, 30, 7), delay_grid=ArmGrid(0, 0.3, 7), encoder=ContextEncoder(), alpha=0.5,
        ridge=1.0, mask_mode="strict", credit="acted", seed=3,
    )  # fmt: skip
    return (cls or F3Policy)(**{**args, **kw})


REQUESTS = [
    ("scale", "increase"),
    ("delay", "decrease"),
    ("both", "increase"),
    ("none", "none"),
]


def _interpretation(what: str, direction: str):
    from exorun.interpret.schema import Interpretation

    return Interpretation(what, direction, "ramp_ascent", "gentle", "high", "indoor")


def test_f3_propensity_is_one_over_the_tied_arms_and_action_probability_agrees():
    from itertools import product

    from exorun.types import Params
    from tests.records import make_record

    f3 = _f3()
    history = [
        make_record(iteration=i + 1, likert=k, params_after=Params(s, 0.15))
        for i, (k, s) in enumerate([(6, 20.0), (2, 25.0), (3, 10.0)])
    ]
    for warm in (False, True):
        f3.rebuild(history if warm else [])
        for what, direction in REQUESTS:
            it, now = _interpretation(what, direction), Params(15.0, 0.15)
            d = f3.propose(it, now, "L1/T0/I1")
            p = d.detail["propensity"]
            assert 0 < p <= 1 and f3.action_probability(it, now, "L1/T0/I1", d.params) == pytest.approx(p)
            # the probabilities over every setting the bandits can reach sum to 1, and each is 0 or p-sized
            grid = [float(v) for v in f3.grids["scale"].values], [float(v) for v in f3.grids["delay"].values]
            settings = [Params(s, t) for s, t in product(grid[0] + [15.0], grid[1] + [0.15])]
            settings = list(dict.fromkeys(settings))
            total = sum(f3.action_probability(it, now, "x", s) for s in settings)
            assert total == pytest.approx(1.0)
            # a parameter no bandit acts on must keep its value
            if what == "scale":
                assert f3.action_probability(it, now, "x", Params(d.params.scale_pct, 0.2)) == 0.0
            # a setting between arms is never proposed
            assert f3.action_probability(it, now, "x", Params(12.5, 0.125)) == 0.0
    cold = _f3()
    d = cold.propose(_interpretation("scale", "increase"), Params(15.0, 0.15), "L1/T0/I1")
    assert d.detail["propensity"] == pytest.approx(1 / d.detail["mask_size"]["scale"])  # a cold bandit: all tie


def test_random_mask_propensity_is_one_over_the_mask_per_acted_parameter():
    from exorun.frameworks.f3 import RandomInMaskPolicy
    from exorun.types import Params
    from tests.records import make_record

    policy = _f3(RandomInMaskPolicy)
    policy.rebuild([make_record(likert=7)])
    for what, direction in REQUESTS:
        it, now = _interpretation(what, direction), Params(15.0, 0.15)
        d = policy.propose(it, now, "L1/T0/I2")
        expected = float(np.prod([1 / m for m in d.detail["mask_size"].values()]))
        assert d.detail["propensity"] == pytest.approx(expected)
        assert policy.action_probability(it, now, "L1/T0/I2", d.params) == pytest.approx(expected)


def test_f1_f2_are_deterministic():
    from exorun.frameworks.recommender import ValueProposalPolicy
    from exorun.interpret.schema import Interpretation
    from exorun.types import Params

    policy = ValueProposalPolicy("f2", exemplars=True, loop=True, max_iterations=2)
    it = Interpretation("scale", "increase", "ramp_ascent", "gentle", "high", "indoor", scale_pct=20.0)
    now = Params(15.0, 0.15)
    d = policy.propose(it, now, "L1/T0/I1")
    assert d.detail["propensity"] == 1.0 and d.params == Params(20.0, 0.15)
    assert policy.action_probability(it, now, "x", Params(20.0, 0.15)) == 1.0
    assert policy.action_probability(it, now, "x", Params(20.0 + 1e-12, 0.15)) == 1.0
    assert policy.action_probability(it, now, "x", Params(25.0, 0.15)) == 0.0


# -- the replay from a study's logs (end to end) -------------------------------------------------


@pytest.fixture(scope="module")
def tiny_study(tmp_path_factory):
    """A two-participant, one-lap F3 study (in-process, ~5 s)."""
    from hydra import compose, initialize_config_dir
    from rich.console import Console

    from exorun.app.study import run_study
    from tests.conftest import CONF

    d = tmp_path_factory.mktemp("ope") / "study"
    overrides = ["protocol=pilot_flat", "tracking=none", "study.frameworks=[f3]", "study.participants=[p1,p2]"]
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("config", overrides=[*overrides, "track.laps=1"])
        run_study(cfg, d, d.parent, ["track.laps=1"], Console(quiet=True), show_progress=False)
    return d


@pytest.mark.slow
def test_f3_evaluated_on_its_own_log_reproduces_the_on_policy_average(tiny_study):
    from exorun.app import ope as app_ope

    out = app_ope.evaluate([tiny_study], ["framework=f3"], resamples=200)
    rows = out["per_decision"]
    assert rows and all(r["pi"] == pytest.approx(r["mu"], abs=1e-12) for r in rows)  # an identical replay
    assert out["support"]["pi_zero"] == 0 and out["support"]["pi_equals_mu"] == len(rows)
    for target in ("reward", "satisfied"):
        est = out["estimates"][target]
        assert est["ips"]["value"] == pytest.approx(est["on_policy"]["value"])
        assert est["snips"]["value"] == pytest.approx(est["on_policy"]["value"])
        assert est["ips"]["ess"] == pytest.approx(len(rows))
        assert est["dr"]["value"] is not None and np.isfinite(est["dr"]["value"])
    assert all(r["q"] is not None and -1 <= r["q"]["reward"] <= 1 for r in rows)


@pytest.mark.slow
def test_random_mask_gets_a_finite_estimate_with_a_smaller_ess(tiny_study, capsys):
    import json

    from exorun.app.report_cli import main as report_main

    assert report_main(["--ope", str(tiny_study), "framework=random_mask", "--resamples", "200"]) == 0
    shown = capsys.readouterr().out
    assert "IPS" in shown and "SNIPS" in shown and "DR" in shown and "logged (on-policy)" in shown
    out = json.loads((tiny_study / "ope_random_mask.json").read_text())
    est = out["estimates"]["reward"]
    assert all(np.isfinite(est[k]["value"]) for k in ("ips", "snips", "dr", "on_policy"))
    assert est["ips"]["ess"] < est["on_policy"]["n"]
    assert out["target"]["framework"] == "random_mask" and out["logging_frameworks"] == ["f3"]


@pytest.mark.slow
def test_a_log_without_propensities_is_refused(tiny_study, tmp_path, capsys):
    import json
    import shutil

    from exorun.app.report_cli import main as report_main

    old = tmp_path / "old_study"
    shutil.copytree(tiny_study, old)
    for f in (old / "sessions").glob("*/interactions.jsonl"):
        lines = [json.loads(x) for x in f.read_text().splitlines()]
        for r in lines:
            r["decision"].pop("propensity", None)
        f.write_text("".join(json.dumps(r) + "\n" for r in lines))
    assert report_main(["--ope", str(old), "framework=f3", "--reward-model", "none"]) == 2
    err = capsys.readouterr().err
    assert "no logged propensities" in err and "Traceback" not in err
    assert not (old / "ope_f3.json").exists()
    # and no target: named, refused
    assert report_main(["--ope", str(tiny_study)]) == 2
    assert "framework=<name>" in capsys.readouterr().err
