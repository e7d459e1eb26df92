"""exorun's sweep path (docs/sweeps.md): the composition caches give the config Hydra composes,
and the pool launcher (`hydra/launcher=pool`) gives the jobs today's path gives — same run
directories, `.hydra/` files, records and summaries — records a failed or killed job and goes on,
and stops cleanly on Ctrl-C."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from collections import deque
from pathlib import Path

import pytest
import yaml
from hydra._internal.config_loader_impl import ConfigLoaderImpl
from hydra._internal.utils import create_config_search_path
from hydra.core.plugins import Plugins
from hydra.errors import ConfigCompositionException
from hydra.types import RunMode
from omegaconf import OmegaConf

from exorun.app import sweep_check
from exorun.app.cli import FRESH_ENTRIES, config_path
from exorun.app.launcher import TARGET, Pool, PoolLauncher, Worker, cores, workers_for
from exorun.app.protocol_study import shipped_protocol
from exorun.errors import ConfigError
from tests.conftest import exorun_cmd

# What a record carries that names the moment or the session rather than what happened.
MOMENT = ("timestamp", "latency_s", "session_id", "record_id")


@pytest.fixture
def loader(monkeypatch) -> ConfigLoaderImpl:
    monkeypatch.delenv("EXORUN_SWEEP_FULL_CHECK", raising=False)
    sweep_check.install()  # idempotent: the CLI's import installed it already
    return ConfigLoaderImpl(config_search_path=create_config_search_path(config_path()))


def _compose(loader: ConfigLoaderImpl, overrides: list[str], mode: RunMode = RunMode.RUN):
    return loader.load_configuration(config_name="config", overrides=overrides, run_mode=mode)


@pytest.mark.parametrize(
    "overrides",
    [
        ["user=p2", "seed=3", "tracking=none"],
        ["seed=4", "user=p2", "bandit.alpha=0.3"],  # a value override before a group override
        ["framework=f1", "bandit=linucb", "hardware=mock", "+session.note=x", "~session.recalibrate"],
        ["protocol=pilot", "cohort=4", "study.order.framework=latin_square"],
        ["hydra/launcher=pool", "hydra.launcher.n_jobs=2", "hydra.sweep.dir=/tmp/x", "hydra/sweeper=optuna"],
        ["user={id: P07}", "participant=human"],  # a dict for a group is a value override (Hydra's rule)
    ],
)
def test_a_cached_composition_is_the_one_hydra_composes(loader, overrides):
    for seed in ("0", "1"):  # the second composes from the cache the first filled
        job = [*overrides, f"+debug.tag={seed}"]
        cached = _compose(loader, job)
        with sweep_check.uncached():
            plain = _compose(loader, job)
        assert OmegaConf.to_yaml(cached) == OmegaConf.to_yaml(plain)
        assert OmegaConf.is_struct(cached) and not OmegaConf.is_readonly(cached.hydra)


def test_each_set_of_group_choices_is_composed_once(loader):
    sweep_check._defaults_lists.clear()  # a cache: emptied, it fills again (others filled it to its bound)
    sweep_check._composed.clear()
    for seed in range(3):
        _compose(loader, ["user=p3", f"seed={seed}", "bandit.alpha=0.2"])
    assert len(sweep_check._defaults_lists) == len(sweep_check._composed) == 1
    _compose(loader, ["user=p3", "framework=f1", "seed=4"])
    assert len(sweep_check._defaults_lists) == 2


def test_a_sweep_and_a_bad_job_compose_as_hydra_composes_them(loader):
    sweep = ["user=p1,p2", "seed=range(3)", "hydra/launcher=pool"]
    cached = _compose(loader, sweep, RunMode.MULTIRUN)
    with sweep_check.uncached():
        assert OmegaConf.to_yaml(cached) == OmegaConf.to_yaml(_compose(loader, sweep, RunMode.MULTIRUN))
    for bad in (["bandit.no_such_key=1"], ["user=p9"]):
        with pytest.raises(ConfigCompositionException) as cached_error:
            _compose(loader, bad)
        with sweep_check.uncached(), pytest.raises(ConfigCompositionException) as plain_error:
            _compose(loader, bad)
        assert str(cached_error.value) == str(plain_error.value)


@pytest.mark.parametrize("overrides", [["user=p2", "framework=f1", "seed=5"], ["user=???"], ["model=???", "seed=1"]])
def test_a_run_after_reading_the_mode_composes_as_hydra_composes_it(loader, overrides):
    # Every invocation composes twice: MULTIRUN mode to read `hydra.mode` (a group left `???` is
    # skipped), then to run. The run reuses the first list only where nothing was skipped.
    _compose(loader, overrides, RunMode.MULTIRUN)
    if any(o.endswith("=???") for o in overrides):
        with pytest.raises(ConfigCompositionException, match="You must specify"):
            _compose(loader, overrides)
        return
    before = len(sweep_check._defaults_lists)
    cached = _compose(loader, overrides)
    assert len(sweep_check._defaults_lists) == before  # the list the mode was read with
    with sweep_check.uncached():
        assert OmegaConf.to_yaml(cached) == OmegaConf.to_yaml(_compose(loader, overrides))


def test_the_pool_launcher_is_hydras_to_build(loader):
    cfg = _compose(loader, ["hydra/launcher=pool", "hydra.launcher.n_jobs=3"])
    assert cfg.hydra.launcher._target_ == TARGET == "hydra_plugins.exorun.PoolLauncher"
    launcher = Plugins.instance()._instantiate(cfg.hydra.launcher)
    assert isinstance(launcher, PoolLauncher) and launcher.requested == 3
    assert workers_for(None) == cores() >= 1
    for bad in (0, -1, "2", True, 1.5):
        with pytest.raises(ConfigError, match=r"hydra.launcher.n_jobs"):
            workers_for(bad)


def _dispatch(n_workers: int, jobs: list[tuple[int, list[str]]]) -> list[list[int]]:
    """The jobs each worker takes when the workers finish in turn (no process started)."""
    pool = Pool.__new__(Pool)
    pool.groups, pool.pending, pool.choices = None, deque(jobs), {}
    pool.workers = [Worker(process=None, conn=None) for _ in range(n_workers)]  # type: ignore[arg-type]
    taken: list[list[int]] = [[] for _ in range(n_workers)]
    turn = 0
    while pool.pending:
        i = turn % n_workers
        taken[i].append(pool._next_for(pool.workers[i], n_workers)[0])
        turn += 1
    return taken


def test_two_workers_take_the_jobs_whose_group_choices_they_have_composed():
    jobs = [(i, [f"user=p{1 + i // 4}", f"seed={i % 4}", "tracking=none"]) for i in range(12)]
    taken = _dispatch(2, jobs)
    assert sorted(i for mine in taken for i in mine) == list(range(12))  # every job once
    users = [{jobs[i][1][0] for i in mine} for mine in taken]
    assert sum(len(u) for u in users) <= 4  # 3 users: each composed by one worker, the last by both at most
    assert taken[0][:4] == [0, 1, 2, 3] and taken[1][0] == 4  # the second begins another user
    assert _dispatch(1, jobs) == [list(range(12))]  # one worker: the sweep's own order


def test_the_up_front_check_names_a_bad_choice_and_lets_another_config_folder_decide(monkeypatch):
    from types import SimpleNamespace

    monkeypatch.setattr(sweep_check, "_original", lambda sweeper, batch: None)  # no composition here
    plain = SimpleNamespace(config=OmegaConf.create({"hydra": {"overrides": {"hydra": []}}}))
    with pytest.raises(sweep_check.UnknownChoice, match=r"sweep job user=p9: `user=p9`: user/ has no option"):
        sweep_check.validate_batch(plain, [["user=p1"], ["user=p9"]])
    # A protocol given as a file joins the search path (exorun.app.cli.protocol_arguments): Hydra decides.
    searched = SimpleNamespace(
        config=OmegaConf.create({"hydra": {"overrides": {"hydra": ["hydra.searchpath=[file:///tmp/x]"]}}})
    )
    sweep_check.validate_batch(searched, [["protocol=_file_my_study"]])


# -- whole sweeps, as processes ----------------------------------------------------------------------

SWEEP = ("tracking=none", "track.laps=1", "ui.progress=false")


def _exorun(cwd: Path, *args: str, full_check: bool = False, timeout: float = 300) -> subprocess.CompletedProcess:
    env = {**os.environ, "EXORUN_SWEEP_FULL_CHECK": "1" if full_check else "0"}
    return subprocess.run([*exorun_cmd(), *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


def _records(path: Path) -> list[dict]:
    rows = [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines()]
    return [{k: v for k, v in row.items() if k not in MOMENT} for row in rows]


def _job(job: Path, sweep: Path) -> dict:
    """What a job is, less the moment it ran and the sweep directory's own name."""
    summary = json.loads((job / "summary.json").read_text(encoding="utf-8"))
    summary.pop("session_id")
    return {
        "summary": summary,
        "records": _records(job / "interactions.jsonl"),
        "config": (job / ".hydra" / "config.yaml").read_text().replace(str(sweep), "SWEEP"),
        "overrides": (job / ".hydra" / "overrides.yaml").read_text(),
        "files": sorted(p.name for p in job.iterdir()),
    }


