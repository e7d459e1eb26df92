"""A fake VLM server for tests: speaks Ollama's /api and the OpenAI-compatible /v1 wire
formats on 127.0.0.1, answers with the rules interpreter's reading of the transcript it
was sent, records every request, and injects faults on demand."""

from __future__ import annotations

import base64
import io
import json
import re
import threading
import time
from collections import deque
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

from PIL import Image

from exorun.interpret.base import InterpreterInput
from exorun.interpret.rules import RulesInterpreter
from exorun.types import Params

FAULTS = (
    "malformed_json",
    "missing_field",
    "wrong_enum",
    "out_of_range",
    "extra_field",
    "http_500",
    "http_429",
    "slow",
    "error_in_200",
    "error_line",
    "drop_connection",
)


class FakeVlm:
    def __init__(self, model: str = "qwen2.5vl:7b", slow_s: float = 3.0):
        self.model = model
        self.slow_s = slow_s
        self.requests: list[dict[str, Any]] = []
        self.faults: deque[str] = deque()
        self.injected: list[str] = []
        self.duration: Any = None  # set to report this value for every *_duration (e.g. NaN)
        self.rules = RulesInterpreter()
        self.server = ThreadingHTTPServer(("127.0.0.1", 0), self._handler())
        self.server.daemon_threads = True
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.server.server_address[1]}"

    def __enter__(self) -> FakeVlm:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.server.shutdown()
        self.server.server_close()

    # -- the "model" ----------------------------------------------------------------------
    def answer(self, system: str, user: str, ask_values: bool) -> dict[str, Any]:
        transcript = re.search(r'Spoken feedback: "(.*)"', user).group(1)
        pitch = float(re.search(r"baseline: ([+-][0-9.]+) degrees", user).group(1))
        scale = float(re.search(r"Current value: ([0-9.]+) %", system).group(1))
        delay = float(re.search(r"Current value: ([0-9.]+) s", system).group(1))
        out = self.rules.interpret(InterpreterInput(transcript, pitch, None, Params(scale, delay), ask_values))
        return out.interpretation.to_dict()

    def _handler(self):
        fake = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args: Any) -> None:
                pass

            def _send(self, status: int, body: Any, raw: bytes | None = None) -> None:
                data = raw if raw is not None else json.dumps(body).encode()
                self.send_response(status)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

            def do_GET(self) -> None:
                if self.path == "/api/tags":
                    self._send(200, {"models": [{"name": fake.model, "model": fake.model}]})
                elif self.path == "/v1/models":
                    self._send(200, {"object": "list", "data": [{"id": fake.model, "object": "model"}]})
                else:
                    self._send(404, {"error": "not found"})

            def do_POST(self) -> None:
                length = int(self.headers.get("Content-Length", 0))
                payload = json.loads(self.rfile.read(length))
                openai = self.path == "/v1/chat/completions"
                if self.path not in ("/api/chat", "/v1/chat/completions"):
                    return self._send(404, {"error": "not found"})
                if not payload.get("messages"):  # Ollama warm-up: load the model
                    return self._send(200, {"model": fake.model, "done": True, "done_reason": "load"})
                t0 = time.perf_counter()
                record = {"path": self.path, "payload": payload, "image_size": None}
                system, user, image_b64 = _unpack(payload["messages"], openai)
                if image_b64:
                    with Image.open(io.BytesIO(base64.b64decode(image_b64))) as img:
                        record["image_size"] = img.size
                        record["image_format"] = img.format
                fake.requests.append(record)
                schema = payload["response_format"]["json_schema"]["schema"] if openai else payload["format"]
                ask_values = "scale_pct" in schema.get("required", [])
                fault = fake.faults.popleft() if fake.faults else None
                if fault:
                    fake.injected.append(fault)
                reply = fake.answer(system, user, ask_values)
                content = json.dumps(reply)
                if fault == "malformed_json":
                    content = content[:-7] + "…"
                elif fault == "missing_field":
                    reply.pop("environment")
                    content = json.dumps(reply)
                elif fault == "wrong_enum":
                    content = json.dumps({**reply, "direction": "upwards"})
                elif fault == "out_of_range":
                    content = json.dumps(
                        {
                            **reply,
                            "parameters_to_change": "scale",
                            "direction": "increase",
                            "scale_pct": 85.0,
                            "delay_s": -0.4,
                        }
                    )
                elif fault == "extra_field":
                    content = json.dumps({**reply, "mood": "cheerful"})
                elif fault == "http_500":
                    return self._send(500, {"error": "llama runner process has terminated"})
                elif fault == "http_429":
                    return self._send(429, {"error": "server busy"})
                elif fault == "slow":
                    time.sleep(fake.slow_s)
                elif fault == "error_in_200":
                    return self._send(200, {"error": "model requires more system memory"})
                elif fault == "error_line":
                    return self._send(200, None, raw=b'{"error":"unexpected EOF"}\n')
                elif fault == "drop_connection":
                    self.close_connection = True
                    self.connection.shutdown(2)
                    return None
                server_ns = int((time.perf_counter() - t0) * 1e9)
                if openai:
                    body = {
                        "id": "x",
                        "object": "chat.completion",
                        "model": fake.model,
                        "choices": [
                            {
                                "index": 0,
                                "message": {"role": "assistant", "content": content},
                                "finish_reason": "stop",
                            }
                        ],
                    }
                else:
                    body = {
                        "model": fake.model,
                        "created_at": "2026-12-12T00:00:00Z",
                        "message": {"role": "assistant", "content": content},
                        "done": True,
                        "total_duration": server_ns if fake.duration is None else fake.duration,
                        "load_duration": 0 if fake.duration is None else fake.duration,
                        "prompt_eval_duration": server_ns // 2 if fake.duration is None else fake.duration,
                        "eval_duration": server_ns // 2 if fake.duration is None else fake.duration,
                        "eval_count": 40,
                    }
                return self._send(200, body)

        return Handler


def _unpack(messages: list[dict[str, Any]], openai: bool) -> tuple[str, str, str | None]:
    system = next(m["content"] for m in messages if m["role"] == "system")
    user_msgs = [m for m in messages if m["role"] == "user"]
    first = user_msgs[0]
    if openai and isinstance(first["content"], list):
        text = next(p["text"] for p in first["content"] if p["type"] == "text")
        url = next((p["image_url"]["url"] for p in first["content"] if p["type"] == "image_url"), None)
        image = url.split(",", 1)[1] if url else None
        return system, text, image
    images = first.get("images") or [None]
    return system, first["content"], images[0]
