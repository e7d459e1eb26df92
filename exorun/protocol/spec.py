"""A protocol as typed values: what `exorun.protocol.parse` reads out of a study's YAML after
checking every key, and what `exorun.protocol.schedule` expands into the steps a study runs."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

if TYPE_CHECKING:
    from exorun.protocol.questionnaires import Questionnaire

# Config groups a run block may choose (besides `framework` and `track`), by name or `$factor`.
BLOCK_GROUPS = ("model", "asr", "bandit", "hardware", "camera", "motor")
# What the analysis can break a comparison down by.
ANALYSIS_BY = ("session", "day", "lap")
SEED_MODES = ("paired", "independent")


@dataclass(frozen=True)
class Participants:
    """Who takes part: named profiles (`user/` configs, simulated), a cohort drawn from the
    population model (simulated), or enrolled real participants (`exorun-enroll` ids)."""

    kind: Literal["profiles", "cohort", "enrolled"]
    ids: tuple[str, ...] = ()  # profiles or enrolled ids; empty for a cohort
    cohort: int | None = None
    overrides: dict[str, tuple[str, ...]] = field(default_factory=dict)  # id → Hydra overrides


@dataclass(frozen=True)
class Order:
    rule: str  # exorun.protocol.orders.ORDER_RULES (or the legacy `counterbalanced`)
    double: bool = False  # a Williams design of an odd count: the square and its mirror


@dataclass(frozen=True)
class Block:
    """One entry of a session's `blocks`. `kind` run: a session run (framework, track, laps, any
    group choice or override; values may be `$factor`); break: a pause; questionnaire: answers
    only. A `calibrate` block becomes the calibration at the start of the session's next run."""

    kind: Literal["run", "break", "questionnaire", "calibrate"]
    path: str  # its key path in the file, for messages
    name: str | None = None
    choices: tuple[tuple[str, str], ...] = ()  # (group, option or "$factor"): framework, track, model, …
    laps: int | str | None = None  # a count or "$factor"
    overrides: tuple[str, ...] = ()  # Hydra overrides; a value may be "$factor"
    calibrate: bool = False
    questionnaires: tuple[str, ...] = ()
    break_s: float | None = None
    until_operator: bool = False
    rest_s: float | None = None  # a run block: a break between its runs (the thesis's between-framework rest)

    def factors(self) -> tuple[str, ...]:
        """The condition factors this block names (`$framework` …), in first-use order."""
        found: list[str] = []
        values = [v for _, v in self.choices] + [str(self.laps)] + [o.partition("=")[2] for o in self.overrides]
        for v in values:
            if v.startswith("$") and v[1:] not in found:
                found.append(v[1:])
        return tuple(found)


@dataclass(frozen=True)
class SessionDecl:
    day: int
    blocks: tuple[Block, ...]
    name: str | None = None


@dataclass(frozen=True)
class Analysis:
    compare: tuple[str, ...]  # the factor(s) whose levels are the compared conditions
    by: tuple[str, ...] = ("lap",)
    metrics: tuple[str, ...] = ()  # empty: every statistic
    figures: tuple[str, ...] = ()  # empty: every figure
    controls: dict[str, str] = field(default_factory=dict)  # condition → its no-learning control


@dataclass(frozen=True)
class Protocol:
    """A whole study (the flat form, `study.frameworks`, is planned by exorun.app.study itself)."""

    name: str
    participants: Participants
    factors: tuple[str, ...]
    conditions: tuple[tuple[tuple[str, str], ...], ...]  # every combination, each as (factor, level) pairs
    order: dict[str, Order]
    sessions: tuple[SessionDecl, ...]
    seeds: str = "paired"
    repetitions: int = 1
    questionnaires: dict[str, Questionnaire] = field(default_factory=dict)
    analysis: Analysis = field(default_factory=lambda: Analysis(compare=("framework",)))
    jobs: int = 1
    launcher: str = "joblib"  # where parallel sessions run: joblib (local processes) or submitit
    submitit: dict[str, object] = field(default_factory=dict)  # cluster (local|slurm), timeout_min, partition
    source: str | None = None

    def levels(self, factor: str) -> tuple[str, ...]:
        """The factor's levels in declared order."""
        return tuple(dict.fromkeys(dict(c)[factor] for c in self.conditions))

    @property
    def human(self) -> bool:
        return self.participants.kind == "enrolled"