def _jobs(sweep: Path) -> dict[str, dict]:
    return {d.name: _job(d, sweep) for d in sorted(sweep.iterdir()) if d.is_dir()}


def test_the_pool_gives_the_jobs_todays_path_gives_subprocess(tmp_path):
    grid = ("user=p1,p2", "seed=0,1", "bandit.alpha=0.1,0.5", *SWEEP)
    today = _exorun(tmp_path, "-m", *grid, "hydra.sweep.dir=today", full_check=True)
    pool = _exorun(tmp_path, "-m", *grid, "hydra/launcher=pool", "hydra.launcher.n_jobs=2", "hydra.sweep.dir=pool")
    assert today.returncode == 0 and pool.returncode == 0, pool.stderr
    assert "Launching 8 jobs on 2 worker process(es)" in pool.stdout
    old, new = _jobs(tmp_path / "today"), _jobs(tmp_path / "pool")
    assert len(old) == 8 and old == new
    mode = (tmp_path / "pool" / "0_p1_f3" / "interactions.jsonl").stat().st_mode & 0o777
    assert mode == 0o600  # the sweep's umask reached the workers: participant data stays private
    summaries = [json.loads((tmp_path / d / "sweep_summary.json").read_text()) for d in ("today", "pool")]
    assert summaries[0]["configurations"] == summaries[1]["configurations"] and summaries[1]["jobs"] == 8


