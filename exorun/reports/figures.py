"""Study figures: the thesis's Fig 5.1–5.3 (*User Intent-Driven and Context-Aware Personalization for
Assistive Exoskeletons*, ch. 5), a condition comparison, and per-participant trajectories, regret and
convergence. Each is a 300 dpi PNG and a vector PDF beside it.

Every aggregate bar carries one dot per participant (that participant's own value of the same
statistic, from `exorun.reports.study_summary.STATISTICS`), so a mean over 30 people shows its
spread; a value that is undefined ("—" in the report) draws no bar. Panels of one quantity share
their axis limits, and Likert axes run from 1 (the scale has no 0)."""

from __future__ import annotations

import math
from collections.abc import Callable, Collection, Iterable, Mapping, Sequence
from functools import wraps
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator

from exorun.metrics.labels import METRICS, long
from exorun.records.interaction import Interaction
from exorun.reports.study_summary import STATISTICS, EpisodeRow, settled_params
from exorun.safety import DELAY_MAX_S, SCALE_MAX_PCT

# (participant, task) → (scale %, delay s): the simulator's hidden preference
Optimum = Mapping[tuple[str, str], tuple[float, float]]

# Protocol name (`analysis.figures`) → PNG file; its PDF has the same stem. The first four keep
# the names studies have always written.
FIGURE_FILES: dict[str, str] = {
    "satisfaction": "fig5_1_satisfaction_recovery.png",
    "outcomes": "fig5_2_episode_outcomes.png",
    "settled": "fig5_3_settled_parameters.png",
    "comparison": "framework_comparison.png",
    "trajectories": "participant_trajectories.png",
    "regret": "regret_over_interactions.png",
    "convergence": "settings_convergence.png",
}

TASK_ORDER = ("level_ground_walking", "ramp_ascent", "ramp_descent", "stair_ascent", "stair_descent")
SYNTHETIC = "simulated participants (synthetic)"
LIKERT = (1.0, 7.0)
SATISFIED_LINE = 5.0
DPI = 300
BAND = "median · interquartile range across participants\n(drawn where at least half of them have a value)"
HIGHLIGHTED = 3  # participants drawn in colour (with their hidden preference) on the trajectories
PEOPLE_COLORS = ("#111111", "#c2185b", "#00897b")
# Paper-sized text, and TrueType (not Type 3) fonts in the PDF so a journal's checks and editors accept it.
STYLE = {
    "font.size": 8,
    "axes.titlesize": 8,
    "axes.labelsize": 8,
    "legend.fontsize": 7,
    "xtick.labelsize": 7,
    "ytick.labelsize": 7,
    "pdf.fonttype": 42,
    "axes.spines.top": False,
    "axes.spines.right": False,
}


def _styled(draw: Callable[..., Figure]) -> Callable[..., Figure]:
    @wraps(draw)
    def inner(*args: Any, **kwargs: Any) -> Figure:
        with plt.rc_context(STYLE):
            return draw(*args, **kwargs)

    return inner


def color_of(frameworks: Sequence[str], fw: str) -> Any:
    """A condition's colour, the same in every figure of a study."""
    return plt.cm.tab10(list(frameworks).index(fw) % 10)


def _label(fw: str) -> str:
    return fw.upper()


def _scale(metric: str) -> float:
    return 100.0 if METRICS[metric].rate else 1.0


# ---------------------------------------------------------------- per-participant values


def participant_values(
    rows: Sequence[EpisodeRow], metric: str, framework: str, lap: int | None = None
) -> dict[str, float]:
    """Each participant's own value of `metric` in one framework (and lap; None: all laps), from
    their episode rows; a participant whose value is undefined (no such episodes) is left out."""
    mine: dict[str, list[EpisodeRow]] = {}
    for r in rows:
        if r.framework == framework and (lap is None or r.lap == lap):
            mine.setdefault(r.participant, []).append(r)
    out = {}
    for person, person_rows in sorted(mine.items()):
        value = STATISTICS[metric](person_rows)
        if value is not None:
            out[person] = float(value)
    return out


