"""`exorun-report --ope STUDY_DIR... framework=NAME`: how another policy would have done on a
study's logged decisions (off-policy evaluation; docs/ope.md).

Per participant, session by session in the order the study ran them, the target policy is built
as that session would have built it (the study's own config with `framework=` and any further
overrides composed in, the session's seed) and rebuilt from the participant's history before the
session (`rebuild`, filtered as `framework.learn_from` says). Then, record by record: a record
whose decision logged a `propensity` (μ) and was a policy step (not `no_change`) gets π = the
target's `action_probability` of the logged setting in the logged situation; then the target
learns from the record (`learn`), exactly as the session lets the logging policy learn. This is
the standard replay approximation for a learning policy: the target learns from the logging
policy's trajectory, and the situations of later steps (the setting carried over, the next
request) depend on the logging policy's earlier choices, not on the target's.

Rewards: the record's `reward` ((Likert − 4)/3, in [−1, 1]) and, as a second target, satisfaction
(Likert ≥ 5). IPS, SNIPS and DR (`exorun.metrics.ope`) with participant-bootstrap 95 % CIs; DR's
reward model is each participant's digital twin (`exorun.sim.twin`, fitted by maximum likelihood to
the same study's records, docs/twin.md): the expected reward of any setting for that participant,
task, setting walked before and trial count.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf, open_dict
from rich.table import Table

from exorun.app.config import compose_config, settings
from exorun.app.factory import build_policy
from exorun.errors import ConfigError, RecordError
from exorun.metrics.episodes import SATISFIED
from exorun.metrics.ope import Estimate, estimate_all
from exorun.records.interaction import Interaction
from exorun.types import Params

REWARD_MODELS = ("twin", "none")
TARGETS = ("reward", "satisfied")  # (Likert − 4)/3; Likert ≥ 5
SAME_SETTING = 1e-9  # two settings this close are one (the policies compare proposals so)
MASS_TOLERANCE = 1e-6  # the target's probabilities over the enumerated settings must sum to 1 within this
BASE_PROFILE = "p1"  # the twin's fixed values (as `exorun-twin fit --base p1`)


@dataclass
class LoggedStep:
    """One logged policy step and what the target makes of it."""

    study: str
    participant: str
    record: Interaction
    mu: float
    pi: float
    proposal: Params  # what the target would have proposed (its `propose`)
    # the target's action distribution over the settings it can take, where it could be enumerated
    distribution: list[tuple[Params, float]] | None
    q: dict[str, float] | None = None  # reward model at the logged setting, per target
    v: dict[str, float] | None = None  # reward model's expectation under the target, per target

    def outcome(self, target: str) -> float:
        return float(self.record.reward) if target == "reward" else float(self.record.likert >= SATISFIED)


def split_arguments(args: Sequence[str]) -> tuple[list[Path], list[str]]:
    """Study directories and `key=value` overrides, in any order."""
    dirs = [Path(a) for a in args if "=" not in a]
    overrides = [a for a in args if "=" in a]
    return dirs, overrides


def target_config(overrides: Sequence[str]) -> tuple[DictConfig, list[str]]:
    """The composed config holding the target framework (and the overrides' other keys)."""
    if not any(o.split("=", 1)[0].lstrip("+~") == "framework" for o in overrides):
        raise ConfigError(
            "name the policy to evaluate: `exorun-report --ope <study dir> framework=<name>` (e.g. framework=f3)."
        )
    composed = compose_config(list(overrides))
    keys = [o.split("=", 1)[0].lstrip("+~") for o in overrides if o.split("=", 1)[0].lstrip("+~") != "framework"]
    return composed, keys


def session_config(study_cfg: DictConfig, composed: DictConfig, keys: Sequence[str], seed: int) -> DictConfig:
    """The study's config with the target framework (and the other overridden keys) composed in, at
    the session's seed: what the session would have run the target under."""
    cfg = OmegaConf.create(OmegaConf.to_container(study_cfg, resolve=True))
    with open_dict(cfg):
        cfg.framework = OmegaConf.create(OmegaConf.to_container(composed.framework, resolve=True))
        for key in keys:
            if key.startswith("framework."):
                continue  # already in the composed framework
            OmegaConf.update(cfg, key, OmegaConf.select(composed, key), merge=False, force_add=True)
        cfg.seed = int(seed)
    return cfg  # type: ignore[return-value]


def _label(r: Interaction) -> str:
    return f"L{r.lap}/T{r.task_index}/I{r.iteration}"


def _candidates(cfg: DictConfig, current: Params, proposal: Params) -> list[Params]:
    """The settings a policy of the bandit's arms can take from `current`: every arm value or the
    current value per parameter, and the target's own proposal."""
    bandit = settings(cfg, "bandit")
    scales = _with(list(map(float, bandit.scale_grid().values)), current.scale_pct)  # type: ignore[attr-defined]
    delays = _with(list(map(float, bandit.delay_grid().values)), current.delay_s)  # type: ignore[attr-defined]
    out = [Params(s, d) for s in scales for d in delays]
    if not any(_same(c, proposal) for c in out):
        out.append(proposal)
    return out


def _with(values: list[float], value: float) -> list[float]:
    """`values` and `value`, which counts once: a setting within 1e-9 of an arm is that arm."""
    return values if any(abs(v - value) <= SAME_SETTING for v in values) else [*values, value]


def _same(a: Params, b: Params) -> bool:
    return abs(a.scale_pct - b.scale_pct) <= SAME_SETTING and abs(a.delay_s - b.delay_s) <= SAME_SETTING


def replay_study(study_dir: Path, composed: DictConfig, keys: Sequence[str]) -> tuple[list[LoggedStep], dict[str, Any]]:
    """Every logged policy step of the study with the target's π, in record order per participant."""
    from exorun.app.study import load_yaml
    from exorun.sim.twin import load_logs

    study_cfg = load_yaml(study_dir / "config.yaml")
    logs = load_logs([study_dir])
    decisions: list[LoggedStep] = []
    counts = {"records": 0, "no_change": 0, "without_propensity": 0, "sessions": 0}
    name = str(composed.framework.name)
    for pid, log in logs.items():
        history: list[Interaction] = []
        for s in log.sessions:
            counts["sessions"] += 1
            seed = s.records[0].seed if s.records else int(s.config.get("seed") or study_cfg.seed)
            cfg = session_config(study_cfg, composed, keys, seed)
            policy = build_policy(cfg)
            if not callable(getattr(policy, "action_probability", None)):
                raise ConfigError(
                    f"framework={name} cannot say how likely it was to propose a setting (it does not implement "
                    "exorun.frameworks.base.Scoring's action_probability), so it cannot be evaluated off-policy."
                )
            learn_all = str(cfg.framework.learn_from) == "all"
            policy.rebuild(history if learn_all else [r for r in history if r.framework == name])
            for r in s.records:
                counts["records"] += 1
                if r.decision.get("no_change"):
                    counts["no_change"] += 1
                    continue  # no policy step: the session lets no policy learn from it
                if "propensity" not in r.decision:
                    counts["without_propensity"] += 1
                else:
                    label = _label(r)
                    pi = float(policy.action_probability(r.interpretation, r.params_before, label, r.params_after))
                    proposal = policy.propose(r.interpretation, r.params_before, label).params
                    decisions.append(
                        LoggedStep(
                            str(study_dir),
                            pid,
                            r,
                            float(r.decision["propensity"]),
                            pi,
                            proposal,
                            _distribution(policy, cfg, r, label, proposal),
                        )
                    )
                policy.learn(r)
            history.extend(s.records)
    return decisions, counts


def _distribution(policy: Any, cfg: DictConfig, r: Interaction, label: str, proposal: Params):
    """The target's probabilities of the settings it can take here; None when they do not sum to 1."""
    own = float(policy.action_probability(r.interpretation, r.params_before, label, proposal))
    if abs(own - 1.0) <= MASS_TOLERANCE:  # deterministic here: its proposal
        return [(proposal, 1.0)]
    listed = getattr(policy, "action_distribution", None)
    if listed is not None:  # a policy over its own grid (F4) lists what it may propose
        dist = [(c, p) for c, p in listed(r.interpretation, r.params_before, label) if p > 0.0]
        return dist if abs(sum(p for _, p in dist) - 1.0) <= MASS_TOLERANCE else None
    try:
        candidates = _candidates(cfg, r.params_before, proposal)
    except ConfigError:
        return None
    dist = [(c, float(policy.action_probability(r.interpretation, r.params_before, label, c))) for c in candidates]
    dist = [(c, p) for c, p in dist if p > 0.0]
    return dist if abs(sum(p for _, p in dist) - 1.0) <= MASS_TOLERANCE else None


# -- the reward model: the participant's digital twin ------------------------------------------------


class TwinRewardModel:
    """Expected reward and P(Likert ≥ 5) of any setting for one participant, from their twin's fit:
    the simulated participant's rating model (`exorun.sim.twin.latent_array`, `rating_probabilities`)
    at the fitted preferences and perception, with the setting walked before (contrast) and the trials
    walked so far (fatigue), as the fit itself scores a rated iteration."""

    def __init__(self, fit: Any, tasks_per_lap: int):
        self.fit = fit
        self.tasks_per_lap = tasks_per_lap
        self.index = {t: i for i, t in enumerate(fit.tasks)}
        self.pref_scale = np.array([fit.preferences[t]["scale_pct"].value for t in fit.tasks], dtype=float)
        self.pref_delay = np.array([fit.preferences[t]["delay_s"].value for t in fit.tasks], dtype=float)
        self.q = {k: e.value for k, e in fit.perception.items()}

    def expected(self, r: Interaction, settings_: Sequence[Params]) -> dict[str, np.ndarray]:
        from exorun.sim.rating import rating_probabilities
        from exorun.sim.twin import RATED, latent_array, make_observations

        n = len(settings_)
        trials = (r.lap - 1) * self.tasks_per_lap + r.task_index + r.iteration - 1
        obs = make_observations(
            self.fit.tasks,
            [self.index[r.task]] * n,
            [RATED] * n,
            [0] * n,
            [p.scale_pct for p in settings_],
            [p.delay_s for p in settings_],
            [r.params_before.scale_pct] * n,
            [r.params_before.delay_s] * n,
            [trials] * n,
        )
        latent = latent_array(obs, self.pref_scale, self.pref_delay, self.q)
        probs = rating_probabilities(latent, self.q["noise_sd"], self.q["lapse_rate"])  # (n, 7)
        likert = np.arange(1, probs.shape[-1] + 1)
        return {"reward": probs @ ((likert - 4) / 3.0), "satisfied": probs[:, SATISFIED - 1 :].sum(axis=-1)}


def fit_twins(study_dir: Path) -> dict[str, TwinRewardModel]:
    from exorun.app.twin import load_base
    from exorun.sim.rating import PerceptionSettings
    from exorun.sim.twin import FitOptions, fit_participant, load_logs, observations

    _, base = load_base(BASE_PROFILE)
    perception = PerceptionSettings.load(dict(base["perception"]))
    prefs = {t: Params(float(p["scale_pct"]), float(p["delay_s"])) for t, p in base["preferences"].items()}
    models = {}
    for pid, log in load_logs([study_dir]).items():
        obs, req = observations(log)
        fit = fit_participant(pid, obs, req, perception, prefs, FitOptions())
        per_lap = max((len(s.tasks) for s in log.sessions), default=1) or 1
        models[pid] = TwinRewardModel(fit, per_lap)
    return models


def apply_reward_model(decisions: Sequence[LoggedStep], models: Mapping[tuple[str, str], TwinRewardModel]) -> None:
    for d in decisions:
        model = models[(d.study, d.participant)]
        logged = model.expected(d.record, [d.record.params_after])
        d.q = {t: float(logged[t][0]) for t in TARGETS}
        if d.distribution is None:
            d.v = None
            continue
        values = model.expected(d.record, [c for c, _ in d.distribution])
        p = np.array([w for _, w in d.distribution])
        d.v = {t: float(p @ values[t] / p.sum()) for t in TARGETS}


# -- the whole evaluation --------------------------------------------------------------------------


NO_PROPENSITIES = (
    "{where} {has} no logged propensities: none of its policy steps recorded `decision.propensity`, the "
    "probability with which the logging policy chose its setting, so how another policy would have done "
    "cannot be estimated from it (a study from before propensities were recorded). Off-policy evaluation "
    "needs a study run by this version of exorun or later; rerun the protocol (`exorun protocol=…`) to get "
    "such a log. Nothing was written."
)


def evaluate(
    study_dirs: Sequence[Path],
    overrides: Sequence[str],
    *,
    reward_model: str = "twin",
    resamples: int = 2000,
    seed: int = 0,
) -> dict[str, Any]:
    """The off-policy estimates of the target (see the module docstring) as a JSON-ready dict."""
    if not study_dirs:
        raise ConfigError("pass at least one study directory: `exorun-report --ope <study dir> framework=<name>`.")
    if reward_model not in REWARD_MODELS:
        raise ConfigError(f"--reward-model {reward_model!r}: choose one of {', '.join(REWARD_MODELS)}.")
    for d in study_dirs:
        if not (d / "config.yaml").is_file() or not (d / "sessions").is_dir():
            raise RecordError(
                f"{d} is not a study directory (no config.yaml and sessions/ in it): pass the directory "
                "`exorun protocol=…` wrote."
            )
    composed, keys = target_config(overrides)
    decisions: list[LoggedStep] = []
    counts: dict[str, int] = {}
    for d in study_dirs:
        found, c = replay_study(d, composed, keys)
        if not found:
            raise RecordError(NO_PROPENSITIES.format(where=d, has="has"))
        decisions += found
        for k, v in c.items():
            counts[k] = counts.get(k, 0) + v
    notes = [
        "replay approximation: the target learns from the logging policy's trajectory; later situations "
        "depend on the logging policy's earlier choices (docs/ope.md)."
    ]
    if counts.get("without_propensity"):
        notes.append(
            f"{counts['without_propensity']} policy step(s) recorded no propensity and were left out of the "
            "estimates (the target still learnt from them)."
        )
    dr_ok = False
    if reward_model == "twin":
        models = {}
        for d in study_dirs:
            for pid, m in fit_twins(d).items():
                models[(str(d), pid)] = m
        apply_reward_model(decisions, models)
        dr_ok = all(x.v is not None for x in decisions)
        if not dr_ok:
            notes.append(
                "doubly robust left out: the target's action distribution could not be enumerated over the "
                "bandit's arms at every decision (its probabilities did not sum to 1)."
            )
        notes.append(
            "DR's reward model: each participant's digital twin fitted to the same records (in-sample, "
            f"base profile {BASE_PROFILE}; docs/twin.md)."
        )
    clusters = [x.participant for x in decisions]
    mu = np.array([x.mu for x in decisions])
    pi = np.array([x.pi for x in decisions])
    results: dict[str, dict[str, Estimate]] = {}
    for t in TARGETS:
        r = np.array([x.outcome(t) for x in decisions])
        q = np.array([x.q[t] for x in decisions]) if dr_ok else None  # type: ignore[index]
        v = np.array([x.v[t] for x in decisions]) if dr_ok else None  # type: ignore[index]
        results[t] = estimate_all(mu, pi, r, clusters, q, v, resamples=resamples, seed=seed)
    zero = int(np.sum(pi == 0.0))
    if zero:
        notes.append(
            f"the target gives {zero} of {len(decisions)} logged settings probability 0"
            + (
                ": it never takes what the log tried, so the log has no support for it and the estimates say "
                "nothing about it (docs/ope.md, limits)."
                if zero == len(decisions)
                else "; where it would take a setting the logging policy never tried, nothing here can show it."
            )
        )
    frameworks = sorted({x.record.framework for x in decisions})
    return {
        "target": {"framework": str(composed.framework.name), "overrides": list(overrides)},
        "studies": [str(d) for d in study_dirs],
        "logging_frameworks": frameworks,
        "participants": sorted(set(clusters)),
        "decisions": len(decisions),
        "counts": counts,
        "reward_model": reward_model if dr_ok else (reward_model if reward_model == "none" else "twin (DR left out)"),
        "resamples": resamples,
        "seed": seed,
        "estimates": {t: {k: e.to_dict() for k, e in res.items()} for t, res in results.items()},
        "support": {
            "pi_zero": zero,
            "pi_equals_mu": int(np.sum(np.abs(pi - mu) <= 1e-12)),
            "max_weight": float(np.max(pi / mu)),
        },
        "notes": notes,
        "per_decision": [
            {
                "record_id": x.record.record_id,
                "participant": x.participant,
                "framework": x.record.framework,
                "mu": x.mu,
                "pi": x.pi,
                "weight": x.pi / x.mu,
                "reward": x.record.reward,
                "likert": x.record.likert,
                "q": x.q,
                "v": x.v,
                "target_proposal": x.proposal.to_dict(),
            }
            for x in decisions
        ],
    }


def output_path(study_dirs: Sequence[Path], framework: str) -> Path:
    """Beside the (first) study's own report: `<study dir>/ope_<framework>.json`."""
    return study_dirs[0] / f"ope_{framework}.json"


def write(result: Mapping[str, Any], path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(result, indent=2))
    tmp.replace(path)


LABELS = {"ips": "IPS", "snips": "SNIPS", "dr": "DR", "on_policy": "logged (on-policy)"}


def ope_table(result: Mapping[str, Any]) -> list[Table]:
    tables = []
    what = {"reward": "mean reward (Likert − 4)/3", "satisfied": "satisfaction rate (Likert ≥ 5)"}
    for t in TARGETS:
        table = Table(
            title=f"framework={result['target']['framework']} off-policy: {what[t]}",
            title_justify="left",
        )
        for col in ("estimator", "value", "95 % CI", "ESS", "n decisions"):
            table.add_column(col, justify="right" if col != "estimator" else "left")
        for key, e in result["estimates"][t].items():
            ci = "—" if e["low"] is None else f"[{e['low']:.3f}, {e['high']:.3f}]"
            value = "—" if e["value"] is None else f"{e['value']:.3f}"
            table.add_row(LABELS[key], value, ci, f"{e['ess']:.1f}", str(e["n"]))
        tables.append(table)
    return tables
