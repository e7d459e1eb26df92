"""exorun: config-driven experiment runner for user-intent-driven hip-exoskeleton personalization.

From Python: `exorun.run_session(overrides)`, `exorun.run_study(protocol, overrides)`,
`exorun.load_run(dir)`, `exorun.load_study(dir)` (docs/api.md). They load on first use, so
`import exorun` stays light.
"""

from __future__ import annotations

from typing import Any

__version__ = "0.1.0"
_API = ("compose_config", "run_session", "run_study", "load_run", "load_study")
__all__ = ["__version__", *_API]


def __getattr__(name: str) -> Any:
    if name in _API:
        from exorun.app import api

        return getattr(api, name)
    raise AttributeError(f"module 'exorun' has no attribute {name!r}")
