"""ASR ablation (issue 14): intent survival, WER and real-time factor of each declared arm
(Whisper model × decoding options) over espeak-ng's English accents × room-noise SNRs.

The protocol is a YAML file (bench/asr_ablation.yaml). Utterances come from the
participant grammar (`exorun.sim.speech.corpus`): options are tuned on its dev split only
(`--tune`) and reported on the heldout split. A phrase's intent survives when the rules
parser reads the same (parameter, direction) from Whisper's transcript as from the words meant
(the definition tests/test_speech.py uses). RTF = transcription latency / audio duration.

    python3 bench/asr_ablation.py                       # the protocol's report split
    python3 bench/asr_ablation.py --tune                # its dev split, to choose options
    python3 bench/asr_ablation.py --n 4 --arms 1,2      # a quick look: 4 utterances, two arms
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from exorun.interpret.rules import parse_intent
from exorun.metrics.wer import wer
from exorun.perception.asr import Utterance, WhisperSpeech
from exorun.perception.audio import Audio
from exorun.sim.speech import corpus
from exorun.sim.voice import EspeakVoice

HERE = Path(__file__).resolve().parent
DEFAULT_PROTOCOL = HERE / "asr_ablation.yaml"  # beside the runner: protocols/ is the session-study group
DEFAULT_OUT = HERE.parent / "docs" / "speech"


@dataclass
class Cell:
    arm: str
    accent: str
    snr_db: float | None
    n: int
    survival: float
    wer: float
    ok_rate: float  # share not re-prompted (Heard.ok)
    rtf_median: float
    rtf_p90: float
    duration_median_s: float
    rtfs: list[float] = field(default_factory=list, repr=False)
    lost: list[tuple[str, str]] = field(default_factory=list, repr=False)


def arm_name(arm: dict[str, Any]) -> str:
    return f"{arm.get('model') or 'tiny.en'}/{arm['options']}"


def load_protocol(path: Path) -> dict[str, Any]:
    protocol = yaml.safe_load(path.read_text())
    for arm in protocol["arms"] + protocol.get("tune_arms", []):
        if arm["options"] not in protocol["options"]:
            raise SystemExit(f"{path}: arm {arm} names an option set that is not declared")
    return protocol


def phrases(protocol: dict[str, Any], tune: bool, n: int | None) -> tuple[str, list[str]]:
    spec = protocol["utterances"]["tune" if tune else "report"]
    return spec["split"], [text for text, _ in corpus(spec["split"], n or spec["n"], seed=spec["seed"])]


def synthesize(protocol: dict[str, Any], accents: list[str], snrs: list[Any], texts: list[str]) -> dict:
    """Every (accent, snr) cell's audio, made once and heard by every arm."""
    v = protocol["voice"]
    audio: dict[tuple[str, Any], list[Audio]] = {}
    for accent in accents:
        for snr in snrs:
            voice = EspeakVoice(
                voice=accent, speed_wpm=v["speed_wpm"], pitch=v["pitch"], snr_db=snr, pad_s=v["pad_s"], seed=v["seed"]
            )
            audio[accent, snr] = [voice.synthesize(t) for t in texts]
    return audio


def build_asr(protocol: dict[str, Any], arm: dict[str, Any]) -> WhisperSpeech:
    options = dict(protocol["options"][arm["options"]])
    threads = int(options.pop("cpu_threads", 0))
    return WhisperSpeech(arm.get("model"), compute_type="int8", cpu_threads=threads, **options)


Reader = Callable[[str], tuple[str, str]]


def intent_reader(model: str) -> Reader:
    """(parameter, direction) as the interpreter `model` reads a text: survival compares its
    reading of the words meant with its reading of the words heard."""
    if model == "rules":
        return parse_intent
    import exorun.app.cli  # noqa: F401  (registers the resolvers the config uses)
    from exorun.app.config import compose_config
    from exorun.app.factory import build_interpreter
    from exorun.interpret.base import InterpreterInput
    from exorun.types import Params

    interpreter = build_interpreter(compose_config([f"model={model}", "tracking=none"]))

    def read(text: str) -> tuple[str, str]:
        got = interpreter.interpret(InterpreterInput(text, 0.0, None, Params(15.0, 0.15))).interpretation
        return str(got.parameters_to_change), str(got.direction)

    return read


def score(name: str, accent: str, snr: Any, texts: list[str], heard: list[Any], read: Reader) -> Cell:
    hyps = [h.text for h in heard]
    survived = [read(t) == read(h) for t, h in zip(texts, hyps, strict=True)]
    rtfs = [float(h.meta.get("rtf", 0.0)) for h in heard]
    return Cell(
        arm=name,
        accent=accent,
        snr_db=snr,
        n=len(texts),
        survival=float(np.mean(survived)),
        wer=wer(texts, hyps),
        ok_rate=float(np.mean([h.ok for h in heard])),
        rtf_median=float(np.median(rtfs)),
        rtf_p90=float(np.percentile(rtfs, 90)),
        duration_median_s=float(np.median([h.meta["duration_s"] for h in heard])),
        rtfs=rtfs,
        lost=[(t, h) for t, h, ok in zip(texts, hyps, survived, strict=True) if not ok],
    )


