"""F4: a Bayesian model of each person's preferred setting per task, the feedback loop, and
pre-emptive settings at each task's start.

Where F3 treats settings as unordered arms and uses a stated direction only to mask one step,
F4 keeps, per task, a belief over the ideal setting (`exorun.frameworks.preference`) and treats
everything the person gives as evidence about where it lies, from then on: the direction and
amount they ask for, every rating, and the start of an episode (the setting was not good enough).
Tasks share a person-level offset (a Gaussian hierarchy over a population prior), so what one
task teaches moves the others. The next setting is a tempered Thompson sample of the belief,
inside the stated direction; its probability is recorded as the decision's propensity.

Two guards keep bad data from being learnt: a request whose outcome contradicts it (asked for
a change, got it, rated it far worse) has its statement down-weighted, and a rating the model
found very unlikely weakens the weight of later ratings (an inconsistent rater). Old evidence is
discounted between sessions (days) and, optionally, between episodes, so a moving preference is
followed. See docs/policies.md.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from exorun.errors import ConfigError
from exorun.frameworks.base import Decision, FrameworkSettings
from exorun.frameworks.preference import (
    SATISFIED,
    Array,
    Axes,
    RaterModel,
    StatementModel,
    amount_loglik,
    direction_loglik,
    gaussian_logprior,
    latent_rating,
    moments,
    normalise,
    pooled_offset,
    rating_logprob,
    satisfied_prob,
    tempered,
    unsatisfied_logprob,
)
from exorun.interpret.schema import TASKS, Interpretation
from exorun.records.interaction import Interaction
from exorun.settings import (
    Settings,
    Wiring,
    boolean,
    check_number,
    choice,
    integer,
    number,
    probability,
    section,
    setting,
)
from exorun.types import Params, keyed_rng

PARAMS = ("scale", "delay")
ITERATION = re.compile(r"/I(\d+)(?:/|$)")
SIGNS = {"increase": 1.0, "decrease": -1.0}
KNOWN_TASKS = tuple(t for t in TASKS if t != "unknown")
# A task whose own evidence leaves its ideal this uncertain (as a share of a flat belief's
# variance) tells the person's offset nothing.
INFORMATIVE_VAR_SHARE = 0.7


def acted(parameters_to_change: str) -> tuple[str, ...]:
    return PARAMS if parameters_to_change in ("both", "none") else (parameters_to_change,)


@dataclass(frozen=True)
class Prior:
    """The population prior: per task, the mean ideal; person and task spreads per parameter."""

    scale_pct: Mapping[str, float]
    delay_s: Mapping[str, float]
    person_sd_pct: float
    task_sd_pct: float
    person_sd_s: float
    task_sd_s: float

    def mean(self, parameter: str, task: str) -> float:
        table = self.scale_pct if parameter == "scale" else self.delay_s
        if task in table:
            return float(table[task])
        return float(np.mean(list(table.values())))  # "unknown": the average task

    def person_sd(self, parameter: str) -> float:
        return self.person_sd_pct if parameter == "scale" else self.person_sd_s

    def task_sd(self, parameter: str) -> float:
        return self.task_sd_pct if parameter == "scale" else self.task_sd_s


@dataclass(frozen=True)
class Guards:
    drop_likert: int  # a change rated this much below the setting before it contradicts its request
    contradicted_weight: float  # the weight a contradicted statement keeps
    surprise_p: float  # a rating the belief gave less than this probability is surprising
    per_session: float  # the weight evidence keeps when a new session (day) begins
    per_episode: float  # the weight evidence keeps when a new episode begins


@dataclass
class Statement:
    """One record's direction/amount evidence, kept so a later check can down-weight it."""

    task: str
    parameter: str
    loglik: Array  # over that parameter's axis
    weight: float


@dataclass
class Belief:
    loglik: Array
    evidence: int = 0
    _moments: Any = None  # the likelihood-only moments, cached until the next update


@dataclass
class Episode:
    key: tuple[str, int, int, int] | None = None
    last_likert: int | None = None


