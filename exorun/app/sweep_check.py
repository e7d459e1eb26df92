"""Composition at a sweep's (and a study's) pace: the up-front check without composing every
job twice, and each config file read once per process.

Hydra's basic sweeper checks each batch by composing every job's config in the sweep's own
process (`validate_batch_is_legal`), then the launcher composes each job again to run it. On a
sweep of short simulated sessions that check was over a third of the sweep's time, serially in
the parent. exorun's check composes the batch's first job only (a bad key, value or
interpolation common to the sweep fails before anything runs) and checks every job's group
choices against the config groups, which needs no composition (exorun.app.groups.unknown_choice).
A job that still cannot be composed fails alone; the sweep records it and goes on.

Installed on Hydra's sweepers when exorun's CLI is imported (`install()`): Hydra builds
sweepers only from its `hydra_plugins` namespace, which an editable install of exorun cannot
reliably join, so a sweeper class of exorun's own would work in a wheel and fail in a checkout.
"""

from __future__ import annotations

import copy
import os
from collections.abc import Sequence
from typing import Any

from exorun.app.groups import conf_dir, unknown_choice
from exorun.errors import ConfigError

_original: Any = None
_files: dict[tuple[tuple[str, ...], str], Any] = {}


def validate_batch(sweeper: Any, batch: Sequence[Sequence[str]]) -> None:
    root = conf_dir()
    for overrides in batch:
        problem = unknown_choice(list(overrides), root)
        if problem is not None:
            raise ConfigError(f"sweep job {' '.join(overrides)}: {problem}")
    if batch:
        _original(sweeper, batch[:1])


def install() -> None:
    """Use `validate_batch` for Hydra's sweepers (idempotent). EXORUN_SWEEP_FULL_CHECK=1 keeps
    Hydra's own check (bench/bench_sweep.py measures against it in the same run). Set on Hydra's
    Sweeper base class, which the sweepers inherit it from: Hydra re-imports its plugin modules
    (the basic sweeper's among them) when it scans for plugins, the base class it does not."""
    global _original
    from hydra.plugins.sweeper import Sweeper

    if os.environ.get("EXORUN_SWEEP_FULL_CHECK") == "1":
        return
    if _original is None:
        _original = Sweeper.validate_batch_is_legal
        Sweeper.validate_batch_is_legal = validate_batch  # type: ignore[method-assign]
        _read_each_config_file_once()


def _read_each_config_file_once() -> None:
    """Hydra reads and parses every YAML file of the config groups anew for each composition: a
    sweep's jobs (and a study's sessions) compose the same files again and again. Keep what was
    read, per search path and file, for this process; each composition gets its own deep copy,
    so nothing it changes reaches another. Files do not change while one exorun process runs."""
    from hydra._internal.config_repository import ConfigRepository

    real = ConfigRepository.load_config

    def load_once(repo: ConfigRepository, config_path: str) -> Any:
        key = (tuple(str(src.path) for src in repo.get_sources()), config_path)
        if key not in _files:
            _files[key] = real(repo, config_path)
        return copy.deepcopy(_files[key])

    ConfigRepository.load_config = load_once  # type: ignore[method-assign]
