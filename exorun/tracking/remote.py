"""Refuse to send a run to a tracking server off this machine unless the config opts in.

MLflow receives the run's config and metrics and, at the end, its artifacts — among them
`interactions.jsonl`, which holds every participant transcript. `tracking.allow_remote=true`
is the one opt-in: with it the artifacts, transcripts included, go to that server; without
it only a local store (a SQLite file, a directory, a loopback server reached directly) is
accepted. Called from `exorun.app.config.validate`, before any session state is written.
"""

from __future__ import annotations

from urllib.parse import urlsplit

from omegaconf import DictConfig

from exorun.errors import ConfigError
from exorun.netloc import display, env_proxy, is_loopback_host


def remote_reason(uri: str) -> str | None:
    """Why logging to `uri` would send data off this machine, or None for a local store."""
    parts = urlsplit(uri)
    scheme = parts.scheme.lower()
    # MLflow reads a bare `databricks` (or `databricks://profile`) as a hosted workspace; urlsplit
    # sees the bare form as a relative path, so name it before the host test.
    if scheme.startswith("databricks") or uri.strip().lower() == "databricks":
        return "it names a Databricks workspace"
    host = parts.hostname
    if host and not is_loopback_host(host):
        return f"its host {host} is not this machine"
    if scheme in ("http", "https") and (proxy := env_proxy(uri)):
        # MLflow's HTTP client (requests) honours HTTP(S)_PROXY/ALL_PROXY even for loopback.
        return f"the environment proxy {display(proxy)} would carry it (add {host} to NO_PROXY to reach it directly)"
    return None  # sqlite:///…, file:///…, a plain path, a loopback host reached directly


def check_uri(uri: str, allow_remote: bool, key: str = "tracking.uri") -> None:
    """ConfigError when `uri` is remote and not opted in (see the module docstring)."""
    reason = remote_reason(uri)
    if reason is None or allow_remote:
        return
    raise ConfigError(
        f"`{key}` = {display(uri)} is not local: {reason}. MLflow would receive the run's config, metrics "
        "and artifacts, including interactions.jsonl with every participant transcript. Pass "
        "tracking.allow_remote=true to log there (transcripts included), or keep the run on this machine "
        "with tracking.uri=sqlite:///outputs/mlflow.db."
    )


def check_tracking_uri(cfg: DictConfig) -> None:
    """Validate `tracking.uri` against `tracking.allow_remote` (absent in configs saved before
    the key existed: treated as false, so a resumed remote run must opt in again)."""
    tracking = cfg.get("tracking")
    if tracking is None or tracking.get("kind") != "mlflow":
        return
    allow = tracking.get("allow_remote", False)
    if not isinstance(allow, bool):
        raise ConfigError(f"`tracking.allow_remote` must be true or false, got {allow!r}.")
    check_uri(str(tracking.get("uri")), allow)
