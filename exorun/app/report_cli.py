"""`exorun-report DIR`: the summary of a sweep directory, or the report of a study directory
recomputed from its sessions' interactions.jsonl.

Exit status: 0 the report was written; 2 it was not, or a sweep job's summary.json was
malformed and left out (one paragraph on stderr names each file; never a traceback)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from rich.console import Console

from exorun.app.sweep import summarize_sweep, sweep_table
from exorun.errors import ExorunError


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="exorun-report", description=__doc__)
    parser.add_argument("directory", type=Path, help="a multirun sweep directory or a study run directory")
    args = parser.parse_args(argv)
    os.umask(0o077)  # a rebuilt summary or report holds participant data: 0600
    console = Console(highlight=False, width=None if Console().is_terminal else 140)
    # soft_wrap: an error stays one paragraph (one line in a log), whatever the terminal width
    err = Console(stderr=True, highlight=False, soft_wrap=True)
    d: Path = args.directory
    if not d.is_dir():
        err.print(f"[red]exorun-report: {d} is not a directory[/]")
        return 2
    try:
        return _report(d, console, err)
    except ExorunError as exc:  # CorruptFileError, RecordError, ...: the message names the file
        err.print(f"[bold red]exorun-report: {type(exc).__name__}:[/] {exc} No report was written.")
    except OSError as exc:  # unreadable or unwritable: a permission, a directory where a file belongs, ...
        where = exc.filename or d
        err.print(f"[bold red]exorun-report: cannot read or write {where}:[/] {exc.strerror or exc}.")
    return 2


def _report(d: Path, console: Console, err: Console) -> int:
    if (d / "sessions").is_dir() and ((d / "oracle.jsonl").exists() or (d / "study.json").exists()):
        from exorun.app.study import recompute_study, study_table

        summary = recompute_study(d)
        console.print(study_table(summary))
        console.print(f"report: {d / 'report.md'}", soft_wrap=True)
        return 0
    out = summarize_sweep(d)
    if out["jobs"]:
        console.print(sweep_table(out))
        console.print(f"sweep summary: {d / 'sweep_summary.md'}", soft_wrap=True)
    skipped = out.get("skipped", [])
    if skipped:
        listed = "; ".join(f"{s['file']} {s['problem']}" for s in skipped)
        err.print(
            f"[bold red]exorun-report: {len(skipped)} job summar{'y' if len(skipped) == 1 else 'ies'} left out:[/] "
            f"{listed}. Resume each such job (`exorun resume=<job dir>` rewrites its summary.json from the "
            "records), then run exorun-report again."
        )
        return 2
    if not out["jobs"]:
        err.print(f"[red]exorun-report: no session summaries (*/summary.json) under {d}[/]")
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
