"""HTTP clients for VLM servers: Ollama's native API and OpenAI-compatible servers (vLLM,
llama.cpp server, Ollama's /v1). httpx, with an injectable transport for unit tests.

Transport faults — timeouts, refused connections, HTTP 429/5xx, an error object inside a
200 reply — are retried with bounded exponential backoff and a total deadline; then
`ServerUnavailable` is raised, which the guard turns into its fallback.

Privacy: frames and speech leave the process only for the configured server. A loopback
server is reached directly — environment proxies (HTTP_PROXY, HTTPS_PROXY, ALL_PROXY) are
ignored for it — and any other host needs `model.allow_remote=true`, whether it is reached
directly or through a proxy.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from typing import Any

import httpx

from exorun.errors import ConfigError, InterpreterError
from exorun.netloc import is_loopback


class ServerUnavailable(InterpreterError):
    """The server did not give a usable reply within the retry budget."""


@dataclass(frozen=True)
class Message:
    role: str  # system | user | assistant
    text: str
    image_b64: str | None = None


@dataclass(frozen=True)
class ChatReply:
    content: str
    wall_s: float
    server_s: dict[str, float] = field(default_factory=dict)
    retries: int = 0
    # Token counts the server reported: `prompt` (read), `completion` (generated).
    tokens: dict[str, int] = field(default_factory=dict)


@dataclass(frozen=True)
class RetryPolicy:
    retries: int = 2
    backoff_s: float = 0.25
    backoff_max_s: float = 2.0
    deadline_s: float = 60.0


class _HttpChat:
    name = "http"

    def __init__(
        self,
        base_url: str,
        model: str,
        *,
        timeout_s: float,
        retry: RetryPolicy,
        allow_remote: bool = False,
        transport: httpx.BaseTransport | None = None,
        headers: dict[str, str] | None = None,
    ):
        local = is_loopback(base_url)
        if not local and not allow_remote:
            raise ConfigError(
                f"`model.base_url` = {base_url} is not on this machine. Participant frames and speech "
                "are personal data: set model.allow_remote=true to send them to that server."
            )
        self.base_url = base_url.rstrip("/")
        self.model = model
        self.retry = retry
        # httpx sends even a loopback request to HTTP(S)_PROXY/ALL_PROXY, which would carry frames
        # and transcripts off the machine: a local server is always reached directly. An opted-in
        # remote server keeps the environment, as it may only be reachable through the proxy.
        self._http = httpx.Client(
            base_url=self.base_url,
            timeout=timeout_s,
            transport=transport,
            headers=headers or {},
            trust_env=not local,
        )

    def close(self) -> None:
        self._http.close()

    def _probe(self, path: str, hint: str) -> dict:
        """The start-up GET; a dead or wrong server becomes one paragraph saying what to run."""
        try:
            body, _ = self._request("GET", path)
        except InterpreterError as exc:  # ServerUnavailable included
            raise InterpreterError(f"no {self.name} server answers at {self.base_url} ({exc}). {hint}") from None
        return body

    def _request(self, method: str, path: str, payload: dict[str, Any] | None = None) -> tuple[dict, int]:
        """One call with retries; returns (body, retries used)."""
        start = time.monotonic()
        last = "no attempt made"
        for attempt in range(self.retry.retries + 1):
            try:
                response = self._http.request(method, path, json=payload)
            except httpx.TimeoutException as exc:
                last = f"timed out ({type(exc).__name__})"
            except httpx.TransportError as exc:
                last = f"cannot reach {self.base_url} ({type(exc).__name__}: {exc})"
            else:
                body = _body(response)
                error = body.get("error") if isinstance(body, dict) else None
                if response.status_code == 429 or response.status_code >= 500:
                    last = f"HTTP {response.status_code}: {_short(error or response.text)}"
                elif response.status_code >= 400:
                    raise InterpreterError(
                        f"{self.base_url}{path} answered HTTP {response.status_code}: {_short(error or response.text)}"
                    )
                elif error:
                    last = f"error in reply: {_short(error)}"
                elif not isinstance(body, dict):
                    last = f"reply is not a JSON object: {_short(response.text)}"
                else:
                    return body, attempt
            delay = min(self.retry.backoff_max_s, self.retry.backoff_s * 2**attempt)
            if attempt == self.retry.retries or time.monotonic() - start + delay > self.retry.deadline_s:
                break
            time.sleep(delay)
        raise ServerUnavailable(f"{self.name} server at {self.base_url}: {last}")


class OllamaChat(_HttpChat):
    """`POST /api/chat`, non-streaming, structured output through `format`."""

    name = "ollama"

    def __init__(self, *args: Any, options: dict[str, Any] | None = None, keep_alive: str = "30m", **kw: Any):
        super().__init__(*args, **kw)
        self.options = options or {}
        self.keep_alive = keep_alive

    def check(self) -> None:
        body = self._probe(
            "/api/tags", f"Start it with `ollama serve` (and `ollama pull {self.model}`), or set model.base_url."
        )
        names = {m.get("name") for m in body.get("models", [])} | {m.get("model") for m in body.get("models", [])}
        wanted = {self.model, f"{self.model}:latest"} if ":" not in self.model else {self.model}
        if not names & wanted:
            raise InterpreterError(
                f"model {self.model!r} is not available on the Ollama server at {self.base_url}: "
                f"run `ollama pull {self.model}` (available: {_names(names)})."
            )

    def warm_up(self) -> None:
        """Load the model now (Ollama loads on an empty chat), not at the first participant."""
        self._request("POST", "/api/chat", {"model": self.model, "messages": [], "keep_alive": self.keep_alive})

    def chat(self, messages: list[Message], schema: dict[str, Any]) -> ChatReply:
        payload = {
            "model": self.model,
            "stream": False,
            "format": schema,
            "options": self.options,
            "keep_alive": self.keep_alive,
            "messages": [_ollama_message(m) for m in messages],
        }
        t0 = time.perf_counter()
        body, retries = self._request("POST", "/api/chat", payload)
        wall = time.perf_counter() - t0
        content = (body.get("message") or {}).get("content")
        if not isinstance(content, str):
            raise ServerUnavailable(f"ollama reply has no message content: {_short(json.dumps(body))}")
        server = {
            k.removesuffix("_duration") + "_s": seconds
            for k in ("total_duration", "load_duration", "prompt_eval_duration", "eval_duration")
            if (seconds := _duration_s(body.get(k))) is not None
        }
        tokens = _tokens(prompt=body.get("prompt_eval_count"), completion=body.get("eval_count"))
        return ChatReply(content, wall, server, retries, tokens)


class OpenAICompatChat(_HttpChat):
    """`POST {base}/chat/completions` with `response_format` json_schema and image parts."""

    name = "openai_compat"

    def __init__(self, *args: Any, sampling: dict[str, Any] | None = None, **kw: Any):
        super().__init__(*args, **kw)
        self.sampling = sampling or {}

    def check(self) -> None:
        body = self._probe(
            "/models", f"Start it (e.g. `vllm serve {self.model}`) or set model.base_url (it ends in /v1)."
        )
        ids = {m.get("id") for m in body.get("data", [])}
        if self.model not in ids:
            raise InterpreterError(f"model {self.model!r} is not served at {self.base_url} (served: {_names(ids)}).")

    def warm_up(self) -> None:
        """OpenAI-compatible servers load their model at start-up; nothing to do."""

    def chat(self, messages: list[Message], schema: dict[str, Any]) -> ChatReply:
        payload = {
            "model": self.model,
            "messages": [_openai_message(m) for m in messages],
            "response_format": {
                "type": "json_schema",
                "json_schema": {"name": "interpretation", "schema": schema, "strict": True},
            },
            **self.sampling,
        }
        t0 = time.perf_counter()
        body, retries = self._request("POST", "/chat/completions", payload)
        wall = time.perf_counter() - t0
        try:
            content = body["choices"][0]["message"]["content"]
        except (KeyError, IndexError, TypeError):
            raise ServerUnavailable(f"openai_compat reply has no choices: {_short(json.dumps(body))}") from None
        if not isinstance(content, str):
            raise ServerUnavailable("openai_compat reply content is not text")
        # `usage` is the OpenAI field (vLLM, llama.cpp, Ollama's /v1); llama.cpp's server adds
        # `timings` (ms), the counterpart of Ollama's prompt_eval/eval durations.
        usage = body.get("usage") if isinstance(body.get("usage"), dict) else {}
        timings = body.get("timings") if isinstance(body.get("timings"), dict) else {}
        tokens = _tokens(
            prompt=usage.get("prompt_tokens", timings.get("prompt_n")),
            completion=usage.get("completion_tokens", timings.get("predicted_n")),
        )
        server = {
            name: seconds
            for name, key in (("prompt_eval_s", "prompt_ms"), ("eval_s", "predicted_ms"))
            if (seconds := _duration_s(_ms_as_ns(timings.get(key)))) is not None
        }
        return ChatReply(content, wall, server, retries, tokens)


def _ollama_message(m: Message) -> dict[str, Any]:
    out: dict[str, Any] = {"role": m.role, "content": m.text}
    if m.image_b64:
        out["images"] = [m.image_b64]
    return out


def _openai_message(m: Message) -> dict[str, Any]:
    if not m.image_b64:
        return {"role": m.role, "content": m.text}
    return {
        "role": m.role,
        "content": [
            {"type": "text", "text": m.text},
            {"type": "image_url", "image_url": {"url": f"data:image/jpeg;base64,{m.image_b64}"}},
        ],
    }


def _body(response: httpx.Response) -> Any:
    """The reply's JSON; for a newline-delimited stream, its last object (Ollama error lines)."""
    try:
        return response.json()
    except ValueError:
        lines = [line for line in response.text.splitlines() if line.strip()]
        try:
            return json.loads(lines[-1]) if lines else None
        except ValueError:
            return None