def _jitter(n: int, width: float) -> np.ndarray:
    # Fixed seed: the same study draws the same figure twice (recompute_study compares nothing, but people do).
    return np.random.default_rng(0).uniform(-width, width, n)


def _bar_group(
    ax: Axes,
    centers: Sequence[float],
    cells: Sequence[tuple[str, Mapping[str, Any], dict[str, float]]],
    frameworks: Sequence[str],
    metric: str,
    bottom: float = 0.0,
) -> int:
    """One bar per cell at `centers`: `cells` are (framework, summary entry, per-participant values).
    A None mean is written as "—" at the axis floor, never a bar; returns how many were."""
    width = 0.8 / max(1, len(frameworks))
    scale = _scale(metric)
    missing = 0
    for x, (fw, entry, people) in zip(centers, cells, strict=True):
        value = entry.get(metric)
        color = color_of(frameworks, fw)
        if value is None:
            ax.text(x, 0.02, "—", transform=ax.get_xaxis_transform(), ha="center", va="bottom", fontsize=12)
            missing += 1
            continue
        ax.bar(x, value * scale - bottom, width * 0.95, bottom=bottom, color=color, alpha=0.45, zorder=1)
        dots = np.array(list(people.values())) * scale
        # unclipped: a participant at the scale's end (Likert 7, 0 %) is a whole dot on the axis line
        ax.scatter(x + _jitter(len(dots), width * 0.3), dots, s=6, color=color, ec="k", lw=0.3, zorder=2, clip_on=False)
        ci = entry.get("ci95", {}).get(metric)
        if ci is not None:
            lo, hi = ci[0] * scale, ci[1] * scale
            ax.errorbar(
                x, value * scale, [[value * scale - lo], [hi - value * scale]], fmt="none", color="k", lw=1, capsize=3
            )
        ax.plot([x - width * 0.45, x + width * 0.45], [value * scale] * 2, color="k", lw=1.2, zorder=3)
    return missing


def _lap_bars(
    ax: Axes,
    summary: Mapping[str, Any],
    rows: Sequence[EpisodeRow],
    frameworks: Sequence[str],
    laps: int,
    metric: str,
    bottom: float = 0.0,
) -> int:
    width = 0.8 / max(1, len(frameworks))
    missing = 0
    for i, fw in enumerate(frameworks):
        offset = (i - (len(frameworks) - 1) / 2) * width
        cells = [
            (fw, summary["frameworks"][fw][f"lap_{lap}"], participant_values(rows, metric, fw, lap))
            for lap in range(1, laps + 1)
        ]
        missing += _bar_group(ax, [lap + offset for lap in range(1, laps + 1)], cells, frameworks, metric, bottom)
    ax.set_xticks(range(1, laps + 1), [f"lap {lap}" for lap in range(1, laps + 1)])
    ax.set_xlim(0.5, laps + 0.5)
    ax.grid(axis="y", alpha=0.3)
    return missing


def _condition_legend(fig: Figure, frameworks: Sequence[str], extra: Sequence[Any] = ()) -> None:
    handles = [plt.Rectangle((0, 0), 1, 1, color=color_of(frameworks, fw), alpha=0.6) for fw in frameworks]
    handles += list(extra)
    labels = [_label(fw) for fw in frameworks] + [h.get_label() for h in extra]
    fig.legend(handles, labels, loc="outside lower center", ncol=min(len(labels), 6), frameon=False)


def _bar_handles(missing: int) -> list[Line2D]:
    handles = [
        Line2D([], [], ls="", marker="o", ms=3, color="0.5", mec="k", mew=0.3, label="one participant"),
        Line2D([], [], color="k", lw=1.2, label="mean · 95 % CI"),
    ]
    if missing:
        handles.append(Line2D([], [], ls="", marker="_", ms=9, mew=1.2, color="k", label="no value (undefined)"))
    return handles


# ---------------------------------------------------------------- Fig 5.1, 5.2, comparison


