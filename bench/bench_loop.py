"""Control-loop deadline benchmark (issue 12): the loop paced in real time on the mock rig (the
real device on the simulated motors and wearer), at 200 Hz and 1 kHz, alone and beside CPU-heavy
loads (a `protocol=pilot` study, a Whisper transcription loop, both), with and without SCHED_FIFO
priority, each for `--seconds` (≥ 10 s) after a 1 s warm-up.

The baseline, measured in the same run: the loop as a thread of the session's process (what
`hardware.loop.process=false` still does), beside the same loads while the session's own Python
work (a busy thread, as the VLM client, MLflow and the console are) shares its interpreter.

    python bench/bench_loop.py              # the full table (≈ 8 min on 2 cores)
    python bench/bench_loop.py --quick      # 200 Hz and 1 kHz alone and beside the study, 10 s each
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import sys
import threading
from collections.abc import Iterator
from pathlib import Path
from tempfile import TemporaryDirectory

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from hydra import compose, initialize_config_dir
from loads import both, study_load, whisper_load

import exorun.app.cli  # noqa: F401  (resolvers)
from exorun.app.config import shipped_conf
from exorun.app.devices import build_device
from exorun.app.factory import build_world
from exorun.device.channel import COL
from exorun.device.realtime import RealtimeRequest, apply_realtime, reset_realtime
from exorun.types import Params

WARMUP_S = 1.0
# Scheduling of the loop: (SCHED_FIFO priority, nice, slice µs). "nice -10 slice 100" is the shipped
# default when FIFO is off or refused (exorun/device/realtime.py); "nice -10" the same with the
# kernel's own slice (the previous default); "nice 0" what any process gets; "FIFO 80" the shipped
# default with privilege.
MODES = {
    "nice 0": (0, 0, 0),
    "nice -10": (0, -10, 0),
    "nice -10 slice 100": (0, -10, 100),
    "FIFO 80": (80, -10, 100),
}
NO_RT = "nice -10 slice 100"  # the shipped default without real-time privilege
BASELINE_MODES = ("nice 0", "FIFO 80")  # the old design had no nice setting


def _cfg(rate_hz: float, mode: str, in_process: bool):
    priority, nice, slice_us = MODES[mode]
    overrides = [
        "tracking=none",
        "hardware=mock",
        "hardware.realtime=true",
        "hardware.can.log=null",
        f"hardware.rate_hz={rate_hz}",
        f"hardware.loop.priority={priority}",
        f"hardware.loop.nice={nice}",
        f"hardware.loop.slice_us={slice_us}",
        f"hardware.loop.process={not in_process}",
    ]
    with initialize_config_dir(config_dir=str(shipped_conf()), version_base="1.3"):
        return compose("config", overrides=overrides)


def _figures(latency_s: np.ndarray, compute_s: np.ndarray, ticks: int, missed: int, elapsed_s: float) -> dict:
    return {
        "achieved_hz": ticks / elapsed_s,
        "missed_pct": 100.0 * missed / max(1, ticks),
        "jitter_p99_us": float(np.percentile(np.abs(latency_s - np.median(latency_s)), 99) * 1e6),
        "latency_p99_us": float(np.percentile(latency_s, 99) * 1e6),
        "compute_median_us": float(np.median(compute_s) * 1e6),
    }


def run_process(rate_hz: float, mode: str, seconds: float, run_dir: Path) -> dict:
    """The product path: the loop in its own process; figures from its telemetry."""
    cfg = _cfg(rate_hz, mode, in_process=False)
    device = build_device(cfg, build_world(cfg), run_dir)
    device.notify = lambda text: None  # the table says it
    with device:
        device.apply(Params(20.0, 0.1))
        device.walk(WARMUP_S, "warm-up")
        before = device.telemetry()
        device.walk(seconds, "measured")
        rows = device.telemetry()
        got = device.info.get("realtime") or {}
    assert device.ring.dropped == 0, "the benchmark lost telemetry rows"
    missed = int(rows[-1, COL["missed_total"]] - before[-1, COL["missed_total"]])
    elapsed = float(rows[-1, COL["t_s"]] - before[-1, COL["t_s"]])
    out = _figures(rows[:, COL["latency_s"]], rows[:, COL["compute_s"]], len(rows), missed, elapsed)
    granted = _granted(got.get("scheduler", "?"), got.get("priority"), got.get("nice"), got.get("slice_us"))
    return {**out, "scheduler": granted}


def run_thread(rate_hz: float, mode: str, seconds: float, run_dir: Path) -> dict:
    """The baseline: the loop ticking on the calling thread of this (busy) process."""
    cfg = _cfg(rate_hz, mode, in_process=True)
    mock = build_device(cfg, build_world(cfg), run_dir)
    priority, _, _ = MODES[mode]
    rt = priority > 0
    got = apply_realtime(RealtimeRequest(priority=priority)) if rt else None
    try:
        with mock:
            stats = mock.device.loop.stats
            mock.apply(Params(20.0, 0.1))
            mock.walk(WARMUP_S, "warm-up")
            ticks, missed, n = stats.ticks, stats.missed, len(stats.latency_s)
            mock.walk(seconds, "measured")
            latency = np.asarray(stats.latency_s)[n:]
            compute = np.asarray(stats.compute_s)[-len(latency) :]
            out = _figures(latency, compute, stats.ticks - ticks, stats.missed - missed, stats.elapsed_s)
    finally:
        if rt:
            reset_realtime()
    return {**out, "scheduler": _granted(got.scheduler, got.priority, 0) if got else "SCHED_OTHER nice 0"}


def _granted(scheduler: str, priority: int | None, nice: int | None, slice_us: float | None = None) -> str:
    if scheduler == "SCHED_FIFO":
        return f"{scheduler} {priority}"
    return f"{scheduler} nice {nice}" + (f" slice {slice_us:g} µs" if slice_us else "")


@contextlib.contextmanager
def busy_session() -> Iterator[None]:
    """The session's own Python work beside the loop: a thread encoding and decoding records."""
    stop = threading.Event()
    record = {"transcript": "a bit more push on the stairs please " * 4, "params": [12.5, 0.1] * 50}

    def work() -> None:
        while not stop.is_set():
            json.loads(json.dumps(record))

    thread = threading.Thread(target=work, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()


LOADS = {
    "alone": lambda: contextlib.nullcontext(),
    "study": study_load,
    "whisper": whisper_load,
    "study + whisper": both,
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    if args.seconds < 10:
        ap.error("--seconds must be at least 10 (the issue's measurement window)")
    loads = ("alone", "study") if args.quick else tuple(LOADS)
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}, "
        f"uid {os.getuid()}; loop on the mock rig (2 simulated AK80-9 on a virtual bus, TCN, safety; CAN log off); "
        f"{args.seconds:.0f} s per row after {WARMUP_S:.0f} s warm-up"
    )
    results: list[tuple[str, str, float, str, dict]] = []
    with TemporaryDirectory() as tmp:
        for load_name in loads:
            with LOADS[load_name]() as load:
                placements = [("own process", run_process)]
                if load_name == loads[-1]:  # the baseline, beside the heaviest load, with a busy session
                    placements.append(("session thread", run_thread))
                for rate in (200.0, 1000.0):
                    for mode in MODES:
                        for where, run in placements:
                            if where == "session thread" and mode not in BASELINE_MODES:
                                continue
                            ctx = busy_session() if where == "session thread" or load_name == loads[-1] else None
                            with ctx or contextlib.nullcontext():
                                r = run(rate, mode, args.seconds, Path(tmp))
                            label = load_name + (" + busy session" if ctx else "")
                            results.append((label, where, rate, mode, r))
                            print(_row(*results[-1]), flush=True)
            if load is not None:  # counted on exit: it ran all along
                ran = load if isinstance(load, tuple) else (load,)
                print("   load ran: " + "; ".join(x.summary() for x in ran), flush=True)
    print()
    _targets(results)


