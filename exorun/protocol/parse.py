"""Read a study's protocol (the `study:` mapping of a protocol file) into a `Protocol`, checking
every key before anything runs. Each problem is one `ProtocolError` naming the key path, what is
wrong and what is allowed; the caller adds the file.

The grammar is in docs/protocols.md. What the names may be (config group options, metric and
figure names) is passed in as `Known`, so this module stays below the layers that define them.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from itertools import product
from typing import Any

from exorun.protocol.errors import ProtocolError
from exorun.protocol.orders import ORDER_RULES, OrderError, williams_square
from exorun.protocol.questionnaires import BUILTIN, parse_questionnaires
from exorun.protocol.spec import (
    ANALYSIS_BY,
    BLOCK_GROUPS,
    SEED_MODES,
    Analysis,
    Block,
    Order,
    Participants,
    Protocol,
    SessionDecl,
)

NAME = re.compile(r"[A-Za-z0-9_.-]{1,64}")
FACTOR = re.compile(r"[a-z][a-z0-9_]{0,31}")
ENROLLED_ID = re.compile(r"[A-Za-z0-9_-]{1,32}")  # exorun-enroll's pseudonymous ids
MAX_COHORT, MAX_DAY, MAX_REPETITIONS, MAX_JOBS = 1000, 365, 20, 64
MAX_BREAK_S = 4 * 3600.0
MAX_LAPS = 20
STUDY_KEYS = (
    "name",
    "description",
    "participants",
    "population",
    "conditions",
    "order",
    "repetitions",
    "seeds",
    "sessions",
    "blocks",
    "questionnaires",
    "analysis",
    "bootstrap_resamples",
    "jobs",
    "launcher",
    "dry_run",
)
LAUNCHERS = ("joblib", "submitit")
POPULATION_KEYS = ("profiles", "scale_sd_pct", "delay_sd_s", "tilt_sd_deg", "weight_cv")  # exorun.sim.population
SUBMITIT_KEYS = ("kind", "cluster", "timeout_min", "partition")
RUN_KEYS = (
    "name",
    "use",
    "framework",
    "track",
    "laps",
    *BLOCK_GROUPS,
    "overrides",
    "calibrate",
    "questionnaires",
    "rest_s",
)
OTHER_BLOCK_KEYS = ("break_s", "break")
ANALYSIS_KEYS = ("compare", "by", "metrics", "figures", "controls")


@dataclass(frozen=True)
class Known:
    """What names exist: `options(group)` lists a config group's options (empty: not checked)."""

    options: Callable[[str], Sequence[str]]
    metrics: Sequence[str] = ()
    figures: Sequence[str] = ()