@_styled
def fig_satisfaction(
    summary: Mapping[str, Any], rows: Sequence[EpisodeRow], frameworks: Sequence[str], laps: int
) -> Figure:
    fig, (a, b) = plt.subplots(1, 2, figsize=(7.0, 3.0), layout="constrained")
    missing = _lap_bars(a, summary, rows, frameworks, laps, "mean_terminal_likert", bottom=LIKERT[0])
    a.axhline(SATISFIED_LINE, color="k", ls="--", lw=0.7)
    a.set_ylim(*LIKERT)
    a.set_ylabel("terminal Likert (1–7)")
    a.set_title("terminal satisfaction (dashed: satisfied, 5)")
    missing += _lap_bars(b, summary, rows, frameworks, laps, "mean_within_episode_gain")
    gains = [v for fw in frameworks for v in participant_values(rows, "mean_within_episode_gain", fw).values()]
    # A gain is a difference of two 1–7 ratings: at most +6, and drawn with 0 in view.
    b.set_ylim(min(0.0, math.floor(min(gains, default=0.0))), LIKERT[1] - LIKERT[0])
    b.axhline(0, color="k", lw=0.6)
    b.set_ylabel("terminal − first Likert")
    b.set_title("within-episode recovery (loop-engaged episodes)")
    _condition_legend(fig, frameworks, _bar_handles(missing))
    fig.suptitle(f"Fig 5.1 — satisfaction and recovery per lap · {SYNTHETIC}")
    return fig


@_styled
def fig_outcomes(
    summary: Mapping[str, Any], rows: Sequence[EpisodeRow], frameworks: Sequence[str], laps: int
) -> Figure:
    fig, (a, b) = plt.subplots(1, 2, figsize=(7.0, 3.0), layout="constrained", sharey=True)
    missing = _lap_bars(a, summary, rows, frameworks, laps, "one_shot_rate")
    a.set_ylabel("% of episodes")
    a.set_title("one-shot success (first rating ≥ 5)")
    missing += _lap_bars(b, summary, rows, frameworks, laps, "no_improvement_rate")
    b.set_title("no-improvement episodes")
    a.set_ylim(0, 100)
    _condition_legend(fig, frameworks, _bar_handles(missing))
    fig.suptitle(f"Fig 5.2 — episode outcomes per lap · {SYNTHETIC}")
    return fig


COMPARED = ("mean_terminal_likert", "one_shot_rate", "satisfied_rate", "regret", "iterations_to_satisfaction")


@_styled
def fig_comparison(summary: Mapping[str, Any], rows: Sequence[EpisodeRow], frameworks: Sequence[str]) -> Figure:
    fig, axes = plt.subplots(1, len(COMPARED), figsize=(9.0, 2.8), layout="constrained")
    missing = 0
    for ax, metric in zip(axes, COMPARED, strict=True):
        cells = [(fw, summary["frameworks"][fw]["all"], participant_values(rows, metric, fw)) for fw in frameworks]
        likert = metric == "mean_terminal_likert"
        bottom = LIKERT[0] if likert else 0.0
        missing += _bar_group(ax, range(len(frameworks)), cells, frameworks, metric, bottom)
        ax.set_xticks(range(len(frameworks)), [_label(fw) for fw in frameworks])
        ax.set_xlim(-0.6, len(frameworks) - 0.4)
        ax.set_title(long(metric) + (" (%)" if METRICS[metric].rate else ""), wrap=True)
        ax.grid(axis="y", alpha=0.3)
        if likert:
            ax.set_ylim(*LIKERT)
        elif METRICS[metric].rate:
            ax.set_ylim(0, 100)
        else:
            ax.set_ylim(bottom=bottom)
    _condition_legend(fig, frameworks, _bar_handles(missing))
    fig.suptitle(f"Conditions compared, all laps · {SYNTHETIC}")
    return fig


# ---------------------------------------------------------------- Fig 5.3


def _tasks(rows: Sequence[EpisodeRow]) -> list[str]:
    seen = {r.task for r in rows}
    return [t for t in TASK_ORDER if t in seen] + sorted(seen - set(TASK_ORDER))


# Fixed ticks on the parameter and Likert axes: the same in every study, and many panels draw
# faster without a tick locator to run at every layout pass.
SCALE_TICKS = (0.0, 10.0, 20.0, 30.0)
DELAY_TICKS = (0.0, 0.1, 0.2, 0.3)
LIKERT_TICKS = (1, 3, 5, 7)


