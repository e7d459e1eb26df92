"""The pool launcher's fork server (exorun.app.forkserver): started from the command line alone
for a pool sweep only, with the imports its jobs' tracking needs, and warmed for every worker."""

from __future__ import annotations

import subprocess
import sys

import pytest

from exorun.app.forkserver import MLFLOW, SESSION, early_preload, preload_modules
from exorun.app.groups import conf_dir

ROOT = conf_dir()


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["-m", "seed=0,1", "hydra/launcher=pool"], SESSION + MLFLOW),  # the default tracking logs to MLflow
        (["-m", "seed=0,1", "hydra/launcher=pool", "tracking=none"], SESSION),
        (["--multirun", "hydra/launcher=pool", "tracking=none,mlflow"], SESSION + MLFLOW),
        (["seed=1", "hydra/launcher=pool"], None),  # not a sweep
        (["-m", "seed=0,1"], None),  # Hydra's basic launcher: no fork server
        (["-m", "seed=0,1", "hydra/launcher=joblib"], None),
    ],
)
def test_the_server_starts_early_only_for_a_pool_sweep(argv: list[str], expected: list[str] | None) -> None:
    assert early_preload(argv, ROOT) == expected


def test_the_launcher_asks_for_the_same_imports() -> None:
    assert preload_modules("none") == SESSION
    assert preload_modules("mlflow") == SESSION + MLFLOW


def _python(code: str) -> subprocess.CompletedProcess[str]:
    """`code` in a fresh interpreter."""
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)


def test_the_warm_up_module_imports_and_warms_in_a_fresh_process() -> None:
    code = (
        "import sys, time\n"
        "import exorun.app.cli\n"
        "import exorun.app.warm\n"
        "from exorun.sim.speech import packaged_lexicon\n"
        "print('cached', packaged_lexicon.cache_info().currsize)\n"
    )
    out = _python(code)
    assert out.returncode == 0, out.stderr
    assert "cached 1" in out.stdout


def test_only_the_server_itself_skips_its_exit_teardown() -> None:
    # Anywhere else (a test, a tool importing the module) an exit keeps its status and handlers.
    out = _python("import atexit, sys\nimport exorun.app.warm\natexit.register(print, 'handler ran')\nsys.exit(3)\n")
    assert out.returncode == 3, out.stderr
    assert "handler ran" in out.stdout


def test_a_server_that_imported_the_warm_up_still_reports_its_workers_exit_codes() -> None:
    code = (
        "import multiprocessing as mp, sys\n"
        "ctx = mp.get_context('forkserver')\n"
        "ctx.set_forkserver_preload(['exorun.app.warm'])\n"
        "p = ctx.Process(target=sys.exit, args=(7,))\n"
        "p.start(); p.join()\n"
        "print('worker exit', p.exitcode)\n"
        "from multiprocessing import forkserver\n"
        "forkserver._forkserver._stop()\n"
        "print('server stopped')\n"
    )
    out = _python(code)
    assert out.returncode == 0, out.stderr
    assert "worker exit 7" in out.stdout and "server stopped" in out.stdout
