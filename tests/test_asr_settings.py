"""`asr=whisper`'s settings without loading a model: the CTranslate2 thread count is checked by
name and reaches WhisperModel, and the speech benchmark's phrase set stays independent of the
language the interpreter and the simulated participants were developed on (issue 18)."""

from __future__ import annotations

import ast
import sys
import types
from pathlib import Path

import pytest
import yaml

from exorun.app.config import validate
from exorun.errors import ConfigError
from exorun.perception.asr import WhisperSettings
from exorun.settings import Wiring

REPO = Path(__file__).resolve().parent.parent


def shipped_whisper() -> dict:
    values = yaml.safe_load((REPO / "conf" / "asr" / "whisper.yaml").read_text())
    values.pop("_target_")
    return values


@pytest.fixture
def loaded(monkeypatch) -> list[dict]:
    """What each WhisperModel was made with: a stand-in for faster_whisper, so no model loads."""
    made: list[dict] = []

    class WhisperModel:
        def __init__(self, path: str, **kwargs):
            made.append({"path": path, **kwargs})

    monkeypatch.setitem(sys.modules, "faster_whisper", types.SimpleNamespace(WhisperModel=WhisperModel))
    return made


@pytest.mark.parametrize("value", [float("nan"), float("inf"), float("-inf"), 1.5, True, -1, 257, "2", None])
def test_a_bad_thread_count_is_refused_by_name(value):
    with pytest.raises(ConfigError, match=r"`asr\.cpu_threads`"):
        WhisperSettings.load({**shipped_whisper(), "cpu_threads": value})


@pytest.mark.parametrize("override", ["asr.cpu_threads=nan", "asr.cpu_threads=-2", "asr.cpu_threads=0.5"])
def test_a_bad_thread_count_on_the_command_line_is_refused_before_anything_runs(make_cfg, override):
    with pytest.raises(ConfigError, match=r"`asr\.cpu_threads`"):
        validate(make_cfg("asr=whisper", override))


def test_the_thread_count_reaches_ctranslate2_and_the_shipped_config_pins_one(loaded):
    """One thread by default: two sweep workers, or a session beside the device loop's process,
    then share 2 cores without oversubscribing them; 0 leaves CTranslate2 its own default."""
    WhisperSettings.load(shipped_whisper()).build(Wiring())
    WhisperSettings.load({**shipped_whisper(), "cpu_threads": 0}).build(Wiring())
    WhisperSettings.load({**shipped_whisper(), "cpu_threads": 3}).build(Wiring())
    assert [m["cpu_threads"] for m in loaded] == [1, 0, 3]
    assert all(m["local_files_only"] for m in loaded)  # nothing is downloaded


def bench_phrases() -> list[str]:
    """bench/bench_speech.py's PHRASES, read without importing the benchmark."""
    tree = ast.parse((REPO / "bench" / "bench_speech.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", "") == "PHRASES" for t in node.targets):
            return list(ast.literal_eval(node.value))
    raise AssertionError("bench/bench_speech.py has no PHRASES")


def test_the_speech_benchmark_phrases_are_its_own():
    """Written for the benchmark: none is taken from the participant grammar's lexicon, the tests'
    phrase sets or the interpreter's sources, so a WER on them does not reward tuning to those."""
    phrases = bench_phrases()
    assert len(phrases) >= 30 and len(set(phrases)) == len(phrases)
    sources = [REPO / "exorun" / "sim" / "lexicon.yaml", *(REPO / "tests" / "data").glob("*")]
    sources += [p for p in (REPO / "exorun" / "interpret").rglob("*") if p.suffix in (".py", ".json", ".yaml")]
    seen = "\n".join(p.read_text(encoding="utf-8").lower() for p in sources)
    assert [p for p in phrases if p.lower() in seen] == []