def _envelope(ax: Axes) -> None:
    ax.set_xlim(-1, SCALE_MAX_PCT + 1)
    ax.set_ylim(-0.01, DELAY_MAX_S + 0.01)
    ax.set_xticks(SCALE_TICKS)
    ax.set_yticks(DELAY_TICKS)
    ax.grid(alpha=0.3)


def distance(a: tuple[float, float], b: tuple[float, float]) -> float:
    """Distance between two settings in shares of the envelope (scale / 30 %, delay / 0.3 s): one
    number that weighs both parameters by their range."""
    return math.hypot((a[0] - b[0]) / SCALE_MAX_PCT, (a[1] - b[1]) / DELAY_MAX_S)


@_styled
def fig_settled(rows: Sequence[EpisodeRow], frameworks: Sequence[str], optimum: Mapping[str, Optimum]) -> Figure:
    """Small multiples, conditions × tasks: per participant the settled setting (filled), the hidden
    preference (open) and a line between them — no per-person colours, so 30 people stay readable."""
    shown = [fw for fw in frameworks if any(r.framework == fw for r in rows)] or list(frameworks)
    tasks = _tasks(rows) or list(TASK_ORDER)
    fig, axes = plt.subplots(
        len(shown),
        len(tasks),
        figsize=(1.55 * len(tasks) + 0.6, 1.5 * len(shown) + 0.9),
        layout="constrained",
        sharex=True,
        sharey=True,
        squeeze=False,
    )
    for i, fw in enumerate(shown):
        settled = settled_params(list(rows), fw)
        target = optimum.get(fw, {})
        color = color_of(frameworks, fw)
        for j, task in enumerate(tasks):
            ax = axes[i][j]
            people = sorted(p for p, t in settled if t == task)
            pairs = [(settled[(p, task)], target.get((p, task))) for p in people]
            for got, want in pairs:
                if want is not None:
                    ax.plot([got[0], want[0]], [got[1], want[1]], color="0.55", lw=0.5, zorder=1)
            wanted = [w for _, w in pairs if w is not None]
            if wanted:
                ax.scatter(*zip(*wanted, strict=True), s=12, facecolor="white", edgecolor="k", lw=0.6, zorder=2)
            if pairs:
                ax.scatter(
                    *zip(*(g for g, _ in pairs), strict=True), s=12, color=color, edgecolor="k", lw=0.3, zorder=3
                )
            gaps = [distance(g, w) for g, w in pairs if w is not None]
            note = f"n = {len(pairs)}" + (f" · median gap {np.median(gaps):.2f}" if gaps else "")
            ax.set_title((task.replace("_", " ") + "\n" if i == 0 else "") + note, fontsize=7)
            _envelope(ax)
            if j == 0:
                ax.set_ylabel(f"{_label(fw)}\ndelay (s)")
            if i == len(shown) - 1:
                ax.set_xlabel("scale (%)")
    handles = [
        Line2D([], [], ls="", marker="o", color="0.5", mec="k", mew=0.3, label="settled setting (last episode)"),
        Line2D([], [], ls="", marker="o", mfc="white", mec="k", label="hidden preference (simulator)"),
        Line2D([], [], color="0.55", lw=0.8, label="settled → preferred"),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncol=3, frameon=False)
    fig.suptitle(
        f"Fig 5.3 — settled parameters against the hidden preference, per participant and task · {SYNTHETIC}\n"
        "gap: distance in shares of the envelope (scale / 30 %, delay / 0.3 s)"
    )
    return fig


# ---------------------------------------------------------------- trajectories, regret, convergence


def _by_person(rows: Sequence[EpisodeRow], framework: str) -> dict[str, list[EpisodeRow]]:
    """A framework's rows per participant, in the order they happened (laps, then the rows' order)."""
    out: dict[str, list[EpisodeRow]] = {}
    for r in sorted((r for r in rows if r.framework == framework), key=lambda r: r.lap):  # stable: task order kept
        out.setdefault(r.participant, []).append(r)
    return dict(sorted(out.items()))


