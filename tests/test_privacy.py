"""Personal data stays on this machine unless a config opts in: VLM requests to a loopback
server ignore environment proxies (a real recording proxy on 127.0.0.1 proves it), and a
tracking URI off this machine needs `tracking.allow_remote=true`."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

import httpx
import numpy as np
import pytest
from omegaconf import OmegaConf

from exorun.errors import ConfigError, InterpreterError
from exorun.interpret.base import InterpreterInput
from exorun.interpret.clients import OllamaChat, OpenAICompatChat, RetryPolicy
from exorun.interpret.guarded import VlmInterpreter
from exorun.interpret.rules import RulesInterpreter
from exorun.netloc import display, env_proxy, is_loopback
from exorun.tracking.remote import check_tracking_uri, remote_reason
from exorun.types import Frame, Params

from .conftest import exorun_cmd
from .fake_vlm import FakeVlm

PROXY_VARS = ("HTTP_PROXY", "HTTPS_PROXY", "ALL_PROXY", "NO_PROXY")
FAST = RetryPolicy(retries=0, backoff_s=0.01, backoff_max_s=0.05, deadline_s=5)
FRAME = Frame(np.random.default_rng(0).integers(0, 255, (96, 96, 3), dtype=np.uint8))
MODEL = "qwen2.5vl:7b"


class RecordingProxy:
    """An HTTP proxy that forwards nothing: it records each request line and answers 403."""

    def __init__(self) -> None:
        self.requests: list[str] = []
        proxy = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args: Any) -> None:
                pass

            def _refuse(self) -> None:
                proxy.requests.append(f"{self.command} {self.path}")
                body = b'{"error": "refused by the test proxy"}'
                self.send_response(403)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)

            do_GET = do_POST = do_CONNECT = _refuse

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.server.daemon_threads = True
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)
        self.thread.start()

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.server.server_address[1]}"

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()


@pytest.fixture(autouse=True)
def no_proxy_env(monkeypatch: pytest.MonkeyPatch) -> None:
    """Each test starts without the developer's own proxy settings."""
    for name in PROXY_VARS:
        monkeypatch.delenv(name, raising=False)
        monkeypatch.delenv(name.lower(), raising=False)


@pytest.fixture
def proxy(monkeypatch: pytest.MonkeyPatch) -> Iterator[RecordingProxy]:
    """The recording proxy, named by every proxy variable in both spellings."""
    server = RecordingProxy()
    for name in PROXY_VARS[:3]:
        monkeypatch.setenv(name, server.url)
        monkeypatch.setenv(name.lower(), server.url)
    yield server
    server.close()


@pytest.fixture
def fake() -> Iterator[FakeVlm]:
    with FakeVlm() as server:
        yield server


def _request() -> InterpreterInput:
    return InterpreterInput("I need more help here", 6.0, FRAME, Params(10.0, 0.1), ask_values=False, key="k")


# -- the VLM clients ------------------------------------------------------------------------
def test_the_proxy_captures_a_client_that_trusts_the_environment(proxy, fake):
    """The control: without the fix, this is where a loopback request would go."""
    with httpx.Client() as client:
        assert client.get(f"{fake.url}/api/tags").status_code == 403
    assert proxy.requests == [f"GET {fake.url}/api/tags"]


@pytest.mark.parametrize("kind", ["ollama", "openai_compat"])
def test_loopback_vlm_requests_bypass_environment_proxies(proxy, fake, kind):
    if kind == "ollama":
        client: Any = OllamaChat(fake.url, MODEL, timeout_s=2, retry=FAST)
        path = "/api/chat"
    else:
        client = OpenAICompatChat(f"{fake.url}/v1", MODEL, timeout_s=2, retry=FAST)
        path = "/v1/chat/completions"
    vlm = VlmInterpreter(client, RulesInterpreter())
    vlm.check()
    out = vlm.interpret(_request())
    assert out.interpretation.parameters_to_change == "scale"  # the fake's answer, not a fallback
    (sent,) = fake.requests
    assert sent["path"] == path and sent["image_size"] is not None  # frame and transcript arrived
    assert proxy.requests == []


def test_a_remote_server_needs_allow_remote_even_behind_a_loopback_proxy(proxy):
    with pytest.raises(ConfigError, match=r"model\.allow_remote=true"):
        OllamaChat("http://10.1.2.3:11434", MODEL, timeout_s=1, retry=FAST)
    assert proxy.requests == []
    # Opted in, the remote server is reached the way the environment says: through the proxy.
    client = OllamaChat("http://10.1.2.3:11434", MODEL, timeout_s=1, retry=FAST, allow_remote=True)
    with pytest.raises(InterpreterError, match="403"):
        client.check()
    assert proxy.requests == ["GET http://10.1.2.3:11434/api/tags"]


# -- the tracking URI -----------------------------------------------------------------------
def _tracking(uri: str, allow_remote: Any = False, kind: str = "mlflow") -> Any:
    return OmegaConf.create({"tracking": {"kind": kind, "uri": uri, "allow_remote": allow_remote}})


REMOTE = [
    "http://mlflow.lab:5000",
    "https://10.0.0.5",
    "http://127.0.0.1.nip.io:5000",  # a name that merely starts like loopback
    "http://0.0.0.0:5000",
    "postgresql://db.lab/mlflow",
    "databricks",
    "databricks://profile",
    "file://fileserver/mlruns",
]
LOCAL = [
    "http://127.0.0.1:5000",
    "http://localhost:5000",
    "http://[::1]:5000",
    "https://127.0.0.5",
    "sqlite:///outputs/mlflow.db",
    "sqlite:////tmp/exorun/mlflow.db",
    "file:///tmp/mlruns",
    "/tmp/mlruns",
    "mlruns",
    "postgresql://localhost/mlflow",
]