def run(
    protocol: dict[str, Any], arms: list[dict], accents: list[str], snrs: list[Any], texts: list[str], read: Reader
) -> list:
    """Each clip is heard by every arm back to back, so a load spike from another process on the
    machine slows all arms alike instead of whichever arm happened to be running."""
    audio = synthesize(protocol, accents, snrs, texts)
    asrs = {arm_name(arm): build_asr(protocol, arm) for arm in arms}
    for asr in asrs.values():
        asr.listen(Utterance(audio=audio[accents[0], snrs[0]][0]))  # warm-up: the first call allocates
    heard: dict[tuple[str, str, Any], list[Any]] = {}
    with Progress(transient=True) as progress:
        task = progress.add_task("transcribing", total=len(asrs) * len(audio) * len(texts))
        for (accent, snr), clips in audio.items():
            progress.update(task, description=f"{accent} {snr} dB")
            for clip in clips:
                for name, asr in asrs.items():
                    heard.setdefault((name, accent, snr), []).append(asr.listen(Utterance(audio=clip)))
                    progress.advance(task)
    return [score(name, accent, snr, texts, got, read) for (name, accent, snr), got in sorted_cells(heard, asrs)]


def sorted_cells(heard: dict, asrs: dict) -> list:
    """Cells grouped by arm, in the protocol's order."""
    order = list(asrs)
    return sorted(heard.items(), key=lambda kv: order.index(kv[0][0]))


# -- output ---------------------------------------------------------------------------------------


def cell_table(cells: list[Cell], title: str) -> Table:
    table = Table(title=title)
    for col in ("arm", "accent", "SNR dB", "n", "survival", "WER", "heard ok", "RTF med", "RTF p90"):
        table.add_column(col, justify="left" if col in ("arm", "accent") else "right")
    for c in cells:
        style = "red" if c.survival < 0.85 else None
        table.add_row(
            c.arm, c.accent, str(c.snr_db), str(c.n), f"{c.survival:.0%}", f"{c.wer:.1%}", f"{c.ok_rate:.0%}",
            f"{c.rtf_median:.3f}", f"{c.rtf_p90:.3f}", style=style,
        )  # fmt: skip
    return table


def summary_table(cells: list[Cell], targets: dict[str, Any]) -> Table:
    """Per arm and SNR: survival averaged over the accents, the worst accent, WER, median RTF."""
    table = Table(title=f"targets at {targets['at_snr_db']} dB: mean ≥ {targets['survival_mean']:.0%}, "
                  f"no accent < {targets['survival_min']:.0%}; median RTF ≤ {targets['median_rtf']}")  # fmt: skip
    for col in ("arm", "SNR dB", "survival mean", "worst accent", "WER", "RTF median"):
        table.add_column(col, justify="left" if col in ("arm", "worst accent") else "right")
    for (arm, snr), group in group_by(cells).items():
        worst = min(group, key=lambda c: c.survival)
        rtf = float(np.median([r for c in group for r in c.rtfs]))
        mean = float(np.mean([c.survival for c in group]))
        table.add_row(
            arm, str(snr), f"{mean:.1%}", f"{worst.accent} {worst.survival:.0%}",
            f"{np.mean([c.wer for c in group]):.1%}", f"{rtf:.3f}",
        )  # fmt: skip
    return table


def group_by(cells: list[Cell]) -> dict[tuple[str, Any], list[Cell]]:
    groups: dict[tuple[str, Any], list[Cell]] = {}
    for c in cells:
        groups.setdefault((c.arm, c.snr_db), []).append(c)
    return groups


def write_cells(cells: list[Cell], out: Path, stem: str, meta: dict[str, Any]) -> None:
    """`<stem>.json` and `.csv`. A cell's `lost` pairs (words meant, transcript) are written for the
    dev split only: held-out phrasings never reach the repository, where people developing the
    interpreter could read them."""
    out.mkdir(parents=True, exist_ok=True)
    rows = [asdict(c) for c in cells]
    if meta.get("split") != "dev":
        for row in rows:
            del row["lost"]
    (out / f"{stem}.json").write_text(json.dumps({"meta": meta, "cells": rows}, indent=1))
    with (out / f"{stem}.csv").open("w", newline="") as f:
        keys = [k for k in rows[0] if k not in ("rtfs", "lost")]
        w = csv.DictWriter(f, keys, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)


