"""A simulated participant answering a questionnaire after a block. Synthetic: the answers are a
plausible model of how the block went, not data from a person, and are saved marked as such.

What the block was like (`BlockExperience`) comes from its interaction records and, in
simulation only, each record's hidden regret (Likert points lost against the hidden optimum).

The raw NASA-TLX, each subscale a load in [0, 1] mapped onto 0–100:
- mental demand: 0.15 + 0.45·sat(spoken requests per task − 1, 2) + 0.15·sat(questions asked back
  per request, 0.5) — saying again and again what one wants, and being asked back, is thinking work;
- physical demand: 0.15 + 0.35·misfit + 0.25·sat(trials walked, 20);
- temporal demand: 0.15 + 0.5·sat(iterations per episode − 1, 2) — long episodes feel hurried;
- performance (0 = perfect): 0.05 + 0.7·(7 − mean terminal rating) / 6;
- effort: 0.15 + 0.35·misfit + 0.15·sat(trials walked, 20) + 0.15·sat(requests per task − 1, 2) —
  walking against a misfit assistance costs effort;
- frustration: 0.05 + 0.65·(0.6·share of episodes ending unsatisfied + 0.4·share of ratings ≤ 3);
where sat(x, k) = x / (x + k) saturates, and misfit = sat(mean regret, 1.5), or without regret
(a real participant's records replayed) (7 − mean rating) / 6.

A declared likert or scale item is read as positively worded (its high end the good one) and
answered from the overall satisfaction (mean rating − 1) / 6 mapped onto [low, high], mirrored
for a `reverse` item; a choice item picks by the same latent, its choices read as ordered from
worst to best; a text item gets a fixed synthetic line.

On top: the person's bias (N(0, 0.08) on the unit scale, drawn from the seed and the person
alone, so they lean the same way after every block) and per-item noise (N(0, 0.07), drawn from
the seed, the whole key and the item). Each answer is rounded to its item's step and clipped to
[low, high]. The same inputs give the same answers.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from exorun.metrics.episodes import SATISFIED
from exorun.protocol.questionnaires import NASA_TLX, Answer, Item, Questionnaire
from exorun.records.interaction import Interaction
from exorun.types import keyed_rng

SIMULATED_COMMENT = "(simulated participant: no comment)"
LOW_RATING = 3  # a rating at or below it counts towards frustration
PERSON_BIAS_SD = 0.08
ITEM_NOISE_SD = 0.07
_LIKERT_LOW, _LIKERT_HIGH = 1, 7


@dataclass(frozen=True)
class BlockExperience:
    """What a block was like for the participant, from its records (see the module docstring)."""

    requests: int  # iterations: each a spoken request and a trial walked
    tasks: int
    episodes: int
    clarifications: int  # questions asked back
    mean_rating: float | None  # over every rating; None: nothing rated
    mean_terminal_rating: float | None  # over each episode's last rating
    unsatisfied_share: float  # episodes whose last rating was below SATISFIED
    low_rating_share: float  # ratings at or below LOW_RATING
    mean_regret: float | None  # simulation only; None when not known

    @property
    def requests_per_task(self) -> float:
        return self.requests / self.tasks if self.tasks else 0.0

    @property
    def iterations_per_episode(self) -> float:
        return self.requests / self.episodes if self.episodes else 0.0


def _mean(values: Sequence[float]) -> float | None:
    return sum(values) / len(values) if values else None


def experience_of(records: Sequence[Interaction], regret: Mapping[str, float] | None = None) -> BlockExperience:
    """The block's experience from its records; `regret` maps record_id → hidden regret."""
    episodes: dict[tuple[str, int, int, int], list[Interaction]] = {}
    for r in records:
        episodes.setdefault((r.session_id, r.lap, r.task_index, r.episode), []).append(r)
    terminal = [max(recs, key=lambda r: r.iteration).likert for recs in episodes.values()]
    ratings = [r.likert for r in records]
    regrets = [regret[r.record_id] for r in records if r.record_id in regret] if regret else []
    return BlockExperience(
        requests=len(records),
        tasks=len({(r.session_id, r.lap, r.task_index) for r in records}),
        episodes=len(episodes),
        clarifications=sum(len(r.clarifications or ()) for r in records),
        mean_rating=_mean(ratings),
        mean_terminal_rating=_mean(terminal),
        unsatisfied_share=_mean([float(t < SATISFIED) for t in terminal]) or 0.0,
        low_rating_share=_mean([float(x <= LOW_RATING) for x in ratings]) or 0.0,
        mean_regret=_mean(regrets),
    )


