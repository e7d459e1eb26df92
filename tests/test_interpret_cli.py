"""`exorun-interpret`: one utterance in, one JSON line out; bad input is one line on stderr, exit 2."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from exorun.app.interpret_cli import main
from exorun.interpret.schema import validate_interpretation

FIELDS = {"parameters_to_change", "direction", "locomotion_task", "terrain_grade", "exertion_demand", "environment"}


def _run(capsys, *argv: str) -> tuple[int, dict | None, str]:
    code = 0
    try:
        main(list(argv))
    except SystemExit as exc:
        code = int(exc.code or 0)
    captured = capsys.readouterr()
    lines = captured.out.strip().splitlines()
    return code, (json.loads(lines[-1]) if lines else None), captured.err


def test_a_clear_request_prints_one_json_line_with_the_six_fields_and_no_question(capsys):
    code, out, err = _run(capsys, "--text", "could you make it a bit stronger please", "model=nlp")
    assert code == 0, err
    assert set(out["interpretation"]) >= FIELDS
    validate_interpretation(out["interpretation"])
    assert (out["interpretation"]["parameters_to_change"], out["interpretation"]["direction"]) == ("scale", "increase")
    assert out["clarify"] is None and 0.0 <= out["confidence"] <= 1.0 and out["interpreter"] == "nlp"
    assert out["transcript"] == "could you make it a bit stronger please"


def test_an_unclear_request_says_which_question_a_session_would_ask(capsys):
    code, out, _ = _run(capsys, "--text", "hmm, change it", "model=nlp")
    assert code == 0
    assert out["clarify"] is not None and out["clarify"]["kind"] in ("repeat", "parameter", "direction")
    assert out["clarify"]["question"].endswith("?")


def test_disabling_clarification_is_an_ordinary_override(capsys):
    code, out, _ = _run(capsys, "--text", "hmm, change it", "model=nlp", "session.clarify.enabled=false")
    assert code == 0 and out["clarify"] is None


def test_pitch_and_the_current_setting_reach_the_interpreter(capsys):
    code, out, _ = _run(capsys, "--text", "too weak", "--pitch-deg", "9", "--scale-pct", "20", "--ask-values")
    assert code == 0
    assert out["interpretation"]["terrain_grade"] == "steep"
    assert out["interpretation"]["scale_pct"] > 20.0  # a step up from the current 20 %


@pytest.mark.parametrize(
    ("argv", "names"),
    [
        (["--text", "x", "--pitch-deg", "nan"], "--pitch-deg"),
        (["--text", "x", "--scale-pct", "45"], "--scale-pct"),
        (["--text", "x", "--delay-s", "inf"], "--delay-s"),
        (["--text", "   "], "--text"),
        (["--text", "x", "model=nope"], "available: nlp"),
        (["--text", "x", "--frame", "/nonexistent.png"], "--frame"),
        (["--wav", "/nonexistent.wav"], "--wav"),
        (["--text", "x", "track=null"], "track=null"),
    ],
)
def test_bad_input_is_one_line_naming_what_and_exit_2(capsys, argv, names):
    code, out, err = _run(capsys, *argv)
    assert code == 2 and out is None
    assert names in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_a_file_that_is_not_a_wav_is_refused_by_name(capsys, tmp_path):
    bogus = tmp_path / "notes.wav"
    bogus.write_text("not audio")
    code, _, err = _run(capsys, "--wav", str(bogus))
    assert code == 2 and "notes.wav" in err and "16-bit PCM WAV" in err


def test_an_interpreter_server_that_is_down_is_named_not_a_traceback(capsys):
    code, _, err = _run(
        capsys, "--text", "too strong", "model=ollama", "model.base_url=http://127.0.0.1:9", "model.timeout_s=2"
    )
    assert code == 2 and "Traceback" not in err and err.startswith("exorun-interpret:")


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng is installed by scripts/test.sh")
def test_a_spoken_wav_is_transcribed_with_the_recognisers_confidence(tmp_path):
    wav = Path(tmp_path) / "u.wav"
    subprocess.run(["espeak-ng", "-v", "en-us", "-w", str(wav), "the assistance is too strong"], check=True)
    done = subprocess.run(
        ["exorun-interpret", "--wav", str(wav), "model=nlp"], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout.strip().splitlines()[-1])
    assert out["asr"]["ok"] is True and "avg_logprob" in out["asr"] and "no_speech_prob" in out["asr"]
    assert "strong" in out["transcript"].lower()
    assert (out["interpretation"]["parameters_to_change"], out["interpretation"]["direction"]) == ("scale", "decrease")


def test_a_garbled_console_line_is_read_not_a_traceback(capsys):
    code, out, err = _run(capsys, "--text", "\udcff more", "model=nlp")
    assert code == 0, err
    assert "characters that are not text were replaced" in out["notes"]
