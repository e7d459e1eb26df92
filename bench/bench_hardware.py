"""Device-path benchmark (issue 5), one run: controller step time (both sides, streaming)
vs full-window eager inference; the control loop's achieved rate on the virtual CAN bus
(free-running, and paced in real time at 1 kHz); the CAN bus-time budget per tick.

    python bench/bench_hardware.py
"""

from __future__ import annotations

import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from hydra import compose, initialize_config_dir

import exorun.app.cli  # noqa: F401  (resolvers)
from exorun.app.devices import build_device, weights_path
from exorun.app.factory import build_world
from exorun.control.tcn import StreamingTCN, load_tcn
from exorun.types import Params

CONF = Path(__file__).resolve().parent.parent / "conf"


def stats_us(values: list[float]) -> str:
    a = np.asarray(values) * 1e6
    return f"median {np.median(a):7.1f} µs  p99 {np.percentile(a, 99):7.1f} µs"


def controller_bench() -> None:
    model, _ = load_tcn(weights_path(None))
    rng = np.random.default_rng(0)
    stream = StreamingTCN(model, batch=2, dtype=np.float64)
    xs = rng.normal(0, 1, (5000, 2, 14))
    for x in xs[:500]:
        stream.step(x)
    st = []
    for x in xs:
        t0 = time.perf_counter()
        stream.step(x)
        st.append(time.perf_counter() - t0)
    window = torch.from_numpy(rng.normal(0, 1, (2, 14, 187)).astype(np.float32))
    full = []
    with torch.inference_mode():
        for _ in range(30):
            model(window)
        for _ in range(500):
            t0 = time.perf_counter()
            model(window)
            full.append(time.perf_counter() - t0)
    print("\ncontroller, both sides (batch 2), one new estimate")
    print(f"  full-window eager torch (187 samples)  : {stats_us(full)}   (baseline)")
    print(
        f"  exorun streaming (cached activations)  : {stats_us(st)}   "
        f"speed-up {np.median(full) / np.median(st):.1f}×  (target ≤ 150 µs median, ≤ 500 µs p99)"
    )


def loop_bench() -> None:
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        print("\ncontrol loop on python-can's virtual bus (2 simulated AK80-9, TCN, safety; CAN log off)")
        for label, rate, realtime, seconds in (
            ("free-running (simulated time)", 200.0, False, 10.0),
            ("paced in real time at 1 kHz", 1000.0, True, 5.0),
        ):
            cfg = compose(
                "config",
                overrides=[
                    "hardware=mock",
                    "hardware.can.log=null",
                    f"hardware.rate_hz={rate}",
                    f"hardware.realtime={realtime}",
                ],
            )
            world = build_world(cfg)
            dev = build_device(cfg, world, Path("/tmp"))  # the real device on the simulated rig
            with dev:
                dev.apply(Params(20.0, 0.1))
                t0 = time.perf_counter()
                dev.walk(seconds, "bench")
                wall = time.perf_counter() - t0
            s = dev.stats()
            achieved = s["ticks"] / wall
            print(
                f"  {label:30s}: {achieved:7.0f} ticks/s  tick compute median {s['compute_median_us']:.0f} µs "
                f"p99 {s['compute_p99_us']:.0f} µs  missed {s['missed_deadlines']}/{s['ticks']} "
                f"({s['missed_rate']:.3%})" + (f"  jitter p99 {s['jitter_p99_us']:.0f} µs" if realtime else "")
            )


def can_budget() -> None:
    # Standard 11-bit frame, 8 data bytes: 111 bits + up to 24 stuff bits; 4 frames per tick.
    base, worst = 111, 135
    per_tick = [4 * b / 1e6 for b in (base, worst)]
    print("\nCAN bus time per tick at 1 Mbit/s (2 commands + 2 replies)")
    print(
        f"  {per_tick[0] * 1e3:.2f}–{per_tick[1] * 1e3:.2f} ms  → at most {1 / per_tick[1]:.0f}–{1 / per_tick[0]:.0f} "
        "ticks/s on the bus, whatever the computer does"
    )


if __name__ == "__main__":
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}, "
        f"torch {torch.__version__} ({torch.get_num_threads()} threads)"
    )
    controller_bench()
    loop_bench()
    can_budget()