def _sat(x: float, k: float) -> float:
    x = max(x, 0.0)
    return x / (x + k)


def _badness(rating: float | None) -> float:
    """A 1–7 rating as 0 (best) … 1 (worst); nothing rated reads as neutral."""
    return 0.5 if rating is None else (_LIKERT_HIGH - rating) / (_LIKERT_HIGH - _LIKERT_LOW)


def tlx_loads(e: BlockExperience) -> dict[str, float]:
    """Each NASA-TLX subscale's load in [0, 1] before bias and noise (the module docstring's table)."""
    repeat = _sat(e.requests_per_task - 1, 2)
    asked_back = _sat(e.clarifications / e.requests, 0.5) if e.requests else 0.0
    walked = _sat(e.requests, 20)
    misfit = _sat(e.mean_regret, 1.5) if e.mean_regret is not None else _badness(e.mean_rating)
    return {
        "mental_demand": 0.15 + 0.45 * repeat + 0.15 * asked_back,
        "physical_demand": 0.15 + 0.35 * misfit + 0.25 * walked,
        "temporal_demand": 0.15 + 0.5 * _sat(e.iterations_per_episode - 1, 2),
        "performance": 0.05 + 0.7 * _badness(e.mean_terminal_rating),
        "effort": 0.15 + 0.35 * misfit + 0.15 * walked + 0.15 * repeat,
        "frustration": 0.05 + 0.65 * (0.6 * e.unsatisfied_share + 0.4 * e.low_rating_share),
    }


def _on_scale(item: Item, unit: float) -> int:
    """A unit-scale value as the item's answer: rounded to its step, clipped to [low, high]."""
    unit = min(max(unit, 0.0), 1.0)
    steps = (item.high - item.low) // item.step
    return item.low + round(unit * steps) * item.step


def simulated_answers(
    q: Questionnaire, experience: BlockExperience, seed: int, key: Sequence[object]
) -> dict[str, Answer]:
    """A simulated participant's answers to `q` after a block (synthetic). `key` names the answering
    occasion, the participant first (e.g. (participant, session, block)): the person's bias is
    drawn from the seed and the participant alone, each item's noise from the seed, the whole key
    and the item. The answers pass `q.check`."""
    person = key[0] if key else ""
    bias = float(keyed_rng(seed, "questionnaire-bias", person).normal(0.0, PERSON_BIAS_SD))
    loads = tlx_loads(experience) if q.name == NASA_TLX.name else {}
    satisfaction = 1.0 - _badness(experience.mean_rating) + bias
    answers: dict[str, Answer] = {}
    for item in q.items:
        noise = float(keyed_rng(seed, *key, q.name, item.id).normal(0.0, ITEM_NOISE_SD))
        if item.kind == "text":
            answers[item.id] = SIMULATED_COMMENT
        elif item.kind == "choice":
            choices = item.choices or ()
            unit = min(max(satisfaction + noise, 0.0), 1.0)
            answers[item.id] = choices[round(unit * (len(choices) - 1))]
        elif item.id in loads:
            answers[item.id] = _on_scale(item, loads[item.id] + bias + noise)
        else:
            answers[item.id] = _on_scale(item, (1.0 - satisfaction if item.reverse else satisfaction) + noise)
    q.check(answers)
    return answers