def parse_protocol(study: Mapping[str, Any], known: Known, cohort: int | None = None) -> Protocol:
    """The protocol, or ProtocolError. `cohort` (the command line's `cohort=N`) replaces the
    declared participants by N simulated ones drawn from the population model."""
    check_keys(study, "study", STUDY_KEYS)
    name = study.get("name")
    if not isinstance(name, str) or not NAME.fullmatch(name):
        raise ProtocolError(
            "study.name", f"= {name!r} is not a study name", "Use 1–64 letters, digits, `_`, `-` or `.`."
        )
    if not isinstance(study.get("dry_run", False), bool):
        raise ProtocolError("study.dry_run", f"= {study['dry_run']!r} must be true or false", "")
    if study.get("population") is not None:
        check_keys(study["population"], "study.population", POPULATION_KEYS)
    participants = _participants(study.get("participants"), known, cohort)
    factors, conditions = _conditions(study.get("conditions"))
    order = _order(study.get("order"), factors, conditions)
    repetitions = _int(study.get("repetitions", 1), "study.repetitions", 1, MAX_REPETITIONS)
    seeds = study.get("seeds", "paired")
    if seeds not in SEED_MODES:
        raise ProtocolError(
            "study.seeds",
            f"= {seeds!r} is not a seed rule",
            "Choose paired (every condition of a participant meets the same random person: common random "
            "numbers) or independent (every run its own seed).",
        )
    questionnaires = parse_questionnaires(study.get("questionnaires") or {}, "study.questionnaires")
    templates = study.get("blocks") or {}
    if not isinstance(templates, Mapping):
        raise ProtocolError("study.blocks", "must be a mapping of block name → block", "e.g. {tlx_run: {...}}.")
    sessions = _sessions(study.get("sessions"), templates, factors, conditions, questionnaires, known)
    used = {f for s in sessions for b in s.blocks for f in b.factors()}
    for f in factors:
        if f not in used:
            raise ProtocolError(
                f"study.conditions.{f}",
                "is declared but no block uses it",
                f"Reference it in a block as `${f}` (e.g. {{{f}: ${f}}}), or remove it.",
            )
    analysis = _analysis(study.get("analysis"), factors, conditions, known)
    jobs = _int(study.get("jobs", 1), "study.jobs", 1, MAX_JOBS)
    if participants.kind == "enrolled" and jobs > 1:
        raise ProtocolError(
            "study.jobs", f"= {jobs} runs sessions in parallel", "Real participants come one at a time: use jobs: 1."
        )
    launcher, submitit = _launcher(study.get("launcher", "joblib"))
    return Protocol(
        name=name,
        participants=participants,
        factors=factors,
        conditions=conditions,
        order=order,
        sessions=sessions,
        seeds=seeds,
        repetitions=repetitions,
        questionnaires=questionnaires,
        analysis=analysis,
        jobs=jobs,
        launcher=launcher,
        submitit=submitit,
    )


# -- pieces -------------------------------------------------------------------------------------


def _launcher(value: Any) -> tuple[str, dict[str, Any]]:
    """`joblib`, `submitit`, or {kind: submitit, cluster: local|slurm, timeout_min, partition}."""
    path = "study.launcher"
    options: dict[str, Any] = {}
    if isinstance(value, Mapping):
        check_keys(value, path, SUBMITIT_KEYS)
        options = {k: v for k, v in value.items() if k != "kind"}
        value = value.get("kind", "submitit")
        if value != "submitit" and options:
            raise ProtocolError(path, "has submitit options for another launcher", "Options belong to kind: submitit.")
        if options.get("cluster", "local") not in ("local", "slurm", "debug"):
            raise ProtocolError(f"{path}.cluster", f"= {options['cluster']!r}", "Choose local, slurm or debug.")
        if "timeout_min" in options:
            _int(options["timeout_min"], f"{path}.timeout_min", 1, 7 * 24 * 60)
    if value not in LAUNCHERS:
        raise ProtocolError(
            path, f"= {value!r} is not a launcher", "Choose joblib (local processes) or submitit (local or SLURM)."
        )
    return str(value), options


def check_keys(value: Any, path: str, allowed: Sequence[str]) -> None:
    """ProtocolError unless `value` is a mapping of only `allowed` keys."""
    if not isinstance(value, Mapping):
        raise ProtocolError(path, f"= {value!r} must be a mapping", f"Its keys are: {', '.join(allowed)}.")
    for key in value:
        if key not in allowed:
            raise ProtocolError(f"{path}.{key}", "is not a key of the protocol language here", _allowed(allowed))


def _allowed(allowed: Sequence[str]) -> str:
    return f"Allowed here: {', '.join(allowed)} (docs/protocols.md)."


def _int(value: Any, path: str, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ProtocolError(path, f"= {value!r} is not allowed", f"Give a whole number from {lo} to {hi}.")
    return value


def _names(value: Any, path: str, what: str) -> tuple[str, ...]:
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, Sequence) or not value or not all(isinstance(v, str) and v for v in value):
        raise ProtocolError(path, f"= {value!r} must be a non-empty list of {what}", "")
    for v in value:
        if list(value).count(v) > 1:
            raise ProtocolError(path, f"lists {v!r} twice", "Each may appear once.")
    return tuple(value)