def plot(cells: list[Cell], out: Path, stem: str) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    arms = list(dict.fromkeys(c.arm for c in cells))
    accents = list(dict.fromkeys(c.accent for c in cells))
    snrs = list(dict.fromkeys(c.snr_db for c in cells))
    fig, axes = plt.subplots(1, len(arms), figsize=(3.2 * len(arms) + 1, 3.6), squeeze=False)
    for ax, arm in zip(axes[0], arms, strict=True):
        grid = np.array([[next(c.survival for c in cells if (c.arm, c.accent, c.snr_db) == (arm, a, s))
                          for s in snrs] for a in accents])  # fmt: skip
        im = ax.imshow(grid, vmin=0.5, vmax=1.0, cmap="viridis", aspect="auto")
        ax.set_xticks(range(len(snrs)), [str(s) for s in snrs])
        ax.set_yticks(range(len(accents)), accents if ax is axes[0][0] else [""] * len(accents))
        ax.set_xlabel("SNR (dB)")
        ax.set_title(arm, fontsize=9)
        for (i, j), v in np.ndenumerate(grid):
            ax.text(j, i, f"{v:.0%}", ha="center", va="center", fontsize=7, color="w" if v < 0.8 else "k")
    fig.colorbar(im, ax=axes[0].tolist(), label="intent survival")
    fig.suptitle("intent survival, synthetic voices (espeak-ng) × room noise", fontsize=10)
    heat = out / f"{stem}_survival.png"
    fig.savefig(heat, dpi=120, bbox_inches="tight")
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(1.6 * len(arms) + 2, 3.4))
    ax.boxplot([[r for c in cells if c.arm == arm for r in c.rtfs] for arm in arms], showfliers=True)
    ax.set_xticks(range(1, len(arms) + 1), arms, rotation=20, fontsize=8)
    ax.axhline(0.2, ls="--", c="r", lw=1, label="target 0.2")
    ax.set_ylabel("RTF (latency / audio duration)")
    ax.legend(fontsize=8)
    rtf = out / f"{stem}_rtf.png"
    fig.savefig(rtf, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return [heat, rtf]


def machine() -> dict[str, Any]:
    load = os.getloadavg()
    return {
        "machine": platform.machine(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "load_avg_1_5_15": [round(x, 2) for x in load],
        "when": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
    }


def relative(path: Path) -> str:
    """A path inside the repository as the repository names it (results are committed)."""
    try:
        return str(path.resolve().relative_to(HERE.parent))
    except ValueError:
        return str(path)


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--protocol", type=Path, default=DEFAULT_PROTOCOL)
    p.add_argument("--tune", action="store_true", help="the dev split (choose options here, never on heldout)")
    p.add_argument("--n", type=int, help="utterances per cell (default: the protocol's)")
    p.add_argument("--arms", help="indices into the protocol's arms (tune_arms with --tune), e.g. 0,2")
    p.add_argument("--accents", help="comma-separated subset of the protocol's accents")
    p.add_argument("--snr", help="comma-separated subset of the protocol's SNRs")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT)
    p.add_argument("--intent-by", help="the interpreter whose reading survival compares (default: the protocol's)")
    return p.parse_args()


def main() -> None:
    args, console = parse_args(), Console(width=140)
    protocol = load_protocol(args.protocol)
    declared = protocol["tune_arms" if args.tune else "arms"]
    arms = [declared[int(i)] for i in args.arms.split(",")] if args.arms else declared
    accents = args.accents.split(",") if args.accents else protocol["accents"]
    snrs = [float(s) for s in args.snr.split(",")] if args.snr else protocol["snr_db"]
    split, texts = phrases(protocol, args.tune, args.n)
    intent_by = args.intent_by or protocol.get("intent_by", "rules")
    meta = {**machine(), "protocol": relative(args.protocol), "split": split, "n": len(texts), "intent_by": intent_by}
    console.print(f"[bold]{protocol['name']}[/] on the {split} split, {len(texts)} utterances per cell; {meta}")
    t0 = time.perf_counter()
    cells = run(protocol, arms, accents, snrs, texts, intent_reader(intent_by))
    meta["wall_s"] = round(time.perf_counter() - t0, 1)
    meta["load_avg_after"] = machine()["load_avg_1_5_15"]
    console.print(cell_table(cells, f"cells ({split}, synthetic voices)"))
    console.print(summary_table(cells, protocol["targets"]))
    stem = f"asr_ablation_{split}"
    write_cells(cells, args.out, stem, meta)
    figures = plot(cells, args.out, stem)
    load = f"load average before/after {meta['load_avg_1_5_15']} / {meta['load_avg_after']}"
    wrote = f"{args.out / stem}.json, .csv, {', '.join(map(str, figures))}"
    console.print(f"wall {meta['wall_s']} s, {load}; wrote {wrote}")


if __name__ == "__main__":
    main()
