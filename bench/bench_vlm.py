"""VLM client overhead (issue 4): what exorun adds on top of the server's own time, per
interaction — prompt building, image downscale + JPEG + base64 of a 1408×1408 frame,
HTTP over loopback, JSON parsing, schema validation — against a bare httpx POST of the
same request measured in the same run. The server is the tests' fake Ollama on 127.0.0.1.

    python bench/bench_vlm.py
"""

from __future__ import annotations

import os
import platform
import statistics
import sys
import time
from pathlib import Path

import httpx
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from exorun.interpret.base import InterpreterInput
from exorun.interpret.clients import OllamaChat, RetryPolicy
from exorun.interpret.guarded import VlmInterpreter
from exorun.interpret.rules import RulesInterpreter
from exorun.sim.render import render_scene
from exorun.types import Params
from tests.fake_vlm import FakeVlm

N = 300


def pct(values, q):
    return float(np.percentile(values, q)) * 1e3


def main() -> None:
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}")
    # A 1408×1408 frame (Aria RGB camera resolution): the synthetic stairs scene rendered at
    # full size, with sensor-like noise — natural-image-like content for the JPEG encoder.
    frame = render_scene("stair_ascent", "transitional", 0, "bench", size=1408)
    with FakeVlm() as fake:
        client = OllamaChat(fake.url, fake.model, timeout_s=5, retry=RetryPolicy(0, 0, 0, 5))
        vlm = VlmInterpreter(client, RulesInterpreter(), image_max_side=448)
        req = InterpreterInput("I need a little more help here", 5.5, frame, Params(10, 0.1), key="b")
        for _ in range(20):
            vlm.interpret(req)  # warm: connection pool, PIL, regex caches
        overhead, encode, total, server = [], [], [], []
        for _ in range(N):
            t0 = time.perf_counter()
            out = vlm.interpret(req)
            wall = time.perf_counter() - t0
            total.append(wall)
            server.append(out.meta["server_s"]["total_s"])
            encode.append(out.meta["image_encode_s"])
            overhead.append(wall - out.meta["server_s"]["total_s"])
        payload = fake.requests[-1]["payload"]  # the same bytes exorun sent, already encoded
        bare = []
        with httpx.Client(base_url=fake.url, timeout=5) as http:
            for _ in range(20):
                http.post("/api/chat", json=payload)
            for _ in range(N):
                t0 = time.perf_counter()
                body = http.post("/api/chat", json=payload).json()
                bare.append(time.perf_counter() - t0 - body["total_duration"] / 1e9)
    ratio = statistics.median(overhead) / statistics.median(bare)
    rows = [
        ("bare httpx POST of the same request, overhead", bare, "(baseline)"),
        ("exorun VlmInterpreter.interpret, overhead", overhead, f"(target p99 ≤ 5 ms) ratio {ratio:.1f}×"),
        ("  of which image downscale + JPEG + base64", encode, ""),
        ("server's own time (fake model)", server, ""),
    ]
    print(f"\nper interaction, {N} calls, 1408×1408 frame → 448 px JPEG, fake Ollama on 127.0.0.1")
    for name, values, note in rows:
        print(f"  {name:46s}: median {pct(values, 50):5.2f} ms  p99 {pct(values, 99):5.2f} ms  {note}")


if __name__ == "__main__":
    main()