def _bands(series: Sequence[Sequence[float]]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """x (1-based), median, 25th and 75th percentile across people, where at least half the people
    (and one) have a value: later points rest on the few who got there, so they are left out."""
    longest = max((len(s) for s in series), default=0)
    need = max(1, math.ceil(len(series) / 2))
    xs, mid, lo, hi = [], [], [], []
    for k in range(longest):
        values = [s[k] for s in series if len(s) > k and not math.isnan(s[k])]
        if len(values) < need:
            break
        xs.append(k + 1)
        q25, q50, q75 = np.percentile(values, [25, 50, 75])
        mid.append(q50)
        lo.append(q25)
        hi.append(q75)
    return np.array(xs), np.array(mid), np.array(lo), np.array(hi)


def _band(ax: Axes, series: Sequence[Sequence[float]], color: Any, label: str) -> None:
    xs, mid, lo, hi = _bands(series)
    if len(xs):
        ax.fill_between(xs, lo, hi, color=color, alpha=0.2, lw=0)
        ax.plot(xs, mid, color=color, lw=1.6, marker="o", ms=2.5, label=label)


# (row label, value of an iteration, preferred value from (scale, delay) or None, y-limits)
TRAJECTORY_ROWS: tuple[tuple[str, Callable[[EpisodeRow, int], float], Callable[[Any], float] | None, Any, Any], ...] = (
    ("Likert (1–7)", lambda r, n: float(r.ratings[n]), None, LIKERT, LIKERT_TICKS),
    ("scale (%)", lambda r, n: r.params[n][0], lambda want: want[0], (-1, SCALE_MAX_PCT + 1), SCALE_TICKS),
    ("delay (s)", lambda r, n: r.params[n][1], lambda want: want[1], (-0.01, DELAY_MAX_S + 0.01), DELAY_TICKS),
)


@_styled
def fig_trajectories(rows: Sequence[EpisodeRow], frameworks: Sequence[str], optimum: Mapping[str, Optimum]) -> Figure:
    """Rating, scale and delay at each interaction (a participant's iterations, episode after
    episode), one faint line per participant and the condition's median; the first few participants
    in colour, an episode per segment, with their hidden preference for that episode's task dashed."""
    fig, axes = plt.subplots(
        3,
        len(frameworks),
        figsize=(2.6 * len(frameworks) + 0.8, 5.6),
        layout="constrained",
        sharex=True,
        sharey="row",
        squeeze=False,
    )
    everyone = sorted({r.participant for r in rows})
    picked = {p: PEOPLE_COLORS[k] for k, p in enumerate(everyone[:HIGHLIGHTED])}  # same people in every panel
    for j, fw in enumerate(frameworks):
        people = _by_person(rows, fw)
        target = optimum.get(fw, {})
        for i, (ylabel, value_of, preferred, ylim, yticks) in enumerate(TRAJECTORY_ROWS):
            ax = axes[i][j]
            series = []
            for mine in people.values():
                ys = [value_of(r, n) for r in mine for n in range(len(r.ratings))]
                series.append(ys)
                ax.plot(range(1, len(ys) + 1), ys, color="0.6", lw=0.5, alpha=0.35, zorder=1)
            _band(ax, series, color_of(frameworks, fw), "median")
            for person, line in picked.items():
                x = 1
                for r in people.get(person, []):
                    xs = list(range(x, x + len(r.ratings)))
                    ax.plot(xs, [value_of(r, n) for n in range(len(r.ratings))], color=line, lw=0.9, marker="o", ms=2)
                    want = target.get((person, r.task))
                    if preferred is not None and want is not None:
                        ax.plot(
                            [xs[0] - 0.4, xs[-1] + 0.4], [preferred(want)] * 2, color=line, ls=(0, (3, 1.5)), lw=0.8
                        )
                    x += len(r.ratings)
            if i == 0:
                ax.axhline(SATISFIED_LINE, color="k", ls=":", lw=0.6)
                ax.set_title(f"{_label(fw)} · {len(people)} participants")
            ax.set_ylim(*ylim)
            ax.set_yticks(yticks)
            ax.grid(alpha=0.3)
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
            if j == 0:
                ax.set_ylabel(ylabel)
            if i == len(TRAJECTORY_ROWS) - 1:
                ax.set_xlabel("interaction (the participant's n-th rating)")
    handles = [Line2D([], [], color=c, lw=0.9, marker="o", ms=2, label=p) for p, c in picked.items()]
    handles += [
        Line2D([], [], color="0.3", ls="--", lw=0.8, label="their hidden preference"),
        Line2D([], [], color="0.6", lw=0.5, label="every participant"),
        Line2D([], [], color="0.3", lw=1.6, marker="o", ms=2.5, label="median · IQR (≥ half the people)"),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncol=3, frameon=False)
    fig.suptitle(f"Trajectories: the rating, then the setting it led to\n{SYNTHETIC}")
    return fig


def regret_by_interaction(
    records: Iterable[Interaction], regret: Mapping[str, float]
) -> dict[tuple[str, str], list[float]]:
    """(participant, condition) → the regret of the setting each interaction left, in the order they
    happened (laps as the study numbers them); records the oracle did not score are left out."""
    ordered = sorted(records, key=lambda r: (r.participant, r.framework, r.lap, r.task_index, r.episode, r.iteration))
    out: dict[tuple[str, str], list[float]] = {}
    for r in ordered:
        if r.record_id in regret:
            out.setdefault((r.participant, r.framework), []).append(float(regret[r.record_id]))
    return out


@_styled
def fig_regret(
    rows: Sequence[EpisodeRow],
    frameworks: Sequence[str],
    per_interaction: Mapping[tuple[str, str], Sequence[float]] | None = None,
) -> Figure:
    """Regret (Likert points the setting loses against the hidden preference), median and IQR across
    people per condition: after each interaction when `per_interaction` is given (see
    `regret_by_interaction`), and at the end of each episode."""
    panels = 2 if per_interaction else 1
    fig, axes = plt.subplots(1, panels, figsize=(3.6 * panels + 0.6, 3.0), layout="constrained", sharey=True)
    axes = np.atleast_1d(axes)
    drawn = False
    for fw in frameworks:
        people = _by_person(rows, fw)
        color = color_of(frameworks, fw)
        episodes = [[math.nan if r.terminal_regret is None else r.terminal_regret for r in m] for m in people.values()]
        if any(not math.isnan(v) for s in episodes for v in s):
            _band(axes[-1], episodes, color, _label(fw))
            drawn = True
        if per_interaction:
            _band(
                axes[0], [per_interaction[(p, fw)] for p in people if per_interaction.get((p, fw))], color, _label(fw)
            )
    for ax in axes:
        if not drawn:  # real participants: no hidden preference, so no regret
            ax.text(0.5, 0.5, "no regret: no simulated participant", transform=ax.transAxes, ha="center")
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    axes[0].set_ylabel("regret (Likert points lost)")
    axes[-1].set_xlabel("episode (the participant's k-th, across laps)")
    axes[-1].set_title("at the end of each episode")
    if per_interaction:
        axes[0].set_xlabel("interaction (the participant's n-th rating)")
        axes[0].set_title("after each interaction")
    handles = [Line2D([], [], color=color_of(frameworks, fw), lw=1.6, label=_label(fw)) for fw in frameworks]
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), frameon=False, title=BAND)
    fig.suptitle(f"Regret over interactions · {SYNTHETIC}")
    return fig


