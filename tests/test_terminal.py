"""The terminal as a person sees it: exorun's lines on the console, every other library's in the
run's cli.log, progress labels that name the task walked, and the device summary's warnings."""

import io
import json
import subprocess
import sys
import time

from rich.console import Console

from exorun.app.cli import console as cli_console
from exorun.app.cli import device_warnings
from exorun.app.ui import SessionProgress
from exorun.session.states import Event
from tests.conftest import CONF

THIRD_PARTY = (
    "faster_whisper",
    "httpx",
    "alembic.runtime.migration",
    "mlflow.store.db.utils",
    "urllib3.connectionpool",
    "sqlalchemy.engine.Engine",
)

# Hydra's logging configs as exorun composes them, applied in a fresh interpreter (dictConfig
# closes every handler of the process it runs in, pytest's too); each phase's lines are marked.
APPLY = """
import logging, logging.config, sys
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
import exorun.app.cli  # the resolvers the config uses

with initialize_config_dir(config_dir=sys.argv[1], version_base="1.3"):
    cfg = compose("config", overrides=["tracking=none"], return_hydra_config=True)
print("env", dict(cfg.hydra.job.env_set), flush=True)
logging.config.dictConfig(OmegaConf.to_container(cfg.hydra.hydra_logging))
logging.getLogger("hydra._internal.core_plugins.basic_launcher").info("hydra: launching")
logging.getLogger("alembic.runtime.plugins").info("setup plugin before any job")
logging.getLogger("alembic.runtime.plugins").warning("an alembic warning before any job")
job = OmegaConf.to_container(cfg.hydra.job_logging, resolve=False)
job["handlers"]["file"]["filename"] = sys.argv[2]
logging.config.dictConfig(job)
for name in sys.argv[3:]:
    logging.getLogger(name).info("third-party line from %s", name)
logging.getLogger("exorun.app.session").warning("exorun's own line")
"""


def test_third_party_logs_go_to_the_run_log_and_exorun_s_to_the_console(tmp_path):
    log = tmp_path / "cli.log"
    proc = subprocess.run(
        [sys.executable, "-c", APPLY, str(CONF), str(log), *THIRD_PARTY],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    console = proc.stdout + proc.stderr
    # MLflow, imported inside a job, gives its loggers no console handler of its own
    assert "'MLFLOW_CONFIGURE_LOGGING': 'false'" in proc.stdout
    assert "third-party line" not in console and "setup plugin" not in console
    assert "hydra: launching" in proc.stdout and "an alembic warning before any job" in proc.stdout
    assert "WARNING: exorun's own line" in proc.stderr  # the console, without a source path
    text = log.read_text()
    for name in THIRD_PARTY[:-1]:
        assert f"[{name}][INFO] - third-party line from {name}" in text
    assert "sqlalchemy" not in text  # its INFO is every SQL statement
    assert "exorun's own line" in text


def test_mlflow_and_alembic_lines_of_a_session_reach_cli_log_only(cli, tmp_path):
    proc = cli("track.laps=1", "tracking.mode=foreground", f"tracking.uri=sqlite:///{tmp_path}/ml.db")
    console = (proc.stdout + proc.stderr).replace(str(tmp_path), "<tmp>")  # the test's name holds "alembic"
    for word in ("alembic", "mlflow.store", "Creating initial", "INFO", "faster_whisper", "httpx"):
        assert word not in console, console
    assert "MLflow: run " in proc.stdout  # exorun's own tracking line stays
    (log,) = tmp_path.glob("outputs/*/*/cli.log")
    text = log.read_text()
    assert "[mlflow.store.db.utils][INFO] - Creating initial MLflow database tables" in text
    assert "[alembic.runtime.migration][INFO]" in text


def _event(dst: str, task_index: int, task: str | None, lap: int = 1) -> Event:
    return Event(1, "lap_start", dst, lap, task_index, task, 0, 0, time.time(), {})


def test_the_progress_label_names_the_task_being_walked():
    tasks = ["level_ground_walking", "ramp_ascent"]
    progress = SessionProgress(Console(file=io.StringIO()), 4, tasks=tasks)
    # The session's start event of a task carries the cursor's previous task (none for the first).
    for index, previous in enumerate([None, "level_ground_walking"]):
        progress(_event("task_start", index, previous))
        assert progress.progress.tasks[0].description == f"lap 1 · {tasks[index]}"
    assert progress.label(_event("task_start", 5, "ramp_ascent", lap=2)) == "lap 2"  # never a stale name


def test_console_log_lines_carry_no_source_path():
    with cli_console.capture() as captured:
        cli_console.log("lap 1 · ramp_ascent: episode 1 ended")
    assert "episode 1 ended" in captured.get() and ".py:" not in captured.get()


# What the issue saw on `hardware=mock` under load, in summary.json's device section.
LOADED = {
    "clock": "accelerated",
    "rate_hz": 200.0,
    "ticks": 10400,
    "missed_deadlines": 2496,
    "missed_rate": 0.24,
    "compute_median_us": 900.0,
    "compute_p99_us": 21000.0,
    "max_abs_torque_nm": 10.0,
}


def test_missed_deadlines_and_a_saturated_torque_are_warned_about():
    missed, torque = device_warnings(LOADED, 10.0, 0.001)
    assert "24.0% of the control loop's ticks" in missed and "21.0 ms against a 5.0 ms period" in missed
    assert "10.0 N·m torque limit" in torque
    (real, _) = device_warnings({**LOADED, "clock": "real"}, 10.0, 0.001)
    assert "missed 24.0% of its deadlines" in real and "device.process.realtime" in real
    calm = {**LOADED, "missed_deadlines": 1, "missed_rate": 1e-4, "compute_p99_us": 600.0, "max_abs_torque_nm": 6.0}
    assert device_warnings(calm, 10.0, 0.001) == []
    assert device_warnings({**LOADED, "max_abs_torque_nm": 9.95}, 10.0, 0.5)[0].startswith("the assistance reached")


def test_a_mock_session_ends_with_its_device_line_and_warnings(cli, tmp_path):
    proc = cli("hardware=mock", "track.laps=1", "tracking=none")
    assert "control loop: " in proc.stdout
    (summary,) = tmp_path.glob("outputs/*/*/summary.json")
    device = json.loads(summary.read_text())["device"]
    saturated = device["max_abs_torque_nm"] >= 9.9
    assert ("warning: the assistance reached the 10.0 N·m torque limit" in proc.stdout) == saturated
    missed = device["missed_rate"] > 0.001
    assert ("of the control loop's ticks computed longer than a period" in proc.stdout) == missed
