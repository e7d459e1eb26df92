"""What a protocol's analysis adds to a study summary: paired differences between its compared
conditions (per study lap and over all laps), its no-learning controls, the lap map (which
session, day and lap of its own each study lap is) and the questionnaire scores."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from exorun.metrics.stats import cluster_bootstrap_ci, paired_difference_ci, paired_sign_flip_test
from exorun.reports.study_summary import STATISTICS, EpisodeRow
from exorun.reports.table import fmt

# What a comparison reports when the protocol names no metrics: the thesis's outcome measures.
DEFAULT_METRICS = ("one_shot_rate", "mean_terminal_likert", "iterations_to_satisfaction", "regret")


def condition_differences(
    rows: Sequence[EpisodeRow],
    reference: str,
    others: Sequence[str],
    laps: int,
    metrics: Sequence[str],
    resamples: int,
    seed: int,
) -> dict[str, Any]:
    """`<other>_minus_<reference>` → lap → metric → the paired difference (participant bootstrap
    95 % CI, exact sign-flip test): each participant met both conditions (a within-subject study)."""
    people = sorted({r.participant for r in rows})
    out: dict[str, Any] = {}
    for other in others:
        per_lap: dict[str, Any] = {}
        for lap in [*range(1, laps + 1), None]:
            pairs = [
                (
                    [
                        r
                        for r in rows
                        if r.participant == p and r.framework == reference and (lap is None or r.lap == lap)
                    ],
                    [r for r in rows if r.participant == p and r.framework == other and (lap is None or r.lap == lap)],
                )
                for p in people
            ]
            entry = {}
            for name in metrics or DEFAULT_METRICS:
                stat = STATISTICS[name]
                est, lo, hi = paired_difference_ci(pairs, stat, resamples, seed)
                diffs = [b - a for a, b in ((stat(x), stat(y)) for x, y in pairs) if a is not None and b is not None]
                test = paired_sign_flip_test(diffs, seed=seed)
                entry[name] = {
                    "difference": est,
                    "ci95": None if lo is None else [lo, hi],
                    "participants": test.n,
                    "p_value": test.p_value,
                }
            per_lap["all" if lap is None else f"lap_{lap}"] = entry
        out[f"{other}_minus_{reference}"] = per_lap
    return out


def questionnaire_summary(answers: Sequence[Mapping[str, Any]], resamples: int, seed: int) -> dict[str, Any]:
    """questionnaire → condition → session → the mean score (participant bootstrap 95 % CI) and n."""
    out: dict[str, Any] = {}
    for a in answers:
        if a.get("score") is None:
            continue
        cond = a.get("label") or "session"
        out.setdefault(a["questionnaire"], {}).setdefault(cond, {}).setdefault(f"session_{a['session']}", []).append(a)
    for q, conds in out.items():
        for sessions in conds.values():
            for key, lines in sessions.items():
                people = sorted({x["participant"] for x in lines})
                clusters = [[float(x["score"]) for x in lines if x["participant"] == p] for p in people]
                est, lo, hi = cluster_bootstrap_ci(clusters, _mean, resamples, seed)
                sessions[key] = {"mean": est, "ci95": None if lo is None else [lo, hi], "n": len(lines)}
        out[q] = conds
    return out


def _mean(values: list[float]) -> float | None:
    return float(np.mean(values)) if values else None


def lap_map(runs: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, int]]:
    """`lap_<n>` → the session, day, block and the session's own lap it is, for the first
    participant's runs of each condition (every participant's schedule has the same shape)."""
    out: dict[str, dict[str, int]] = {}
    first = runs[0]["participant"] if runs else None
    for r in runs:
        if r["participant"] != first:
            continue
        for lap in range(1, int(r["laps"]) + 1):
            out.setdefault(f"lap_{r['lap_offset'] + lap}", {"session": r["session"], "day": r["day"], "lap": lap})
    return out


def protocol_section(summary: Mapping[str, Any]) -> str:
    """The report's protocol section: the lap map, the condition differences and the questionnaires."""
    p = summary.get("protocol") or {}
    lines = ["", "## Conditions compared", ""]
    compare = ", ".join(p.get("compare") or []) or "framework"
    lines.append(f"Compared: **{compare}** — conditions {', '.join(p.get('conditions', []))}; study laps map to:")
    lines.append("")
    lines.append("| study lap | session | day | lap in session |")
    lines.append("|---|---|---|---|")
    for lap, where in (p.get("lap_map") or {}).items():
        lines.append(f"| {lap.removeprefix('lap_')} | {where['session']} | {where['day']} | {where['lap']} |")
    for part in ("session", "day"):
        per = p.get(f"by_{part}")
        if not per:
            continue
        keys = list(next(iter(per.values())).keys())
        lines += [
            "",
            f"### By {part} (pooled over its laps): one-shot rate · end Likert · iterations to satisfaction",
            "",
        ]
        lines.append("| condition | " + " | ".join(k.replace("_", " ") for k in keys) + " |")
        lines.append("|---|" + "---|" * len(keys))
        for cond, values in per.items():
            cells = [
                f"{fmt(m['one_shot_rate'], '{:.0%}')} · {fmt(m['mean_terminal_likert'], '{:.2f}')} · "
                f"{fmt(m['iterations_to_satisfaction'], '{:.2f}')}"
                for m in (values[k] for k in keys)
            ]
            lines.append(f"| {cond} | " + " | ".join(cells) + " |")
    for name, per_lap in (p.get("comparisons") or {}).items():
        lines += ["", f"### {name.replace('_minus_', ' − ')} (paired by participant)", ""]
        metrics = list(next(iter(per_lap.values())).keys()) if per_lap else []
        lines.append("| lap | " + " | ".join(metrics) + " |")
        lines.append("|---|" + "---|" * len(metrics))
        for lap, entry in per_lap.items():
            cells = []
            for m in metrics:
                e = entry[m]
                ci = e["ci95"]
                p_text = "" if e["p_value"] is None else f", p = {e['p_value']:.3f}"
                ci_text = "" if ci is None else f" [{ci[0]:+.2f}, {ci[1]:+.2f}]"
                cells.append(f"{fmt(e['difference'], '{:+.2f}')}{ci_text}{p_text}")
            lines.append(f"| {lap.removeprefix('lap_')} | " + " | ".join(cells) + " |")
    for q, conds in (p.get("questionnaires") or {}).items():
        lines += ["", f"### Questionnaire {q} (mean score, participant-bootstrap 95 % CI)", ""]
        sessions = sorted({s for c in conds.values() for s in c})
        lines.append("| condition | " + " | ".join(s.replace("_", " ") for s in sessions) + " |")
        lines.append("|---|" + "---|" * len(sessions))
        for cond, per in conds.items():
            cells = []
            for s in sessions:
                e = per.get(s)
                if e is None:
                    cells.append("—")
                    continue
                ci = e["ci95"]
                cells.append(
                    f"{fmt(e['mean'], '{:.1f}')}"
                    + ("" if ci is None else f" [{ci[0]:.1f}, {ci[1]:.1f}]")
                    + f" (n={e['n']})"
                )
            lines.append(f"| {cond} | " + " | ".join(cells) + " |")
    if p.get("synthetic_answers"):
        lines += ["", "Questionnaire answers of simulated participants are SYNTHETIC (exorun.sim.questionnaire)."]
    return "\n".join(lines) + "\n"