@_styled
def fig_convergence(rows: Sequence[EpisodeRow], frameworks: Sequence[str], optimum: Mapping[str, Optimum]) -> Figure:
    """|setting − hidden preference| for scale and delay: after each episode (left) and after each
    iteration within an episode (right), median and IQR across people per condition."""
    fig, axes = plt.subplots(2, 2, figsize=(7.0, 4.6), layout="constrained", sharey="row")
    for fw in frameworks:
        target = optimum.get(fw, {})
        color = color_of(frameworks, fw)
        for i in range(2):  # 0: scale, 1: delay
            over_episodes, within = [], []
            for person, mine in _by_person(rows, fw).items():
                wants = [target.get((person, r.task)) for r in mine]
                over_episodes.append(
                    [
                        float("nan") if w is None else abs(r.terminal_params[i] - w[i])
                        for r, w in zip(mine, wants, strict=True)
                    ]
                )
                gaps = [[abs(p[i] - w[i]) for p in r.params] for r, w in zip(mine, wants, strict=True) if w]
                within.append(_mean_by_iteration(gaps))
            _band(axes[i][0], over_episodes, color, _label(fw))
            _band(axes[i][1], within, color, _label(fw))
    for i, (name, top) in enumerate((("scale (% points)", SCALE_MAX_PCT), ("delay (s)", DELAY_MAX_S))):
        axes[i][0].set_ylabel(f"|{name.split()[0]} − preferred|\n{name}")
        axes[i][0].set_ylim(0, top)
        for ax in axes[i]:
            ax.grid(alpha=0.3)
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    axes[1][0].set_xlabel("episode (the participant's k-th, across laps)")
    axes[1][1].set_xlabel("iteration within an episode")
    axes[0][0].set_title("after each episode (settled setting)")
    axes[0][1].set_title("within an episode (participant's mean per iteration)")
    handles = [Line2D([], [], color=color_of(frameworks, fw), lw=1.6, label=_label(fw)) for fw in frameworks]
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), frameon=False, title=BAND)
    fig.suptitle(f"Convergence of the settings to the hidden preference · {SYNTHETIC}")
    return fig