def _option(known: Known, group: str, value: str, path: str) -> None:
    options = [o for o in known.options(group) if not o.startswith("_")]
    if options and value not in options:
        raise ProtocolError(path, f"= {value!r} is not a {group}/ config", f"Choose from: {', '.join(options)}.")


def _participants(value: Any, known: Known, cohort: int | None) -> Participants:
    path = "study.participants"
    overrides: dict[str, tuple[str, ...]] = {}
    if isinstance(value, Mapping):
        check_keys(value, path, ("cohort", "profiles", "enrolled", "overrides"))
        overrides = _participant_overrides(value.get("overrides"), f"{path}.overrides")
        forms = [k for k in ("cohort", "profiles", "enrolled") if k in value]
        if len(forms) != 1:
            raise ProtocolError(
                path,
                f"names {' and '.join(forms) or 'no participants'}",
                "Give exactly one of: cohort: N (simulated, drawn from study.population), profiles: [p1, …] "
                "(user/ configs, simulated) or enrolled: [P07, …] (real participants, exorun-enroll ids).",
            )
        form = forms[0]
    elif isinstance(value, Sequence) and not isinstance(value, str):
        form, value = "profiles", {"profiles": value}
    else:
        raise ProtocolError(
            path,
            f"= {value!r} declares no participants",
            "Give a list of user/ configs, {cohort: N} or {enrolled: [...]}.",
        )
    if cohort is not None:  # the command line's cohort=N wins over the file
        form, value = "cohort", {"cohort": cohort}
    if form == "cohort":
        n = _int(value["cohort"], f"{path}.cohort", 2, MAX_COHORT)
        ids = tuple(f"c{i + 1:03d}" for i in range(n))
        people = Participants("cohort", (), n, overrides)
    else:
        ids = _names(value[form], f"{path}.{form}", "participant ids")
        for i, pid in enumerate(ids):
            if form == "profiles":
                _option(known, "user", pid, f"{path}.profiles[{i}]")
            elif not ENROLLED_ID.fullmatch(pid):
                raise ProtocolError(
                    f"{path}.enrolled[{i}]",
                    f"= {pid!r} is not a pseudonymous id",
                    "Use letters, digits, - or _ (e.g. P07), as exorun-enroll does; never a name.",
                )
        people = Participants(form, ids, None, overrides)
    for pid in overrides:
        if pid not in ids:
            raise ProtocolError(
                f"{path}.overrides.{pid}", "is not one of the study's participants", f"They are: {', '.join(ids[:8])}…"
            )
    return people


def _participant_overrides(value: Any, path: str) -> dict[str, tuple[str, ...]]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ProtocolError(
            path, "must map a participant id to a list of overrides", "e.g. {p2: [session.trial_walk_s=4.0]}."
        )
    return {str(k): _override_list(v, f"{path}.{k}") for k, v in value.items()}


def _override_list(value: Any, path: str) -> tuple[str, ...]:
    """Hydra overrides, as a list of `key=value` strings or a mapping key → value."""
    if isinstance(value, Mapping):
        value = [f"{k}={_scalar(v, f'{path}.{k}')}" for k, v in value.items()]
    if not isinstance(value, Sequence) or isinstance(value, str):
        raise ProtocolError(
            path, f"= {value!r} must be a list of overrides", "e.g. [model=nlp, session.trial_walk_s=4.0]."
        )
    for i, o in enumerate(value):
        if not isinstance(o, str) or "=" not in o or not o.partition("=")[0].strip():
            raise ProtocolError(
                f"{path}[{i}]", f"= {o!r} is not an override", "Write key=value, as on the command line."
            )
        key = o.partition("=")[0].lstrip("+~")
        if key in ("study", "protocol", "cohort", "resume", "seed", "user") or key.startswith(("hydra.", "study.")):
            raise ProtocolError(
                f"{path}[{i}]",
                f"sets `{key}`, which the study itself decides",
                "Participants, seeds and the schedule come from the study's own keys.",
            )
    return tuple(value)


