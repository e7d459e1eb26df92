"""Device-path benchmark (issue 5), one run: controller step time (both sides, streaming)
vs full-window eager inference done fairly (valid convolutions over the 187-sample window, the
last output only, the streaming path's float64, one thread), beside the old baseline (all 187
outputs, float32, torch's default threads); the control loop's achieved rate on the virtual CAN
bus (free-running, and paced in real time at 1 kHz); the CAN bus-time budget per tick.

numpy's BLAS and torch run on one thread (stated on the machine line) except in the old-baseline
row, which keeps torch's default; repetitions interleaved, wall and CPU time, median (min–max).

    python bench/bench_hardware.py
"""

from __future__ import annotations

import copy
import os
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import measure
from hydra import compose, initialize_config_dir

import exorun.app.cli  # noqa: F401  (resolvers)
from exorun.app.devices import build_device, weights_path
from exorun.app.factory import build_world
from exorun.control.tcn import StreamingTCN, load_tcn
from exorun.types import Params

CONF = Path(__file__).resolve().parent.parent / "conf"
TORCH_DEFAULT_THREADS = torch.get_num_threads()  # before pin_threads: the old baseline's setting
WINDOW, REPEATS = 187, 11


def valid_last_output(model: torch.nn.Module, window: torch.Tensor) -> torch.Tensor:
    """The model's last output from a window of exactly its receptive field: every convolution
    unpadded ("valid"), so each layer computes only positions the last output depends on (a
    187-sample window shrinks to one), the residual cropped to match. Equal to `model(window)[:, -1]`."""
    h = (window - model.input_mean[None, :, None]) / model.input_std[None, :, None]
    for block in model.blocks:
        y = h
        for conv in block.convs:
            y = torch.relu(torch.nn.functional.conv1d(y, conv.weight, conv.bias, dilation=conv.dilation))
        res = h if block.downsample is None else block.downsample(h)
        h = torch.relu(y + res[..., -y.shape[-1] :])
    return model.head(h[..., -1]).squeeze(-1) * model.output_scale_nm


def block_of(
    step: Callable[[], object], calls: int, threads: int, per_call: list[float]
) -> Callable[[], measure.Sample]:
    """One repetition: `calls` calls of `step` under `threads` torch threads; wall and CPU per call
    (each call's wall also appended to `per_call`, for the p99)."""

    def run() -> measure.Sample:
        torch.set_num_threads(threads)
        time.sleep(0.02)  # let the last case's OpenMP/BLAS workers stop spinning: not this case's CPU

        def calls_() -> None:
            for _ in range(calls):
                t0 = time.perf_counter()
                step()
                per_call.append(time.perf_counter() - t0)

        s = measure.timed(calls_)
        return measure.Sample(s.wall_s / calls, s.cpu_s / calls)

    return run


def controller_bench() -> None:
    model, _ = load_tcn(weights_path(None))
    model64 = copy.deepcopy(model).double()
    assert model.cfg.receptive_field == WINDOW
    rng = np.random.default_rng(0)
    xs = rng.normal(0, 1, (5000, 2, 14))
    stream = StreamingTCN(model, batch=2, dtype=np.float64)  # what the device runs (float64, batch 2)
    for x in xs[:WINDOW]:
        last = stream.step(x).copy()
    window64 = torch.from_numpy(np.ascontiguousarray(xs[:WINDOW].transpose(1, 2, 0)))  # (2, 14, 187)
    window32 = window64.float()
    with torch.inference_mode():
        gap = max(
            float(np.abs(valid_last_output(model64, window64).numpy() - last).max()),
            float(np.abs(model64(window64)[:, -1].numpy() - last).max()),
        )
        ticks = iter(np.resize(xs, (10**6, 2, 14)))  # the streaming path sees a new sample every call
        old, fair, fair32, ours = (
            f"old baseline: all {WINDOW} outputs, f32, {TORCH_DEFAULT_THREADS} threads",
            "eager torch, valid window, last output, f64, 1 thread",
            "  the same in f32 (for comparison)",
            "exorun streaming (cached activations), f64",
        )
        per_call: dict[str, list[float]] = {old: [], fair: [], fair32: [], ours: []}
        cases = {  # calls per repetition: ≈ 10–30 ms each on a quiet machine
            old: block_of(lambda: model(window32), 10, TORCH_DEFAULT_THREADS, per_call[old]),
            fair: block_of(lambda: valid_last_output(model64, window64), 20, 1, per_call[fair]),
            fair32: block_of(lambda: valid_last_output(model, window32), 20, 1, per_call[fair32]),
            ours: block_of(lambda: stream.step(next(ticks)), 300, 1, per_call[ours]),
        }
        for case in cases.values():  # warm-up: first calls allocate and fill caches
            case()
        for calls in per_call.values():
            calls.clear()
        print(f"\n{measure.machine_line(threads=1)}")
        got = measure.interleaved(cases, REPEATS)
        torch.set_num_threads(1)
    med = {name: measure.median([s.wall_s for s in samples]) for name, samples in got.items()}
    print(
        f"controller, both sides (batch 2), one new estimate; µs per call: median (min–max) of {REPEATS} "
        f"interleaved repetitions, p99 over all calls; streaming equals the full window to {gap:.1e}"
    )
    for name, note in (
        (old, f"exorun {med[old] / med[ours]:.1f}× faster (the old figure)"),
        (fair, "(baseline)"),
        (fair32, f"exorun {med[fair32] / med[ours]:.1f}× faster"),
        (ours, f"{med[fair] / med[ours]:.1f}× faster  (target ≤ 150 µs median, ≤ 500 µs p99)"),
    ):
        wall, cpu = (measure.spread([getattr(s, k) for s in got[name]], 1e6, ".1f") for k in ("wall_s", "cpu_s"))
        p99 = np.percentile(per_call[name], 99) * 1e6
        print(f"  {name:46s}: wall {wall:24}  CPU {cpu:24}  p99 {p99:7.1f}  {note}")
    print(f"  {measure.machine_line()}")
    for base, case, note in (
        (fair, "controller step, both sides", "same work and dtype: the last output, f64, 1 thread each"),
        (old, "controller step, old baseline", f"{WINDOW} outputs in f32 on {TORCH_DEFAULT_THREADS} torch threads"),
    ):
        measure.record(
            "hardware", case, baseline=base.removeprefix("old baseline: "),
            baseline_value=med[base], value=med[ours], unit="s", note=note,
        )  # fmt: skip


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
        f"torch {torch.__version__} ({TORCH_DEFAULT_THREADS} threads by default), numpy {np.__version__}"
    )
    measure.pin_threads(1)  # BLAS, OpenMP and torch: one thread unless a row says otherwise
    controller_bench()
    print(f"\n{measure.machine_line(threads=1)}")
    loop_bench()
    can_budget()
