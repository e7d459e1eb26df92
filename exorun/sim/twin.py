"""A digital twin of each participant, fitted from a study's logs alone.

A lab has, per session, the interaction records (`interactions.jsonl`: what was said, how it
was interpreted, the setting before and after, the rating), `progress.jsonl` (every task
walked, with the episode counter: a task whose counter did not advance had no episode, so the
carried-over setting satisfied the person) and the calibration. From those, this module fits the
simulated participant's own rating model (`exorun.sim.rating`, the perception model of the
thesis *User Intent-Driven and Context-Aware Personalization for Assistive Exoskeletons*) by
maximum likelihood, and writes the result as a `user` profile the simulator can run.

The likelihood, observation by observation, is exactly the model the simulator samples from:

- a **rated iteration** (setting `params_after`, Likert k): P(k) from `rating_probabilities`
  of latent = `latent_rating(comfort(felt_loss(after, pref[task]).total, trials), comfort_before)`,
  with comfort_before the comfort of `params_before` (the setting walked before), at the same
  trial count, as `SimulatedParticipant.rate` computes it;
- a **task without an episode**: P(rating ≥ 5) of the carried-over setting, no contrast
  (`SimulatedParticipant.wants_episode`); a task whose episode started: P(rating < 5);
- optionally (`requests=True`) the **direction of each request**: "scale increase" said at
  setting x says today's preferred scale is above x. Now and then a request says nothing
  (misattribution, an interpreter's slip), so P(direction | x) = r · Φ(±(pref − x) / τ) + (1 − r) / 2,
  with r, the participant's reliability for that parameter, fitted alongside, and τ the day's
  drift (the base profile's `drift_*_sd`: the person names today's preference).

Trials walked before a rating are (lap − 1) · tasks_per_lap + task_index + (iteration − 1), as in
the simulator (fatigue). Free by default: each task's preferred scale and delay, the two loss
weights and the rater noise; everything else stays at the base profile's value unless named in
`free` (see docs/twin.md for why).

How (`FitOptions.method`): **integrated** (default) — the shared parameters maximise the
likelihood with every task's preference integrated over the envelope on a grid (the likelihood
separates by task once they are given), with a weak prior centred on the base profile; each
preference is then the mode of its grid posterior, its interval the posterior's equal-tailed 95 %,
widened by the day-to-day drift. The shared parameters' intervals are the wider of the Laplace one
(numerical Hessian, in a log/logit space) and the likelihood-ratio one. **joint** — everything
maximised together, with each session's day shift as a random effect; at pilot sizes it halves the
rater noise (docs/twin.md, Recovery).

Pure functions and small dataclasses; reading the files is `load_logs`. The simulator's oracle
(`oracle.jsonl`) and the hidden parts of a session's `config.yaml` are never read: only `track`,
`framework`, `bandit`, `model`, `hardware`, `participant`, `seed`, `session` (the protocol's
starting setting) and `user.id` (`LAB_KEYS`).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from scipy.optimize import minimize, minimize_scalar
from scipy.special import expit, logit, logsumexp, ndtr

from exorun.errors import CorruptFileError, RecordError
from exorun.metrics.episodes import SATISFIED
from exorun.records.interaction import Interaction
from exorun.records.jsonl import read_json, read_jsonl
from exorun.records.validate import check_calibration, check_progress, read_interactions
from exorun.safety import DELAY_MAX_S, SCALE_MAX_PCT
from exorun.sim.rating import LIKERT_MAX, LIKERT_MIN, SCENARIO_KEYS, PerceptionSettings, rating_probabilities
from exorun.sim.speech import packaged_lexicon
from exorun.types import Params

# Observation kinds: a rating (1–7), a task without an episode (rating ≥ 5), an episode's start (< 5).
RATED, SATISFIED_OBS, UNSATISFIED_OBS = 0, 1, 2
SCALE, DELAY = 0, 1
# How each perception parameter is searched and how its interval is formed: the transform the
# Hessian is taken in and the bounds of the search (natural units).
SPACES: dict[str, tuple[str, float, float]] = {
    "scale_weight_per_pct": ("log", 0.01, 10.0),
    "delay_weight_per_s": ("log", 0.1, 1000.0),
    "noise_sd": ("log", 0.05, 5.0),
    "too_strong_factor": ("log", 0.1, 10.0),
    "too_late_factor": ("log", 0.1, 10.0),
    "contrast_gain": ("lin", 0.0, 2.0),
    "lapse_rate": ("logit", 0.001, 0.5),
    "fatigue_per_trial": ("lin", 0.0, 0.3),
    "scale_jnd_pct": ("lin", 0.0, 10.0),
    "delay_jnd_s": ("lin", 0.0, 0.15),
}
CORE_FREE = ("scale_weight_per_pct", "delay_weight_per_s", "noise_sd")
RELIABILITY_BOUNDS = (0.02, 0.999)  # r of a request: share of requests that name today's direction
PREF_BOUNDS = {SCALE: (0.0, SCALE_MAX_PCT), DELAY: (0.0, DELAY_MAX_S)}
# Finite-difference steps of the Hessian (natural units for preferences, transformed otherwise):
# wide enough to average over a JND's kink, small against the parameter's range.
PREF_STEP = {SCALE: 0.25, DELAY: 0.004}
TRANSFORMED_STEP = 0.03
Z95 = 1.959963984540054
MIN_REQUESTS = 5  # fewer requests than this: speech rates stay at the base profile's
# What the fitter may read of a session's config.yaml besides `user.id`: never the rest of `user`.
LAB_KEYS = ("track", "session", "framework", "bandit", "seed", "model", "hardware", "participant")


# -- the data a lab has ------------------------------------------------------------------------


@dataclass(frozen=True)
class Observations:
    """Everything rated, as arrays (one entry per observation)."""

    tasks: tuple[str, ...]  # task names; `task` indexes into them
    task: np.ndarray
    kind: np.ndarray  # RATED, SATISFIED_OBS, UNSATISFIED_OBS
    likert: np.ndarray  # the rating (RATED), else 0
    scale: np.ndarray  # the setting rated
    delay: np.ndarray
    before_scale: np.ndarray  # the setting walked before it (contrast); NaN: none
    before_delay: np.ndarray
    trials: np.ndarray  # trials walked this session before the rating (fatigue)
    session: np.ndarray  # which session (0, 1, …): drift makes each session's preference its own

    @property
    def n(self) -> int:
        return len(self.kind)

    def count(self, kind: int) -> int:
        return int(np.sum(self.kind == kind))


@dataclass(frozen=True)
class Requests:
    """The direction of each request, per parameter named ("both" gives one of each)."""

    task: np.ndarray
    param: np.ndarray  # SCALE or DELAY
    sign: np.ndarray  # +1 increase, −1 decrease
    scale: np.ndarray  # the setting the request was made at (params_before)
    delay: np.ndarray
    session: np.ndarray  # which session: the day's preference is the one named

    @property
    def n(self) -> int:
        return len(self.sign)


@dataclass(frozen=True)
class SessionLog:
    """One session's files, as a lab has them."""

    path: Path
    participant: str
    framework: str
    records: tuple[Interaction, ...]
    progress: tuple[dict[str, Any], ...]
    tasks: tuple[str, ...]  # the track's tasks, in order (one lap)
    laps: int | None
    initial: Params | None  # the protocol's starting setting (`session.initial_*`)
    baseline_pitch_deg: float | None  # from the participant's calibration.json, when found
    config: Mapping[str, Any] = field(default_factory=dict)  # config.yaml's `LAB_KEYS` (and user.id)


@dataclass(frozen=True)
class ParticipantLog:
    participant: str
    sessions: tuple[SessionLog, ...]

    @property
    def records(self) -> list[Interaction]:
        return [r for s in self.sessions for r in s.records]

    @property
    def tasks(self) -> tuple[str, ...]:
        seen: dict[str, None] = {}
        for s in self.sessions:
            seen.update(dict.fromkeys(s.tasks))
            seen.update(dict.fromkeys(r.task for r in s.records))
            seen.update(dict.fromkeys(str(p["task"]) for p in s.progress))
        return tuple(seen)


def find_sessions(paths: Iterable[Path]) -> list[Path]:
    """Every session directory under `paths` (a session, a study or any folder of them)."""
    found: list[Path] = []
    for path in paths:
        path = Path(path)
        if not path.is_dir():
            raise RecordError(f"{path} is not a directory: pass a study directory or session directories.")
        if _is_session(path):
            here = [path]
        else:
            here = sorted(
                {p.parent for p in path.rglob("progress.jsonl")} | {p.parent for p in path.rglob("interactions.jsonl")}
            )
            here = [p for p in here if _is_session(p) and "predictive_check" not in p.parts]
        if not here:
            raise RecordError(
                f"{path} holds no exorun session records (no progress.jsonl or interactions.jsonl under it): "
                "pass a study directory (exorun protocol=…) or the session directories it ran."
            )
        found += [p for p in here if p not in found]
    return found


