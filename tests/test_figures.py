"""Study figures and report.html from synthetic episode rows: 30 participants × 2 frameworks × 2 laps,
with one undefined cell (F1 lap 2 has no loop-engaged episode, so no within-episode gain)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.collections import PathCollection
from matplotlib.patches import Rectangle

from exorun.reports.figures import (
    FIGURE_FILES,
    LIKERT,
    draw_study_figures,
    fig_comparison,
    fig_outcomes,
    fig_regret,
    fig_satisfaction,
    fig_settled,
    fig_trajectories,
    participant_values,
    regret_by_interaction,
)
from exorun.reports.html import render_html
from exorun.reports.report import render_report
from exorun.reports.study_summary import STATISTICS, EpisodeRow, summarize
from tests.records import make_record

FRAMEWORKS = ["f1", "f3"]
LAPS = 2
PEOPLE = [f"c{k:03d}" for k in range(1, 31)]
TASKS = ("level_ground_walking", "stair_ascent")
META = {"name": "synthetic", "track": "two_task", "seed": 0, "sessions": 60, "order": "declared", "resamples": 100}


def _rows() -> list[EpisodeRow]:
    rng = np.random.default_rng(7)
    rows = []
    for person in PEOPLE:
        for fw in FRAMEWORKS:
            for lap in range(1, LAPS + 1):
                for task in TASKS:
                    # F1 lap 2: single ratings only, so no episode is loop-engaged there
                    n = 1 if (fw, lap) == ("f1", 2) else int(rng.integers(1, 5))
                    ratings = [int(rng.integers(1, 5)) for _ in range(n)]
                    if n > 1:
                        ratings[-1] = int(rng.integers(5, 8))  # recovered: a positive gain
                    params = tuple((5.0 * int(rng.integers(0, 7)), 0.05 * int(rng.integers(0, 7))) for _ in range(n))
                    rows.append(
                        EpisodeRow(
                            person, fw, lap, task, tuple(ratings), 0, True, params, params[-1], rng.uniform(0, 4)
                        )
                    )
    return rows


ROWS = _rows()
OPTIMUM = {
    fw: {(p, t): (float(3 + k % 25), 0.01 * (k % 30)) for k, (p, t) in enumerate((p, t) for p in PEOPLE for t in TASKS)}
    for fw in FRAMEWORKS
}


@pytest.fixture(scope="module")
def summary() -> dict[str, Any]:
    return summarize(ROWS, FRAMEWORKS, LAPS, resamples=100, seed=0)


@pytest.fixture(scope="module")
def drawn(summary, tmp_path_factory) -> tuple[Path, list[str]]:
    out = tmp_path_factory.mktemp("figures")
    return out, draw_study_figures(summary, ROWS, FRAMEWORKS, LAPS, OPTIMUM, out)


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def test_every_figure_is_a_png_and_a_pdf(drawn):
    out, written = drawn
    expected = [name for png in FIGURE_FILES.values() for name in (png, png.replace(".png", ".pdf"))]
    assert written == expected
    for png in FIGURE_FILES.values():
        data = (out / png).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, png
        pdf = (out / png).with_suffix(".pdf").read_bytes()
        assert pdf[:5] == b"%PDF-" and b"/Type3" not in pdf, png  # vector, with TrueType (editable) text


def test_chosen_figures_only(summary, tmp_path):
    written = draw_study_figures(summary, ROWS, FRAMEWORKS, LAPS, OPTIMUM, tmp_path, [FIGURE_FILES["regret"]])
    assert written == ["regret_over_interactions.png", "regret_over_interactions.pdf"]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(written)


def _bars(ax) -> list[Rectangle]:
    return [p for p in ax.patches if isinstance(p, Rectangle)]


def test_an_undefined_cell_draws_no_bar(summary):
    assert summary["frameworks"]["f1"]["lap_2"]["mean_within_episode_gain"] is None
    assert summary["frameworks"]["f1"]["lap_1"]["mean_within_episode_gain"] is not None
    likert, gain = fig_satisfaction(summary, ROWS, FRAMEWORKS, LAPS).axes
    assert len(_bars(likert)) == 4  # 2 frameworks × 2 laps
    assert len(_bars(gain)) == 3 and all(b.get_height() > 0 for b in _bars(gain))
    assert [t.get_text() for t in gain.texts] == ["—"]


def test_one_dot_per_participant_with_their_own_value(summary):
    likert = fig_satisfaction(summary, ROWS, FRAMEWORKS, LAPS).axes[0]
    dots = [c for c in likert.collections if isinstance(c, PathCollection)]
    assert [len(c.get_offsets()) for c in dots] == [30] * 4
    mine = [r for r in ROWS if r.participant == "c005" and r.framework == "f3" and r.lap == 2]
    assert participant_values(ROWS, "mean_terminal_likert", "f3", 2)["c005"] == STATISTICS["mean_terminal_likert"](mine)
    # F1 lap 2 has no gain for anyone: no dots there either
    assert participant_values(ROWS, "mean_within_episode_gain", "f1", 2) == {}


def test_likert_axes_start_at_1(summary):
    assert fig_satisfaction(summary, ROWS, FRAMEWORKS, LAPS).axes[0].get_ylim() == LIKERT
    assert fig_comparison(summary, ROWS, FRAMEWORKS).axes[0].get_ylim() == LIKERT
    trajectories = fig_trajectories(ROWS, FRAMEWORKS, OPTIMUM)
    assert trajectories.axes[0].get_ylim()[0] == LIKERT[0]


def test_panels_of_one_quantity_share_their_limits(summary):
    one_shot, no_improvement = fig_outcomes(summary, ROWS, FRAMEWORKS, LAPS).axes
    assert one_shot.get_ylim() == no_improvement.get_ylim() == (0, 100)
    grid = fig_trajectories(ROWS, FRAMEWORKS, OPTIMUM).axes  # rating, scale, delay rows × framework columns
    for row in range(3):
        assert grid[2 * row].get_ylim() == grid[2 * row + 1].get_ylim()
    settled = fig_settled(ROWS, FRAMEWORKS, OPTIMUM).axes
    assert len(settled) == len(FRAMEWORKS) * len(TASKS)
    assert len({(ax.get_xlim(), ax.get_ylim()) for ax in settled}) == 1


def test_regret_per_interaction_in_the_order_they_happened():
    records = [
        make_record(participant="p1", framework="f3", lap=lap, task_index=t, iteration=i)
        for lap in (2, 1)
        for t in (1, 0)
        for i in (2, 1)
    ]
    records.append(make_record(session_id="s1", participant="p1", framework="f1"))  # unscored: left out
    regret = {r.record_id: 10.0 * r.lap + r.task_index + 0.1 * r.iteration for r in records if r.framework == "f3"}
    assert regret_by_interaction(records, regret) == {
        ("p1", "f3"): pytest.approx([10.1, 10.2, 11.1, 11.2, 20.1, 20.2, 21.1, 21.2])
    }
    per_interaction = {(p, fw): [1.0, 2.0, 3.0] for p in PEOPLE for fw in FRAMEWORKS}
    left, right = fig_regret(ROWS, FRAMEWORKS, per_interaction).axes
    assert left.get_ylim() == right.get_ylim() and left.get_ylim()[0] == 0
    assert len(fig_regret(ROWS, FRAMEWORKS).axes) == 1  # no per-interaction regret: episodes only


def test_report_html_has_every_table_heading_and_figure(summary, drawn):
    _, written = drawn
    figures = [f"figures/{f}" for f in written]
    report = render_report(summary, META, [f for f in figures if f.endswith(".png")])
    page = render_html(report, figures)
    headings = [line.lstrip("#").strip() for line in report.splitlines() if line.startswith("#")]
    header_cells = [
        c.strip()
        for line, below in zip(report.splitlines(), report.splitlines()[1:], strict=False)
        if line.startswith("|") and below.startswith("|---")
        for c in line.strip("|").split("|")
    ]
    assert headings and header_cells
    for text in headings:
        assert f">{text}</h" in page, text
    for cell in header_cells:
        assert f"<th>{cell}</th>" in page, cell
    for f in figures:
        assert f'"{f}"' in page, f  # each PNG shown, each PDF linked
    assert page.count("<table>") == report.count("\n|---")


def test_report_html_embeds_given_images(drawn):
    out, _ = drawn
    png = f"figures/{FIGURE_FILES['regret']}"
    page = render_html(f"# r\n\n![{png}]({png})\n", [png], {png: (out / FIGURE_FILES["regret"]).read_bytes()})
    assert 'src="data:image/png;base64,iVBORw0KGgo' in page and png in page
    # an unreferenced PNG is still shown
    assert "figures/extra.png" in render_html("# r\n", ["figures/extra.png"])


def test_report_html_escapes_and_marks_up():
    page = render_html("# a < b\n\nsee `x<y` and **bold**, *it*\n- one\n- two\n\n| h |\n|---|\n| 1 \\| 2 |\n", [])
    assert "<h1>a &lt; b</h1>" in page and "<code>x&lt;y</code>" in page
    assert "<strong>bold</strong>" in page and "<em>it</em>" in page
    assert "<li>one</li>" in page and "<td>1 | 2</td>" in page
