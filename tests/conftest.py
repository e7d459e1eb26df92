from __future__ import annotations

import atexit
import copy
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra._internal.config_repository import ConfigRepository, ConfigResult  # see `_compose`
from omegaconf import DictConfig

import exorun.app.cli  # noqa: F401  (registers the resolvers the config uses)
from exorun.app.factory import build_components, session_spec
from exorun.session.session import Session

REPO = Path(__file__).resolve().parent.parent
CONF = REPO / "conf"

# The background sync worker a session starts exits as soon as its queue is empty (one worker per
# run, as if it were short-lived), so no test leaves one idling behind; tests/test_sync_worker.py
# sets a longer idle time where a test needs a worker that serves several runs.
os.environ["EXORUN_SYNC_IDLE_S"] = "0"
# The front door's cache of composed configs (exorun.app.composed) lives in this run's own folder,
# not in the home directory: each test run starts cold and leaves nothing behind.
if "EXORUN_COMPOSE_CACHE" not in os.environ:
    os.environ["EXORUN_COMPOSE_CACHE"] = tempfile.mkdtemp(prefix="exorun-compose-")
    atexit.register(shutil.rmtree, os.environ["EXORUN_COMPOSE_CACHE"], True)


# Hydra's `compose` takes 0.1-0.3 s on 2 cores (entering `initialize_config_dir` costs well under
# a millisecond, so keeping it open would gain nothing), and the config tests compose ~100 configs.
# `make_cfg` makes that cheaper in three ways, none of which changes the config it returns:
#   - each distinct override list is composed once per run; every call gets its own deep copy;
#   - compose() drops the `hydra` node from what it returns but still builds it: _SMALL_HYDRA_NODE
#     builds a smaller one (a fifth of the time);
#   - Hydra reads and parses each YAML file of conf/ anew for every composition: `_files` keeps what
#     it read (per config path) and hands each composition a deep copy (a quarter of the time).
# An override list that touches `hydra` itself is composed the plain way.
_SMALL_HYDRA_NODE = ("hydra/job_logging=none", "hydra/hydra_logging=none")


@pytest.fixture(scope="session")
def _composed() -> dict[tuple[str, ...], DictConfig]:
    """Composed configs by override list, kept for the whole test run."""
    return {}


@pytest.fixture(scope="session")
def _files() -> dict[str, ConfigResult | None]:
    """What Hydra loaded for each config path of conf/ (and Hydra's own), kept for the whole run."""
    return {}


def _compose(overrides: list[str], files: dict[str, ConfigResult | None]) -> DictConfig:
    real_load = ConfigRepository.load_config

    def load_once(repo: ConfigRepository, config_path: str) -> ConfigResult | None:
        if config_path not in files:
            files[config_path] = real_load(repo, config_path)
        return copy.deepcopy(files[config_path])

    with pytest.MonkeyPatch.context() as mp, initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        mp.setattr(ConfigRepository, "load_config", load_once)
        return compose("config", overrides=[*overrides, *_SMALL_HYDRA_NODE])


@pytest.fixture
def make_cfg(_composed, _files):
    """The config `exorun` composes from conf/ with these overrides (and `tracking=none`): see above.
    A composition that fails is not kept: it raises again on every call."""

    def _make(*overrides: str) -> DictConfig:
        key = ("tracking=none", *overrides)
        if key not in _composed:
            if any(o.lstrip("+~").startswith("hydra") for o in overrides):
                with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
                    _composed[key] = compose("config", overrides=list(key))
            else:
                _composed[key] = _compose(list(key), _files)
        return copy.deepcopy(_composed[key])

    return _make


@pytest.fixture
def run_session(tmp_path):
    """Run a session in-process; returns (result, events)."""

    def _run(cfg, run_dir: Path | None = None):
        from exorun.app.config import validate

        validate(cfg)
        d = run_dir or tmp_path / "run"
        events = []
        session = Session(session_spec(cfg), build_components(cfg, d, tmp_path), d, [events.append])
        return session.run(), events

    return _run


def exorun_cmd(script: str = "exorun") -> list[str]:
    """The installed console script, or its module when only the source tree is importable."""
    exe = shutil.which(script)
    if exe:
        return [exe]
    return [sys.executable, "-m", {"exorun": "exorun.app.entry", "exorun-sync": "exorun.app.sync_cli"}[script]]