def _mean_by_iteration(episodes: Sequence[Sequence[float]]) -> list[float]:
    """Mean over a participant's episodes at each iteration, over those that lasted that long."""
    longest = max((len(e) for e in episodes), default=0)
    return [float(np.mean([e[k] for e in episodes if len(e) > k])) for k in range(longest)]


# ---------------------------------------------------------------- files


def save(fig: Figure, png: Path) -> list[Path]:
    """The figure as a 300 dpi PNG and a vector PDF of the same stem; no dates in the PDF, so the
    same study writes the same bytes."""
    pdf = png.with_suffix(".pdf")
    with plt.rc_context(STYLE):  # the PDF's font type is read when it is written
        fig.savefig(png, dpi=DPI)
        fig.set_layout_engine("none")  # the PNG's layout, kept: laying out again is half the time
        fig.savefig(pdf, metadata={"CreationDate": None})
    plt.close(fig)
    return [png, pdf]


def draw_study_figures(
    summary: Mapping[str, Any],
    rows: Sequence[EpisodeRow],
    frameworks: Sequence[str],
    laps: int,
    optimum: Mapping[str, Optimum],
    figures_dir: Path,
    chosen: Collection[str] | None = None,
    per_interaction: Mapping[tuple[str, str], Sequence[float]] | None = None,
) -> list[str]:
    """Every figure whose PNG name is in `chosen` (None: all of FIGURE_FILES), as PNG and PDF in
    `figures_dir`; returns the file names written, each PNG before its PDF.

    `optimum` is each condition's hidden preference per (participant, task) (simulation only;
    a condition or person missing from it is drawn without one); `per_interaction` is each
    (participant, condition)'s regret after every interaction (`regret_by_interaction`), for the
    regret figure's left panel."""
    draw: dict[str, Callable[[], Figure]] = {
        "satisfaction": lambda: fig_satisfaction(summary, rows, frameworks, laps),
        "outcomes": lambda: fig_outcomes(summary, rows, frameworks, laps),
        "settled": lambda: fig_settled(rows, frameworks, optimum),
        "comparison": lambda: fig_comparison(summary, rows, frameworks),
        "trajectories": lambda: fig_trajectories(rows, frameworks, optimum),
        "regret": lambda: fig_regret(rows, frameworks, per_interaction),
        "convergence": lambda: fig_convergence(rows, frameworks, optimum),
    }
    written: list[str] = []
    for name, png in FIGURE_FILES.items():
        if chosen is None or png in chosen:
            written += [p.name for p in save(draw[name](), figures_dir / png)]
    return written