class F4Policy:
    def __init__(
        self,
        *,
        axes: Axes,
        prior: Prior,
        rater: RaterModel,
        statement: StatementModel,
        guards: Guards,
        temperature: float,
        amount_weight: float,
        preempt: bool,
        vague: str = "sample",
        seed: int,
        loop: bool = True,
        max_iterations: int = 6,
        name: str = "f4",
    ):
        self.name = name
        self.loop = loop
        self.max_iterations = max_iterations
        self.asks_values = True  # the interpreter's proposed step says how far ("a bit", "a lot")
        self.axes = axes
        self.prior = prior
        self.rater = rater
        self.statement = statement
        self.guards = guards
        self.temperature = temperature
        self.amount_weight = amount_weight
        self.preempts = preempt
        self.vague = vague
        self.seed = seed
        self._flat_vars = {p: float(np.var(axes.axis(p))) for p in PARAMS}
        self._reset()

    # -- state ------------------------------------------------------------------------------
    def _reset(self) -> None:
        self.beliefs: dict[str, Belief] = {}
        self._statements: list[Statement] = []
        self._episode = Episode()
        self._session: str | None = None
        self._rating_weight = 1.0
        self._surprises = 0
        self._pending: list[dict[str, Any]] = []  # validation notes for the next decision
        # Any task's evidence moves every task's prior (the person offset): one version for all.
        self._version = 0
        self._priors: dict[str, tuple[int, Array]] = {}
        self._said: tuple[tuple[Interpretation, Params], dict[str, Array]] | None = None
        self._not_enough: tuple[Params, Array] | None = None

    def _belief(self, task: str) -> Belief:
        if task not in self.beliefs:
            self.beliefs[task] = Belief(np.zeros(self.axes.shape))
        return self.beliefs[task]

    def _discount(self, factor: float) -> None:
        if factor >= 1.0:
            return
        for b in self.beliefs.values():
            b.loglik *= factor
            b._moments = None
        self._version += 1
        for s in self._statements:
            s.weight *= factor

    # -- the belief ---------------------------------------------------------------------------
    def log_prior(self, task: str) -> Array:
        """The population prior for `task`, shifted by the person's offset read from other tasks."""
        cached = self._priors.get(task)
        if cached is not None and cached[0] == self._version:
            return cached[1]
        terms = []
        for p in PARAMS:
            locations = []
            for other, b in self.beliefs.items():
                if other == task or b.evidence == 0:
                    continue
                m = self._likelihood_moments(b)
                mean, var = (m.scale_mean, m.scale_var) if p == "scale" else (m.delay_mean, m.delay_var)
                if var < INFORMATIVE_VAR_SHARE * self._flat_var(p):
                    locations.append((mean - self.prior.mean(p, other), var))
            offset, offset_var = pooled_offset(locations, self.prior.person_sd(p), self.prior.task_sd(p))
            sd = float(np.sqrt(self.prior.task_sd(p) ** 2 + offset_var))
            terms.append(gaussian_logprior(self.axes.axis(p), self.prior.mean(p, task) + offset, sd))
        prior = terms[0][:, None] + terms[1][None, :]
        self._priors[task] = (self._version, prior)
        return prior

    def posterior(self, task: str) -> Array:
        b = self.beliefs.get(task)
        lp = self.log_prior(task)
        return normalise(lp if b is None else lp + b.loglik)

    def _flat_var(self, parameter: str) -> float:
        return self._flat_vars[parameter]

    def _likelihood_moments(self, b: Belief) -> Any:
        if b._moments is None:
            b._moments = moments(normalise(b.loglik), self.axes)
        return b._moments

    def _request_loglik(self, interpretation: Interpretation, current: Params) -> dict[str, Array]:
        """The 1-D log-likelihood of what this request says, per parameter it names (the last one
        is kept: `propose` and the `learn` of its record read the same request)."""
        key = (interpretation, current)
        if self._said is not None and self._said[0] == key:
            return self._said[1]
        out = self._read_request(interpretation, current)
        self._said = (key, out)
        return out

    def _unsatisfied(self, setting: Params) -> Array:
        """log P(rating < 5) of `setting` over the grid (the last one is kept, as above)."""
        if self._not_enough is None or self._not_enough[0] != setting:
            latent = latent_rating(self.axes, *_pair(setting), self.rater)
            self._not_enough = (setting, unsatisfied_logprob(latent, self.rater))
        return self._not_enough[1]

    def _read_request(self, interpretation: Interpretation, current: Params) -> dict[str, Array]:
        sign = SIGNS.get(interpretation.direction)
        if sign is None or interpretation.parameters_to_change == "none":
            return {}
        out = {}
        proposed = {"scale": interpretation.scale_pct, "delay": interpretation.delay_s}
        for p in acted(interpretation.parameters_to_change):
            values = self.axes.axis(p)
            c = current.scale_pct if p == "scale" else current.delay_s
            tol = self.rater.tolerance_pct if p == "scale" else self.rater.tolerance_s
            ll = direction_loglik(values, c, sign, tol, self.statement.softness(p), self.statement.wrong(p))
            amount = proposed[p]
            if amount is not None and self.amount_weight > 0 and abs(amount - c) > 1e-9:
                floor = self.statement.amount_floor(p)
                ll = ll + self.amount_weight * amount_loglik(values, c, sign, abs(amount - c), floor)
            out[p] = ll
        return out

    @staticmethod
    def _as_grid(parameter: str, ll: Array) -> Array:
        return ll[:, None] if parameter == "scale" else ll[None, :]

    # -- Policy ---------------------------------------------------------------------------------
    def rebuild(self, history: Sequence[Interaction]) -> None:
        """Replays the participant's history through `learn`, in order: the same state as a
        session that learnt it one record at a time (a resumed session continues exactly)."""
        self._reset()
        for rec in history:
            if not rec.decision.get("no_change"):
                self.learn(rec)
        self._pending = []

    def exemplar(self, task: str) -> None:
        return None

    def propose(self, interpretation: Interpretation, current: Params, label: str) -> Decision:
        task = interpretation.locomotion_task
        post = self._request_posterior(interpretation, current, label)
        chosen, propensity, mask_size = self._choose(post, interpretation, current, label)
        m = moments(post, self.axes)
        detail: dict[str, Any] = {
            "task": task,
            "acted": list(acted(interpretation.parameters_to_change)),
            "propensity": round(propensity, 12),
            "mask_size": mask_size,
            "belief": _belief_summary(m),
        }
        if self._pending:
            detail["validation"], self._pending = self._pending, []
        return Decision(chosen, detail)

    def _candidates(
        self, post: Array, interpretation: Interpretation, current: Params
    ) -> tuple[Array, tuple[str, ...]]:
        """The tempered sampling distribution over the cells this request allows."""
        params = acted(interpretation.parameters_to_change)
        sign = SIGNS.get(interpretation.direction)
        if sign is None and self.vague == "best":
            return self._best_guess(post, params, current), params
        if len(params) == 1:
            axis = 1 if params[0] == "scale" else 0
            q = tempered(post.sum(axis=axis), self.temperature)
        else:
            q = tempered(post, self.temperature)
        if sign is not None:
            masks = []
            for p in params:
                values = self.axes.axis(p)
                c = current.scale_pct if p == "scale" else current.delay_s
                eps = 1e-9 * float(values[-1])
                mask = sign * (values - c) > eps
                if not mask.any():  # already at the range end: stay there
                    mask = np.zeros(len(values), dtype=bool)
                    mask[self.axes.nearest(p, c)] = True
                masks.append(mask)
            allowed = masks[0] if len(params) == 1 else masks[0][:, None] & masks[1][None, :]
            q = np.where(allowed, q, 0.0)
            total = q.sum()
            q = allowed / allowed.sum() if total <= 0 else q / total
        return q, params

    def _best_guess(self, post: Array, params: tuple[str, ...], current: Params) -> Array:
        """A request with no direction says only "not this": the belief's mean or most probable
        setting for the named parameter(s), whichever it gives the higher probability of a rating
        ≥ 5 (the other parameter keeps its value). Deterministic: a one-hot over the cells."""
        m = moments(post, self.axes)
        i, j = np.unravel_index(int(np.argmax(post)), post.shape)
        guesses = {
            "mean": {
                "scale": _snap(m.scale_mean, self.axes.scale_pct),
                "delay": _snap(m.delay_mean, self.axes.delay_s),
            },
            "mode": {"scale": float(self.axes.scale_pct[i]), "delay": float(self.axes.delay_s[j])},
        }
        best, best_p = None, -1.0
        for guess in guesses.values():
            values = {"scale": current.scale_pct, "delay": current.delay_s}
            for p in params:
                values[p] = guess[p]
            odds = self.satisfaction(post, Params(values["scale"], values["delay"]))
            if odds > best_p:
                best, best_p = values, odds
        assert best is not None
        index = tuple(self.axes.nearest(p, best[p]) for p in params)
        q = np.zeros(self.axes.shape if len(params) == 2 else len(self.axes.axis(params[0])))
        q[index] = 1.0
        return q

    def _choose(
        self, post: Array, interpretation: Interpretation, current: Params, label: str
    ) -> tuple[Params, float, int]:
        q, params = self._candidates(post, interpretation, current)
        u = keyed_rng(self.seed, "f4", label).random()
        flat = q.ravel()
        cdf = np.cumsum(flat)
        cell = min(int(np.searchsorted(cdf, u * cdf[-1], side="right")), flat.size - 1)
        while flat[cell] <= 0.0:  # never a cell the request rules out (u at a boundary)
            cell -= 1
        values = {"scale": current.scale_pct, "delay": current.delay_s}
        if len(params) == 1:
            values[params[0]] = float(self.axes.axis(params[0])[cell])
        else:
            i, j = np.unravel_index(cell, q.shape)
            values["scale"], values["delay"] = float(self.axes.scale_pct[i]), float(self.axes.delay_s[j])
        return Params(values["scale"], values["delay"]), float(flat[cell]), int(np.count_nonzero(flat))

    def _request_distribution(
        self, interpretation: Interpretation, current: Params, label: str
    ) -> tuple[Array, tuple[str, ...]]:
        """What `propose` samples from for this request in the current state."""
        return self._candidates(self._request_posterior(interpretation, current, label), interpretation, current)

    def _request_posterior(self, interpretation: Interpretation, current: Params, label: str) -> Array:
        """The task's belief with this request's own evidence added (not learnt until rated)."""
        task = interpretation.locomotion_task
        logpost = self.log_prior(task)
        b = self.beliefs.get(task)
        if b is not None:
            logpost = logpost + b.loglik
        for p, ll in self._request_loglik(interpretation, current).items():
            logpost = logpost + self._as_grid(p, ll)
        if self._first_of_episode(label):  # asking at all says the setting walked was not good enough
            logpost = logpost + self._unsatisfied(current)
        return normalise(logpost)

    def _first_of_episode(self, label: str) -> bool:
        """The episode's first request (`…/I1`): the same test `learn` makes with the record's
        iteration, so the belief a proposal came from is the one its record teaches, in a resumed
        session too. A label without an iteration (a caller outside a session) is not a first."""
        found = ITERATION.search(label)
        return found is not None and int(found.group(1)) == 1

    def action_distribution(
        self, interpretation: Interpretation, current: Params, label: str
    ) -> list[tuple[Params, float]]:
        """Every setting `propose` may return here, with its probability (they sum to 1)."""
        q, params = self._request_distribution(interpretation, current, label)
        out = []
        for index in zip(*np.nonzero(q), strict=True):
            values = {"scale": current.scale_pct, "delay": current.delay_s}
            for p, k in zip(params, index, strict=True):
                values[p] = float(self.axes.axis(p)[k])
            out.append((Params(values["scale"], values["delay"]), float(q[index])))
        return out

    def action_probability(
        self, interpretation: Interpretation, current: Params, label: str, proposed: Params
    ) -> float:
        """P(propose gives `proposed`) in the current state: the tempered mass of its cell."""
        q, params = self._request_distribution(interpretation, current, label)
        kept = {"scale": current.scale_pct, "delay": current.delay_s}
        new = {"scale": proposed.scale_pct, "delay": proposed.delay_s}
        index = []
        for p in PARAMS:
            if p not in params:
                if abs(new[p] - kept[p]) > 1e-9:
                    return 0.0
                continue
            k = self.axes.nearest(p, new[p])
            if abs(float(self.axes.axis(p)[k]) - new[p]) > 1e-9:
                return 0.0
            index.append(k)
        return float(q[tuple(index)])

    def preempt(self, scene: Interpretation, current: Params, label: str) -> Decision | None:
        """The task's most promising setting, when it beats the one carried over."""
        if not self.preempts:
            return None
        task = scene.locomotion_task
        post = self.posterior(task)
        m = moments(post, self.axes)
        i, j = np.unravel_index(int(np.argmax(post)), post.shape)
        candidates = {
            "carried": current,
            "mean": Params(_snap(m.scale_mean, self.axes.scale_pct), _snap(m.delay_mean, self.axes.delay_s)),
            "mode": Params(float(self.axes.scale_pct[i]), float(self.axes.delay_s[j])),
        }
        odds = {k: self.satisfaction(post, v) for k, v in candidates.items()}
        best = max(odds, key=lambda k: odds[k])
        if best == "carried" or odds[best] <= odds["carried"] + 1e-9:
            return None
        detail = {
            "task": task,
            "preempt": best,
            "propensity": 1.0,
            "p_satisfied": {k: round(v, 6) for k, v in odds.items()},
            "belief": _belief_summary(m),
        }
        return Decision(candidates[best], detail)

    def satisfaction(self, post: Array, setting: Params) -> float:
        """The belief's probability that `setting` is rated ≥ 5."""
        latent = latent_rating(self.axes, *_pair(setting), self.rater)
        return float((post * satisfied_prob(latent, self.rater)).sum())

    def learn(self, record: Interaction) -> None:
        task = record.interpretation.locomotion_task
        if self._session is not None and record.session_id != self._session:
            self._discount(self.guards.per_session)  # a new day: yesterday's evidence counts less
        self._session = record.session_id
        key = (record.session_id, record.lap, record.task_index, record.episode)
        ep = self._episode
        if key != ep.key:
            self._discount(self.guards.per_episode)
            ep.key, ep.last_likert = key, None
        b = self._belief(task)
        before = record.params_before
        if record.iteration == 1:  # the episode began: the setting walked was not good enough
            b.loglik += self._unsatisfied(before)
        statements = []
        for p, ll in self._request_loglik(record.interpretation, before).items():
            s = Statement(task, p, ll, 1.0)
            b.loglik += self._as_grid(p, ll)
            statements.append(s)
        self._statements += statements
        after = record.params_after
        latent = latent_rating(self.axes, *_pair(after), self.rater)
        logp = rating_logprob(latent, record.likert, self.rater)
        self._check_rater(task, logp, record)
        b.loglik += self._rating_weight * logp
        self._check_contradiction(record, statements, ep.last_likert)
        b.evidence += 1
        b._moments = None
        self._version += 1
        ep.last_likert = record.likert

    # -- guards ---------------------------------------------------------------------------------
    def _check_rater(self, task: str, logp: Array, record: Interaction) -> None:
        """A rating the belief found very unlikely: it and every later rating of this participant
        weigh less (an inconsistent rater); the weight is the participant's, across tasks and days."""
        b = self.beliefs[task]
        if b.evidence < 2:  # too little known to be surprised
            return
        post = normalise(self.log_prior(task) + b.loglik)
        p = float((post * np.exp(logp)).sum())
        if p < self.guards.surprise_p:
            self._surprises += 1
            self._rating_weight = 1.0 / (1.0 + 0.5 * self._surprises)
            self._pending.append(
                {
                    "record": record.record_id,
                    "check": "inconsistent_rater",
                    "why": f"rating {record.likert} had probability {p:.3f} under the belief",
                    "rating_weight": round(self._rating_weight, 6),
                }
            )

    def _check_contradiction(self, record: Interaction, statements: list[Statement], before_likert: int | None) -> None:
        """Asked for a change, got it, rated it far worse: the request was probably wrong."""
        if not statements:
            return
        sign = SIGNS[record.interpretation.direction]
        moved = all(
            sign * (_value(record.params_after, s.parameter) - _value(record.params_before, s.parameter)) > 1e-9
            for s in statements
        )
        if not moved:
            return
        if before_likert is not None:
            worse = record.likert <= before_likert - self.guards.drop_likert
            why = f"rated the change {record.likert}, {before_likert - record.likert} below the setting before"
        else:  # the first change of an episode: the setting before was below 5 but unrated
            worse = record.likert <= SATISFIED - 1 - self.guards.drop_likert
            why = f"rated the change {record.likert}"
        if not worse:
            return
        b = self.beliefs[statements[0].task]
        for s in statements:
            keep = self.guards.contradicted_weight
            b.loglik -= (1.0 - keep) * s.weight * self._as_grid(s.parameter, s.loglik)
            s.weight *= keep
        b._moments = None
        self._version += 1
        asked = f"{record.interpretation.direction} {record.interpretation.parameters_to_change}"
        self._pending.append(
            {
                "record": record.record_id,
                "check": "contradicted_request",
                "why": f"asked to {asked}; {why}",
                "statement_weight": self.guards.contradicted_weight,
            }
        )


