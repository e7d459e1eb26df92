"""Sweeps an optimiser can drive (docs/sweeps.md): `objective` checked, one float per job, the
working Optuna setup, and what the optimisation tuned on."""

import json
import math
from pathlib import Path

import pytest
import yaml
from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from omegaconf import OmegaConf

from exorun.app.config import Objective, check_objective
from exorun.app.sweep import check_optimisation, is_optimiser, objective_value, optimisation_start
from exorun.errors import ConfigError

OPTUNA = "hydra_plugins.hydra_optuna_sweeper.optuna_sweeper.OptunaSweeper"


class Grid(BasicSweeper):
    """A grid sweeper of a project's own: it ignores return values like Hydra's basic one."""


def _with_sweeper(cfg, task=(), **sweeper):
    """`cfg` with the hydra node a multirun's callback sees (compose drops it)."""
    hydra = {"sweeper": {"_target_": OPTUNA, "direction": "minimize", "storage": None, **sweeper}}
    hydra["overrides"] = {"task": list(task)}
    OmegaConf.set_struct(cfg, False)
    return OmegaConf.merge(cfg, {"hydra": hydra})


def test_the_objective_is_checked_against_the_job(make_cfg):
    assert check_objective(make_cfg()) == Objective("lap_last", "mean_terminal_likert", "maximize", None)
    with pytest.raises(ConfigError, match=r"`objective.metric` = 'lap_last.regret' is not a session metric.*one_shot"):
        check_objective(make_cfg("objective.metric=lap_last.regret"))  # a study statistic
    with pytest.raises(ConfigError, match=r"walks 1 lap"):
        check_objective(make_cfg("objective.metric=lap_2.one_shot_rate", "track.laps=1"))
    with pytest.raises(ConfigError, match=r"`objective.direction` = 'up'"):
        check_objective(make_cfg("objective.direction=up"))
    with pytest.raises(ConfigError, match=r"only a study"):
        check_objective(make_cfg("objective.condition=f3"))
    study = check_objective(make_cfg("protocol=pilot", "objective.metric=all.regret", "objective.condition=f3"))
    assert study == Objective("all", "regret", "maximize", "f3")


def test_the_number_comes_from_the_summary():
    session = {"laps": {"lap_1": {"mean_iterations": 3.0}, "lap_2": {"mean_iterations": 1.5}}}
    assert objective_value(session, Objective("lap_last", "mean_iterations", "minimize", None)) == 1.5
    assert objective_value(session, Objective("lap_1", "mean_iterations", "minimize", None)) == 3.0
    study = {"study": {}, "frameworks": {"f1": {"all": {"regret": 2.0}}, "f3": {"all": {"regret": 0.5}}}}
    assert objective_value(study, Objective("all", "regret", "minimize", "f3")) == 0.5
    with pytest.raises(ConfigError, match=r"compares f1, f3"):
        objective_value(study, Objective("all", "regret", "minimize", None))
    with pytest.raises(ConfigError, match=r"undefined for this job \(None"):
        objective_value({"laps": {"lap_1": {"mean_iterations": None}}}, Objective("lap_1", "mean_iterations", "", None))
    with pytest.raises(ConfigError, match=r"no numbers to optimise"):
        objective_value({"dry_run": True, "study": {}}, Objective("all", "regret", "minimize", None))


def test_the_optimiser_setup_is_checked_before_the_first_trial(make_cfg):
    cfg = make_cfg()
    assert is_optimiser(_with_sweeper(cfg).hydra.sweeper)
    assert not is_optimiser(OmegaConf.create({"_target_": "hydra._internal.core_plugins.basic_sweeper.BasicSweeper"}))
    assert not is_optimiser(OmegaConf.create({"_target_": f"{__name__}.Grid"}))  # a basic sweeper of exorun's own
    with pytest.raises(ConfigError, match=r"pass hydra.sweeper.direction=maximize"):
        check_optimisation(_with_sweeper(cfg))  # Optuna minimises by default
    assert check_optimisation(_with_sweeper(cfg, direction="maximize")).direction == "maximize"
    with pytest.raises(ConfigError, match=r"SQLAlchemy 2.*hydra.sweeper.storage=null"):
        check_optimisation(_with_sweeper(cfg, direction="maximize", storage="sqlite:///optuna.db"))
    line, warning = optimisation_start(_with_sweeper(cfg, direction="maximize"), check_objective(cfg))
    assert line.endswith("on participant p1, seed 0") and warning is None
    searched = _with_sweeper(cfg, ["user=choice(p1,p2)", "bandit.alpha=interval(0.05,2.0)"], direction="maximize")
    _, warning = optimisation_start(searched, check_objective(cfg))
    assert warning is not None and "chooses user itself" in warning


def _objective(job: Path) -> float:
    laps = json.loads((job / "summary.json").read_text())["laps"]
    return laps[max(laps, key=lambda k: int(k[4:]))]["mean_terminal_likert"]


def test_a_tiny_optimisation_through_the_cli(cli, tmp_path):
    sweep = tmp_path / "sweep"
    args = ["-m", "hydra/sweeper=optuna", "hydra.sweeper.n_trials=3", "hydra.sweeper.sampler.seed=0"]
    args += ["bandit.alpha=interval(0.05,2.0)", "track.laps=1", "tracking=none", f"hydra.sweep.dir={sweep}"]
    refused = cli(*args, check=False)  # Optuna minimises by default; the objective is maximised
    assert refused.returncode == 2 and "pass hydra.sweeper.direction=maximize" in refused.stderr
    assert not sweep.exists()

    proc = cli(*args, "hydra.sweeper.direction=maximize", timeout=300)
    assert "optimising lap_last.mean_terminal_likert (maximize) on participant p1, seed 0" in proc.stdout
    jobs = sorted(p for p in sweep.iterdir() if p.is_dir())
    assert len(jobs) == 3 and all((j / "summary.json").is_file() for j in jobs)
    results = yaml.safe_load((sweep / "optimization_results.yaml").read_text())
    best = results["best_value"]
    assert isinstance(best, float) and math.isfinite(best)
    assert best in [_objective(j) for j in jobs] and best == max(_objective(j) for j in jobs)
    out = json.loads((sweep / "sweep_summary.json").read_text())
    assert out["tuned_on"] == {"participants": ["p1"], "seeds": [0]}
    result = out["optimisation"]
    assert result["metric"] == "lap_last.mean_terminal_likert" and result["best_value"] == best
    assert "tuned on participant(s) p1 · seed(s) 0" in proc.stdout


def test_a_failed_trial_ends_the_optimisation_in_one_paragraph(cli, tmp_path):
    sweep = tmp_path / "sweep"
    proc = cli(
        "-m",
        "hydra/sweeper=optuna",
        "hydra.sweeper.direction=maximize",
        "hydra.sweeper.n_trials=1",
        "bandit.alpha=interval(-2.0,-1.0)",  # out of bandit.alpha's range: every trial is refused
        "tracking=none",
        f"hydra.sweep.dir={sweep}",
        check=False,
    )
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert "exorun: trial 0 failed (ConfigError: `bandit.alpha`" in proc.stderr
    (failed,) = [json.loads(line) for line in (sweep / "failed_jobs.jsonl").read_text().splitlines()]
    assert failed["job"] == 0 and failed["exit_code"] == 2