def _is_session(path: Path) -> bool:
    return (path / "progress.jsonl").is_file() or (path / "interactions.jsonl").is_file()


def read_session(path: Path) -> SessionLog:
    """A session's records, progress, track and calibration; every file checked as it is read."""
    records = read_interactions(path / "interactions.jsonl") if (path / "interactions.jsonl").exists() else []
    progress = read_jsonl(path / "progress.jsonl", check=check_progress) if (path / "progress.jsonl").exists() else []
    cfg = _session_config(path)
    track = cfg.get("track") if isinstance(cfg.get("track"), Mapping) else {}
    tasks = tuple(str(t["name"]) for t in track.get("tasks") or [] if isinstance(t, Mapping) and "name" in t)
    laps = track.get("laps") if isinstance(track.get("laps"), int) else None
    session = cfg.get("session") if isinstance(cfg.get("session"), Mapping) else {}
    initial = None
    if isinstance(session.get("initial_scale_pct"), int | float) and isinstance(
        session.get("initial_delay_s"), int | float
    ):
        initial = Params(float(session["initial_scale_pct"]), float(session["initial_delay_s"]))
    user = cfg.get("user") if isinstance(cfg.get("user"), Mapping) else {}
    meta = read_json(path / "session.json") if (path / "session.json").is_file() else {}
    participant = records[0].participant if records else str(meta.get("participant") or user.get("id") or "")
    if not participant:
        raise RecordError(f"{path} names no participant (no records, session.json or user.id in config.yaml).")
    framework = records[0].framework if records else str(meta.get("framework") or _framework(cfg))
    if not tasks:  # no config.yaml: the tasks as walked
        by_index = {int(p["task_index"]): str(p["task"]) for p in progress} | {r.task_index: r.task for r in records}
        tasks = tuple(by_index[i] for i in sorted(by_index))
    return SessionLog(
        path=path,
        participant=participant,
        framework=framework,
        records=tuple(sorted(records, key=lambda r: (r.lap, r.task_index, r.iteration))),
        progress=tuple(sorted(progress, key=lambda p: (p["lap"], p["task_index"]))),
        tasks=tasks,
        laps=laps,
        initial=initial,
        baseline_pitch_deg=_baseline(path, participant),
        config=cfg,
    )


def _framework(cfg: Mapping[str, Any]) -> str:
    fw = cfg.get("framework")
    return str(fw.get("name", "")) if isinstance(fw, Mapping) else ""