def _scalar(value: Any, path: str) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and not math.isfinite(value):
        raise ProtocolError(path, f"= {value!r} is not a finite number", "NaN and inf are never valid settings.")
    if isinstance(value, (int, float, str)):
        return str(value)
    raise ProtocolError(path, f"= {value!r} must be a single value", "")


def _conditions(value: Any) -> tuple[tuple[str, ...], tuple[tuple[tuple[str, str], ...], ...]]:
    """(factors, every combination): a mapping factor → levels is crossed (full factorial); a
    list of rows (a PsychoPy-style conditions table) is taken as written."""
    path = "study.conditions"
    if value is None:
        return (), ((),)
    if isinstance(value, Mapping):
        factors = tuple(str(f) for f in value)
        levels = []
        for f in factors:
            _factor_name(f, f"{path}.{f}")
            levels.append(tuple(_scalar(v, f"{path}.{f}") for v in _levels(value[f], f"{path}.{f}")))
        return factors, tuple(tuple(zip(factors, combo, strict=True)) for combo in product(*levels))
    if isinstance(value, Sequence) and not isinstance(value, str) and value:
        rows = []
        for i, row in enumerate(value):
            if not isinstance(row, Mapping) or not row:
                raise ProtocolError(f"{path}[{i}]", f"= {row!r} must be a mapping factor → level", "")
            if i and list(row) != list(value[0]):
                raise ProtocolError(
                    f"{path}[{i}]", f"has the factors {list(row)}", f"Every row names {list(value[0])}."
                )
            for k in row:
                _factor_name(str(k), f"{path}[{i}].{k}")
            rows.append(tuple((str(k), _scalar(v, f"{path}[{i}].{k}")) for k, v in row.items()))
        if len(set(rows)) != len(rows):
            raise ProtocolError(path, "lists a row twice", "Use study.repetitions to run conditions more than once.")
        return tuple(k for k, _ in rows[0]), tuple(rows)
    raise ProtocolError(path, f"= {value!r} is not a conditions table", "Give {factor: [levels]} or a list of rows.")


def _factor_name(name: str, path: str) -> None:
    if not FACTOR.fullmatch(name) or name == "conditions":
        raise ProtocolError(
            path,
            "is not a factor name",
            "Use lower-case letters, digits and _ (not `conditions`, which study.order uses for a whole table).",
        )


def _levels(value: Any, path: str) -> Sequence[Any]:
    if not isinstance(value, Sequence) or isinstance(value, str) or not value:
        raise ProtocolError(path, f"= {value!r} must be a non-empty list of levels", "e.g. [f1, f3].")
    if len(set(map(str, value))) != len(value):
        raise ProtocolError(path, "lists a level twice", "Each level may appear once.")
    return value


def _order(value: Any, factors: tuple[str, ...], conditions: tuple) -> dict[str, Order]:
    path = "study.order"
    value = value or {}
    if isinstance(value, str):  # one rule for every factor
        value = dict.fromkeys(factors, value)
    if not isinstance(value, Mapping):
        raise ProtocolError(path, f"= {value!r} must map a factor to an order rule", _rules())
    rows_form = bool(factors) and len(conditions) != math.prod(len({dict(c)[f] for c in conditions}) for f in factors)
    out: dict[str, Order] = {}
    for factor, rule in value.items():
        where = f"{path}.{factor}"
        if factor not in factors and not (factor == "conditions" and factors):
            raise ProtocolError(
                where, "orders a factor that study.conditions does not declare", f"Factors: {', '.join(factors)}."
            )
        if factor == "conditions" and len(value) > 1:
            raise ProtocolError(
                where, "orders the whole conditions table beside single factors", "Give one or the other, not both."
            )
        if rows_form and factor != "conditions":
            raise ProtocolError(
                where, "orders one factor of a conditions table", "Order its rows with `order: {conditions: <rule>}`."
            )
        double = False
        if isinstance(rule, Mapping):
            check_keys(rule, where, ("rule", "double"))
            double = rule.get("double", False)
            if not isinstance(double, bool):
                raise ProtocolError(f"{where}.double", f"= {double!r} must be true or false", "")
            rule = rule.get("rule")
        if rule not in ORDER_RULES:
            raise ProtocolError(where, f"= {rule!r} is not an order rule", _rules())
        n = len(conditions) if factor == "conditions" else len({dict(c)[factor] for c in conditions})
        if double and (rule != "balanced_latin_square" or n % 2 == 0):
            raise ProtocolError(
                f"{where}.double",
                "is set, but only a balanced Latin square of an odd count needs two squares",
                f"Drop it: {rule} of {n} levels is complete as it is.",
            )
        if rule == "balanced_latin_square":
            try:
                williams_square(n, double)
            except OrderError as exc:
                raise ProtocolError(where, f"cannot be counterbalanced: {exc}", "") from None
        out[str(factor)] = Order(str(rule), double)
    if rows_form and "conditions" not in out:
        out["conditions"] = Order("declared")
    for f in factors:
        if not rows_form:
            out.setdefault(f, Order("declared"))
    return out