@pytest.mark.parametrize("uri", REMOTE)
def test_remote_tracking_is_refused_without_allow_remote(uri):
    with pytest.raises(ConfigError, match=r"tracking\.allow_remote=true") as err:
        check_tracking_uri(_tracking(uri))
    assert "`tracking.uri`" in str(err.value) and "transcript" in str(err.value) and "\n" not in str(err.value)
    check_tracking_uri(_tracking(uri, allow_remote=True))  # opted in


@pytest.mark.parametrize("uri", LOCAL)
def test_local_tracking_is_allowed(uri):
    assert remote_reason(uri) is None
    check_tracking_uri(_tracking(uri))


def test_credentials_in_a_refused_uri_are_not_echoed():
    with pytest.raises(ConfigError) as err:
        check_tracking_uri(_tracking("https://alice:s3cret@mlflow.lab/"))
    assert "s3cret" not in str(err.value) and "mlflow.lab" in str(err.value)
    assert display("https://alice:s3cret@mlflow.lab:8443/x") == "https://***@mlflow.lab:8443/x"


def test_a_loopback_tracking_server_behind_an_environment_proxy_counts_as_remote(proxy, monkeypatch):
    with pytest.raises(ConfigError, match="NO_PROXY"):
        check_tracking_uri(_tracking("http://127.0.0.1:5000"))
    check_tracking_uri(_tracking("http://127.0.0.1:5000", allow_remote=True))
    check_tracking_uri(_tracking("sqlite:///outputs/mlflow.db"))  # a file: no proxy is involved
    monkeypatch.setenv("NO_PROXY", "127.0.0.1,localhost")
    monkeypatch.setenv("no_proxy", "127.0.0.1,localhost")
    check_tracking_uri(_tracking("http://127.0.0.1:5000"))


def test_tracking_none_and_bad_values():
    check_tracking_uri(_tracking("http://mlflow.lab:5000", kind="none"))  # nothing is logged
    with pytest.raises(ConfigError, match="true or false"):
        check_tracking_uri(_tracking("sqlite:///x.db", allow_remote="yes"))
    # A config saved before the key existed (a resumed run) is treated as not opted in.
    old = OmegaConf.create({"tracking": {"kind": "mlflow", "uri": "http://mlflow.lab:5000"}})
    with pytest.raises(ConfigError, match="allow_remote"):
        check_tracking_uri(old)


def test_the_shipped_config_is_local_and_not_opted_in(make_cfg):
    cfg = make_cfg("tracking=mlflow")
    assert cfg.tracking.allow_remote is False
    check_tracking_uri(cfg)
    with pytest.raises(ConfigError, match="allow_remote"):
        check_tracking_uri(make_cfg("tracking=mlflow", "tracking.uri=http://mlflow.lab:5000"))
    check_tracking_uri(make_cfg("tracking=mlflow", "tracking.uri=http://mlflow.lab:5000", "tracking.allow_remote=true"))


def test_netloc_helpers(monkeypatch):
    assert is_loopback("http://LOCALHOST:1") and is_loopback("http://[::1]:1") and is_loopback("http://127.9.9.9")
    assert not is_loopback("http://localhost.example.com") and not is_loopback("sqlite:///x.db")
    assert env_proxy("http://127.0.0.1:5000") is None
    monkeypatch.setenv("ALL_PROXY", "http://proxy.lab:3128")
    assert env_proxy("https://127.0.0.1:5000") == "http://proxy.lab:3128"
    monkeypatch.setenv("NO_PROXY", "::1")
    assert env_proxy("http://[::1]:5000") is None and env_proxy("http://127.0.0.1:5000") is not None


def test_participant_data_is_private_to_its_owner(cli, tmp_path):
    """Files 0600 and directories 0700, whatever the caller's umask."""
    cli("tracking=none", "track.laps=1", "store=shared", f"store.dir={tmp_path / 'store'}", "hydra.run.dir=r")
    made = [*(tmp_path / "r").rglob("*"), *(tmp_path / "store").rglob("*"), tmp_path / "r", tmp_path / "store" / "p1"]
    assert any(p.name == "history.jsonl" for p in made) and any(p.name == "interactions.jsonl" for p in made)
    for path in made:
        mode = path.stat().st_mode & 0o777
        assert mode == (0o700 if path.is_dir() else 0o600), (path, oct(mode))


def test_sweeps_and_exorun_sync_refuse_a_remote_tracking_uri(cli, tmp_path):
    proc = cli("-m", "tracking.uri=http://mlflow.example.org:5000", "user=p1,p2", check=False)
    assert proc.returncode == 2 and "tracking.allow_remote=true" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "outputs").exists()  # refused before any job or store was made
    (tmp_path / "runs").mkdir()
    sync = subprocess.run(
        [*exorun_cmd("exorun-sync"), "--uri", "http://mlflow.example.org:5000", str(tmp_path / "runs")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert sync.returncode == 2 and "--allow-remote" in sync.stderr and "Traceback" not in sync.stderr


def test_mlflow_telemetry_is_off_in_every_exorun_process_unless_asked_for() -> None:
    env = {k: v for k, v in os.environ.items() if k != "MLFLOW_DISABLE_TELEMETRY"}
    code = "import exorun, os; print(os.environ['MLFLOW_DISABLE_TELEMETRY'])"
    off = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=60)
    asked = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env={**env, "MLFLOW_DISABLE_TELEMETRY": "false"},
        timeout=60,
    )
    assert (off.stdout.strip(), asked.stdout.strip()) == ("true", "false")
