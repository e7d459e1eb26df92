"""The fork server that `hydra/launcher=pool`'s workers are forked from (exorun.app.launcher): what
it imports once for every worker, and starting it as early as the command line allows.

A worker forked from a server that has imported everything a session needs starts its first job
at once; whatever the server did not import, every worker imports again for itself. The server's
imports take about a second, so the front door (exorun.app.entry) starts it from the command line
alone, before the sweep's own process imports the CLI and Hydra composes: on two cores the two
overlap instead of the sweep waiting for the server at its first launch. Nothing here imports Hydra.
"""

from __future__ import annotations

from pathlib import Path

# What every session imports: the CLI (Hydra, the session stack, the simulated participant); and
# what a session imports only as it runs, named here so a worker's first job does not import it.
SESSION = [
    "exorun.app.cli",
    "exorun.app.factory",  # the session stack, which the CLI imports only when it runs a session
    "exorun.session.session",
    # What a worker's first job imported itself (measured: 34 modules, ≈ 0.1 s): a session's
    # random generators, Hydra's job logging, the device and fault paths, and the components of
    # the default choices (a sweep over others imports those in its first job, as before).
    "numpy.random",
    "secrets",
    "hydra._internal.logging_config",
    "exorun.app.devices",
    "exorun.app.enroll",
    "exorun.session.faults",
    "exorun.sim.device",
    "exorun.frameworks.f3",
    "exorun.bandit.linucb",
    "exorun.interpret.rules",
    "exorun.sim.camera",
    "exorun.sim.render",
    "exorun.sim.voice",
    "exorun.app.warm",  # the parsers, image library, console and phrase lexicon a first job warms up
]
# What a job logging to MLflow adds: over a second per process otherwise.
MLFLOW = ["mlflow", "mlflow.store.tracking.sqlalchemy_store"]


def preload_modules(tracking_kind: object) -> list[str]:
    """The fork server's imports for jobs whose `tracking.kind` is this."""
    return SESSION + (MLFLOW if tracking_kind == "mlflow" else [])


def start(preload: list[str]) -> None:
    """Start the fork server with these imports, unless it runs already (then it keeps its own:
    a worker imports anything else it needs itself, which only costs time)."""
    import multiprocessing
    from multiprocessing import forkserver

    multiprocessing.get_context("forkserver").set_forkserver_preload(preload)
    forkserver.ensure_running()


def early_preload(argv: list[str], root: Path) -> list[str] | None:
    """The fork server's imports for a `-m … hydra/launcher=pool` command line, by its jobs'
    tracking choice (the command line's, else conf/config.yaml's default); None for any other.
    The front door starts the server with them; the launcher then finds it running (had the guess
    been short, a worker would import the rest itself, which only costs time)."""
    if not {"-m", "--multirun"} & set(argv) or "hydra/launcher=pool" not in argv:
        return None
    from exorun.app.precheck import config_defaults

    tracking = dict(config_defaults(root)).get("tracking")
    for arg in argv:
        key, _, value = arg.partition("=")
        if key == "tracking":
            tracking = value if "," not in value else "mlflow"  # a sweep over it: the heavier imports
    return preload_modules(tracking)
