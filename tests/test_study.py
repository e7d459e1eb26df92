import json
from collections import Counter

import pytest
from hydra import compose, initialize_config_dir

from exorun.app.study import FIGURES, plan_sessions, run_study
from exorun.metrics.episodes import per_lap_metrics
from exorun.records.jsonl import read_jsonl
from exorun.records.validate import read_interactions

from .conftest import CONF


@pytest.fixture
def study_cfg():
    def _make(*overrides):
        return compose("config", overrides=["protocol=pilot_flat", "tracking=none", *overrides])

    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        yield _make


def test_protocol_composition(study_cfg):
    cfg = study_cfg()
    assert list(cfg.study.participants) == ["p1", "p2", "p3"]
    assert list(cfg.study.frameworks) == ["f1", "f2", "f3"]
    assert cfg.track.laps == 2 and cfg.seed == 0
    plain = compose("config", overrides=["tracking=none"])
    assert plain.study is None


def test_declared_and_counterbalanced_orders(study_cfg):
    cfg = study_cfg()
    declared = plan_sessions(cfg.study, 0, None)
    assert [(p.participant, p.framework) for p in declared[:3]] == [("p1", "f1"), ("p1", "f2"), ("p1", "f3")]
    assert {p.seed for p in declared if p.participant == "p2"} == {1}  # paired seeds
    cfg.study.order = "counterbalanced"
    cb = plan_sessions(cfg.study, 0, 6)
    positions = Counter((i % 3, p.framework) for i, p in enumerate(cb))
    assert set(positions.values()) == {2}  # Latin square: each framework twice in each position


def test_pilot_study_outputs_and_recomputed_numbers(study_cfg, tmp_path):
    cfg = study_cfg()
    from rich.console import Console

    summary = run_study(
        cfg,
        tmp_path / "study",
        tmp_path,
        ["protocol=pilot_flat", "tracking=none"],
        Console(quiet=True),
        show_progress=False,
    )
    d = tmp_path / "study"
    assert json.loads((d / "summary.json").read_text())["frameworks"].keys() == {"f1", "f2", "f3"}
    for name in FIGURES:
        data = (d / "figures" / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    report = (d / "report.md").read_text()
    assert "Simulation beside the thesis" in report and "synthetic" in report
    # Every number in the summary is recomputable from the sessions' interactions.jsonl.
    sessions = sorted((d / "sessions").iterdir())
    assert len(sessions) == 9
    by_fw: dict[str, list] = {}
    for s in sessions:
        by_fw.setdefault(s.name.split("_")[-1], []).extend(read_interactions(s / "interactions.jsonl"))
    for fw, recs in by_fw.items():
        expected = per_lap_metrics(recs, 2)
        for lap in ("lap_1", "lap_2"):
            for key in (
                "episodes",
                "one_shot_rate",
                "no_improvement_rate",
                "mean_terminal_likert",
                "mean_within_episode_gain",
            ):
                assert summary["frameworks"][fw][lap][key] == pytest.approx(expected[lap][key]), (
                    fw,
                    lap,
                    key,
                )
    # Calibration once per participant: later sessions reuse the first one's baseline.
    for person in ("p1", "p2", "p3"):
        cal = json.loads((d / "participants" / person / "calibration.json").read_text())
        first = next(s for s in sessions if f"_{person}_" in s.name)
        assert cal["session_id"] == json.loads((first / "session.json").read_text())["session_id"]
        later = [s for s in sessions if f"_{person}_" in s.name][1:]
        for s in later:
            assert read_jsonl(s / "events.jsonl")[0]["info"].get("calibration") == "reused"
    # Regret comes from the simulator, after the fact, for every record.
    assert len(read_jsonl(d / "oracle.jsonl")) == sum(len(v) for v in by_fw.values())


def test_report_recomputed_by_exorun_report(study_cfg, tmp_path):
    from rich.console import Console

    from exorun.app.report_cli import main as report_main

    cfg = study_cfg("study.frameworks=[f3]", "track.laps=1", "study.participants=[p1,p2]")
    first = run_study(cfg, tmp_path / "s", tmp_path, [], Console(quiet=True), show_progress=False)
    (tmp_path / "s" / "summary.json").unlink()
    assert report_main([str(tmp_path / "s")]) == 0
    again = json.loads((tmp_path / "s" / "summary.json").read_text())
    assert again["frameworks"] == json.loads(json.dumps(first["frameworks"]))


def test_cohort_draws_distinct_participants_with_cis(study_cfg, tmp_path):
    from rich.console import Console

    cfg = study_cfg("cohort=4", "study.frameworks=[f3]", "track.laps=2")
    summary = run_study(cfg, tmp_path / "c", tmp_path, ["cohort=4"], Console(quiet=True), show_progress=False)
    assert summary["participants"] == ["c001", "c002", "c003", "c004"]
    ci = summary["frameworks"]["f3"]["lap_1"]["ci95"]["mean_terminal_likert"]
    assert ci is not None and ci[0] <= summary["frameworks"]["f3"]["lap_1"]["mean_terminal_likert"] <= ci[1]
    prefs = [json.loads(p.read_text()) for p in (tmp_path / "c" / "sessions").glob("*/session.json")]
    assert len(prefs) == 4
    comp = summary["comparisons"]["f3_lap2_minus_lap1"]["one_shot_rate"]
    assert {"difference", "ci95", "significant", "p_value", "min_attainable_p", "effect_size_dz"} <= set(comp)
    # Four participants: the exact sign-flip test cannot go below 2/16, so nothing is "significant".
    assert comp["participants"] == 4 and comp["min_attainable_p"] == 0.125 and comp["significant"] is False
    assert comp["distinct_bootstrap_resamples"] == 35


def test_population_draw_is_seeded_and_jittered():
    from exorun.sim.population import draw_user

    base = {
        "id": "p1",
        "preferences": {"t": {"scale_pct": 20.0, "delay_s": 0.1}},
        "body": {"resting_tilt_deg": 3.0},
        "perception": {"scale_weight_per_pct": 0.4, "delay_weight_per_s": 10.0},
    }
    pop = {"scale_sd_pct": 3.0, "delay_sd_s": 0.03, "tilt_sd_deg": 2.0, "weight_cv": 0.15}
    a, b, c = draw_user(base, 0, 7, pop), draw_user(base, 0, 7, pop), draw_user(base, 1, 7, pop)
    assert a == b and a != c and a["id"] == "c001" and base["preferences"]["t"]["scale_pct"] == 20.0


def test_the_report_names_every_framework_and_its_no_learning_controls(study_cfg, tmp_path):
    from rich.console import Console

    cfg = study_cfg("study.frameworks=[f2_loop,random_mask]", "track.laps=2", "study.participants=[p1,p2]")
    run_study(cfg, tmp_path / "s", tmp_path, [], Console(quiet=True), show_progress=False)
    report = (tmp_path / "s" / "report.md").read_text()
    assert "| F2_LOOP |" in report and "| RANDOM_MASK |" in report  # not both cut to "F2" / "RANDOM"
    assert "No-learning controls in this study: RANDOM_MASK" in report
    assert "no difference here can reach p < 0.05" in report  # two participants: p ≥ 0.5
