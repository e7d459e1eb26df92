"""exorun: config-driven experiment runner for user-intent-driven hip-exoskeleton personalization.

From Python: `exorun.run_session(overrides)`, `exorun.run_study(protocol, overrides)`,
`exorun.load_run(dir)`, `exorun.load_study(dir)` (docs/api.md). They load on first use, so
`import exorun` stays light.
"""

from __future__ import annotations

import os
from typing import Any

# MLflow 3 sends usage telemetry to its vendor unless told not to. A lab's runs stay on its own
# machines (docs/privacy.md): off in every exorun process and the sync worker it starts, unless
# someone sets the variable themselves.
os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")

__version__ = "0.1.0"
_API = ("compose_config", "run_session", "run_study", "load_run", "load_study")
__all__ = ["__version__", *_API]


def __getattr__(name: str) -> Any:
    if name in _API:
        from exorun.app import api

        return getattr(api, name)
    raise AttributeError(f"module 'exorun' has no attribute {name!r}")