class F4WithoutLearning(F4Policy):
    """The no-learning control for F4: the same population prior, the same reading of each
    request, the same sampling, pre-emption from the prior alone, but nothing is ever learnt
    (no rating, no earlier request). What it gains across laps needs no learning."""

    def rebuild(self, history: Sequence[Interaction]) -> None:
        self._reset()

    def learn(self, record: Interaction) -> None:
        return None


def _pair(p: Params) -> tuple[float, float]:
    return p.scale_pct, p.delay_s


def _value(p: Params, parameter: str) -> float:
    return p.scale_pct if parameter == "scale" else p.delay_s


def _snap(value: float, axis: Array) -> float:
    return float(axis[int(np.argmin(np.abs(axis - value)))])


def _belief_summary(m: Any) -> dict[str, float]:
    return {
        "scale_mean_pct": round(m.scale_mean, 4),
        "scale_sd_pct": round(float(np.sqrt(m.scale_var)), 4),
        "delay_mean_s": round(m.delay_mean, 5),
        "delay_sd_s": round(float(np.sqrt(m.delay_var)), 5),
    }


# -- settings -------------------------------------------------------------------------------------


def _per_task(lo: float, hi: float, unit: str) -> Any:
    def check(key: str, value: Any) -> dict[str, float]:
        if not isinstance(value, Mapping):
            raise ConfigError(f"`{key}` must map each task ({', '.join(KNOWN_TASKS)}) to a value in {unit}.")
        missing = [t for t in KNOWN_TASKS if t not in value]
        unknown = [t for t in value if t not in KNOWN_TASKS]
        if missing or unknown:
            raise ConfigError(
                f"`{key}` must give exactly the tasks {', '.join(KNOWN_TASKS)}"
                + (f"; missing {', '.join(missing)}" if missing else "")
                + (f"; unknown {', '.join(map(str, unknown))}" if unknown else "")
                + "."
            )
        return {t: check_number(f"{key}.{t}", value[t], lo, hi) for t in KNOWN_TASKS}

    return setting(check)


