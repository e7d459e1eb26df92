"""Speech benchmark (issues 6, 14): faster-whisper tiny.en int8 latency and real-time factor on a
≈4 s espeak-ng utterance, with the decoding of conf/asr/whisper.yaml against the defaults before
issue 14 (the baseline, measured in the same run), and the end-to-end latency from the end of speech to parameters
applied (ASR → VLM client against the fake Ollama server on 127.0.0.1 → F3 → device).

    python bench/bench_speech.py
"""

from __future__ import annotations

import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from exorun.bandit.arms import ArmGrid
from exorun.bandit.context import ContextEncoder
from exorun.frameworks.f3 import F3Policy
from exorun.interpret.base import InterpreterInput
from exorun.interpret.clients import OllamaChat, RetryPolicy
from exorun.interpret.guarded import VlmInterpreter
from exorun.interpret.rules import RulesInterpreter
from exorun.perception.asr import Utterance, WhisperSettings, WhisperSpeech
from exorun.settings import Wiring
from exorun.sim.device import SimExo
from exorun.sim.render import render_scene
from exorun.sim.voice import EspeakVoice
from exorun.sim.world import Body, SimWorld
from exorun.types import Params
from tests.fake_vlm import FakeVlm

TEXT = "can you give me a little more help on these stairs please"
N = 20


def ms(values, q):
    return float(np.percentile(values, q)) * 1e3


def configured() -> WhisperSpeech:
    """Whisper as `asr=whisper` configures it by default."""
    values = yaml.safe_load((Path(__file__).resolve().parent.parent / "conf" / "asr" / "whisper.yaml").read_text())
    values.pop("_target_")
    return WhisperSettings.load(values).build(Wiring())


def main() -> None:
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}")
    audio = EspeakVoice(speed_wpm=150, snr_db=20.0, pad_s=0.3, seed=0).synthesize(TEXT)
    print(f"\nASR: faster-whisper tiny.en int8, CPU; utterance {audio.duration_s:.1f} s (espeak-ng, 20 dB SNR)")
    print(f"  audio duration (real time)       : {audio.duration_s * 1e3:7.0f} ms")
    before = WhisperSpeech(None, beam_size=1, without_timestamps=False, temperature_fallback=True)
    for label, asr in (("defaults before issue 14 (baseline)", before), ("conf/asr/whisper.yaml", configured())):
        asr.listen(Utterance(audio=audio))  # warm
        lat = []
        for _ in range(N):
            heard = asr.listen(Utterance(audio=audio))
            lat.append(heard.meta["latency_s"])
        rtf = np.asarray(lat) / audio.duration_s
        print(f"  {label}:")
        print(f"    transcription latency          : median {ms(lat, 50):5.0f} ms  p90 {ms(lat, 90):5.0f} ms")
        print(f"    real-time factor               : median {np.median(rtf):.3f}  (target ≤ 0.2)")
        print(f"    heard                          : {heard.text!r}")

    world = SimWorld(Body(4.0, {}), seed=0)
    frame = render_scene("stair_ascent", "indoor", 0, "b", size=448)
    policy = F3Policy(
        scale_grid=ArmGrid(0, 30, 7),
        delay_grid=ArmGrid(0, 0.3, 7),
        encoder=ContextEncoder(),
        alpha=0.6,
        ridge=1.0,
        mask_mode="strict",
        credit="acted",
        seed=0,
    )
    device = SimExo(world, 100.0, 30.0, 0.3)
    with FakeVlm() as fake:
        vlm = VlmInterpreter(
            OllamaChat(fake.url, fake.model, timeout_s=5, retry=RetryPolicy(0, 0, 0, 5)),
            RulesInterpreter(),
            image_max_side=448,
        )
        stages = {"asr": [], "interpreter": [], "policy+device": [], "total": []}
        for i in range(N):
            t0 = time.perf_counter()  # the participant stops speaking
            heard = asr.listen(Utterance(audio=audio))
            t1 = time.perf_counter()
            out = vlm.interpret(InterpreterInput(heard.text, 8.0, frame, Params(10, 0.1), key=f"b{i}"))
            t2 = time.perf_counter()
            applied = device.apply(policy.propose(out.interpretation, Params(10, 0.1), f"b{i}").params)
            t3 = time.perf_counter()
            for k, v in zip(stages, (t1 - t0, t2 - t1, t3 - t2, t3 - t0), strict=True):
                stages[k].append(v)
    print("\nend of speech → parameters applied (fake VLM server on 127.0.0.1, hardware=sim)")
    for k, v in stages.items():
        print(f"  {k:32s} : median {ms(v, 50):6.1f} ms  p90 {ms(v, 90):6.1f} ms")
    print(
        f"  (last applied: scale {applied.scale_pct:.1f} %, delay {applied.delay_s:.2f} s; a real Qwen 2.5 VL adds "
        "its own generation time on the GPU server)"
    )


if __name__ == "__main__":
    main()
