"""`exorun-report DIR`: the summary of a sweep directory, or the report of a study directory
recomputed from its sessions' interactions.jsonl.

`exorun-report --ope STUDY_DIR [STUDY_DIR ...] framework=NAME [key=value ...]`: off-policy
evaluation — how framework NAME would have done on the studies' logged decisions (IPS, SNIPS,
doubly robust, participant-bootstrap 95 % CIs; docs/ope.md), written to
`<first study dir>/ope_<NAME>.json` (or `--out`).

Exit status: 0 the report was written; 2 it was not, or a sweep job's summary.json was
malformed and left out (one paragraph on stderr names each file; never a traceback)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from rich.console import Console

from exorun.app.sweep import summarize_sweep, sweep_table
from exorun.errors import ConfigError, ExorunError


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="exorun-report", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "directory",
        nargs="+",
        help="a multirun sweep directory or a study run directory (with --ope: study directories and overrides)",
    )
    parser.add_argument("--ope", action="store_true", help="off-policy evaluation of framework=NAME on the studies")
    parser.add_argument(
        "--reward-model", choices=("twin", "none"), default="twin", help="--ope: DR's reward model (default twin)"
    )
    parser.add_argument("--resamples", type=int, default=2000, help="--ope: participant-bootstrap resamples")
    parser.add_argument("--out", type=Path, default=None, help="--ope: the JSON file to write")
    args = parser.parse_args(argv)
    os.umask(0o077)  # a rebuilt summary or report holds participant data: 0600
    console = Console(highlight=False, width=None if Console().is_terminal else 140)
    # soft_wrap: an error stays one paragraph (one line in a log), whatever the terminal width
    err = Console(stderr=True, highlight=False, soft_wrap=True)
    if args.ope:
        return _ope(args, console, err)
    if len(args.directory) != 1 or "=" in args.directory[0]:
        parser.error("pass one directory (overrides and several directories go with --ope)")
    d = Path(args.directory[0])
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


def _ope(args: argparse.Namespace, console: Console, err: Console) -> int:
    from exorun.app import ope

    dirs, overrides = ope.split_arguments(args.directory)
    try:
        if not 100 <= args.resamples <= 100_000:
            raise ConfigError(f"--resamples {args.resamples}: pass 100 to 100000 bootstrap resamples.")
        for d in dirs:
            if not d.is_dir():
                raise ConfigError(f"{d} is not a directory: pass study directories (`exorun protocol=…` wrote them).")
        result = ope.evaluate(dirs, overrides, reward_model=args.reward_model, resamples=args.resamples)
        path = args.out or ope.output_path(dirs, result["target"]["framework"])
        ope.write(result, path)
    except ExorunError as exc:
        err.print(f"[bold red]exorun-report --ope: {type(exc).__name__}:[/] {' '.join(str(exc).split())}")
        return 2
    except ValueError as exc:  # an estimator refused its inputs (exorun.metrics.ope names the problem)
        err.print(f"[bold red]exorun-report --ope: the estimates were refused:[/] {exc}. Nothing was written.")
        return 2
    except OSError as exc:
        err.print(f"[bold red]exorun-report --ope: cannot read or write {exc.filename}:[/] {exc.strerror or exc}.")
        return 2
    for table in ope.ope_table(result):
        console.print(table)
    for note in result["notes"]:
        console.print(f"note: {note}", soft_wrap=True)
    console.print(f"off-policy evaluation: {path}", soft_wrap=True)
    return 0


def _report(d: Path, console: Console, err: Console) -> int:
    if (d / "sessions").is_dir() and ((d / "oracle.jsonl").exists() or (d / "study.json").exists()):
        from exorun.app.study import recompute_study, study_table
        from exorun.records.lock import DirLock

        # The study directory's own lock: a study running (or resuming) there is not reported on
        # half-way, and its summary.json is never written by two processes (LockHeld names the holder).
        with DirLock(d, "run directory"):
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