@dataclass(frozen=True, kw_only=True)
class PriorSettings(Settings):
    SECTION = "framework.prior"

    scale_pct: dict[str, float] = _per_task(0.0, 30.0, "%")  # noqa: RUF009 (a dataclasses.field)
    delay_s: dict[str, float] = _per_task(0.0, 0.3, "s")  # noqa: RUF009 (a dataclasses.field)
    person_sd_pct: float = number(0.0, 30.0, open_lo=True)
    task_sd_pct: float = number(0.0, 30.0, open_lo=True)
    person_sd_s: float = number(0.0, 0.3, open_lo=True)
    task_sd_s: float = number(0.0, 0.3, open_lo=True)


@dataclass(frozen=True, kw_only=True)
class RaterSettings(Settings):
    SECTION = "framework.rater"

    loss_per_pct: float = number(0.0, 10.0, open_lo=True)
    tolerance_pct: float = number(0.0, 30.0)
    loss_per_s: float = number(0.0, 1000.0, open_lo=True)
    tolerance_s: float = number(0.0, 0.3)
    noise_sd: float = number(0.05, 5.0)
    lapse: float = number(0.0, 0.5)


@dataclass(frozen=True, kw_only=True)
class StatementSettings(Settings):
    SECTION = "framework.statement"

    wrong_scale: float = number(0.0, 0.49)
    wrong_delay: float = number(0.0, 0.49)
    softness_pct: float = number(0.0, 30.0, open_lo=True)
    softness_s: float = number(0.0, 0.3, open_lo=True)
    amount_weight: float = number(0.0, 10.0)
    amount_floor_pct: float = number(0.0, 30.0, open_lo=True)
    amount_floor_s: float = number(0.0, 0.3, open_lo=True)


