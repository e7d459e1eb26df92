"""The study report (Markdown): main table, the thesis beside the simulation, significance."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from exorun.metrics.labels import METRICS, long
from exorun.reports.table import fmt

ROWS = tuple(
    (key, long(key), pattern, 100 if METRICS[key].rate else 1)
    for key, pattern in (
        ("episodes", "{:.0f}"),
        ("one_shot_rate", "{:.0f} %"),
        ("no_improvement_rate", "{:.0f} %"),
        ("mean_terminal_likert", "{:.2f}"),
        ("mean_within_episode_gain", "{:+.2f}"),
        ("satisfied_rate", "{:.0f} %"),
        ("iterations_to_satisfaction", "{:.2f}"),
        ("freeze_rate", "{:.1f} %"),
        ("exploration_breadth", "{:.1f}"),
        ("regret", "{:.2f}"),
    )
)

# The last-lap-minus-first comparisons the report tabulates, with their format.
DELTAS = {"one_shot_rate": "{:+.0f} %", "mean_terminal_likert": "{:+.2f}", "no_improvement_rate": "{:+.0f} %"}


def _cell(entry: Mapping[str, Any], key: str, pattern: str, scale: float) -> str:
    value = entry.get(key)
    if value is None:
        return "—"
    text = pattern.format(value * scale)
    ci = entry.get("ci95", {}).get(key)
    if ci is not None and key != "episodes":
        text += f" [{pattern.format(ci[0] * scale).replace(' %', '')}, {pattern.format(ci[1] * scale)}]"
    return text


def render_report(summary: Mapping[str, Any], meta: Mapping[str, Any], figures: Sequence[str]) -> str:
    fws = list(summary["frameworks"])
    # In lap order (lap_10 after lap_9): a study over several days numbers laps across them.
    laps = sorted((k for k in summary["frameworks"][fws[0]] if k.startswith("lap_")), key=lambda k: int(k[4:]))
    lines = [
        f"# Study report — {meta['name']}",
        "",
        f"**Simulated participants (synthetic data)**: {', '.join(summary['participants'])}. "
        f"Frameworks {', '.join(f.upper() for f in fws)}; {len(laps)} laps of the {meta['track']} track; "
        f"seed {meta['seed']}; {meta['sessions']} sessions; order {meta['order']}. "
        "Values are means pooled over participants with 95 % participant-bootstrap CIs "
        f"({meta['resamples']} resamples) in brackets. Definitions: exorun/metrics/episodes.py; regret = "
        "Likert points the terminal setting loses against the simulator's hidden preference, "
        "computed after the fact.",
        *(
            [
                "",
                f"Over {meta['days']} days of {meta['laps_per_day']} laps each: laps are numbered across days "
                f"(day k's lap 1 is lap (k − 1) · {meta['laps_per_day']} + 1).",
            ]
            if meta.get("days", 1) > 1
            else []
        ),
        "",
        "## Per framework and lap",
        "",
        "| metric | " + " | ".join(f"{fw.upper()} {lap.replace('_', ' ')}" for fw in fws for lap in laps) + " |",
        "|---|" + "---|" * (len(fws) * len(laps)),
    ]
    for key, label, pattern, scale in ROWS:
        cells = [_cell(summary["frameworks"][fw][lap], key, pattern, scale) for fw in fws for lap in laps]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "## Simulation beside the thesis (F3)",
        "",
        "The thesis column is the pilot's **reported** result (n = 3 people), not a simulation.",
        "",
        "| metric | thesis lap 1 | simulated lap 1 | thesis lap 2 | simulated lap 2 |",
        "|---|---|---|---|---|",
    ]
    reported = summary["thesis_reported"]["f3"]
    if "f3" in summary["frameworks"] and len(laps) >= 2:
        sim = summary["frameworks"]["f3"]
        for key, label, pattern, scale in ROWS[1:5]:
            thesis_1 = pattern.format(reported["lap_1"][key] * scale)
            thesis_2 = pattern.format(reported["lap_2"][key] * scale)
            sim_1 = _cell(sim["lap_1"], key, pattern, scale)
            sim_2 = _cell(sim[laps[-1]], key, pattern, scale)
            lines.append(f"| {label} | {thesis_1} | {sim_1} | {thesis_2} | {sim_2} |")
    if "f1" in summary["frameworks"]:
        f1 = summary["frameworks"]["f1"]["all"]
        lines += [
            "",
            f"F1 freeze rate: thesis {reported_freeze(summary):.1f} % · simulated "
            f"{_cell(f1, 'freeze_rate', '{:.1f} %', 100)} with interpreter `{meta.get('model', 'rules')}`"
            + (
                " (the offline rules freeze only at a range end; model=noisy_rules injects the VLM's freezes)."
                if meta.get("model", "rules") == "rules"
                else "."
            ),
        ]
    lines += [
        "",
        "## Does the last lap beat the first?",
        "",
        "Last lap − lap 1, pooled over episodes, with the paired participant bootstrap's 95 % interval; "
        "p: exact two-sided sign-flip test of the per-participant differences (each participant's "
        "difference equally likely either sign under no change), d_z: their mean / SD; "
        "*significant* only when p < 0.05.",
        "",
        *_small_sample_warning(summary),
        "| framework | " + " | ".join(f"Δ {long(k)}" for k in DELTAS) + " |",
        "|---|---|---|---|",
    ]
    for name, comp in summary["comparisons"].items():
        cells = []
        for key, pattern in DELTAS.items():
            scale = 100 if METRICS[key].rate else 1
            c = comp[key]
            if c["difference"] is None:
                cells.append("—")
                continue
            text = pattern.format(c["difference"] * scale)
            if c["ci95"]:
                text += f" [{pattern.format(c['ci95'][0] * scale)}, {pattern.format(c['ci95'][1] * scale)}]"
            if c.get("p_value") is not None:
                text += f", p = {c['p_value']:.2f}"
                if c.get("effect_size_dz") is not None:
                    text += f", d_z = {c['effect_size_dz']:.2f}"
            cells.append(text + (" **significant**" if c["significant"] else ""))
        framework = name.rsplit("_lap", 2)[0]  # "<framework>_lap<N>_minus_lap1": f2_loop keeps its name
        lines.append(f"| {framework.upper()} | " + " | ".join(cells) + " |")
    lines += ["", _controls_line(fws)]
    lines += _intent_section(summary.get("interpreter_vs_intent") or {})
    lines += ["", "## Figures", ""] + [f"![{f}]({f})" for f in figures] + [""]
    return "\n".join(lines)


def _intent_section(agreement: Mapping[str, Any]) -> list[str]:
    """The interpreter against what the simulated person meant (their oracle), per framework."""
    rows = {fw: a for fw, a in agreement.items() if a.get("utterances")}
    if not rows:
        return []
    lines = [
        "",
        "## The interpreter against what the person meant",
        "",
        "Share of utterances whose interpretation names the parameter and direction the simulated "
        "person meant (simulation only: their oracle file, read after the fact).",
        "",
        "| framework | utterances | parameter | direction | parameter + direction | scale | delay | both | none |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for fw, a in rows.items():
        by = a["intent_accuracy_by_parameter"]
        cells = [fmt(a[k], "{:.0%}") for k in ("parameter_accuracy", "direction_accuracy", "intent_accuracy")]
        cells += [
            fmt(by[p], "{:.0%}") + f" ({a['utterances_by_parameter'][p]})" for p in ("scale", "delay", "both", "none")
        ]
        lines.append(f"| {fw.upper()} | {a['utterances']} | " + " | ".join(cells) + " |")
    return lines


NO_LEARNING = ("f1", "random_mask")  # frameworks that cannot learn: their lap trends need no learning


def _controls_line(frameworks: Sequence[str]) -> str:
    """Which no-learning controls ran on the same participants and seeds, or that none did."""
    controls = [fw for fw in frameworks if fw in NO_LEARNING]
    if controls:
        return (
            f"No-learning controls in this study: {', '.join(fw.upper() for fw in controls)} (same participants "
            "and seeds). A lap-over-lap change a control shows too needs no learning: it comes from the protocol "
            "(settings carried between tasks, episodes opened only below 5) or from the simulator."
        )
    return (
        "No no-learning control ran in this study: add `f1` or `random_mask` to `study.frameworks` before "
        "reading a lap-over-lap change as learning."
    )


def _small_sample_warning(summary: Mapping[str, Any]) -> list[str]:
    """A paragraph when the cohort is too small for any test here to reach p < 0.05."""
    comps = [c for comp in summary["comparisons"].values() for c in comp.values() if c.get("min_attainable_p")]
    if not comps:
        return []
    worst = max(comps, key=lambda c: c["min_attainable_p"])
    if worst["min_attainable_p"] < 0.05:
        return []
    n = worst["participants"]
    return [
        f"**With n = {n} participants no difference here can reach p < 0.05** (the smallest attainable p is "
        f"{worst['min_attainable_p']:.2f}), and the participant bootstrap has only "
        f"{worst['distinct_bootstrap_resamples']} distinct resamples: read these differences as descriptive, "
        "and compare each with the no-learning framework (F1) on the same participants.",
        "",
    ]


def reported_freeze(summary: Mapping[str, Any]) -> float:
    return summary["thesis_reported"]["f1"]["all"]["freeze_rate"] * 100
