"""Intent accuracy of an interpreter on the simulated participant's speech grammar (exorun.sim.speech).

Builds a labelled synthetic corpus of one split (or both), runs the interpreter over it as the
app builds it (`exorun.app.factory.build_interpreter` on the shipped config with `model=<name>`),
and prints, per split, how often the interpreter's parameter, direction and the pair of them match
the intent: overall, per intended parameter, per style feature, and weighted by the prompt mix
the thesis reports (54.8 % scale, 33.7 % delay, 8.4 % both, 3 % ambiguous).

The heldout split is measurement only: it is never used to develop or tune the interpreter.
The interpreter's developers use the dev split.

    python bench/intent_accuracy.py [--split heldout|dev|both] [--n 1000] [--seed 0] [--model rules]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from omegaconf import DictConfig
from rich.console import Console
from rich.table import Table

import exorun.app.cli  # noqa: F401  (registers the resolvers the config uses)
from exorun.app.config import compose_config
from exorun.app.factory import build_interpreter
from exorun.interpret.base import Interpreter, InterpreterInput
from exorun.sim.speech import PARAMETERS, Composed, Intent, composed_corpus
from exorun.types import Params

# The share of each kind of prompt in the thesis's study (chapter 5, 182 prompts; "none" = ambiguous).
THESIS_MIX = {"scale": 0.548, "delay": 0.337, "both": 0.084, "none": 0.03}
# Where the assistance stands when the participant speaks: mid-range, so no request hits a limit.
CURRENT = Params(scale_pct=15.0, delay_s=0.15)
FEATURES = ("negation", "number", "comparison", "hedge", "filler", "disfluency", "task", "degree")


@dataclass(frozen=True)
class Scored:
    utterance: Composed
    parameter: str  # what the interpreter said
    direction: str

    @property
    def parameter_ok(self) -> bool:
        return self.parameter == self.utterance.intent.parameter

    @property
    def direction_ok(self) -> bool:
        return self.direction == self.utterance.intent.direction

    @property
    def pair_ok(self) -> bool:
        return self.parameter_ok and self.direction_ok


def load_config(model: str, overrides: Iterable[str] = ()) -> DictConfig:
    """The config the `exorun` command composes (`exorun.app.cli.config_path`), with `model=<name>`."""
    return compose_config([f"model={model}", "tracking=none", *overrides])


def score(interpreter: Interpreter, utterances: Iterable[Composed], split: str) -> list[Scored]:
    out = []
    for i, u in enumerate(utterances):
        # No camera frame and a level pelvis: the words alone must carry the intent.
        request = InterpreterInput(
            transcript=u.text, pelvis_pitch_deg=0.0, frame=None, current=CURRENT, key=f"{split}-{i}"
        )
        got = interpreter.interpret(request).interpretation
        out.append(Scored(u, str(got.parameters_to_change), str(got.direction)))
    return out


def phrase_set(path: Path) -> list[Composed]:
    """A labelled hand-written set (`tests/data/everyday_phrasings.jsonl`) as utterances to score.
    Its lines carry no intensity, and intensity is not scored: "medium" only satisfies `Intent`."""
    out = []
    for line in path.read_text().splitlines():
        row = json.loads(line)
        intensity = "none" if row["parameter"] == "none" else "medium"
        out.append(
            Composed(row["text"], Intent(row["parameter"], row["direction"], intensity), (row["id"],), frozenset())
        )
    return out


def _pct(hits: int, n: int) -> str:
    return f"{100.0 * hits / n:5.1f} %" if n else "    –"


def _row(table: Table, label: str, rows: list[Scored]) -> None:
    n = len(rows)
    table.add_row(
        label,
        str(n),
        _pct(sum(r.parameter_ok for r in rows), n),
        _pct(sum(r.direction_ok for r in rows), n),
        _pct(sum(r.pair_ok for r in rows), n),
    )


def report(console: Console, split: str, scored: list[Scored], elapsed_s: float) -> None:
    table = Table(title=f"{split} split: {len(scored)} utterances, interpreted in {elapsed_s:.1f} s")
    for column in ("intended", "n", "parameter", "direction", "parameter+direction"):
        table.add_column(column, justify="left" if column == "intended" else "right")
    _row(table, "all", scored)
    for parameter in PARAMETERS:
        _row(table, parameter, [r for r in scored if r.utterance.intent.parameter == parameter])
    if any(r.utterance.features for r in scored):  # a hand-written set carries no style features
        table.add_section()
        for feature in FEATURES:
            _row(table, f"with {feature}", [r for r in scored if feature in r.utterance.features])
    console.print(table)
    weighted = sum(
        share * sum(r.pair_ok for r in rows) / len(rows)
        for parameter, share in THESIS_MIX.items()
        if (rows := [r for r in scored if r.utterance.intent.parameter == parameter])
    )
    console.print(f"  parameter+direction weighted by the thesis prompt mix: {100.0 * weighted:.1f} %")
    confusion = {
        (want, got): sum(r.utterance.intent.parameter == want and r.parameter == got for r in scored)
        for want in PARAMETERS
        for got in PARAMETERS
    }
    console.print("  parameter confusion (intended → interpreted):")
    for want in PARAMETERS:
        cells = "  ".join(f"{got} {confusion[want, got]:4d}" for got in PARAMETERS)
        console.print(f"    {want:>5} → {cells}")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--split", choices=("heldout", "dev", "both"), default="heldout")
    parser.add_argument("--n", type=int, default=1000, help="utterances per split")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--model", default="rules", help="the `model` config group (rules: offline)")
    parser.add_argument("--set", action="append", default=[], help="a config override, e.g. model.embedding=true")
    parser.add_argument(
        "--phrases", type=Path, help="score a labelled JSONL phrase set instead (tests/data/everyday_phrasings.jsonl)"
    )
    args = parser.parse_args(argv)
    console = Console(highlight=False)
    interpreter = build_interpreter(load_config(args.model, args.set))
    interpreter.check()
    if args.phrases is not None:
        console.print(
            f"[bold]Hand-written phrase set[/bold] {args.phrases} (labelled by its writer; measurement only), "
            f"model={args.model} {' '.join(args.set)}."
        )
        utterances = phrase_set(args.phrases)
        start = time.perf_counter()
        report(console, args.phrases.stem, score(interpreter, utterances, "phrases"), time.perf_counter() - start)
        return
    for split in ("dev", "heldout") if args.split == "both" else (args.split,):
        console.print(
            f"[bold]Synthetic corpus[/bold] (exorun.sim.speech, not recorded speech): {split} split, "
            f"n={args.n}, seed={args.seed}, model={args.model} {' '.join(args.set)}. "
            + (
                "The heldout split is measurement only: never used to develop or tune the interpreter."
                if split == "heldout"
                else "The dev split is the one the interpreter's developers may use; heldout is measurement only."
            )
        )
        utterances = composed_corpus(split, args.n, args.seed)
        start = time.perf_counter()
        scored = score(interpreter, utterances, split)
        report(console, split, scored, time.perf_counter() - start)


if __name__ == "__main__":
    main()
