"""`exorun-report DIR`: the summary of a sweep directory, or the report of a study directory
recomputed from its sessions' interactions.jsonl."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rich.console import Console

from exorun.analysis.sweep import summarize_sweep, sweep_table


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="exorun-report", description=__doc__)
    parser.add_argument("directory", type=Path, help="a multirun sweep directory or a study run directory")
    args = parser.parse_args(argv)
    console = Console(highlight=False, width=None if Console().is_terminal else 140)
    d: Path = args.directory
    if not d.is_dir():
        console.print(f"[red]exorun-report: {d} is not a directory[/]")
        return 2
    if (d / "oracle.jsonl").exists() and (d / "sessions").is_dir():
        from exorun.protocol.study import recompute_study, study_table

        summary = recompute_study(d)
        console.print(study_table(summary))
        console.print(f"report: {d / 'report.md'}", soft_wrap=True)
        return 0
    out = summarize_sweep(d)
    if not out["jobs"]:
        console.print(f"[red]exorun-report: no session summaries (*/summary.json) under {d}[/]")
        return 2
    console.print(sweep_table(out))
    console.print(f"sweep summary: {d / 'sweep_summary.md'}", soft_wrap=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