def _session_config(path: Path) -> dict[str, Any]:
    """The parts of config.yaml a lab may read: the protocol (track, session, framework, seed), the
    system under test (model, hardware, participant: how answers reach it) and `user.id`."""
    file = path / "config.yaml"
    if not file.is_file():
        return {}
    try:
        cfg = yaml.safe_load(file.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        first = " ".join(str(exc).split())[:160]
        raise CorruptFileError(f"{file} is not valid YAML ({first}); restore it or leave the session out.") from None
    if not isinstance(cfg, dict):
        raise CorruptFileError(f"{file} is not a YAML mapping, so not an exorun session config.")
    user = cfg.get("user") if isinstance(cfg.get("user"), Mapping) else {}
    # Only what a lab knows: never the hidden user.preferences / perception / speech.
    known = {k: cfg.get(k) for k in LAB_KEYS if k in cfg}
    return {**known, "user": {"id": user.get("id")}}


def _baseline(path: Path, participant: str) -> float | None:
    """baseline_pitch_deg of the participant's calibration: the session's store, else the study's."""
    for root in (path, path.parent.parent):
        file = root / "participants" / participant / "calibration.json"
        if file.is_file():
            return float(read_json(file, check=check_calibration)["baseline_pitch_deg"])
    return None


def load_logs(paths: Iterable[Path]) -> dict[str, ParticipantLog]:
    """Every participant's sessions under `paths`, grouped by the records' `participant`."""
    by_person: dict[str, list[SessionLog]] = {}
    for path in find_sessions(paths):
        log = read_session(path)
        by_person.setdefault(log.participant, []).append(log)
    if not any(s.records or s.progress for logs in by_person.values() for s in logs):
        listed = ", ".join(str(p) for p in paths)
        raise RecordError(
            f"no interactions or tasks walked under {listed}: the sessions there recorded nothing to fit."
        )
    return {p: ParticipantLog(p, tuple(logs)) for p, logs in sorted(by_person.items())}


# -- observations -------------------------------------------------------------------------------


def observations(log: ParticipantLog) -> tuple[Observations, Requests]:
    """The rating observations and request directions of one participant's sessions.

    Per session, every task walked in order: a task with records is an episode's start
    (P(rating < 5) of the carried-over setting, iteration 1's `params_before`) and its rated
    iterations; a task without records whose episode counter did not advance had no episode
    (P(rating ≥ 5) of the carried-over setting, which its progress line carries on)."""
    tasks = log.tasks
    index = {t: i for i, t in enumerate(tasks)}
    rows: list[tuple] = []
    reqs: list[tuple] = []
    nan = float("nan")
    for n_session, s in enumerate(log.sessions):
        indices = [int(p["task_index"]) for p in s.progress] + [r.task_index for r in s.records]
        per_lap = len(s.tasks) or 1 + max(indices, default=0)
        by_key: dict[tuple[int, int], list[Interaction]] = {}
        for r in s.records:
            by_key.setdefault((r.lap, r.task_index), []).append(r)
        progress = {(int(p["lap"]), int(p["task_index"])): p for p in s.progress}
        carried, episodes = s.initial, 0
        for key in sorted(set(by_key) | set(progress)):
            lap, task_index = key
            recs, line = by_key.get(key, []), progress.get(key)
            task = index[recs[0].task if recs else str(line["task"]) if line else ""]
            trials0 = (lap - 1) * per_lap + task_index
            if recs:
                start = recs[0].params_before if recs[0].iteration == 1 else carried
                if start is not None:
                    rows.append(
                        (task, UNSATISFIED_OBS, 0, start.scale_pct, start.delay_s, nan, nan, trials0, n_session)
                    )
                for r in recs:
                    a, b = r.params_after, r.params_before
                    trials = trials0 + r.iteration - 1
                    rows.append(
                        (task, RATED, r.likert, a.scale_pct, a.delay_s, b.scale_pct, b.delay_s, trials, n_session)
                    )
                    reqs += _requests(r, task, n_session)
                episodes = max(episodes, recs[-1].episode)
                carried = recs[-1].params_after
            elif line is not None:
                params = Params.from_dict(line["params"])
                if int(line["episode"]) > episodes:  # an episode began but nothing intelligible was heard
                    if carried is not None:
                        rows.append(
                            (task, UNSATISFIED_OBS, 0, carried.scale_pct, carried.delay_s, nan, nan, trials0, n_session)
                        )
                else:  # no episode: the carried-over setting satisfied the person
                    rows.append(
                        (task, SATISFIED_OBS, 0, params.scale_pct, params.delay_s, nan, nan, trials0, n_session)
                    )
            if line is not None:
                episodes = max(episodes, int(line["episode"]))
                carried = Params.from_dict(line["params"])
    return _observations(tasks, rows), _requests_of(reqs)


def _requests(r: Interaction, task: int, session: int) -> list[tuple]:
    what, direction = r.interpretation.parameters_to_change, r.interpretation.direction
    if what == "none" or direction not in ("increase", "decrease"):
        return []
    sign = 1.0 if direction == "increase" else -1.0
    params = {"scale": (SCALE,), "delay": (DELAY,), "both": (SCALE, DELAY)}[what]
    return [(task, p, sign, r.params_before.scale_pct, r.params_before.delay_s, session) for p in params]


def _requests_of(rows: list[tuple]) -> Requests:
    a = np.array(rows, dtype=float).reshape(-1, 6)
    return Requests(a[:, 0].astype(int), a[:, 1].astype(int), a[:, 2], a[:, 3], a[:, 4], a[:, 5].astype(int))


def make_requests(
    task: Sequence[int],
    param: Sequence[int],
    sign: Sequence[float],
    scale: Sequence[float],
    delay: Sequence[float],
    session: Sequence[int] | None = None,
) -> Requests:
    """Requests from plain sequences (synthetic data, tests): param SCALE/DELAY, sign ±1."""
    sessions = [0] * len(task) if session is None else session
    return _requests_of(list(zip(task, param, sign, scale, delay, sessions, strict=True)))


def _observations(tasks: Sequence[str], rows: list[tuple]) -> Observations:
    a = np.array(rows, dtype=float).reshape(-1, 9)
    return Observations(
        tasks=tuple(tasks),
        task=a[:, 0].astype(int),
        kind=a[:, 1].astype(int),
        likert=a[:, 2].astype(int),
        scale=a[:, 3],
        delay=a[:, 4],
        before_scale=a[:, 5],
        before_delay=a[:, 6],
        trials=a[:, 7],
        session=a[:, 8].astype(int),
    )


def make_observations(
    tasks: Sequence[str],
    task: Sequence[int],
    kind: Sequence[int],
    likert: Sequence[int],
    scale: Sequence[float],
    delay: Sequence[float],
    before_scale: Sequence[float],
    before_delay: Sequence[float],
    trials: Sequence[float],
    session: Sequence[int] | None = None,
) -> Observations:
    """Observations from plain sequences (synthetic data, tests); NaN before = no contrast."""
    sessions = [0] * len(task) if session is None else session
    rows = list(zip(task, kind, likert, scale, delay, before_scale, before_delay, trials, sessions, strict=True))
    return _observations(tasks, rows)


# -- the model as a likelihood ------------------------------------------------------------------


def felt_parts_array(scale, delay, pref_scale, pref_delay, q: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """`exorun.sim.rating.felt_loss` for arrays (the same formula; the tests hold them equal): the
    scale and delay parts (`Felt.scale_loss`, `Felt.delay_loss`). Broadcasts: a batch of parameter
    vectors gives `q` values and preferences with a leading batch axis."""
    ds = np.asarray(scale) - pref_scale
    dd = np.asarray(delay) - pref_delay
    s = (
        q["scale_weight_per_pct"]
        * np.maximum(0.0, np.abs(ds) - q["scale_jnd_pct"])
        * np.where(ds > 0, q["too_strong_factor"], 1.0)
    )
    d = (
        q["delay_weight_per_s"]
        * np.maximum(0.0, np.abs(dd) - q["delay_jnd_s"])
        * np.where(dd > 0, q["too_late_factor"], 1.0)
    )
    return s, d


def felt_loss_array(scale, delay, pref_scale, pref_delay, q: Mapping[str, Any]) -> np.ndarray:
    """`felt_loss(...).total` for arrays."""
    s, d = felt_parts_array(scale, delay, pref_scale, pref_delay, q)
    return s + d


Days = tuple[np.ndarray, np.ndarray] | None  # each session's shift of the preference (scale, delay)


def day_preferences(pref_scale, pref_delay, task: np.ndarray, session: np.ndarray, days: Days):
    """The preference each observation was made under: the stable one of its task, shifted by its
    session's day (`exorun.sim.rating.session_preference`: one draw per session, clipped to the envelope)."""
    ps, pd = pref_scale[..., task], pref_delay[..., task]
    if days is None:
        return ps, pd
    ps = np.clip(ps + days[0][..., session], *PREF_BOUNDS[SCALE])
    return ps, np.clip(pd + days[1][..., session], *PREF_BOUNDS[DELAY])


def latent_array(
    obs: Observations, pref_scale: np.ndarray, pref_delay: np.ndarray, q: Mapping[str, Any], days: Days = None
) -> np.ndarray:
    """The noiseless rating of every observation, `latent_rating(comfort(loss, trials), comfort_before)`,
    shape (..., n): a leading batch axis of preferences (..., tasks) and of `q` values (..., 1) carries through."""
    ps, pd = day_preferences(pref_scale, pref_delay, obs.task, obs.session, days)
    fatigue = q["fatigue_per_trial"] * obs.trials
    now = LIKERT_MAX - felt_loss_array(obs.scale, obs.delay, ps, pd, q) - fatigue
    has_before = ~np.isnan(obs.before_scale)
    bs = np.where(has_before, obs.before_scale, 0.0)
    bd = np.where(has_before, obs.before_delay, 0.0)
    before = LIKERT_MAX - felt_loss_array(bs, bd, ps, pd, q) - fatigue
    return np.where(has_before, now + q["contrast_gain"] * (now - before), now)


def observation_probabilities(
    obs: Observations, pref_scale: np.ndarray, pref_delay: np.ndarray, q: Mapping[str, Any], days: Days = None
) -> np.ndarray:
    """P(what was observed) of each observation under the model (`rating_probabilities`): the
    rating itself, P(rating ≥ 5) for a task without an episode, P(rating < 5) for an episode's start."""
    lapse = np.asarray(q["lapse_rate"], dtype=float)
    probs = rating_probabilities(
        latent_array(obs, pref_scale, pref_delay, q, days), q["noise_sd"], lapse[..., None] if lapse.ndim else lapse
    )
    satisfied = probs[..., SATISFIED - LIKERT_MIN :].sum(axis=-1)
    rated = probs[..., np.arange(obs.n), np.clip(obs.likert, LIKERT_MIN, LIKERT_MAX) - LIKERT_MIN]
    return np.where(obs.kind == RATED, rated, np.where(obs.kind == SATISFIED_OBS, satisfied, 1.0 - satisfied))


def request_log_probabilities(
    req: Requests,
    pref_scale: np.ndarray,
    pref_delay: np.ndarray,
    reliability: tuple[Any, Any],
    tau: tuple[float, float],
    days: Days = None,
) -> np.ndarray:
    """log P(the direction asked) of each request: r · Φ(±(pref − x)/τ) + (1 − r)/2, pref the day's."""
    is_scale = req.param == SCALE
    ps, pd = day_preferences(pref_scale, pref_delay, req.task, req.session, days)
    pref = np.where(is_scale, ps, pd)
    x = np.where(is_scale, req.scale, req.delay)
    t = np.where(is_scale, tau[0], tau[1])
    r = np.where(is_scale, reliability[0], reliability[1])
    return np.log(r * ndtr(req.sign * (pref - x) / t) + (1.0 - r) / 2.0)


# -- the fit ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FitOptions:
    free: tuple[str, ...] = CORE_FREE  # perception keys fitted besides the preferences
    requests: bool = True  # the request directions inform the preferences
    starts: int = 2  # optimizer starts: the base profile, then random ones (joint: a per-task grid search first)
    seed: int = 0  # for the random starts
    # A weak prior on the free perception parameters, centred on the base profile: the SD of
    # log(value) (a factor of e^0.7 ≈ 2); 0 = plain maximum likelihood. See `_log_prior`.
    prior_sd: float = 0.7
    # Each session's day shift of the preferences as a random effect, N(0, the base drift SD):
    # the simulator's `session_preference`. False: one preference for every session.
    drift: bool = True
    # integrated (default): the shared parameters maximise the likelihood with each task's
    # preference integrated over the envelope, the preferences are then read off their grid
    # posterior (`_fit_integrated`); joint: everything maximised together (`_fit_joint`).
    method: str = "integrated"

    def __post_init__(self) -> None:
        unknown = [k for k in self.free if k not in SPACES]
        if unknown:
            raise ValueError(f"cannot fit {unknown}: choose from {', '.join(SPACES)}")
        if self.method not in ("integrated", "joint"):
            raise ValueError(f"method {self.method!r}: choose integrated or joint")


@dataclass(frozen=True)
class Estimate:
    value: float
    se: float | None  # in the space the interval is formed in (see `space`); None: fixed
    lo: float
    hi: float
    fitted: bool
    space: str = "lin"  # lin, log or logit: the interval is symmetric there
    at_bound: bool = False

    def to_dict(self) -> dict[str, Any]:
        return {
            "estimate": _round(self.value),
            "ci95": [_round(self.lo), _round(self.hi)] if self.fitted else None,
            "se": None if self.se is None else _round(self.se),
            "space": self.space if self.fitted else None,
            "fitted": self.fitted,
            "at_bound": self.at_bound,
        }


@dataclass(frozen=True)
class TwinFit:
    participant: str
    tasks: tuple[str, ...]
    preferences: dict[str, dict[str, Estimate]]  # task → scale_pct / delay_s
    perception: dict[str, Estimate]  # every PerceptionSettings key but SCENARIO_KEYS; fitted or the base's
    reliability: dict[str, Estimate]  # scale / delay: share of requests naming today's direction
    loglik: float
    loglik_ratings: float
    n_rated: int
    n_satisfied: int
    n_unsatisfied: int
    n_requests: int
    converged: bool
    starts: int
    options: FitOptions
    hessian_ok: bool
    days: tuple[dict[str, Estimate], ...] = ()  # each session's day shift of the preferences

    @property
    def n_interactions(self) -> int:
        return self.n_rated

    def pref(self, task: str) -> Params:
        p = self.preferences[task]
        return Params(p["scale_pct"].value, p["delay_s"].value)

    def perception_settings(self) -> PerceptionSettings:
        return PerceptionSettings(**{k: e.value for k, e in self.perception.items()})

    def to_dict(self) -> dict[str, Any]:
        return {
            "participant": self.participant,
            "interactions": self.n_rated,
            "tasks_without_episode": self.n_satisfied,
            "episode_starts": self.n_unsatisfied,
            "requests": self.n_requests,
            "loglik": _round(self.loglik),
            "loglik_ratings": _round(self.loglik_ratings),
            "converged": self.converged,
            "hessian_ok": self.hessian_ok,
            "starts": self.starts,
            "uses_requests": self.options.requests,
            "preferences": {t: {k: e.to_dict() for k, e in p.items()} for t, p in self.preferences.items()},
            "perception": {k: e.to_dict() for k, e in self.perception.items()},
            "reliability": {k: e.to_dict() for k, e in self.reliability.items()},
            "session_shifts": [{k: e.to_dict() for k, e in d.items()} for d in self.days],
        }


@dataclass(frozen=True)
class _Layout:
    """Where each free parameter sits in the search vector, and how it maps to the model."""

    tasks: tuple[str, ...]
    fitted_tasks: tuple[int, ...]  # tasks with data: their preferences are free
    free: tuple[str, ...]
    requests: bool
    base: Mapping[str, float]
    base_scale: np.ndarray
    base_delay: np.ndarray
    tau: tuple[float, float]
    days: int = 0  # sessions with a day shift of their own (0: no drift in the model)
    drift: tuple[float, float] = (0.0, 0.0)  # the day shift's prior SD (scale, delay)

    @property
    def size(self) -> int:
        return 2 * len(self.fitted_tasks) + len(self.free) + (2 if self.requests else 0) + 2 * self.days

    @property
    def day_start(self) -> int:
        return self.size - 2 * self.days

    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict[str, Any], tuple[Any, Any], Days]:
        """Preferences (..., tasks), perception values, reliabilities and day shifts for `x` (..., size):
        a batch of vectors gives each free value a trailing axis of 1, to broadcast over observations."""
        x = np.asarray(x, dtype=float)
        k = len(self.fitted_tasks)
        batch = x.shape[:-1]
        ps = np.broadcast_to(self.base_scale, (*batch, len(self.tasks))).copy()
        pd = np.broadcast_to(self.base_delay, (*batch, len(self.tasks))).copy()
        idx = list(self.fitted_tasks)
        ps[..., idx] = x[..., :k]
        pd[..., idx] = x[..., k : 2 * k]
        q: dict[str, Any] = dict(self.base)
        for i, name in enumerate(self.free):
            q[name] = _from_space(SPACES[name][0], x[..., 2 * k + i, None])
        rel: tuple[Any, Any] = (1.0, 1.0)
        if self.requests:
            j = 2 * k + len(self.free)
            rel = (expit(x[..., j, None]), expit(x[..., j + 1, None]))
        days: Days = None
        if self.days:
            d0 = self.day_start
            days = (x[..., d0 : d0 + self.days], x[..., d0 + self.days :])
        return ps, pd, q, rel, days

    def bounds(self) -> list[tuple[float, float]]:
        k = len(self.fitted_tasks)
        out = [PREF_BOUNDS[SCALE]] * k + [PREF_BOUNDS[DELAY]] * k
        for name in self.free:
            space, lo, hi = SPACES[name]
            out.append((float(_to_space(space, lo)), float(_to_space(space, hi))))
        if self.requests:
            out += [(float(logit(RELIABILITY_BOUNDS[0])), float(logit(RELIABILITY_BOUNDS[1])))] * 2
        out += [(-4 * self.drift[0], 4 * self.drift[0])] * self.days + [
            (-4 * self.drift[1], 4 * self.drift[1])
        ] * self.days
        return out

    def steps(self) -> np.ndarray:
        k = len(self.fitted_tasks)
        middle = [TRANSFORMED_STEP] * (self.day_start - 2 * k)
        days = [PREF_STEP[SCALE]] * self.days + [PREF_STEP[DELAY]] * self.days
        return np.array([PREF_STEP[SCALE]] * k + [PREF_STEP[DELAY]] * k + middle + days)

    def pack(self, ps: np.ndarray, pd: np.ndarray, q: Mapping[str, float], rel: tuple[float, float]) -> np.ndarray:
        idx = list(self.fitted_tasks)
        parts = [np.asarray(ps)[idx], np.asarray(pd)[idx], [_to_space(SPACES[n][0], q[n]) for n in self.free]]
        if self.requests:
            parts.append([logit(np.clip(rel[0], *RELIABILITY_BOUNDS)), logit(np.clip(rel[1], *RELIABILITY_BOUNDS))])
        parts.append(np.zeros(2 * self.days))
        x = np.concatenate([np.asarray(p, dtype=float) for p in parts])
        lo, hi = np.array(self.bounds()).T
        return np.clip(x, lo, hi)


def _to_space(space: str, v: Any) -> Any:
    if space == "log":
        return np.log(v)
    if space == "logit":
        return logit(v)
    return v


def _from_space(space: str, v: Any) -> Any:
    if space == "log":
        return np.exp(v)
    if space == "logit":
        return expit(v)
    return v


def negative_loglik_batch(
    x: np.ndarray, layout: _Layout, obs: Observations, req: Requests, ratings_only: bool = False
) -> np.ndarray:
    """−log L of each parameter vector in `x` (batch, size)."""
    ps, pd, q, rel, days = layout.unpack(x)
    total = np.sum(np.log(np.maximum(observation_probabilities(obs, ps, pd, q, days), 1e-300)), axis=-1)
    if layout.requests and not ratings_only and req.n:
        total = total + np.sum(request_log_probabilities(req, ps, pd, rel, layout.tau, days), axis=-1)
    return -total


def prior_sds(layout: _Layout, prior_sd: float) -> np.ndarray:
    """The prior SD of each free perception parameter in its search space: `prior_sd` on the log
    scale, twice it on the logit scale, `prior_sd` · range / 4 on a linear one."""
    out = []
    for name in layout.free:
        space, lo, hi = SPACES[name]
        out.append(prior_sd * {"log": 1.0, "logit": 2.0}.get(space, (hi - lo) / 4.0))
    return np.array(out)


def _log_prior(layout: _Layout, prior_sd: float):
    """−log of the priors: the day shifts' N(0, drift SD) (the model's own, part of the
    likelihood of the sessions), and the weak Gaussian prior on the free perception parameters
    (in the search space) centred on the base profile; preferences and reliabilities are flat
    within their bounds."""
    k = 2 * len(layout.fitted_tasks)
    use_prior = prior_sd > 0 and bool(layout.free)
    centre = np.array([_to_space(SPACES[n][0], layout.base[n]) for n in layout.free], dtype=float)
    sds = prior_sds(layout, prior_sd) if use_prior else np.ones(len(layout.free))
    day_sd = np.repeat(np.array(layout.drift, dtype=float), layout.days)

    def penalty(x: np.ndarray) -> np.ndarray:
        x = np.asarray(x)
        out = np.zeros(x.shape[:-1])
        if use_prior:
            z = (x[..., k : k + len(layout.free)] - centre) / sds
            out = out + 0.5 * np.sum(z * z, axis=-1)
        if layout.days:
            z = x[..., layout.day_start :] / day_sd
            out = out + 0.5 * np.sum(z * z, axis=-1)
        return out

    return penalty


def negative_loglik(
    x: np.ndarray, layout: _Layout, obs: Observations, req: Requests, ratings_only: bool = False
) -> float:
    """−log L of one parameter vector."""
    return float(negative_loglik_batch(np.asarray(x, dtype=float)[None], layout, obs, req, ratings_only)[0])


def _with_gradient(f_batch, steps: np.ndarray):
    """f and its forward-difference gradient in one batched evaluation (size + 1 vectors)."""
    n = len(steps)
    offsets = np.concatenate([np.zeros((1, n)), np.diag(steps)])

    def fg(x: np.ndarray) -> tuple[float, np.ndarray]:
        v = f_batch(x[None] + offsets)
        return float(v[0]), (v[1:] - v[0]) / steps

    return fg


LBFGSB = {"ftol": 1e-8, "gtol": 1e-5, "maxiter": 500}


def fit_participant(
    participant: str,
    obs: Observations,
    req: Requests,
    base_perception: PerceptionSettings,
    base_preferences: Mapping[str, Params],
    options: FitOptions | None = None,
) -> TwinFit:
    """Fit one participant's rating model (see the module docstring and docs/twin.md):
    `options.method` integrated (default) or joint; intervals per parameter."""
    options = options or FitOptions()
    if obs.n == 0:
        raise RecordError(f"participant {participant} has no rated iteration and no task walked: nothing to fit.")
    base = dataclasses.asdict(base_perception)
    drifts = base["drift_scale_sd_pct"] > 0 and base["drift_delay_sd_s"] > 0
    # Day shifts couple the tasks of a session: only the joint fit carries them as parameters.
    with_days = options.drift and drifts and options.method == "joint"
    n_days = 1 + int(max(obs.session.max(initial=0), req.session.max(initial=0))) if with_days else 0
    default = Params(SCALE_MAX_PCT / 2, DELAY_MAX_S / 2)
    prefs = [base_preferences.get(t, default) for t in obs.tasks]
    layout = _Layout(
        tasks=obs.tasks,
        fitted_tasks=tuple(i for i in range(len(obs.tasks)) if np.any(obs.task == i)),
        free=tuple(options.free),
        requests=options.requests and req.n > 0,
        base=base,
        base_scale=np.array([p.scale_pct for p in prefs], dtype=float),
        base_delay=np.array([p.delay_s for p in prefs], dtype=float),
        # The request's direction is today's: a step at the day's preference, which lies a drift SD
        # from the stable one (with the day shifts in the model, half of one: smoothing the step).
        tau=(
            max(base["drift_scale_sd_pct"] / (2 if n_days else 1), 0.25),
            max(base["drift_delay_sd_s"] / (2 if n_days else 1), 0.0025),
        ),
        days=n_days,
        drift=(base["drift_scale_sd_pct"], base["drift_delay_sd_s"]),
    )
    penalty = _log_prior(layout, options.prior_sd)

    def f_batch(x: np.ndarray) -> np.ndarray:
        return negative_loglik_batch(x, layout, obs, req) + penalty(x)

    fit = _fit_integrated if options.method == "integrated" else _fit_joint
    x, cov, lr, ok, converged, starts = fit(f_batch, layout, obs, req, options)
    return _result(participant, obs, req, layout, x, cov, lr, ok, converged, starts, options, base_perception)


COARSE = (25, 25)  # a task's (scale, delay) grid while the shared parameters are searched: 1.25 % × 12.5 ms


def _fit_integrated(f_batch, layout: _Layout, obs: Observations, req: Requests, options: FitOptions):
    """The shared parameters (weights, noise, reliabilities, any `free` extra) by maximum
    integrated likelihood: each task's preference integrated over the envelope (a flat prior, on a
    grid: the likelihood separates by task once the shared parameters are given), L-BFGS-B with
    multiple bounded starts, Laplace and likelihood-ratio intervals. Then each preference from its
    grid posterior: the mode (refined off the grid) and the equal-tailed 95 % interval.

    Why not maximise everything together: with a preference per task, ~30 ratings leave few degrees
    of freedom, and the joint mode fits the preferences to the ratings at the noise's expense (it
    comes out about half its size, the small-sample bias of a variance estimated beside its means;
    integrating the means out is what REML does). The grid posterior also keeps both modes of a
    preference a badly rated setting leaves ("far from here", not on which side)."""
    k = len(layout.fitted_tasks)
    n = layout.size
    bounds = layout.bounds()
    lo, hi = np.array(bounds).T
    shared = np.arange(2 * k, n)
    prior = _log_prior(layout, options.prior_sd)
    template = layout.pack(layout.base_scale, layout.base_delay, dict(layout.base), (0.85, 0.75))
    own = [(_only(obs, obs.task == t), _only(req, req.task == t)) for t in layout.fitted_tasks]

    def task_values(theta: np.ndarray, pos: int, grid: tuple[int, int]) -> np.ndarray:
        """−log L of task `pos`'s own observations, (len(theta), grid points)."""
        gs, gd = np.linspace(*PREF_BOUNDS[SCALE], grid[0]), np.linspace(*PREF_BOUNDS[DELAY], grid[1])
        ms, md = (m.ravel() for m in np.meshgrid(gs, gd, indexing="ij"))
        full = np.repeat(template[None], len(theta) * ms.size, axis=0)
        full[:, shared] = np.repeat(theta, ms.size, axis=0)
        full[:, pos], full[:, k + pos] = np.tile(ms, len(theta)), np.tile(md, len(theta))
        o, r = own[pos]
        v = np.concatenate([negative_loglik_batch(full[a : a + 4096], layout, o, r) for a in range(0, len(full), 4096)])
        return v.reshape(len(theta), ms.size)

    def marginal(theta: np.ndarray) -> np.ndarray:
        """−log of the integrated likelihood (and the shared parameters' prior), per row of theta."""
        theta = np.atleast_2d(theta)
        full = np.repeat(template[None], len(theta), axis=0)
        full[:, shared] = theta
        total = prior(full)
        for pos in range(k):
            v = task_values(theta, pos, COARSE)
            total = total - (logsumexp(-v, axis=1) - math.log(v.shape[1]))
        return total

    if len(shared):
        lo_s, hi_s = lo[shared], hi[shared]
        fg = _with_gradient(marginal, (hi_s - lo_s) * 1e-6)
        rng = np.random.default_rng(options.seed)
        theta0 = template[shared]
        starts = [theta0] + [
            np.clip(theta0 + rng.normal(0.0, 0.5, len(shared)), lo_s, hi_s) for _ in range(max(0, options.starts - 1))
        ]
        ends = [
            minimize(fg, t0, jac=True, method="L-BFGS-B", bounds=list(zip(lo_s, hi_s, strict=True)), options=LBFGSB)
            for t0 in starts
        ]
        best = min(ends, key=lambda r: r.fun)
        theta = np.clip(best.x, lo_s, hi_s)
        converged = sum(r.fun <= best.fun + 0.5 for r in ends) >= min(2, len(ends))
        h = numerical_hessian(marginal, theta, layout.steps()[shared])
        cov_s, ok = _covariance(h, lo_s, hi_s)
        lr_s = _lr_intervals(marginal, theta, lo_s, hi_s, points=25)
    else:
        theta, converged, ok, starts = template[shared], True, True, [template[shared]]
        cov_s, lr_s = np.zeros((0, 0)), np.zeros((0, 2))
    # The preferences: each task's grid posterior under the shared estimates.
    x = template.copy()
    x[shared] = theta
    cov = np.zeros((n, n))
    cov[np.ix_(shared, shared)] = cov_s
    lr = np.zeros((n, 2))
    lr[shared] = lr_s
    gs, gd = np.linspace(*PREF_BOUNDS[SCALE], GRID[0]), np.linspace(*PREF_BOUNDS[DELAY], GRID[1])
    for pos in range(k):
        v = task_values(theta[None], pos, GRID)[0]
        post = np.exp(-(v - v.min())).reshape(GRID)
        post /= post.sum()
        i, j = np.unravel_index(int(np.argmax(post)), GRID)
        x[pos], x[k + pos] = _refine_mode(f_batch, x, pos, k, gs[i], gd[j])
        for row, grid, mass in ((pos, gs, post.sum(axis=1)), (k + pos, gd, post.sum(axis=0))):
            mean = float(np.sum(grid * mass))
            cov[row, row] = float(np.sum((grid - mean) ** 2 * mass))
            lr[row] = _quantiles(grid, mass, (0.025, 0.975))
            lr[row] = min(lr[row, 0], x[row]), max(lr[row, 1], x[row])
    return x, cov, lr, ok, converged, len(starts)


def _refine_mode(f_batch, x: np.ndarray, pos: int, k: int, scale: float, delay: float) -> tuple[float, float]:
    """A task's preference mode off the grid: L-BFGS-B on its two coordinates from the grid's best."""
    steps = np.array([1e-5 * SCALE_MAX_PCT, 1e-5 * DELAY_MAX_S])

    def f2(batch: np.ndarray) -> np.ndarray:
        full = np.repeat(x[None], len(batch), axis=0)
        full[:, pos], full[:, k + pos] = batch[:, 0], batch[:, 1]
        return f_batch(full)

    start = np.array([scale, delay])
    res = minimize(
        _with_gradient(f2, steps),
        start,
        jac=True,
        method="L-BFGS-B",
        bounds=[PREF_BOUNDS[SCALE], PREF_BOUNDS[DELAY]],
        options=LBFGSB,
    )
    best = res.x if res.fun <= float(f2(start[None])[0]) else start
    return float(best[0]), float(best[1])


def _quantiles(grid: np.ndarray, mass: np.ndarray, probs: tuple[float, float]) -> tuple[float, float]:
    """Quantiles of a distribution given as masses on an even grid (each point the centre of its cell)."""
    step = grid[1] - grid[0]
    edges = np.concatenate([[grid[0] - step / 2], grid + step / 2])
    cdf = np.concatenate([[0.0], np.cumsum(mass)])
    lo, hi = (float(np.interp(p, cdf, edges)) for p in probs)
    return max(grid[0], lo), min(grid[-1], hi)


def _fit_joint(f_batch, layout: _Layout, obs: Observations, req: Requests, options: FitOptions):
    """Every free parameter maximised together (L-BFGS-B, multiple starts), then each task's
    grid checked for a better mode; Laplace and likelihood-ratio intervals."""
    bounds = layout.bounds()
    lo, hi = np.array(bounds).T
    fg = _with_gradient(f_batch, (hi - lo) * 1e-6)
    starts = _starts(layout, obs, req, options)
    ends = [minimize(fg, x0, jac=True, method="L-BFGS-B", bounds=bounds, options=LBFGSB) for x0 in starts]
    best = min(ends, key=lambda r: r.fun)
    # A restart from the best point (fresh curvature memory: the JND hinges kink the surface).
    again = minimize(fg, best.x, jac=True, method="L-BFGS-B", bounds=bounds, options=LBFGSB)
    if again.fun < best.fun:
        best = again
    x = np.clip(best.x, lo, hi)
    # Converged: the best optimum was reached from more than one start (within 0.5 log-likelihood).
    converged = sum(r.fun <= best.fun + 0.5 for r in ends) >= 2
    # A preference the optimizer left in the wrong one of two modes (a setting rated badly says
    # "far from here", not on which side): each task's fine grid finds it; start again from there.
    for _ in range(3):
        grids = _task_grids(f_batch, x, layout, obs, req)
        fx = float(f_batch(x[None])[0])
        moved = x.copy()
        for pos, (values, gs, gd) in enumerate(grids):
            if values.min() < fx - 0.05:
                i, j = np.unravel_index(int(np.argmin(values)), values.shape)
                moved[pos], moved[len(grids) + pos] = gs[i], gd[j]
        if np.array_equal(moved, x):
            break
        res = minimize(fg, moved, jac=True, method="L-BFGS-B", bounds=bounds, options=LBFGSB)
        if res.fun >= fx:
            break
        x = np.clip(res.x, lo, hi)
    cov, ok = _laplace(f_batch, x, layout.steps(), lo, hi)
    lr = _lr_intervals(f_batch, x, lo, hi)
    lr = _task_lr_intervals(lr, grids, float(f_batch(x[None])[0]))
    return x, cov, lr, ok, converged, len(starts)


GRID = (61, 61)  # a task's (scale, delay) grid: 0.5 % × 5 ms


def _task_grids(
    f_batch, x: np.ndarray, layout: _Layout, obs: Observations, req: Requests
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """−log posterior (the rest held at `x`) of each fitted task's preference on a (scale, delay)
    grid over the envelope: (values, scale grid, delay grid) per task. Only the task's own
    observations change along its grid, so only they are evaluated (plus the rest, once)."""
    k = len(layout.fitted_tasks)
    gs, gd = np.linspace(*PREF_BOUNDS[SCALE], GRID[0]), np.linspace(*PREF_BOUNDS[DELAY], GRID[1])
    ms, md = (m.ravel() for m in np.meshgrid(gs, gd, indexing="ij"))
    f0 = float(f_batch(x[None])[0])
    out = []
    for pos, task in enumerate(layout.fitted_tasks):
        own, asks = _only(obs, obs.task == task), _only(req, req.task == task)
        here = float(negative_loglik_batch(x[None], layout, own, asks)[0])
        batch = np.repeat(x[None], ms.size, axis=0)
        batch[:, pos], batch[:, k + pos] = ms, md
        values = np.concatenate(
            [negative_loglik_batch(batch[a : a + 1024], layout, own, asks) for a in range(0, len(batch), 1024)]
        )
        out.append(((values - here + f0).reshape(GRID), gs, gd))
    return out


def _only(data: Any, mask: np.ndarray) -> Any:
    """The observations (or requests) where `mask` holds."""
    return dataclasses.replace(
        data, **{f.name: getattr(data, f.name)[mask] for f in dataclasses.fields(data) if f.name != "tasks"}
    )


def _task_lr_intervals(lr: np.ndarray, grids, f0: float) -> np.ndarray:
    """A task's preference intervals from its grid: every scale (delay) whose best delay (scale)
    keeps −log L within 1.92 of the minimum — the hull of that set, so two modes both count."""
    out = lr.copy()
    k = len(grids)
    for pos, (values, gs, gd) in enumerate(grids):
        floor = min(f0, float(values.min()))
        for axis, grid, row in ((1, gs, pos), (0, gd, k + pos)):
            inside = np.flatnonzero(values.min(axis=axis) - floor <= 1.92)
            if inside.size:
                step = grid[1] - grid[0]
                out[row, 0] = min(out[row, 0], max(grid[0], grid[inside[0]] - step))
                out[row, 1] = max(out[row, 1], min(grid[-1], grid[inside[-1]] + step))
    return out


def _starts(layout: _Layout, obs: Observations, req: Requests, options: FitOptions) -> list[np.ndarray]:
    """A grid start (each task's preference searched on a grid with the rest at the base), the
    base profile, and random starts around them."""
    rng = np.random.default_rng(options.seed)
    q0 = dict(layout.base)
    rel0 = (0.85, 0.75)
    base = layout.pack(layout.base_scale, layout.base_delay, q0, rel0)
    out = [_grid_start(layout, obs, req, base), base]
    lo, hi = np.array(layout.bounds()).T
    k = len(layout.fitted_tasks)
    while len(out) < max(1, options.starts):
        x = out[0].copy()
        if len(out) % 2:  # preferences anywhere in the envelope
            x[: 2 * k] = rng.uniform(lo[: 2 * k], hi[: 2 * k])
        else:  # near the grid start
            x[: 2 * k] += rng.normal(0.0, 0.1, size=2 * k) * (hi[: 2 * k] - lo[: 2 * k])
        x[2 * k :] += rng.normal(0.0, 0.5, size=len(x) - 2 * k)
        out.append(np.clip(x, lo, hi))
    return out[: max(1, options.starts)]


def _grid_start(layout: _Layout, obs: Observations, req: Requests, x0: np.ndarray) -> np.ndarray:
    """Each task's (scale, delay) preference at the best point of a 31 × 31 grid, the others held:
    the likelihood separates by task once the shared parameters are fixed."""
    k = len(layout.fitted_tasks)
    gs, gd = np.meshgrid(np.linspace(*PREF_BOUNDS[SCALE], 31), np.linspace(*PREF_BOUNDS[DELAY], 31), indexing="ij")
    x = x0.copy()
    for pos in range(k):
        batch = np.repeat(x[None], gs.size, axis=0)
        batch[:, pos], batch[:, k + pos] = gs.ravel(), gd.ravel()
        best = int(np.argmin(negative_loglik_batch(batch, layout, obs, req)))
        x[pos], x[k + pos] = gs.ravel()[best], gd.ravel()[best]
    return x


def numerical_hessian(f_batch, x: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """Central-difference Hessian at `x` of a batched function (the model is defined beyond the
    search bounds, so the stencil may cross them)."""
    n = len(x)
    e = np.diag(steps)
    pts = [x]
    for i in range(n):
        pts += [x + e[i], x - e[i]]
        for j in range(i):
            pts += [x + e[i] + e[j], x + e[i] - e[j], x - e[i] + e[j], x - e[i] - e[j]]
    v = np.concatenate([f_batch(np.array(pts[a : a + 256])) for a in range(0, len(pts), 256)])
    h = np.zeros((n, n))
    f0, at = v[0], 1
    for i in range(n):
        h[i, i] = (v[at] - 2.0 * f0 + v[at + 1]) / steps[i] ** 2
        at += 2
        for j in range(i):
            h[i, j] = h[j, i] = (v[at] - v[at + 1] - v[at + 2] + v[at + 3]) / (4.0 * steps[i] * steps[j])
            at += 4
    return h


def _laplace(f_batch, x: np.ndarray, steps: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, bool]:
    """The covariance of the Laplace approximation, (H + P)⁻¹.

    H, the Hessian of −log L, is projected onto its positive part (a direction the data do not
    curve, or curve the wrong way at a kink, carries no information); P is the precision of the
    search box read as a uniform prior (variance = range² / 12), so a parameter the data say
    nothing about gets an interval as wide as its bounds instead of an infinite one, while the
    well-determined ones are untouched. `ok`: H itself was positive definite."""
    return _covariance(numerical_hessian(f_batch, x, steps), lo, hi)


def _covariance(h: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, bool]:
    """(H₊ + P)⁻¹ of a Hessian H (see `_laplace`), and whether H was positive definite."""
    h = (h + h.T) / 2.0
    w, v = np.linalg.eigh(h)
    ok = bool(np.all(w > 0))
    h_pos = (v * np.maximum(w, 0.0)) @ v.T
    prior = np.diag(12.0 / (hi - lo) ** 2)
    return np.linalg.inv(h_pos + prior), ok


def _lr_intervals(f_batch, x: np.ndarray, lo: np.ndarray, hi: np.ndarray, points: int = 81) -> np.ndarray:
    """Per parameter, the conditional likelihood-ratio interval: where −log L (the others held at
    the optimum) stays within χ²₁(0.95)/2 = 1.92 of its minimum, on a grid across the bounds.
    It sees what a quadratic cannot: the plateau a JND makes, a wall at a bound."""
    n = len(x)
    out = np.zeros((n, 2))
    f0 = float(f_batch(x[None])[0])
    for i in range(n):
        grid = np.unique(np.concatenate([np.linspace(lo[i], hi[i], points), [x[i]]]))
        batch = np.repeat(x[None], len(grid), axis=0)
        batch[:, i] = grid
        values = f_batch(batch)
        inside = values - min(f0, float(values.min())) <= 1.92
        at = int(np.argmin(np.abs(grid - x[i])))
        a = b = at
        while a > 0 and inside[a - 1]:
            a -= 1
        while b < len(grid) - 1 and inside[b + 1]:
            b += 1
        # One grid step beyond the last point inside: the crossing lies between them.
        out[i] = grid[max(a - 1, 0)], grid[min(b + 1, len(grid) - 1)]
    return out


def _result(
    participant: str,
    obs: Observations,
    req: Requests,
    layout: _Layout,
    x: np.ndarray,
    cov: np.ndarray,
    lr: np.ndarray,
    ok: bool,
    converged: bool,
    starts: int,
    options: FitOptions,
    base_perception: PerceptionSettings,
) -> TwinFit:
    bounds = layout.bounds()
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    k = len(layout.fitted_tasks)
    ps, pd, q, _, _ = layout.unpack(x)

    def estimate(i: int, space: str, drift: float = 0.0) -> Estimate:
        """The interval: the wider of the Laplace and the likelihood-ratio ones; without day shifts
        in the model, a preference's is widened in quadrature by the drift it is known up to."""
        lo_b, hi_b = bounds[i]
        below = max(Z95 * se[i], x[i] - lr[i, 0])
        above = max(Z95 * se[i], lr[i, 1] - x[i])
        if drift > 0:
            below, above = math.hypot(below, Z95 * drift), math.hypot(above, Z95 * drift)
        lo_t, hi_t = max(lo_b, x[i] - below), min(hi_b, x[i] + above)
        at_bound = bool(abs(x[i] - lo_b) < 1e-9 or abs(x[i] - hi_b) < 1e-9)
        return Estimate(
            value=float(_from_space(space, x[i])),
            se=float(se[i]),
            lo=float(_from_space(space, lo_t)),
            hi=float(_from_space(space, hi_t)),
            fitted=True,
            space=space,
            at_bound=at_bound,
        )

    prefs: dict[str, dict[str, Estimate]] = {}
    for j, task in enumerate(layout.tasks):
        if j in layout.fitted_tasks:
            pos = layout.fitted_tasks.index(j)
            # Without day shifts in the model the stable preference is the mean of the sessions' own
            # (drifted) ones: known up to drift_sd / √(sessions that walked the task), beyond what
            # the likelihood says. With them (the default), the Laplace covariance holds this already.
            days = math.sqrt(len(np.unique(obs.session[obs.task == j])))
            drift_s, drift_d = (
                (0.0, 0.0) if layout.days else (q["drift_scale_sd_pct"] / days, q["drift_delay_sd_s"] / days)
            )
            prefs[task] = {"scale_pct": estimate(pos, "lin", drift_s), "delay_s": estimate(k + pos, "lin", drift_d)}
        else:
            prefs[task] = {"scale_pct": _fixed(ps[j]), "delay_s": _fixed(pd[j])}
    # The rating model's keys; the drift scenario's (SCENARIO_KEYS) are no part of it: a twin has none.
    perception = {
        name: _fixed(v) for name, v in dataclasses.asdict(base_perception).items() if name not in SCENARIO_KEYS
    }
    for i, name in enumerate(layout.free):
        perception[name] = estimate(2 * k + i, SPACES[name][0])
    reliability = {"scale": _fixed(1.0), "delay": _fixed(1.0)}
    if layout.requests:
        j = 2 * k + len(layout.free)
        reliability = {"scale": estimate(j, "logit"), "delay": estimate(j + 1, "logit")}
    d0 = layout.day_start
    days = tuple(
        {"scale_pct": estimate(d0 + i, "lin"), "delay_s": estimate(d0 + layout.days + i, "lin")}
        for i in range(layout.days)
    )
    ll = -negative_loglik(x, layout, obs, req)
    ll_ratings = -negative_loglik(x, layout, obs, req, ratings_only=True)
    return TwinFit(
        participant=participant,
        tasks=layout.tasks,
        preferences=prefs,
        perception=perception,
        reliability=reliability,
        loglik=ll,
        loglik_ratings=ll_ratings,
        n_rated=obs.count(RATED),
        n_satisfied=obs.count(SATISFIED_OBS),
        n_unsatisfied=obs.count(UNSATISFIED_OBS),
        n_requests=int(req.n) if layout.requests else 0,
        converged=converged,
        starts=starts,
        options=options,
        hessian_ok=ok,
        days=days,
    )


def _fixed(v: float) -> Estimate:
    return Estimate(value=float(v), se=None, lo=float(v), hi=float(v), fitted=False)


def _round(v: float | None, digits: int = 6) -> float | None:
    return None if v is None else float(round(float(v), digits))


# -- speech, body, patience ---------------------------------------------------------------------


@dataclass(frozen=True)
class SpeechEstimate:
    values: dict[str, float]  # every SpeechSettings key: estimated or the base's
    estimated: dict[str, str]  # key → how it was estimated (absent: copied from the base)
    counts: dict[str, int]


def estimate_speech(
    records: Sequence[Interaction],
    fit: TwinFit,
    base_speech: Mapping[str, float],
    *,
    seed: int = 0,
    miss_rates: Mapping[str, float] | None = None,
) -> SpeechEstimate:
    """Speech-style rates from the records (estimators in docs/twin.md); the rest copied from the base.

    `miss_rates` (scale, delay, both → share) is how often the sessions' interpreter read a clear
    request of the simulator's grammar as naming no parameter: the records see the person through
    the interpreter, and the twin will speak through it again, so p_vague and the mention ratio
    are corrected for it (else a twin would be vague once for the person and again for the
    interpreter)."""
    values = dict(base_speech)
    how: dict[str, str] = {}
    miss = {k: float(np.clip((miss_rates or {}).get(k, 0.0), 0.0, 0.95)) for k in ("scale", "delay", "both")}
    n = len(records)
    kinds = [r.interpretation.parameters_to_change for r in records]
    counts = {k: kinds.count(k) for k in ("scale", "delay", "both", "none")} | {"records": n}
    if n >= MIN_REQUESTS:
        # Clear requests behind the named ones, and the share of them the interpreter loses.
        behind = {k: counts[k] / (1.0 - miss[k]) for k in ("scale", "delay", "both")}
        total = sum(behind.values())
        lost = sum(behind[k] * miss[k] for k in behind) / total if total else float(np.mean(list(miss.values())))
        raw = counts["none"] / n
        values["p_vague"] = float(np.clip((raw - lost) / (1.0 - lost), 0.0, 1.0))
        how["p_vague"] = "share of interpretations naming no parameter" + (
            f", less the interpreter's own misses ({lost:.0%} of clear requests)" if lost > 0 else ""
        )
    index = {t: i for i, t in enumerate(fit.tasks)}
    q = dataclasses.asdict(fit.perception_settings())
    ps = np.array([fit.pref(t).scale_pct for t in fit.tasks])
    pd = np.array([fit.pref(t).delay_s for t in fit.tasks])
    named = [r for r in records if r.interpretation.parameters_to_change in ("scale", "delay", "both")]
    if named:
        ti = np.array([index[r.task] for r in named])
        xs = np.array([r.params_before.scale_pct for r in named])
        xd = np.array([r.params_before.delay_s for r in named])
        ls, ld = felt_parts_array(xs, xd, ps[ti], pd[ti], q)
        which = [r.interpretation.parameters_to_change for r in named]
        single = np.array([w != "both" for w in which])
        is_scale = np.array([w == "scale" for w in which])
        if single.sum() >= MIN_REQUESTS and 0 < is_scale[single].sum() < single.sum():
            values["scale_salience"] = _salience(
                ls[single], ld[single], is_scale[single], base_speech, (1 - miss["scale"], 1 - miss["delay"]), seed
            )
            how["scale_salience"] = (
                "maximum likelihood of the scale-vs-delay mention ratio given the fitted felt losses"
            )
        small = float(base_speech["small_loss"])
        same_way = np.sign(ps[ti] - xs) == np.sign(pd[ti] - xd)
        eligible = (ls >= small) & (ld >= small) & same_way
        counts["both_eligible"] = int(eligible.sum())
        if eligible.sum() >= 3:
            values["p_both"] = float(np.mean([w == "both" for w, e in zip(which, eligible, strict=True) if e]))
            how["p_both"] = (
                "share naming both among requests where both losses exceed small_loss and agree in direction"
            )
        tau_d = max(float(q["drift_delay_sd_s"]), 0.0025)
        clear = [
            i
            for i, r in enumerate(named)
            if which[i] == "delay"
            and r.interpretation.direction in ("increase", "decrease")
            and abs(pd[ti[i]] - xd[i]) > 2 * tau_d
        ]
        counts["delay_requests_clear"] = len(clear)
        if len(clear) >= 3:
            wrong = [(named[i].interpretation.direction == "increase") != (pd[ti[i]] > xd[i]) for i in clear]
            values["p_wrong_delay_direction"] = float(np.mean(wrong))
            how["p_wrong_delay_direction"] = (
                "share of delay requests whose direction disagrees with the fitted preference (where it is "
                "further than 2 drift SDs); includes misattributions and interpreter slips"
            )
    texts = [r.transcript for r in records if r.transcript]
    counts["transcripts"] = len(texts)
    if len(texts) >= MIN_REQUESTS:
        for key, cue in style_cues().items():
            if key in values:
                pool = texts
                if key == "p_comparison":  # a comparison needs an earlier setting in the episode
                    pool = [r.transcript for r in records if r.transcript and r.iteration > 1] or texts
                values[key] = float(np.mean([bool(cue.search(t)) for t in pool]))
                how[key] = "rough: share of transcripts matching a word-list cue"
    return SpeechEstimate(values, how, counts)


def _salience(
    ls: np.ndarray,
    ld: np.ndarray,
    is_scale: np.ndarray,
    base: Mapping[str, float],
    heard: tuple[float, float],
    seed: int,
) -> float:
    """s maximising Π P(topic): P(scale) = E[(s·ps + ε)/(s·ps + pd + 2ε)] over the perception noise
    (`exorun.sim.intent.choose_intent`), mixed with the base misattribution rate, and thinned by
    how often the interpreter hears each topic (`heard`: 1 − its miss rate)."""
    rng = np.random.default_rng(seed)
    sd = float(base.get("perceive_sd", 0.0))
    noise = rng.normal(0.0, sd, size=(2, 256, 1)) if sd > 0 else np.zeros((2, 1, 1))
    ps = np.maximum(0.0, ls[None, :] + noise[0])
    pd = np.maximum(0.0, ld[None, :] + noise[1])
    pm = float(base.get("p_misattribution", 0.0))

    def nll(log_s: float) -> float:
        w = np.exp(log_s) * ps + 1e-3
        q = np.mean(w / (w + pd + 1e-3), axis=0)
        q = (1 - pm) * q + pm * (1 - q)
        q = q * heard[0] / (q * heard[0] + (1 - q) * heard[1])
        p = np.where(is_scale, q, 1 - q)
        return -float(np.sum(np.log(np.clip(p, 1e-12, 1.0))))

    res = minimize_scalar(nll, bounds=(math.log(0.05), math.log(10.0)), method="bounded")
    return float(np.exp(res.x))


@functools.cache
def style_cues() -> dict[str, re.Pattern[str]]:
    """Rough transcript cues for the style rates: generic English word lists, joined by the
    simulator's own lexicon entries for fillers, hedges, comparisons, task phrases and amounts
    (`exorun.sim.speech`), so the rates mean what the twin's grammar means by them. A filler
    counts at the start of an utterance only (where the grammar puts it)."""
    words = {key: list(generic) for key, generic in GENERIC_CUES.items()}
    try:
        slots = packaged_lexicon().slots
    except Exception:  # no lexicon: the generic cues alone
        slots = {}
    for key, slot in LEXICON_CUES.items():
        if slot in slots:
            texts = {str(e.form("text")).strip(" ,.—").lower() for e in slots[slot].entries if e.form("text")}
            words[key] += sorted(re.escape(t) for t in texts if t and "{" not in t)
    out = {}
    for key, w in words.items():
        alternatives = "|".join(sorted(w, key=len, reverse=True))
        out[key] = re.compile((r"^\s*(" if key == "p_filler" else r"(?<!\w)(") + alternatives + r")(?!\w)", re.I)
    out["p_negation"] = re.compile(r"\b(not|never|no|hardly|barely)\b|n't\b", re.I)
    out["p_disfluency"] = re.compile(r"\b(\w+(?:'\w+)?)(?:,|\.\.\.|…)?\s+(?:uh,\s+)?\1\b|\w— |, I mean,", re.I)
    return out


LEXICON_CUES = {
    "p_filler": "filler",
    "p_hedge": "hedge",
    "p_comparison": "comparison",
    "p_task_mention": "task",
    "p_number": "amount",
}
GENERIC_CUES: dict[str, tuple[str, ...]] = {
    "p_filler": (r"um+", r"uh+", r"erm", r"hmm+", r"okay so", r"ok so", r"ah", r"oh", r"well"),
    "p_hedge": (r"i think", r"i guess", r"maybe", r"perhaps", r"kind of", r"sort of", r"probably", r"i suppose"),
    "p_comparison": (
        r"better",
        r"worse",
        r"than before",
        r"than the last",
        r"same as",
        r"improvement",
        r"no different",
    ),
    "p_task_mention": (
        r"stairs?",
        r"steps",
        r"ramp",
        r"slope",
        r"incline",
        r"hill",
        r"flat",
        r"level ground",
        r"uphill",
        r"downhill",
    ),
    "p_number": (r"\d+(?:\.\d+)?\s*(?:%|percent|ms|milliseconds?|seconds?)", r"percent", r"milliseconds?"),
}


def estimate_body(log: ParticipantLog, base_body: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, str]]:
    """Task lean: the mean relative pelvis pitch of each task's episodes; resting tilt: the calibration."""
    body = {k: (dict(v) if isinstance(v, Mapping) else v) for k, v in base_body.items()}
    how: dict[str, str] = {}
    pitches: dict[str, dict[tuple, float]] = {}
    for r in log.records:  # one value per episode: every record of an episode carries the same pitch
        pitches.setdefault(r.task, {})[(r.session_id, r.lap, r.task_index, r.episode)] = r.pelvis_pitch_deg
    lean = dict(body.get("task_lean_deg") or {})
    for task, per_episode in pitches.items():
        lean[task] = round(float(np.mean(list(per_episode.values()))), 3)
        how[f"task_lean_deg.{task}"] = f"mean relative pelvis pitch of {len(per_episode)} episode(s)"
    body["task_lean_deg"] = lean
    tilts = [s.baseline_pitch_deg for s in log.sessions if s.baseline_pitch_deg is not None]
    if tilts:
        body["resting_tilt_deg"] = round(float(np.mean(tilts)), 3)
        how["resting_tilt_deg"] = "calibration baseline pitch"
    return body, how


def estimate_patience(records: Sequence[Interaction], base: int) -> tuple[int, str | None]:
    """The iteration at which the person gave up (episode_end gave_up), when they ever did."""
    gave_up = [r.iteration for r in records if r.episode_end == "gave_up"]
    if not gave_up:
        return base, None
    values, counts = np.unique(gave_up, return_counts=True)
    return int(values[np.argmax(counts)]), f"most common iteration of {len(gave_up)} gave-up episode(s)"


# -- the twin as a profile ----------------------------------------------------------------------


@dataclass(frozen=True)
class Twin:
    """A fitted participant: the fit, the speech and body estimates and the profile they make."""

    fit: TwinFit
    speech: SpeechEstimate
    body: dict[str, Any]
    body_estimated: dict[str, str]
    patience: int
    patience_estimated: str | None
    sessions: int
    profile: dict[str, Any] = field(default_factory=dict)


def twin_profile(
    twin_id: str,
    fit: TwinFit,
    base_user: Mapping[str, Any],
    speech: SpeechEstimate,
    body: Mapping[str, Any],
    patience: int,
    sessions: int,
) -> dict[str, Any]:
    """A `user` profile (same keys as conf/user/p1.yaml) for the fitted participant."""
    prefs = {
        t: {"scale_pct": round(fit.pref(t).scale_pct, 3), "delay_s": round(fit.pref(t).delay_s, 4)} for t in fit.tasks
    }
    for task, p in (base_user.get("preferences") or {}).items():  # tasks never walked keep the base's
        prefs.setdefault(task, {"scale_pct": float(p["scale_pct"]), "delay_s": float(p["delay_s"])})
    perception = {k: float(round(e.value, 6)) for k, e in fit.perception.items()}
    speech_values = {k: float(round(v, 4)) for k, v in speech.values.items()}
    # The speech model's own rule: a small felt loss never exceeds a large one.
    if speech_values.get("small_loss", 0.0) > speech_values.get("large_loss", math.inf):
        speech_values["small_loss"] = speech_values["large_loss"]
    return {
        "id": twin_id,
        "kind": "simulated",
        "day": 1,
        "description": (
            f"fitted digital twin (synthetic) of participant {fit.participant} from {fit.n_rated} interactions "
            f"in {sessions} session(s) (exorun-twin)"
        ),
        "patience_iterations": int(patience),
        "body": dict(body),
        "preferences": prefs,
        "perception": perception,
        "speech": speech_values,
    }


def make_twin(
    log: ParticipantLog,
    base_user: Mapping[str, Any],
    twin_id: str,
    options: FitOptions | None = None,
    miss_rates: Mapping[str, float] | None = None,
) -> Twin:
    """Fit one participant's logs and build their twin profile."""
    options = options or FitOptions()
    obs, req = observations(log)
    base_perception = PerceptionSettings.load(dict(base_user["perception"]))
    base_prefs = {t: Params(float(p["scale_pct"]), float(p["delay_s"])) for t, p in base_user["preferences"].items()}
    fit = fit_participant(log.participant, obs, req, base_perception, base_prefs, options)
    records = log.records
    speech = estimate_speech(records, fit, dict(base_user["speech"]), seed=options.seed, miss_rates=miss_rates)
    body, body_how = estimate_body(log, base_user["body"])
    patience, patience_how = estimate_patience(records, int(base_user["patience_iterations"]))
    profile = twin_profile(twin_id, fit, base_user, speech, body, patience, len(log.sessions))
    return Twin(fit, speech, body, body_how, patience, patience_how, len(log.sessions), profile)