def _rules() -> str:
    return (
        f"Rules: {', '.join(ORDER_RULES)}; a balanced Latin square of an odd count needs "
        "{rule: balanced_latin_square, double: true}."
    )


def _sessions(
    value: Any,
    templates: Mapping[str, Any],
    factors: tuple[str, ...],
    conditions: tuple,
    questionnaires: Mapping[str, Any],
    known: Known,
) -> tuple[SessionDecl, ...]:
    path = "study.sessions"
    if not isinstance(value, Sequence) or isinstance(value, str) or not value:
        raise ProtocolError(path, "must be a non-empty list of sessions", "e.g. [{day: 1, blocks: [...]}].")
    out, last_day = [], 0
    for i, s in enumerate(value):
        where = f"{path}[{i}]"
        check_keys(s, where, ("day", "name", "blocks"))
        day = _int(s.get("day", 1), f"{where}.day", 1, MAX_DAY)
        if day < last_day:
            raise ProtocolError(f"{where}.day", f"= {day} comes before day {last_day}", "List sessions in day order.")
        last_day = day
        if s.get("name") is not None and not isinstance(s.get("name"), str):
            raise ProtocolError(f"{where}.name", f"= {s['name']!r} must be text", "")
        blocks_in = s.get("blocks")
        if not isinstance(blocks_in, Sequence) or isinstance(blocks_in, str) or not blocks_in:
            raise ProtocolError(f"{where}.blocks", "must be a non-empty list of blocks", "")
        blocks = tuple(
            _block(
                _expand_use(b, templates, f"{where}.blocks[{j}]"),
                f"{where}.blocks[{j}]",
                factors,
                conditions,
                questionnaires,
                known,
            )
            for j, b in enumerate(blocks_in)
        )
        for j, b in enumerate(blocks):
            if b.kind == "calibrate" and not any(n.kind == "run" for n in blocks[j + 1 :]):
                raise ProtocolError(
                    b.path, "calibrates, but no run block follows it in this session", "Put it before a run."
                )
        if not any(b.kind == "run" for b in blocks):
            raise ProtocolError(
                f"{where}.blocks", "has no run block", "A session runs at least one block with a framework or track."
            )
        out.append(SessionDecl(day, blocks, s.get("name")))
    return tuple(out)


def _expand_use(block: Any, templates: Mapping[str, Any], path: str, seen: tuple[str, ...] = ()) -> Mapping[str, Any]:
    """A block `{use: name, …}` is the template `study.blocks.name` with the block's own keys on top
    (templates may use templates; a cycle is an error)."""
    if not isinstance(block, Mapping):
        raise ProtocolError(path, f"= {block!r} must be a mapping", "e.g. {framework: f3, track: five_task, laps: 2}.")
    if "use" not in block:
        return block
    name = block["use"]
    if not isinstance(name, str):
        raise ProtocolError(f"{path}.use", f"= {name!r} must name one template", "e.g. use: day_run.")
    if name in seen:
        chain = " → ".join((*seen, name))
        raise ProtocolError(path, f"uses the templates in a cycle ({chain})", "A template may not use itself.")
    if name not in templates:
        raise ProtocolError(
            f"{path}.use",
            f"= {name!r} is not a template in study.blocks",
            f"Templates: {', '.join(templates) or 'none'}.",
        )
    base = _expand_use(templates[name], templates, f"study.blocks.{name}", (*seen, name))
    return {**base, **{k: v for k, v in block.items() if k != "use"}}