def _names(names: set[Any]) -> str:
    return ", ".join(sorted(str(n) for n in names if n)) or "none"


def _short(value: Any, limit: int = 200) -> str:
    text = str(value)
    return text if len(text) <= limit else text[:limit] + "…"


def _ms_as_ns(ms: Any) -> Any:
    """llama.cpp's milliseconds in Ollama's unit, for `_duration_s` to check (anything else as is)."""
    if isinstance(ms, bool) or not isinstance(ms, int | float):
        return ms
    return ms * 1e6


def _tokens(**counts: Any) -> dict[str, int]:
    """The counts that are counts: a non-integer, negative or absurd one is the server's noise."""
    return {
        name: int(n)
        for name, n in counts.items()
        if isinstance(n, int) and not isinstance(n, bool) and 0 <= n <= 10_000_000
    }


def _duration_s(ns: Any) -> float | None:
    """A server-reported duration (ns) in seconds, or None: a NaN, negative, absurd or
    non-numeric value is the server's noise, never a value for the record."""
    if isinstance(ns, bool) or not isinstance(ns, int | float):
        return None
    try:
        seconds = float(ns) / 1e9
    except OverflowError:
        return None
    return seconds if math.isfinite(seconds) and 0.0 <= seconds <= 86_400.0 else None
