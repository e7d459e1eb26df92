"""The VLM clients against fake Ollama / OpenAI-compatible servers on 127.0.0.1 (real
sockets, real wire format), with fault injection."""

from __future__ import annotations

import base64
import io
import json
import socket

import httpx
import numpy as np
import pytest
from PIL import Image

from exorun.errors import ConfigError, InterpreterError
from exorun.interpret.base import Exemplar, InterpreterInput
from exorun.interpret.clients import OllamaChat, OpenAICompatChat, RetryPolicy
from exorun.interpret.guarded import VlmInterpreter, clamp_values, parse_reply
from exorun.interpret.prompts import PROMPT_VERSION, reply_schema
from exorun.interpret.rules import RulesInterpreter
from exorun.interpret.schema import Interpretation
from exorun.records.jsonl import read_jsonl
from exorun.records.validate import validate_record
from exorun.types import Frame, Params

from .fake_vlm import FAULTS, FakeVlm

FAST = RetryPolicy(retries=2, backoff_s=0.01, backoff_max_s=0.05, deadline_s=10)
BIG_FRAME = Frame(np.random.default_rng(0).integers(0, 255, (1408, 1408, 3), dtype=np.uint8))


@pytest.fixture
def fake():
    with FakeVlm(slow_s=1.0) as server:
        yield server


def ollama(url, **kw):
    client = OllamaChat(
        url,
        "qwen2.5vl:7b",
        timeout_s=kw.pop("timeout_s", 0.5),
        retry=kw.pop("retry", FAST),
        options={"temperature": 0.0, "seed": 7, "num_predict": 256},
        keep_alive="5m",
    )
    return VlmInterpreter(client, RulesInterpreter(), **kw)


RAMP = Interpretation("scale", "increase", "ramp_ascent", "gentle", "high", "indoor")


def request(text="I need more help here", frame=BIG_FRAME, ask_values=False, exemplar=None):
    return InterpreterInput(text, 6.0, frame, Params(10.0, 0.1), ask_values=ask_values, exemplar=exemplar, key="k")


def test_ollama_wire_format(fake):
    vlm = ollama(fake.url, image_max_side=448)
    vlm.check()
    out = vlm.interpret(
        request(
            ask_values=True,
            exemplar=Exemplar("ramp_ascent", "better", RAMP, Params(20.0, 0.1), 6),
        )
    )
    assert out.interpretation.parameters_to_change == "scale" and out.interpretation.locomotion_task == "ramp_ascent"
    (sent,) = fake.requests
    p = sent["payload"]
    assert sent["path"] == "/api/chat" and p["stream"] is False and p["model"] == "qwen2.5vl:7b"
    assert p["format"] == reply_schema(True) and p["options"] == {
        "temperature": 0.0,
        "seed": 7,
        "num_predict": 256,
    }
    assert p["keep_alive"] == "5m"
    assert sent["image_format"] == "JPEG" and max(sent["image_size"]) == 448
    system = p["messages"][0]["content"]
    assert "10.0 %" in system and "0.100 s" in system and "TRUST THE IMU SIGN" in system
    assert "rated 6/7" in system  # F2's exemplar reaches the prompt
    assert out.meta["prompt_version"] == PROMPT_VERSION and out.meta["attempts"] == 1
    assert out.meta["server_s"]["total_s"] > 0


def test_openai_compatible_wire_format(fake):
    client = OpenAICompatChat(
        f"{fake.url}/v1",
        "qwen2.5vl:7b",
        timeout_s=1,
        retry=FAST,
        sampling={"temperature": 0.0, "max_tokens": 128},
    )
    vlm = VlmInterpreter(client, RulesInterpreter(), image_max_side=320)
    vlm.check()
    out = vlm.interpret(request("it comes too late"))
    assert (out.interpretation.parameters_to_change, out.interpretation.direction) == ("delay", "decrease")
    (sent,) = fake.requests
    fmt = sent["payload"]["response_format"]
    assert fmt["type"] == "json_schema" and fmt["json_schema"]["schema"] == reply_schema(False)
    assert sent["payload"]["max_tokens"] == 128 and max(sent["image_size"]) == 320


def test_mock_transport_unit():
    """httpx.MockTransport: no socket, the handler sees exactly what is sent."""
    seen = []

    def handler(req: httpx.Request) -> httpx.Response:
        seen.append(json.loads(req.content))
        reply = {
            "parameters_to_change": "none",
            "direction": "none",
            "locomotion_task": "unknown",
            "terrain_grade": "none",
            "exertion_demand": "low",
            "environment": "indoor",
        }
        return httpx.Response(200, json={"message": {"role": "assistant", "content": json.dumps(reply)}})

    client = OllamaChat("http://127.0.0.1:1", "m", timeout_s=1, retry=FAST, transport=httpx.MockTransport(handler))
    out = VlmInterpreter(client, RulesInterpreter()).interpret(request(frame=None))
    assert out.interpretation.locomotion_task == "unknown" and "images" not in seen[0]["messages"][1]


