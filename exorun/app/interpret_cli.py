"""`exorun-interpret --text "…" | --wav FILE [--pitch-deg X] [--frame FILE] [overrides…]`: one interpretation.

For the operator (what would the session make of this?) and for checking an interpreter or a
recogniser by hand. Prints one JSON line:

- `transcript`: the text given, or what the recogniser heard in the WAV (`asr`: whether it was
  intelligible, its confidence — `avg_logprob`, `no_speech_prob`, `compression_ratio` — and timing);
- `interpretation`: the six fields (and absolute values with `--ask-values`);
- `confidence` and `clarify`: how sure the interpreter is, and the question a session would ask
  before spending a policy step (null: none);
- `interpreter`, `latency_s`.

Any config override applies as it would to `exorun`: `model=ollama`, `model=nlp`, `asr.beam_size=5`,
`asr.model=/models/faster-whisper-small.en`, `session.clarify.min_confidence=0.6`. A WAV makes the
recogniser `asr=whisper` unless another one is named.

Exit status: 0 printed; 2 bad input (an empty text, an unreadable WAV or image, a non-finite
pitch, an unknown config choice, an interpreter server that is down) — one line on stderr.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

from exorun.errors import ExorunError

# The setting the participant walked when they spoke: mid-range unless given (comparatives such as
# "better, but still weak" are about it).
DEFAULT_SCALE_PCT = 15.0
DEFAULT_DELAY_S = 0.15


def parse_args(argv: list[str]) -> tuple[argparse.Namespace, list[str]]:
    parser = argparse.ArgumentParser(
        prog="exorun-interpret",
        description="Interpret one utterance as a session would, and print one JSON line.",
        epilog="Further arguments are config overrides, e.g. model=nlp asr.beam_size=5.",
    )
    given = parser.add_mutually_exclusive_group(required=True)
    given.add_argument("--text", help="the feedback as text")
    given.add_argument("--wav", type=Path, help="the feedback as a WAV file (any rate, mono or stereo)")
    parser.add_argument("--pitch-deg", type=float, default=0.0, help="pelvis pitch relative to baseline (deg)")
    parser.add_argument("--frame", type=Path, help="an egocentric camera frame (an image file)")
    parser.add_argument("--scale-pct", type=float, default=DEFAULT_SCALE_PCT, help="the current assistance scale")
    parser.add_argument("--delay-s", type=float, default=DEFAULT_DELAY_S, help="the current assistance delay")
    parser.add_argument("--ask-values", action="store_true", help="ask for absolute values too (as F1/F2 do)")
    args, rest = parser.parse_known_args(argv)
    unknown = [a for a in rest if a.startswith("-")]
    if unknown:
        parser.error(f"unrecognised arguments: {' '.join(unknown)}")
    return args, rest


def run(args: argparse.Namespace, overrides: list[str]) -> dict[str, Any]:
    """Compose, build, hear, interpret; raises ExorunError on bad input."""
    import exorun.app.cli  # noqa: F401  (registers the resolvers the config uses)
    from exorun.app.config import clarify_settings, compose_config, settings, validate
    from exorun.app.factory import build_interpreter
    from exorun.errors import ConfigError
    from exorun.interpret.base import InterpreterInput
    from exorun.interpret.clarify import decide
    from exorun.perception.asr import Heard, Utterance
    from exorun.safety import DELAY_MAX_S, SCALE_MAX_PCT
    from exorun.types import Params

    if not math.isfinite(args.pitch_deg) or abs(args.pitch_deg) > 90.0:
        raise ConfigError(f"--pitch-deg {args.pitch_deg!r}: give a finite pitch in degrees, within ±90.")
    if not (math.isfinite(args.scale_pct) and 0.0 <= args.scale_pct <= SCALE_MAX_PCT):
        raise ConfigError(f"--scale-pct {args.scale_pct!r}: the current scale is a number in [0, {SCALE_MAX_PCT}].")
    if not (math.isfinite(args.delay_s) and 0.0 <= args.delay_s <= DELAY_MAX_S):
        raise ConfigError(f"--delay-s {args.delay_s!r}: the current delay is a number in [0, {DELAY_MAX_S}] s.")
    if args.text is not None and not args.text.strip():
        raise ConfigError("--text is empty: give the participant's words.")
    if args.wav is not None and not any(o.split("=", 1)[0].lstrip("+") == "asr" for o in overrides):
        overrides = ["asr=whisper", *overrides]
    cfg = compose_config(["tracking=none", *overrides])
    validate(cfg)

    heard: Heard | None = None
    if args.wav is not None:
        import wave

        from exorun.perception.audio import read_wav
        from exorun.settings import Wiring

        if not args.wav.is_file():
            raise ConfigError(f"--wav {args.wav}: no such file.")
        try:
            audio = read_wav(args.wav)
        except (wave.Error, ValueError, EOFError) as exc:  # not a WAV, or not 16-bit PCM
            raise ConfigError(f"--wav {args.wav}: not a readable 16-bit PCM WAV ({exc}).") from None
        heard = settings(cfg, "asr").build(Wiring()).listen(Utterance(audio=audio))
        transcript = heard.text
    else:
        transcript = args.text.strip()
    frame = None
    if args.frame is not None:
        from exorun.perception.camera import load_image

        if not args.frame.is_file():
            raise ConfigError(f"--frame {args.frame}: no such image file.")
        try:
            frame = load_image(args.frame)
        except Exception as exc:  # PIL raises several kinds for a file that is not an image
            raise ConfigError(f"--frame {args.frame}: not a readable image ({type(exc).__name__}).") from None

    result: dict[str, Any] = {"transcript": transcript}
    if heard is not None:
        result["asr"] = {"ok": heard.ok, "reason": heard.reason or None, **heard.meta}
        if not heard.ok:  # a session re-prompts here, before any interpreter runs
            result.update(interpretation=None, confidence=0.0, clarify=None, interpreter=None)
            result["reprompt"] = heard.reason
            return result
    interpreter = build_interpreter(cfg)
    interpreter.check()
    t0 = time.perf_counter()
    out = interpreter.interpret(
        InterpreterInput(
            transcript,
            float(args.pitch_deg),
            frame,
            Params(float(args.scale_pct), float(args.delay_s)),
            ask_values=bool(args.ask_values),
            key="exorun-interpret",
        )
    )
    elapsed = time.perf_counter() - t0
    question = decide(out, heard.meta if heard else {}, clarify_settings(cfg))
    result.update(
        interpretation=out.interpretation.to_dict(),
        confidence=round(float(out.confidence), 4),
        clarify=None if question is None else _question(question),
        interpreter=out.meta.get("name", interpreter.name),
        latency_s=round(elapsed, 6),
    )
    if out.notes:
        result["notes"] = list(out.notes)
    return result


def _question(question: Any) -> dict[str, str]:
    """The question as printed: its kind, its words and why it would be asked (the trigger)."""
    return {"kind": question.kind, "question": question.text, "why": question.trigger}


def main(argv: list[str] | None = None) -> None:
    args, overrides = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        result = run(args, overrides)
    except ExorunError as exc:
        print(f"exorun-interpret: {type(exc).__name__}: {exc}", file=sys.stderr)
        sys.exit(2)
    except OSError as exc:  # an unreadable file named on the command line
        print(f"exorun-interpret: cannot read {exc.filename or 'a file'}: {exc.strerror or exc}", file=sys.stderr)
        sys.exit(2)
    print(json.dumps(result, sort_keys=False))


if __name__ == "__main__":
    main()