def test_the_pool_records_a_failed_job_and_a_killed_worker_and_goes_on_subprocess(tmp_path):
    # Jobs 2 and 3 are refused by validation (nan); job 1's session SIGKILLs its own process, the
    # worker, after 3 records.
    args = ("-m", "hydra/launcher=pool", "hydra.launcher.n_jobs=2", *SWEEP, "hydra.sweep.dir=sw")
    proc = _exorun(tmp_path, *args, "bandit.alpha=0.1,nan", "debug.sigkill_after_records=null,3")
    sweep = tmp_path / "sw"
    failed = {f["job"]: f for f in map(json.loads, (sweep / "failed_jobs.jsonl").read_text().splitlines())}
    assert proc.returncode == 2 and "3 job(s) failed" in proc.stdout, proc.stderr
    assert set(failed) == {1, 2, 3} and failed[2]["exit_code"] == failed[3]["exit_code"] == 2
    assert "killed by SIGKILL" in failed[1]["error"] and "Traceback" not in proc.stderr
    killed = sweep / "1_p1_f3"
    assert f"resumes with: exorun resume={killed}" in proc.stderr
    assert (sweep / "0_p1_f3" / "summary.json").exists() and not (killed / "summary.json").exists()
    resumed = _exorun(tmp_path, f"resume={killed}", "ui.progress=false")
    assert resumed.returncode == 0, resumed.stderr
    summary = json.loads((killed / "summary.json").read_text())
    assert summary["interactions"] == len(_records(killed / "interactions.jsonl"))


def test_the_optimiser_on_the_pool_finds_what_it_finds_on_the_basic_launcher_subprocess(tmp_path):
    args = ("-m", "hydra/sweeper=optuna", "hydra.sweeper.direction=maximize", "hydra.sweeper.n_trials=4")
    args += ("hydra.sweeper.sampler.seed=0", "bandit.alpha=interval(0.05,2.0)", *SWEEP)
    basic = _exorun(tmp_path, *args, "hydra.sweep.dir=basic")
    pool = _exorun(tmp_path, *args, "hydra/launcher=pool", "hydra.sweep.dir=pool")
    assert basic.returncode == 0 and pool.returncode == 0, pool.stderr
    results = [yaml.safe_load((tmp_path / d / "optimization_results.yaml").read_text()) for d in ("basic", "pool")]
    assert results[0] == results[1] and "best_params" in results[0]
    assert _jobs(tmp_path / "basic") == _jobs(tmp_path / "pool")


