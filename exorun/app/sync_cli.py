"""`exorun-sync PATH…`: log exorun runs to MLflow from their files (`exorun.tracking.sync`).

`exorun-sync --worker SPOOL --lock-fd N` is the background sync worker a session with
`tracking.mode=background` starts, detached, when no worker serves its store
(`SYNC_COMMAND`, handed to `BackgroundTracker` by the composition root; `exorun.tracking.worker`).
Every sync writes what it cost (CPU and wall seconds) into the run's `mlflow_sync.json`.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from exorun.errors import CorruptFileError, ExorunError
from exorun.tracking.manifest import MANIFEST, read_sync_marker
from exorun.tracking.remote import check_uri
from exorun.tracking.sync import sync_run
from exorun.tracking.worker import CpuMeter, Worker, idle_seconds

# The background sync: this module run by the interpreter running exorun.
SYNC_COMMAND = (sys.executable, "-m", "exorun.app.sync_cli")


def pending_runs(root: Path) -> tuple[list[Path], list[CorruptFileError]]:
    """Run directories under `root` that have a manifest but no completed sync, and the
    damaged `mlflow_sync.json` files found on the way (those runs are left alone)."""
    pending, damaged = [], []
    for manifest in sorted(root.rglob(MANIFEST)):
        try:
            if read_sync_marker(manifest.parent) is None:
                pending.append(manifest.parent)
        except CorruptFileError as exc:
            damaged.append(exc)
    return pending, damaged


def one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def main(argv: list[str] | None = None) -> int:
    """Exit 0 when every run is in MLflow; 2 when a file or the store needs the operator
    (printed as one line each, no traceback); 1 when MLflow failed otherwise."""
    parser = argparse.ArgumentParser(
        prog="exorun-sync",
        description="Log exorun runs to MLflow from their files (idempotent; a run left half-logged by a kill "
        "is repaired). A run directory is synced even if it was synced before; a parent directory syncs every "
        "run under it not yet synced.",
    )
    parser.add_argument("paths", nargs="*", type=Path, help="run directories, or directories containing them")
    parser.add_argument("--uri", help="tracking URI to log to instead of the one the run recorded")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    parser.add_argument(
        "--allow-remote",
        action="store_true",
        help="allow a --uri off this machine (it receives interactions.jsonl, i.e. every transcript)",
    )
    # The background worker (started by exorun, not by hand): docs/tracking.md.
    parser.add_argument("--worker", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--lock-fd", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    os.umask(0o077)  # what it writes beside the records is participant data too
    if args.worker is not None:
        if args.lock_fd is None or args.paths:
            parser.error("--worker SPOOL takes --lock-fd N and no paths")
        Worker(args.worker, args.lock_fd, sync_run, idle_seconds()).run()
        # Every file the worker wrote is complete (fsynced, renamed into place) and MLflow has
        # committed, so nothing is left to flush: skip the interpreter's teardown, which with
        # mlflow loaded costs ≈0.9 s of CPU (measured), more than the runs a warm worker logs.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(0)
    if not args.paths:
        parser.error("name at least one run directory, or a directory containing them")
    if args.uri:
        try:
            check_uri(args.uri, allow_remote=args.allow_remote, key="--uri")
        except ExorunError as exc:
            print(f"exorun-sync: {one_line(exc)} (for exorun-sync: pass --allow-remote)", file=sys.stderr)
            return 2

    runs: list[Path] = []
    rc = 0
    for path in args.paths:
        if not path.is_dir():
            print(f"exorun-sync: {path} is not a directory", file=sys.stderr)
            return 2
        if (path / MANIFEST).exists():
            runs.append(path)
        elif not any(path.rglob(MANIFEST)):
            print(f"exorun-sync: no exorun run with MLflow tracking under {path}", file=sys.stderr)
            return 2
        else:
            pending, damaged = pending_runs(path)
            runs.extend(pending)
            for exc in damaged:
                print(f"exorun-sync: {one_line(exc)}", file=sys.stderr)
                rc = 2
    if not runs and rc == 0:
        print(f"every run under {', '.join(map(str, args.paths))} is already in MLflow")
        return 0
    meter, logged = CpuMeter(), 0
    for run_dir in runs:
        t0 = time.monotonic()

        def cost(n: int = logged + 1, t0: float = t0) -> dict[str, object]:
            # The first run's figure includes this process's start-up (mlflow's import, the store).
            return {
                "by": "exorun-sync",
                "pid": os.getpid(),
                "cpu_s": round(meter.take(), 4),
                "wall_s": round(time.monotonic() - t0, 4),
                "runs": n,
            }

        try:
            done = sync_run(run_dir.resolve(), args.uri, cost)
        except ExorunError as exc:  # a damaged file or an unusable store: the operator's to fix
            print(f"exorun-sync: {run_dir}: {one_line(exc)}", file=sys.stderr)
            rc = 2
            continue
        except (RuntimeError, OSError, ValueError) as exc:
            print(f"exorun-sync: {run_dir}: {one_line(exc)}", file=sys.stderr)
            rc = max(rc, 1)
            continue
        logged += 1
        if not args.quiet:
            print(
                f"{run_dir}: run {done['run_id']} {done['status']}, {done['iterations']} iterations → {done['uri']} "
                f"({done['sync']['cpu_s']:.2f} s CPU)"
            )
    return rc


if __name__ == "__main__":
    sys.exit(main())
