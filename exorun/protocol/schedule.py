"""A protocol expanded into its schedule: every participant × session × block, in the order
they run, with the conditions, seeds, overrides and lap numbering each run block gets.

A block that names factors (`framework: $framework`) becomes one run per combination of those
factors' levels, in the participant's order (the order rules of `exorun.protocol.orders`), times
`study.repetitions`. Laps are numbered per participant and condition across the study
(`number_laps`): a condition's second run block continues its laps where the first stopped
(day 1's laps 1–2, day 4's laps 3–4), so the summary compares the same lap of every condition.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

from exorun.protocol.orders import participant_order, rows_of
from exorun.protocol.parse import condition_label
from exorun.protocol.spec import Block, Protocol

Condition = tuple[tuple[str, str], ...]


@dataclass(frozen=True)
class Step:
    """One entry of the schedule. `index` is its position (the study directory's order)."""

    index: int
    kind: Literal["run", "break", "questionnaire"]
    participant: str
    profile: str  # the user/ config it is built from ("human" for an enrolled person)
    participant_index: int
    session: int  # 1-based, within the participant
    day: int
    block: int  # 1-based position of the declared block in its session
    condition: Condition = ()
    label: str = ""  # the condition as the analysis names it
    framework: str | None = None
    overrides: tuple[str, ...] = ()
    seed: int | None = None
    laps: int | None = None
    lap_offset: int = 0  # study lap = lap_offset + the session's own lap
    calibrate: bool = False
    questionnaires: tuple[str, ...] = ()
    break_s: float | None = None
    until_operator: bool = False
    repetition: int = 0
    path: str = ""  # the declared block's key path in the protocol file (for messages)
    about: tuple[int, ...] = field(default=(), compare=False)  # questionnaire: the run steps it asks about

    @property
    def name(self) -> str:
        """A short stable name: the run directory's and the progress line's."""
        what = {"run": self.label or self.framework or "run", "break": "break", "questionnaire": "survey"}[self.kind]
        rep = f"r{self.repetition + 1}" if self.repetition else ""
        return f"{self.index:03d}_{self.participant}_s{self.session}b{self.block}{rep}_{what}".replace("·", "-")


def participant_ids(protocol: Protocol) -> list[tuple[str, str]]:
    """(id, profile) per participant: a cohort's ids c001… start from the population's profiles."""
    people = protocol.participants
    if people.kind == "cohort":
        return [(f"c{i + 1:03d}", "") for i in range(people.cohort or 0)]
    if people.kind == "enrolled":
        return [(pid, "human") for pid in people.ids]
    return [(pid, pid) for pid in people.ids]


def condition_sequence(protocol: Protocol, participant_index: int, seed: int, repetition: int) -> list[Condition]:
    """Every condition once, in the order this participant runs them: the first factor of
    `study.order` outermost, each factor ordered by its rule (a conditions table by its rows')."""
    if not protocol.factors:
        return [()]
    if "conditions" in protocol.order:  # a table: its rows are the levels
        o = protocol.order["conditions"]
        return participant_order(
            o.rule, list(protocol.conditions), participant_index, seed, "conditions", o.double, repetition
        )
    factors = sorted(protocol.factors, key=lambda f: list(protocol.order).index(f))
    ordered = {
        f: participant_order(
            protocol.order[f].rule,
            list(protocol.levels(f)),
            participant_index,
            seed,
            f,
            protocol.order[f].double,
            repetition,
        )
        for f in factors
    }
    out: list[Condition] = [()]
    for f in factors:
        out = [(*c, (f, level)) for c in out for level in ordered[f]]
    by_factor = {tuple(sorted(c)): c for c in protocol.conditions}
    # Back to the declared factor order inside each condition (labels and overrides read it so).
    return [
        tuple(sorted(c, key=lambda kv: protocol.factors.index(kv[0]))) for c in out if tuple(sorted(c)) in by_factor
    ]


def build_schedule(protocol: Protocol, seed: int, profiles: Sequence[str] = ()) -> list[Step]:
    """The whole schedule. Simulated participants run one after another, each through all their
    sessions; enrolled (real) ones session by session across people (everyone's day 1 first), the
    order a lab sees them in. `profiles`: the population's profiles a cohort starts from."""
    people = participant_ids(protocol)
    n_people = len(people)
    per_person: list[list[Step]] = []
    for i, (pid, profile) in enumerate(people):
        if protocol.participants.kind == "cohort":
            profile = profiles[i % len(profiles)] if profiles else "p1"
        per_person.append(_participant_steps(protocol, seed, i, pid, profile, n_people))
    if protocol.human:
        ordered = sorted((s for steps in per_person for s in steps), key=lambda s: (s.session, s.participant_index))
    else:
        ordered = [s for steps in per_person for s in steps]
    renumbered = {id(s): k for k, s in enumerate(ordered)}
    out = []
    for s in ordered:
        about = tuple(renumbered[a] for a in s.about) if s.about else ()
        out.append(_replace(s, index=renumbered[id(s)], about=about))
    return number_laps(out, {s.index: s.laps for s in out if s.kind == "run" and s.laps is not None})


def number_laps(steps: Sequence[Step], laps_of: Mapping[int, int]) -> list[Step]:
    """The schedule with study laps numbered from each run's lap count (`laps_of`, by schedule
    index: the declared laps, or the composed ones once the configs are built; a run missing
    from it keeps its laps unknown and counts none).

    A compared condition's laps run on across blocks and sessions: a block (or a repetition of
    it) starts after the last lap any earlier block gave that condition. Within one block, the
    levels of factors not compared (a crossed design's model × framework) all start there, so a
    study lap pools the same lap of each."""
    done: dict[str, dict[str, int]] = {}  # participant → condition label → laps so far
    base: dict[str, dict[str, int]] = {}
    group: dict[str, tuple[int, int, int]] = {}
    out = []
    for s in steps:
        if s.kind != "run":
            out.append(s)
            continue
        mine = done.setdefault(s.participant, {})
        here = (s.session, s.block, s.repetition)
        if group.get(s.participant) != here:
            group[s.participant] = here
            base[s.participant] = dict(mine)
        laps = laps_of.get(s.index)
        offset = base[s.participant].get(s.label, 0)
        mine[s.label] = max(mine.get(s.label, 0), offset + (laps or 0))
        out.append(_replace(s, laps=laps, lap_offset=offset))
    return out


def _replace(step: Step, **changes: object) -> Step:
    from dataclasses import replace

    return replace(step, **changes)  # type: ignore[arg-type]


def _participant_steps(protocol: Protocol, seed: int, i: int, pid: str, profile: str, n_people: int) -> list[Step]:
    steps: list[Step] = []
    run_blocks = 0
    extra = protocol.participants.overrides.get(pid, ())
    for s_no, session in enumerate(protocol.sessions, start=1):
        calibrate_next = False
        session_runs: list[int] = []
        for b_no, block in enumerate(session.blocks, start=1):
            common = dict(
                participant=pid,
                profile=profile,
                participant_index=i,
                session=s_no,
                day=session.day,
                block=b_no,
                path=block.path,
            )
            if block.kind == "calibrate":
                calibrate_next = True
                continue
            if block.kind == "break":
                steps.append(Step(0, "break", **common, break_s=block.break_s, until_operator=block.until_operator))
                continue
            if block.kind == "questionnaire":
                about = tuple(id(steps[k]) for k in session_runs)
                steps.append(Step(0, "questionnaire", **common, questionnaires=block.questionnaires, about=about))
                continue
            expanded = [
                (rep, condition)
                for rep in range(protocol.repetitions)
                for condition in _block_conditions(protocol, block, i, seed, rep)
            ]
            for k, (rep, condition) in enumerate(expanded):
                if k and block.rest_s:
                    steps.append(Step(0, "break", **common, break_s=block.rest_s))
                run = _run_step(protocol, block, condition, common, extra, calibrate_next, rep)
                calibrate_next = False
                # paired: every condition of participant i meets the same random person (seed + i);
                # a repetition is another meeting. independent: every run a seed of its own.
                paired = protocol.seeds == "paired"
                seed_of = seed + i + rep * n_people if paired else seed + i * 1000 + run_blocks
                run = _replace(run, seed=seed_of)
                run_blocks += 1
                steps.append(run)
                session_runs.append(len(steps) - 1)
                if block.questionnaires:
                    steps.append(
                        Step(
                            0,
                            "questionnaire",
                            **common,
                            condition=condition,
                            label=run.label,
                            framework=run.framework,
                            questionnaires=block.questionnaires,
                            repetition=rep,
                            about=(id(run),),
                        )
                    )
    return steps


def _block_conditions(protocol: Protocol, block: Block, i: int, seed: int, rep: int) -> list[Condition]:
    """The distinct combinations of the block's own factors, in the participant's order."""
    mine = block.factors()
    seen: dict[Condition, None] = {}
    for c in condition_sequence(protocol, i, seed, rep):
        seen.setdefault(tuple(kv for kv in c if kv[0] in mine), None)
    return list(seen)


def _run_step(
    protocol: Protocol,
    block: Block,
    condition: Condition,
    common: dict,
    extra: tuple[str, ...],
    calibrate: bool,
    rep: int,
) -> Step:
    levels = dict(condition)

    def value(v: str) -> str:
        return levels[v[1:]] if v.startswith("$") else v

    framework = None
    overrides = []
    for group, v in block.choices:
        if group == "framework":
            framework = value(v)
        else:
            overrides.append(f"{group}={value(v)}")
    laps = int(value(str(block.laps))) if block.laps is not None else None
    if laps is not None:
        overrides.append(f"track.laps={laps}")
    overrides += [f"{o.partition('=')[0]}={value(o.partition('=')[2])}" for o in block.overrides]
    overrides += extra
    compare = protocol.analysis.compare
    label = condition_label(condition, compare) if compare and condition else (framework or "run")
    return Step(
        0,
        "run",
        **common,
        condition=condition,
        label=label,
        framework=framework,
        overrides=tuple(overrides),
        laps=laps,
        calibrate=calibrate or block.calibrate,
        questionnaires=block.questionnaires,
        repetition=rep,
    )


def balance_note(protocol: Protocol) -> str | None:
    """A warning when the participants are not a multiple of a counterbalancing's orders."""
    n = len(participant_ids(protocol))
    for factor, order in protocol.order.items():
        levels = len(protocol.conditions) if factor == "conditions" else len(protocol.levels(factor))
        rows = rows_of(order.rule, levels, order.double)
        if rows and n % rows:
            return (
                f"{factor}: {order.rule} has {rows} orders but the study has {n} participants, so the orders "
                f"are not used equally often; use a multiple of {rows} for full counterbalancing."
            )
    return None