def test_startup_check_messages(fake):
    missing = OllamaChat(fake.url, "llava:13b", timeout_s=1, retry=FAST)
    with pytest.raises(InterpreterError, match="ollama pull llava:13b"):
        missing.check()
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    down = OllamaChat(f"http://127.0.0.1:{port}", "qwen2.5vl:7b", timeout_s=0.3, retry=FAST)
    with pytest.raises(InterpreterError, match="ollama serve"):
        down.check()
    with pytest.raises(ConfigError, match="allow_remote"):
        OllamaChat("http://10.1.2.3:11434", "m", timeout_s=1, retry=FAST)
    OllamaChat("http://10.1.2.3:11434", "m", timeout_s=1, retry=FAST, allow_remote=True)  # opted in


def test_parse_and_clamp():
    assert parse_reply('```json\n{"a": 1}\n```', False)[0] == {"a": 1}
    assert parse_reply('{"scale_pct": NaN}', True)[1]
    clamped, unsafe = clamp_values({"scale_pct": 80.0, "delay_s": -1.0}, (0, 30), (0, 0.3))
    assert clamped == {"scale_pct": 30.0, "delay_s": 0.0} and len(unsafe) == 2


@pytest.mark.parametrize("fault", FAULTS)
def test_each_fault_is_survived_and_nothing_unvalidated_leaves(fake, fault):
    fake.faults.append(fault)
    vlm = ollama(fake.url)
    out = vlm.interpret(request(ask_values=True))
    assert fake.injected == [fault]
    i = out.interpretation
    assert 0 <= i.scale_pct <= 30 and 0 <= i.delay_s <= 0.3  # validated and in range, always
    if fault in ("malformed_json", "missing_field", "wrong_enum", "extra_field"):
        assert out.meta["attempts"] == 2 and out.meta["fallback"] is None  # the re-ask fixed it
        assert "mood" not in i.to_dict()
    elif fault == "out_of_range":
        assert out.meta["unsafe"] and i.scale_pct == 30.0 and i.delay_s == 0.0
    else:  # transport faults: retried, then answered
        assert out.meta["retries"] >= 1 and out.meta["fallback"] is None


def test_two_bad_replies_fall_back(fake):
    fake.faults.extend(["wrong_enum", "malformed_json"])
    out = ollama(fake.url).interpret(request())
    assert out.meta["fallback"] == "rules" and out.meta["attempts"] == 2 and not out.no_change
    fake.faults.extend(["wrong_enum", "missing_field"])
    out = ollama(fake.url, fallback="no_change").interpret(request())
    assert out.no_change and out.interpretation.parameters_to_change == "none"


def test_connection_refused_and_timeouts_are_bounded():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    import time

    t0 = time.perf_counter()
    out = ollama(f"http://127.0.0.1:{port}").interpret(request())
    assert out.meta["fallback"] == "rules" and "cannot reach" in out.meta["errors"][0]
    assert time.perf_counter() - t0 < 2.0


def test_session_survives_a_storm_of_faults(fake, make_cfg, run_session, tmp_path):
    import random

    rng = random.Random(3)
    fake.faults.extend(rng.choice(FAULTS) for _ in range(400))
    cfg = make_cfg(
        "model=ollama",
        f"model.base_url={fake.url}",
        "model.timeout_s=0.5",
        "model.backoff_s=0.01",
        "model.backoff_max_s=0.02",
        "framework=f2",
    )
    result, _ = run_session(cfg)  # no exception: zero crashes
    records = read_jsonl(result.run_dir / "interactions.jsonl")
    assert len(fake.injected) >= len(records) > 0
    for r in records:
        validate_record(r)  # every applied value passed the schema and the safe range
        assert r["interpreter"]["name"] == "ollama" and r["interpreter"]["prompt_version"] == PROMPT_VERSION
    unsafe = [r for r in records if r["interpreter"]["unsafe"]]
    injected_oor = fake.injected.count("out_of_range")
    assert injected_oor == 0 or unsafe or any(r["interpreter"]["fallback"] for r in records)


