from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

import exorun.app.cli  # noqa: F401  (registers the resolvers the config uses)
from exorun.app.factory import build_components, session_spec
from exorun.session.session import Session

REPO = Path(__file__).resolve().parent.parent
CONF = REPO / "conf"


@pytest.fixture
def make_cfg():
    def _make(*overrides: str):
        with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
            return compose("config", overrides=["tracking=none", *overrides])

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
    return [sys.executable, "-m", {"exorun": "exorun.app.cli", "exorun-sync": "exorun.tracking.sync"}[script]]


@pytest.fixture
def cli(tmp_path):
    def _cli(*args: str, timeout: float = 120, check: bool = True):
        proc = subprocess.run([*exorun_cmd(), *args], cwd=tmp_path, capture_output=True, text=True, timeout=timeout)
        if check and proc.returncode != 0:
            raise AssertionError(f"exorun {args} failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
        return proc

    return _cli


# Two tiers: `pytest -m "not slow"` is the fast loop (pure units and in-process sessions);
# anything that starts exorun as a real process (the `cli` fixture, or `exorun_cmd`) is `slow`.
# The README's test command runs both.
SLOW_MODULES = {
    "test_concurrency",
    "test_console",
    "test_integrity",
    "test_mlflow_integrity",
    "test_os_errors",
    "test_resume_checks",
    "test_resume_device",
    "test_resume_integrity",
    "test_speech",
    "test_study_integrity",
    "test_sweeps",
}


def pytest_collection_modifyitems(config, items):
    for item in items:
        module = item.module.__name__.rsplit(".", 1)[-1] if item.module else ""
        uses_process = "cli" in getattr(item, "fixturenames", ()) or module in SLOW_MODULES
        if uses_process or "subprocess" in item.name or "sigkill" in item.name:
            item.add_marker(pytest.mark.slow)
