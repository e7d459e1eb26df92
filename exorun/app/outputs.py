"""Where a run's output directory goes, checked before Hydra creates it: light (no Hydra), so that
the front door (exorun.app.composed) makes the check the full path (exorun.app.cli) makes first."""

from __future__ import annotations

import os
from pathlib import Path

from exorun.errors import ConfigError

# What a command line's `key=` means "nothing" by (`user=null`, `resume=`, `hydra.run.dir=''`).
NO_VALUE = ("", "null", "None", "''", '""', "~")


def check_writable(target: Path) -> None:
    """Hydra creates the output directory before exorun runs: say now, in one paragraph, if
    it cannot (a file on the path, a read-only or unwritable location)."""
    existing = target
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise ConfigError(
            f"cannot create {target}: {existing} is a file where a directory is expected. "
            "Move it aside, or pass another directory with hydra.run.dir=/path."
        )
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ConfigError(
            f"cannot write into {existing} (read-only or no permission): run exorun from a writable "
            "directory, or pass hydra.run.dir=/writable/path (hydra.sweep.dir= for sweeps)."
        )