@pytest.fixture
def cli(tmp_path):
    def _cli(*args: str, timeout: float = 120, check: bool = True):
        proc = subprocess.run([*exorun_cmd(), *args], cwd=tmp_path, capture_output=True, text=True, timeout=timeout)
        if check and proc.returncode != 0:
            raise AssertionError(f"exorun {args} failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
        return proc

    return _cli


# -- the two tiers -------------------------------------------------------------------------------
# `pytest -m "not slow"` is the fast loop: pure units of every layer (codec, safety clamps, bandit,
# interpreter rules, VLM client guards, metrics, records and validation, config validation, one
# session step, architecture). Everything end to end is marked `slow` here, in one place:
#   - a test that starts exorun as a real process: it uses the `cli` fixture, has `subprocess` or
#     `sigkill` in its name, or sits in one of PROCESS_MODULES (they call `exorun_cmd`);
#   - a test that uses one of END_TO_END_FIXTURES (a whole session, a server on a loopback port,
#     the mock rig walked for seconds);
#   - a test named in END_TO_END_TESTS: sessions and studies built by hand in modules that
#     otherwise hold units.
# The README's test command (`bash scripts/test.sh`) runs both tiers.

# Modules whose every test starts `exorun` (or `exorun-sync`) as a real process.
PROCESS_MODULES = {
    "test_concurrency",
    "test_console",
    "test_integrity",
    "test_loop_process",
    "test_mlflow_integrity",
    "test_os_errors",
    "test_resume_checks",
    "test_resume_device",
    "test_resume_integrity",
    "test_speech",
    "test_study_integrity",
    "test_sweeps",
}

# Fixtures whose use makes a test end to end rather than a unit:
END_TO_END_FIXTURES = {
    "run_session",  # a whole session, in-process
    "fake",  # tests/fake_vlm.py's FakeVlm, a real HTTP server on a loopback port (~0.5 s to stop)
    "proxy",  # test_privacy's RecordingProxy, a real HTTP proxy on a loopback port (~0.5 s to stop)
    "mock_device",  # test_hardware: `hardware=mock` walked for seconds of simulated time, faults injected
}

# End-to-end tests in mixed modules that build and run a Session (or a study) themselves.
END_TO_END_TESTS = {
    # test_session.py
    "test_exception_aborts_and_zeroes_device",
    "test_resume_right_after_an_episode_ended_moves_on",
    "test_record_listeners_hear_each_record_once_it_is_durable_and_before_the_history",
    "test_the_kill_fault_fires_once_the_run_file_holds_n_records",
    # test_study.py: whole pilot studies and cohorts
    "test_pilot_study_outputs_and_recomputed_numbers",
    "test_report_recomputed_by_exorun_report",
    "test_cohort_draws_distinct_participants_with_cis",
    "test_the_report_names_every_framework_and_its_no_learning_controls",
    # test_cli.py: a session that crashes, then its background MLflow sync
    "test_a_failed_session_is_logged_in_the_background_as_failed",
}


def _is_slow(item: pytest.Item) -> bool:
    module = item.module.__name__.rsplit(".", 1)[-1] if getattr(item, "module", None) else ""
    fixtures = set(getattr(item, "fixturenames", ()))
    name = getattr(item, "originalname", item.name)  # without the [parameter] suffix
    starts_a_process = (
        "cli" in fixtures or module in PROCESS_MODULES or "subprocess" in item.name or "sigkill" in item.name
    )
    end_to_end = bool(fixtures & END_TO_END_FIXTURES) or name in END_TO_END_TESTS
    return starts_a_process or end_to_end


def pytest_collection_modifyitems(config, items):
    for item in items:
        if _is_slow(item):
            item.add_marker(pytest.mark.slow)


def pytest_ignore_collect(collection_path, config):
    """The fast tier (`-m "not slow"`) does not even import the modules whose every test is slow:
    test_mlflow_integrity alone imports MLflow (~4 s)."""
    if collection_path.stem in PROCESS_MODULES and config.getoption("markexpr", "").split() == ["not", "slow"]:
        return True
    return None


def wait_gone(pid: int, timeout_s: float = 120) -> None:
    """Wait for a process that may not be our child (a detached sync or sync worker) to end."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            os.kill(pid, 0)
            stat = Path(f"/proc/{pid}/stat")
            if stat.exists() and stat.read_text().rsplit(")", 1)[1].split()[0] == "Z":
                return  # dead, not yet reaped by whoever adopted it
        except (ProcessLookupError, FileNotFoundError):
            return
        assert time.monotonic() < deadline, f"process {pid} is still running"
        time.sleep(0.05)