def _block(
    b: Mapping[str, Any],
    path: str,
    factors: tuple[str, ...],
    conditions: tuple,
    questionnaires: Mapping[str, Any],
    known: Known,
) -> Block:
    check_keys(b, path, (*RUN_KEYS, *OTHER_BLOCK_KEYS))
    name = b.get("name")
    if "break_s" in b or "break" in b:
        extra = [k for k in b if k not in ("break_s", "break", "name")]
        if extra:
            raise ProtocolError(
                f"{path}.{extra[0]}", "does not belong in a break", "A break has break_s: seconds or break: operator."
            )
        if "break" in b:
            if b["break"] != "operator":
                raise ProtocolError(
                    f"{path}.break",
                    f"= {b['break']!r}",
                    "Write break: operator (wait until the operator continues) or break_s: 120.",
                )
            return Block("break", path, name, until_operator=True)
        return Block("break", path, name, break_s=_seconds(b["break_s"], f"{path}.break_s"))
    qs = ()
    if "questionnaires" in b:
        qs = _names(b["questionnaires"], f"{path}.questionnaires", "questionnaire names")
        for k, q in enumerate(qs):
            if q not in questionnaires:
                raise ProtocolError(
                    f"{path}.questionnaires[{k}]",
                    f"= {q!r} is not a questionnaire",
                    f"Built in: {', '.join(BUILTIN)}; declare others under study.questionnaires "
                    f"(known here: {', '.join(questionnaires)}).",
                )
    calibrate = b.get("calibrate", False)
    if not isinstance(calibrate, bool):
        raise ProtocolError(f"{path}.calibrate", f"= {calibrate!r} must be true or false", "")
    run_keys = [k for k in b if k in ("framework", "track", "laps", "overrides", *BLOCK_GROUPS)]
    if not run_keys:
        if calibrate and not qs:
            return Block("calibrate", path, name, calibrate=True)
        if qs and not calibrate:
            return Block("questionnaire", path, name, questionnaires=qs)
        raise ProtocolError(
            path, "is an empty block", "A block runs (framework/track/laps), calibrates, breaks or asks questionnaires."
        )
    choices = []
    for group in ("framework", "track", *BLOCK_GROUPS):
        if group in b:
            choices.append((group, _choice(b[group], group, f"{path}.{group}", factors, conditions, known)))
    laps: int | str | None = None
    if "laps" in b:
        if isinstance(b["laps"], str) and b["laps"].startswith("$"):
            laps = _factor_ref(b["laps"], f"{path}.laps", factors)
            for level in {dict(c)[laps[1:]] for c in conditions}:
                if not level.isdigit() or not 1 <= int(level) <= MAX_LAPS:
                    raise ProtocolError(
                        f"{path}.laps", f"takes the level {level!r} of {laps}", f"Laps are whole numbers 1–{MAX_LAPS}."
                    )
        else:
            laps = _int(b["laps"], f"{path}.laps", 1, MAX_LAPS)
    rest_s = _seconds(b["rest_s"], f"{path}.rest_s") if "rest_s" in b else None
    overrides = _override_list(b["overrides"], f"{path}.overrides") if "overrides" in b else ()
    for k, o in enumerate(overrides):
        key, _, val = o.partition("=")
        if key.lstrip("+~") in ("framework", "track", *BLOCK_GROUPS):
            raise ProtocolError(
                f"{path}.overrides[{k}]", f"chooses `{key}`", f"Write it as the block's own key: {{{key}: {val}}}."
            )
        if val.startswith("$"):
            _factor_ref(val, f"{path}.overrides[{k}]", factors)
    return Block("run", path, name, tuple(choices), laps, overrides, calibrate, qs, rest_s=rest_s)