def _alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


def test_ctrl_c_stops_a_pool_sweep_cleanly_subprocess(tmp_path):
    cmd = [*exorun_cmd(), "-m", "hydra/launcher=pool", "hydra.launcher.n_jobs=2", "seed=range(40)", *SWEEP]
    env = {**os.environ, "EXORUN_SWEEP_FULL_CHECK": "0"}
    proc = subprocess.Popen(
        [*cmd, "track.laps=2", "hydra.sweep.dir=sw"],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group: the terminal's Ctrl-C reaches every process in it
    )
    sweep = tmp_path / "sw"
    deadline = time.monotonic() + 240
    while not list(sweep.glob("*/summary.json")) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "sweep interrupted" in err and "Traceback" not in err
    while _alive(proc.pid) and time.monotonic() < deadline:  # workers and the fork server end with it
        time.sleep(0.1)
    assert not _alive(proc.pid)
    jobs = [d for d in sweep.iterdir() if d.is_dir()]
    assert 1 <= len([d for d in jobs if (d / "summary.json").exists()]) < 40
    for job in jobs:  # finished, resumable, or nothing but what Hydra made before the session began
        names = {p.name for p in job.iterdir()}
        assert "summary.json" in names or "session.json" in names or names <= FRESH_ENTRIES, (job, names)
        if "session.json" in names and "summary.json" not in names:
            assert f"exorun resume={job}" in err


def test_the_pool_refuses_jobs_on_a_person_a_bad_worker_count_or_choice_subprocess(tmp_path):
    human = ("participant=human", "user.id=P07", "store=lab", "seed=0,1", "tracking=none")
    for args, message in (
        (("hydra.launcher.n_jobs=2", *human), "cannot run side by side"),
        (("hydra.launcher.n_jobs=0", "seed=0,1", "tracking=none"), "`hydra.launcher.n_jobs` = 0"),
    ):
        proc = _exorun(tmp_path, "-m", "hydra/launcher=pool", *args, "hydra.sweep.dir=sw")
        assert proc.returncode == 2 and message in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
        assert not (tmp_path / "sw").exists()  # refused before any job or directory
    proc = _exorun(tmp_path, "-m", "hydra/launcher=pool", "user=p1,p9", "tracking=none", "hydra.sweep.dir=bad")
    assert proc.returncode == 2 and "sweep job user=p9" in proc.stderr and "Traceback" not in proc.stderr
    assert not list((tmp_path / "bad").glob("*_p1_*"))  # the up-front check refused it: no job ran


def test_each_pool_job_logs_its_own_mlflow_run_subprocess(tmp_path):
    from mlflow import MlflowClient

    uri = f"sqlite:///{tmp_path}/ml.db"
    proc = _exorun(tmp_path, "-m", "hydra/launcher=pool", "seed=0,1", "track.laps=1", f"tracking.uri={uri}")
    assert proc.returncode == 0 and "MLflow logging failed" not in proc.stderr, proc.stderr
    client = MlflowClient(tracking_uri=uri)
    runs = client.search_runs([client.get_experiment_by_name("exorun").experiment_id])
    assert len(runs) == 2 and {r.info.status for r in runs} == {"FINISHED"}
    assert {r.data.tags["seed"] for r in runs} == {"0", "1"}


def test_a_sweep_of_a_protocol_file_runs_its_studies_on_the_pool_subprocess(tmp_path):
    study = tmp_path / "my_study.yaml"
    study.write_text(shipped_protocol("pilot_flat").read_text())
    args = ("-m", "hydra/launcher=pool", f"protocol={study}", "seed=0,1", "study.frameworks=[f3]", *SWEEP)
    proc = _exorun(tmp_path, *args, "hydra.sweep.dir=sw")
    assert proc.returncode == 0, proc.stderr
    jobs = sorted((tmp_path / "sw").glob("*_study_*"))
    assert len(jobs) == 2 and all((j / "study.json").exists() and (j / ".protocol").is_dir() for j in jobs)
