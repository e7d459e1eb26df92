"""How often the interpreter read what the (simulated) person meant: a pure comparison of each
record's interpretation with the intent the simulator wrote to its oracle file. Simulation only,
after the fact — nothing the system under test reads."""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Mapping
from typing import Any

PARAMETERS = ("scale", "delay", "both", "none")


def intent_agreement(pairs: Iterable[tuple[Mapping[str, Any], Mapping[str, Any]]]) -> dict[str, Any]:
    """For (intended, interpretation) pairs: the share whose parameter, direction and both agree,
    overall and per intended parameter (None where there were none)."""
    n: Counter[str] = Counter()
    hit: Counter[str] = Counter()
    for intended, read in pairs:
        want = str(intended["parameter"])
        same_parameter = read["parameters_to_change"] == want
        same_direction = read["direction"] == intended["direction"]
        for group in ("all", want):
            n[group] += 1
            hit[f"{group}:parameter"] += same_parameter
            hit[f"{group}:direction"] += same_direction
            hit[f"{group}:intent"] += same_parameter and same_direction
    out: dict[str, Any] = {"utterances": n["all"]}
    for what in ("parameter", "direction", "intent"):
        out[f"{what}_accuracy"] = hit[f"all:{what}"] / n["all"] if n["all"] else None
    out["intent_accuracy_by_parameter"] = {p: (hit[f"{p}:intent"] / n[p] if n[p] else None) for p in PARAMETERS}
    out["utterances_by_parameter"] = {p: n[p] for p in PARAMETERS}
    return out