def _seconds(secs: Any, path: str) -> float:
    finite = isinstance(secs, (int, float)) and not isinstance(secs, bool) and math.isfinite(secs)
    if not finite or not 0 < secs <= MAX_BREAK_S:
        raise ProtocolError(
            path, f"= {secs!r} is not a break", f"Give seconds, more than 0 and at most {MAX_BREAK_S:.0f}."
        )
    return float(secs)


def _choice(value: Any, group: str, path: str, factors: tuple[str, ...], conditions: tuple, known: Known) -> str:
    if not isinstance(value, str) or not value:
        raise ProtocolError(path, f"= {value!r} must name a {group}/ config or a factor ($name)", "")
    if not value.startswith("$"):
        _option(known, group, value, path)
        return value
    ref = _factor_ref(value, path, factors)
    for c in conditions:
        _option(known, group, dict(c)[ref[1:]], f"study.conditions.{ref[1:]}")
    return ref


def _factor_ref(value: str, path: str, factors: tuple[str, ...]) -> str:
    if value[1:] not in factors:
        raise ProtocolError(
            path,
            f"= {value!r} refers to a factor study.conditions does not declare",
            f"Factors: {', '.join(factors) or 'none (add study.conditions)'}.",
        )
    return value


def _analysis(value: Any, factors: tuple[str, ...], conditions: tuple, known: Known) -> Analysis:
    path = "study.analysis"
    value = value or {}
    check_keys(value, path, ANALYSIS_KEYS)
    default = ("framework",) if "framework" in factors else factors[:1]
    compare = value.get("compare", list(default))
    compare = _names(compare, f"{path}.compare", "factors") if compare else ()
    for f in compare:
        if f not in factors:
            raise ProtocolError(
                f"{path}.compare", f"names {f!r}, which is not a factor", f"Factors: {', '.join(factors) or 'none'}."
            )
    by = _names(value.get("by", ["lap"]), f"{path}.by", "breakdowns")
    for b in by:
        if b not in ANALYSIS_BY:
            raise ProtocolError(f"{path}.by", f"names {b!r}", f"Break down by any of: {', '.join(ANALYSIS_BY)}.")
    metrics = _names(value["metrics"], f"{path}.metrics", "metrics") if "metrics" in value else ()
    for m in metrics:
        if known.metrics and m not in known.metrics:
            raise ProtocolError(f"{path}.metrics", f"names {m!r}", f"Metrics: {', '.join(known.metrics)}.")
    figures = _names(value["figures"], f"{path}.figures", "figures") if "figures" in value else ()
    for f in figures:
        if known.figures and f not in known.figures:
            raise ProtocolError(f"{path}.figures", f"names {f!r}", f"Figures: {', '.join(known.figures)}.")
    labels = {condition_label(c, compare) for c in conditions}
    controls = value.get("controls") or {}
    if not isinstance(controls, Mapping):
        raise ProtocolError(
            f"{path}.controls", "must map a condition to its no-learning control", "e.g. {f3: f3_static}."
        )
    for cond, ctrl in controls.items():
        for v in (cond, ctrl):
            if str(v) not in labels:
                raise ProtocolError(
                    f"{path}.controls.{cond}",
                    f"names {v!r}, not a compared condition",
                    f"Conditions: {', '.join(sorted(labels))}.",
                )
    return Analysis(compare, by, metrics, figures, {str(k): str(v) for k, v in controls.items()})


def condition_label(condition: tuple[tuple[str, str], ...], compare: Sequence[str]) -> str:
    """The name a condition goes by in the summary: its compared factors' levels, joined by `·`."""
    levels = dict(condition)
    return "·".join(levels[f] for f in compare if f in levels) or "all"