def test_cli_session_against_fake_ollama(fake, cli, tmp_path):
    proc = cli("model=ollama", f"model.base_url={fake.url}", "track.laps=1", "tracking=none", "hydra.run.dir=r")
    records = read_jsonl(tmp_path / "r" / "interactions.jsonl")
    assert records and all(r["interpreter"]["name"] == "ollama" for r in records)
    assert all(r["interpreter"]["server_s"]["total_s"] >= 0 for r in records)
    assert all(q["image_size"] is not None for q in fake.requests)  # real image bytes sent
    for r in records:  # participant speech never reaches the console
        assert r["transcript"] not in proc.stdout + proc.stderr


def test_cli_refuses_to_start_without_a_server(cli, tmp_path):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = cli(
        "model=ollama",
        f"model.base_url=http://127.0.0.1:{port}",
        "model.timeout_s=0.3",
        "tracking=none",
        "hydra.run.dir=r",
        check=False,
    )
    assert proc.returncode == 2 and "ollama serve" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "r" / "interactions.jsonl").exists() and not (tmp_path / "r" / "config.yaml").exists()


def test_frame_sources(tmp_path):
    from exorun.perception.camera import DirectorySource, ImageFileSource

    for task, colors in (("ramp_ascent", (10, 20)), ("stair_ascent", (30,))):
        (tmp_path / task).mkdir()
        for i, c in enumerate(colors):
            Image.new("RGB", (64, 48), (c, c, c)).save(tmp_path / task / f"{i:03d}.jpg")
    src = DirectorySource(tmp_path, by_task=True)
    seq = [int(src.capture("x", "ramp_ascent").rgb[0, 0, 0]) for _ in range(3)]
    assert [abs(a - b) <= 2 for a, b in zip(seq, (10, 20, 10), strict=True)] == [True] * 3
    assert src.capture("x", "level_ground_walking") is None
    one = ImageFileSource(tmp_path / "stair_ascent" / "000.jpg").capture("x")
    assert one.rgb.shape == (48, 64, 3)


def test_sim_frames_are_real_jpegs():
    from exorun.perception.jpeg import jpeg_base64
    from exorun.sim.render import render_scene

    b64 = jpeg_base64(render_scene("stair_descent", "outdoor", 0, "x", size=448), max_side=448)
    with Image.open(io.BytesIO(base64.b64decode(b64))) as img:
        assert img.format == "JPEG" and img.size == (448, 448)


@pytest.mark.parametrize("duration", [float("nan"), float("inf"), -5, 10**400, "soon"])
def test_server_reported_durations_never_reach_a_record_unchecked(fake, make_cfg, run_session, duration):
    """A server's own timing fields are its noise: a non-finite, negative, absurd or non-numeric
    one is dropped, and the session goes on (records stay valid JSON, no NaN)."""
    fake.duration = duration
    result, _ = run_session(make_cfg("model=ollama", f"model.base_url={fake.url}", "track.laps=1"))
    records = read_jsonl(result.run_dir / "interactions.jsonl")
    assert records
    for r in records:
        validate_record(r)
        assert r["interpreter"]["server_s"] == {}


@pytest.mark.parametrize("kind", ["ollama", "openai_compat"])
def test_vlm_settings_build_the_guarded_client_the_config_describes(make_cfg, monkeypatch, kind):
    from exorun.app.factory import build_interpreter

    monkeypatch.setenv("EXORUN_TEST_KEY", "s3cret")
    cfg = make_cfg(
        f"model={kind}",
        "model.timeout_s=3",
        "model.retries=1",
        "model.fallback=no_change",
        "model.api_key_env=EXORUN_TEST_KEY" if kind == "openai_compat" else "model.keep_alive=-1",
        "framework=f2",
        "hardware.delay_max_s=0.25",
    )
    transport = httpx.MockTransport(lambda request: httpx.Response(503))
    vlm = build_interpreter(cfg, transport=transport)
    assert isinstance(vlm, VlmInterpreter) and vlm.fallback == "no_change" and vlm.client.model == cfg.model.name
    assert vlm.ranges == ((0.0, 30.0), (0.0, 0.25)) and vlm.client.retry.retries == 1
    if kind == "openai_compat":
        assert vlm.client._http.headers["Authorization"] == "Bearer s3cret"
    else:
        assert vlm.client.keep_alive == "-1"
    out = vlm.interpret(request(frame=None))  # the injected transport answers 503: the guard's fallback
    assert out.no_change and out.meta["fallback"] == "no_change"


def test_clients_take_their_settings_as_keywords():
    with pytest.raises(TypeError):
        OllamaChat("http://127.0.0.1:1", "m", 1.0, FAST)  # type: ignore[misc]
    with pytest.raises(TypeError):
        VlmInterpreter(OllamaChat("http://127.0.0.1:1", "m", timeout_s=1, retry=FAST), RulesInterpreter(), "rules")  # type: ignore[misc]