def _row(load: str, where: str, rate: float, mode: str, r: dict) -> str:
    return (
        f"{load:30s} {where:15s} {rate:6.0f} Hz  {mode:18s} (got {r['scheduler']:31s})  "
        f"achieved {r['achieved_hz']:7.1f} Hz  missed {r['missed_pct']:7.3f} %  "
        f"jitter p99 {r['jitter_p99_us']:7.0f} µs  "
        f"latency p99 {r['latency_p99_us']:7.0f} µs  compute median {r['compute_median_us']:5.0f} µs"
    )


def _targets(results: list[tuple[str, str, float, str, dict]]) -> None:
    """The issue's targets against this run's rows (loaded rows only, the product path)."""
    own = [(load, rate, mode, r) for load, where, rate, mode, r in results if where == "own process"]
    loaded = [x for x in own if x[0] != "alone"]

    def worst(rate: float, mode: str) -> float:
        return max(r["missed_pct"] for _, ra, m, r in loaded if ra == rate and m == mode)

    medians = [r["compute_median_us"] for *_, r in own]
    checks = [
        ("200 Hz beside the load, no RT priority (nice -10 slice 100): < 0.1 %", worst(200.0, NO_RT), 0.1),
        ("  the same with the kernel's slice, nice -10 (for comparison)", worst(200.0, "nice -10"), 0.1),
        ("  the same at nice 0 (for comparison)", worst(200.0, "nice 0"), 0.1),
        ("200 Hz beside the load, SCHED_FIFO: 0 missed", worst(200.0, "FIFO 80"), 0.0),
        ("1 kHz beside the load, SCHED_FIFO: < 1 % missed", worst(1000.0, "FIFO 80"), 1.0),
        ("median tick compute ≤ 300 µs (virtual bus), worst row", max(medians), 300.0),
    ]
    print("targets (worst loaded row of the loop process, missed in %):")
    for text, value, limit in checks:
        ok = value <= limit if limit == 0.0 or "compute" in text else value < limit
        print(f"  {'met ' if ok else 'MISS'}  {text:70s} {value:8.3f}")
    base = [(load, rate, mode, r) for load, where, rate, mode, r in results if where == "session thread"]
    for load, rate, mode, r in base:
        new = next(x for lo, ra, m, x in own if lo == load and ra == rate and m == mode)
        print(
            f"  baseline, {load}, {rate:.0f} Hz, {mode}: session thread {r['missed_pct']:.3f} % missed "
            f"vs own process {new['missed_pct']:.3f} %"
        )


if __name__ == "__main__":
    main()