@dataclass(frozen=True, kw_only=True)
class GuardSettings(Settings):
    SECTION = "framework.guards"

    drop_likert: int = integer(1, 6)
    contradicted_weight: float = probability()
    surprise_p: float = probability()
    per_session: float = probability()
    per_episode: float = probability()


@dataclass(frozen=True, kw_only=True)
class F4Settings(FrameworkSettings):
    """`framework=f4`: a belief over each task's preferred setting; see `F4Policy`."""

    KIND = "preference"
    POLICY: ClassVar[type[F4Policy]] = F4Policy

    temperature: float = number(0.01, 10.0)
    vague: str = choice("sample", "best")  # a request with no direction: sampled, or the best guess
    preempt: bool = boolean()
    grid_points: int = integer(5, 301)
    prior: PriorSettings = section(PriorSettings)  # noqa: RUF009 (a dataclasses.field)
    rater: RaterSettings = section(RaterSettings)  # noqa: RUF009 (a dataclasses.field)
    statement: StatementSettings = section(StatementSettings)  # noqa: RUF009 (a dataclasses.field)
    guards: GuardSettings = section(GuardSettings)  # noqa: RUF009 (a dataclasses.field)

    def build(self, wiring: Wiring) -> F4Policy:
        s, r, g = self.statement, self.rater, self.guards
        return self.POLICY(
            axes=Axes.over(self.grid_points, self.grid_points),
            prior=Prior(
                self.prior.scale_pct,
                self.prior.delay_s,
                self.prior.person_sd_pct,
                self.prior.task_sd_pct,
                self.prior.person_sd_s,
                self.prior.task_sd_s,
            ),
            rater=RaterModel(r.loss_per_pct, r.tolerance_pct, r.loss_per_s, r.tolerance_s, r.noise_sd, r.lapse),
            statement=StatementModel(
                s.wrong_scale, s.wrong_delay, s.softness_pct, s.softness_s, s.amount_floor_pct, s.amount_floor_s
            ),
            guards=Guards(g.drop_likert, g.contradicted_weight, g.surprise_p, g.per_session, g.per_episode),
            temperature=self.temperature,
            amount_weight=s.amount_weight,
            preempt=self.preempt,
            vague=self.vague,
            seed=wiring.seed,
            loop=self.loop,
            max_iterations=self.max_iterations,
            name=self.name,
        )


@dataclass(frozen=True, kw_only=True)
class F4WithoutLearningSettings(F4Settings):
    """`framework=f4_static`: F4 that never learns (`F4WithoutLearning`), a control for F4."""

    POLICY: ClassVar[type[F4Policy]] = F4WithoutLearning
