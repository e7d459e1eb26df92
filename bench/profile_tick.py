"""Per-tick compute of the control loop on the simulated rig (`hardware=mock`), one run: the
device built as `build_mock` builds it (the rig's own loopback bus, or python-can's virtual
bus with `--virtual`), ≥ 10,000 ticks of `device.loop.tick` in accelerated time, the median
and p99 tick compute, a cProfile top-15, and the controller step alone for comparison.

    python bench/profile_tick.py [--ticks 20000] [--virtual] [--dtype float32|float64]
"""

from __future__ import annotations

import argparse
import cProfile
import os
import platform
import pstats
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from hydra import compose, initialize_config_dir

import exorun.app.cli  # noqa: F401  (resolvers)
from exorun.app.devices import build_controller, build_exo, motor_ranges, motor_specs
from exorun.app.factory import build_world
from exorun.sim.rig import MockExo, MockRig, virtual_channel
from exorun.types import Params

CONF = Path(__file__).resolve().parent.parent / "conf"


def stats_us(values: np.ndarray) -> str:
    a = np.asarray(values) * 1e6
    return f"median {np.median(a):7.1f} µs  p99 {np.percentile(a, 99):7.1f} µs"


def build(virtual: bool, dtype: str | None) -> MockExo:
    """The mock device, as `exorun.app.devices.build_mock` wires it."""
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("config", overrides=["hardware=mock", "hardware.can.log=null"])
    world = build_world(cfg)
    controller = build_controller(cfg)
    if dtype is not None:  # the same weights in another precision
        from exorun.control.tcn import StreamingTCN

        old = controller.tcn
        controller.tcn = StreamingTCN.from_state(old.state, old.config, batch=2, dtype=np.dtype(dtype))
    h = cfg.hardware
    rig = MockRig(
        world,
        motor_specs(h),
        motor_ranges(cfg.motor),
        float(h.rate_hz),
        float(h.mass_kg),
        virtual_channel(),
        interface="virtual" if virtual else "loopback",
    )
    bus = rig.device_bus
    run_dir = Path(tempfile.mkdtemp(prefix="exorun-profile-"))
    device = build_exo(cfg, run_dir, controller, bus=bus, imu=rig.imu, before_collect=rig.step)
    return MockExo(device, rig)


def run_ticks(mock: MockExo, n: int) -> np.ndarray:
    """n ticks of the device's loop in accelerated time; their compute times (s)."""
    dev = mock.device
    loop = dev.loop
    start = len(loop.stats.compute_s)
    for _ in range(n):
        loop.tick(dev.now_s)
        loop.stats.ticks += 1
        dev.now_s += loop.period_s
    return np.asarray(list(loop.stats.compute_s)[start:])


def controller_alone(mock: MockExo, n: int) -> np.ndarray:
    """The controller step alone on the gait's inputs (a fresh reader, the same world)."""
    from exorun.sim.gait_imu import GaitImuReader

    c = mock.device.controller
    imu = GaitImuReader(mock.rig.world, mock.device.rate_hz)
    inputs = [imu.read(0.0)[:2] for _ in range(n)]
    out = np.empty(n)
    for i, (right, left) in enumerate(inputs):
        t0 = time.perf_counter()
        c.step(right, left, i * 0.005)
        out[i] = time.perf_counter() - t0
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=20_000)
    ap.add_argument("--virtual", action="store_true", help="python-can's virtual bus instead of the loopback")
    ap.add_argument("--dtype", choices=["float32", "float64"], default=None, help="rebuild the TCN in this dtype")
    ap.add_argument("--no-profile", action="store_true")
    args = ap.parse_args()
    n = max(10_000, args.ticks)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}")
    mock = build(args.virtual, args.dtype)
    bus = type(mock.device.motors.bus).__name__
    with mock:
        mock.apply(Params(20.0, 0.1))
        run_ticks(mock, 1000)  # warm-up: ramp settled, caches hot
        ticks = run_ticks(mock, n)
        print(f"\ntick compute, {n} ticks on {bus} (device.loop.tick, accelerated time)")
        print(f"  {stats_us(ticks)}")
        if not args.no_profile:
            prof = cProfile.Profile()
            prof.enable()
            run_ticks(mock, n)
            prof.disable()
            print(f"\ncProfile, {n} more ticks (profiler overhead inflates every figure), top 15 by own time")
            pstats.Stats(prof).sort_stats("tottime").print_stats(15)
    ctl = controller_alone(mock, n)
    print(f"controller step alone (AssistController.step, {type(mock.device.controller.tcn).__name__})")
    print(f"  {stats_us(ctl)}")


if __name__ == "__main__":
    main()
