"""The one table `make bench` ends with: every benchmark's headline comparisons (written by
bench/measure.py `record`), each against the baseline measured in the same run, with the load
the machine was under when it was measured.

    python3 bench/table.py            # the rows of the latest `make bench`
    python3 bench/table.py --clear    # start a new run (make bench does this first)

A benchmark run again after `make bench` (to repeat one figure) replaces its earlier rows: each
(benchmark, case) is shown once, from its latest run, in the order first recorded.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from measure import RESULTS, machine_line


def _fmt(value: float, unit: str) -> str:
    if unit == "s" and value < 0.01:
        return f"{value * 1e6:.1f} µs"
    if unit == "s" and value < 1:
        return f"{value * 1e3:.2f} ms"
    if unit == "%":
        return f"{value:.2f} %"
    return f"{value:.3g} {unit}".strip()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--clear", action="store_true")
    args = ap.parse_args()
    if args.clear:
        RESULTS.unlink(missing_ok=True)
        return
    if not RESULTS.is_file():
        print(f"no benchmark rows yet ({RESULTS}); run `make bench`")
        return
    recorded = [json.loads(line) for line in RESULTS.read_text(encoding="utf-8").splitlines() if line.strip()]
    latest = {(r["bench"], r["case"]): r for r in recorded}  # dicts keep the first insertion's order
    rows = list(latest.values())
    print(machine_line())
    head = ("benchmark", "case", "baseline (same run)", "baseline", "exorun", "better by", "load")
    body = [
        (
            r["bench"],
            r["case"],
            r["baseline"],
            _fmt(r["baseline_value"], r["unit"]),
            _fmt(r["value"], r["unit"]),
            f"{r['ratio']:.2f}×",
            f"{r['load_1min']:.2f}",
        )
        for r in rows
    ]
    widths = [max(len(str(x)) for x in col) for col in zip(head, *body, strict=True)]
    line = "  ".join(f"{{:{w}}}" for w in widths)
    print(line.format(*head))
    print("  ".join("-" * w for w in widths))
    for b in body:
        print(line.format(*b))
    notes = [(r["bench"], r["case"], r["note"]) for r in rows if r.get("note")]
    for bench, case, note in notes:
        print(f"  {bench} / {case}: {note}")
    print("'better by': baseline ÷ exorun for times, exorun ÷ baseline for rates; > 1 is better.")


if __name__ == "__main__":
    main()
