"""`model=ollama` and `model=openai_compat`: the settings of a VLM interpreter behind its
guard (`exorun.interpret.guarded.VlmInterpreter`). Checking them needs no HTTP stack; httpx
loads only when `build` makes the client."""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

from exorun.errors import ConfigError
from exorun.interpret.rules import RulesSettings
from exorun.netloc import is_loopback
from exorun.settings import Wiring, boolean, choice, integer, matching, number, setting, text


def _keep_alive(key: str, value: Any) -> str:
    """Ollama takes a duration (`30m`, `1h`) or a number of seconds (`-1`: keep it loaded)."""
    if isinstance(value, bool) or not isinstance(value, str | int) or value == "":
        raise ConfigError(f"`{key}` = {value!r}: give a duration such as 30m, or a number of seconds.")
    return str(value)


@dataclass(frozen=True, kw_only=True)
class OllamaSettings(RulesSettings):
    """Qwen 2.5 VL (or another VLM) on an Ollama server; the rules' thresholds serve the fallback."""

    KIND = "ollama"

    name: str = text()  # the model's tag on the server
    base_url: str = matching(r"https?://\S+", "give the server's http:// or https:// URL.")
    allow_remote: bool = boolean()
    timeout_s: float = number(0.0, 600.0, open_lo=True)
    retries: int = integer(0, 10)
    backoff_s: float = number(0.0, 10.0)
    backoff_max_s: float = number(0.0, 60.0)
    deadline_s: float = number(0.0, 3600.0, open_lo=True)
    temperature: float = number(0.0, 2.0)
    model_seed: int = integer(0)
    num_predict: int = integer(1)
    keep_alive: str = setting(_keep_alive)
    image_max_side: int = integer(32, 4096)
    jpeg_quality: int = integer(10, 100)
    warm_up: bool = boolean()
    fallback: str = choice("rules", "no_change")

    def check(self) -> None:
        super().check()
        if not self.allow_remote and not is_loopback(self.base_url):  # the client refuses it too
            raise ConfigError(
                f"`model.base_url` = {self.base_url} is not on this machine. Participant frames and speech "
                "are personal data: set model.allow_remote=true to send them to that server."
            )

    def http(self, wiring: Wiring) -> dict[str, Any]:
        """The client's transport settings."""
        from exorun.interpret.clients import RetryPolicy

        return {
            "timeout_s": self.timeout_s,
            "retry": RetryPolicy(self.retries, self.backoff_s, self.backoff_max_s, self.deadline_s),
            "allow_remote": self.allow_remote,
            "transport": wiring.transport,
        }

    def client(self, wiring: Wiring) -> Any:
        from exorun.interpret.clients import OllamaChat

        options = {"temperature": self.temperature, "seed": self.model_seed, "num_predict": self.num_predict}
        return OllamaChat(self.base_url, self.name, options=options, keep_alive=self.keep_alive, **self.http(wiring))

    def build(self, wiring: Wiring) -> Any:
        """The guarded interpreter; its clamp is the device's envelope, not only the hard limits."""
        from exorun.interpret.guarded import VlmInterpreter

        scale_max_pct, delay_max_s = wiring.envelope
        return VlmInterpreter(
            self.client(wiring),
            self.rules(),
            fallback=self.fallback,
            image_max_side=self.image_max_side,
            jpeg_quality=self.jpeg_quality,
            scale_range_pct=(0.0, scale_max_pct),
            delay_range_s=(0.0, delay_max_s),
            warm_up=self.warm_up,
        )


@dataclass(frozen=True, kw_only=True)
class OpenAICompatSettings(OllamaSettings):
    """An OpenAI-compatible server (vLLM, llama.cpp server, Ollama's /v1)."""

    KIND = "openai_compat"

    api_key_env: str = matching(r"[A-Za-z_][A-Za-z0-9_]*", "name an environment variable.")

    def client(self, wiring: Wiring) -> Any:
        from exorun.interpret.clients import OpenAICompatChat

        key = os.environ.get(self.api_key_env, "")
        sampling = {"temperature": self.temperature, "seed": self.model_seed, "max_tokens": self.num_predict}
        headers = {"Authorization": f"Bearer {key}"} if key else None
        return OpenAICompatChat(self.base_url, self.name, sampling=sampling, headers=headers, **self.http(wiring))
