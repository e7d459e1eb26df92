"""Study figures after the thesis's Fig 5.1–5.3, plus a framework comparison (PNG)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt

from exorun.metrics.labels import METRICS, long
from exorun.reports.study_summary import EpisodeRow, settled_params

TASK_MARKERS = {
    "level_ground_walking": "o",
    "ramp_ascent": "^",
    "ramp_descent": "v",
    "stair_ascent": "P",
    "stair_descent": "X",
}
SYNTHETIC = "simulated participants (synthetic)"


def _bars(ax, summary: Mapping[str, Any], frameworks: Sequence[str], laps: int, metric: str, pct: bool) -> None:
    width = 0.8 / max(1, len(frameworks))
    for i, fw in enumerate(frameworks):
        xs, ys, errs = [], [], [[], []]
        for lap in range(1, laps + 1):
            entry = summary["frameworks"][fw][f"lap_{lap}"]
            value = entry[metric]
            ci = entry["ci95"][metric]
            xs.append(lap + (i - (len(frameworks) - 1) / 2) * width)
            ys.append(0.0 if value is None else value * (100 if pct else 1))
            lo, hi = (value, value) if ci is None or value is None else ci
            scale = 100 if pct else 1
            errs[0].append(0 if value is None else (value - lo) * scale)
            errs[1].append(0 if value is None else (hi - value) * scale)
        ax.bar(xs, ys, width, yerr=errs, capsize=3, label=fw.upper())
    ax.set_xticks(range(1, laps + 1), [f"lap {lap}" for lap in range(1, laps + 1)])
    ax.grid(axis="y", alpha=0.3)


def fig_satisfaction(summary, frameworks, laps, path: Path) -> Path:
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    _bars(a, summary, frameworks, laps, "mean_terminal_likert", pct=False)
    a.axhline(5, color="k", ls="--", lw=0.8)
    a.set_ylim(1, 7)
    a.set_ylabel("mean terminal Likert (1–7)")
    a.set_title("terminal satisfaction")
    _bars(b, summary, frameworks, laps, "mean_within_episode_gain", pct=False)
    b.set_ylabel("terminal − first Likert")
    b.set_title("within-episode recovery (loop-engaged episodes)")
    a.legend()
    fig.suptitle(f"Fig 5.1 — satisfaction and recovery per lap · {SYNTHETIC} · 95 % CI")
    return _save(fig, path)


def fig_outcomes(summary, frameworks, laps, path: Path) -> Path:
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    _bars(a, summary, frameworks, laps, "one_shot_rate", pct=True)
    a.set_ylabel("% of episodes")
    a.set_title("one-shot success (first rating ≥ 5)")
    _bars(b, summary, frameworks, laps, "no_improvement_rate", pct=True)
    b.set_title("no-improvement episodes")
    for ax in (a, b):
        ax.set_ylim(0, 100)
    a.legend()
    fig.suptitle(f"Fig 5.2 — episode outcomes per lap · {SYNTHETIC} · 95 % CI")
    return _save(fig, path)


def fig_settled(
    rows: list[EpisodeRow], framework: str, optimum: Mapping[tuple[str, str], tuple[float, float]], path: Path
) -> Path:
    settled = settled_params(rows, framework)
    people = sorted({p for p, _ in settled} | {p for p, _ in optimum})
    colors = {p: plt.cm.tab10(i % 10) for i, p in enumerate(people)}
    fig, ax = plt.subplots(figsize=(7, 5))
    for (person, task), (scale, delay) in settled.items():
        ax.scatter(scale, delay, s=80, color=colors[person], marker=TASK_MARKERS.get(task, "o"), edgecolor="k")
    for (person, task), (scale, delay) in optimum.items():
        ax.scatter(scale, delay, s=40, facecolor="none", edgecolor=colors[person], marker=TASK_MARKERS.get(task, "o"))
    for person in people:
        ax.scatter([], [], color=colors[person], label=person)
    for task, marker in TASK_MARKERS.items():
        ax.scatter([], [], color="grey", marker=marker, label=task.replace("_", " "))
    ax.scatter([], [], facecolor="none", edgecolor="grey", label="hidden preference (simulator)")
    ax.set_xlim(-1, 31)
    ax.set_ylim(-0.01, 0.31)
    ax.set_xlabel("scale (% of biological moment)")
    ax.set_ylabel("delay (s)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best", ncol=2)
    ax.set_title(f"Fig 5.3 — settled {framework.upper()} parameters per participant and task\n{SYNTHETIC}")
    return _save(fig, path)


def fig_comparison(summary, frameworks, path: Path) -> Path:
    metrics = [
        (key, long(key) + (" %" if METRICS[key].rate else ""), 100 if METRICS[key].rate else 1)
        for key in ("mean_terminal_likert", "one_shot_rate", "regret", "satisfied_rate", "iterations_to_satisfaction")
    ]
    fig, axes = plt.subplots(1, len(metrics), figsize=(17, 3.8))
    for ax, (metric, label, scale) in zip(axes, metrics, strict=True):
        ys, lo, hi = [], [], []
        for fw in frameworks:
            entry = summary["frameworks"][fw]["all"]
            v = entry[metric]
            ci = entry["ci95"][metric]
            ys.append(0 if v is None else v * scale)
            lo.append(0 if v is None or ci is None else (v - ci[0]) * scale)
            hi.append(0 if v is None or ci is None else (ci[1] - v) * scale)
        ax.bar(
            [fw.upper() for fw in frameworks],
            ys,
            yerr=[lo, hi],
            capsize=3,
            color=plt.cm.tab10(range(len(frameworks))),
        )
        ax.set_title(label)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle(f"Framework comparison, all laps · {SYNTHETIC} · 95 % CI")
    return _save(fig, path)


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
