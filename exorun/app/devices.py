"""Build `hardware=mock` and `hardware=exo` devices from config."""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

import can
from omegaconf import DictConfig

from exorun.control.loop import AssistController
from exorun.control.tcn import StreamingTCN, load_tcn
from exorun.device.exo import ExoDevice, socketcan_is_up, virtual_channel
from exorun.errors import ConfigError, DeviceFault
from exorun.hardware.imu import ImuReader
from exorun.sim.gait_imu import GaitImuReader
from exorun.hardware.mit_codec import MotorRanges
from exorun.hardware.motor import MotorPair, MotorSpec
from exorun.safety import SafetyConfig
from exorun.sim.motors import SimulatedAK80
from exorun.sim.world import SimWorld

DEMO_WEIGHTS = "tcn_synthetic_demo.pt"


def motor_ranges(m: DictConfig) -> MotorRanges:
    return MotorRanges(
        *m.p_range_rad,
        *m.v_range_rad_s,
        *m.kp_range,
        *m.kd_range,
        *m.t_range_nm,
        temperature_offset_c=int(m.temperature_offset_c),
    )


def weights_path(weights: str | None) -> Path:
    if weights:
        path = Path(weights)
        if not path.is_file():
            raise ConfigError(f"`hardware.controller.weights` = {weights} does not exist.")
        return path
    return Path(str(resources.files("exorun.control").joinpath("weights", DEMO_WEIGHTS)))


def build_exo(cfg: DictConfig, world: SimWorld | None, run_dir: Path) -> ExoDevice:
    h = cfg.hardware
    ranges = motor_ranges(cfg.motor)
    specs = [MotorSpec(int(m.id), str(m.side), float(m.sign)) for m in h.motors]
    path = weights_path(h.controller.weights)
    try:
        model, _meta = load_tcn(path)
    except Exception as exc:  # not a TCN checkpoint (or a damaged one): say which file, not the unpickler
        raise ConfigError(
            f"`hardware.controller.weights` = {path} is not a TCN checkpoint exorun can load "
            f"({type(exc).__name__}: {str(exc)[:200]}). Save one with exorun.control.tcn.save_tcn."
        ) from None
    rate = float(h.rate_hz)
    safety = SafetyConfig(
        float(h.safety.torque_limit_nm),
        float(h.safety.watchdog_s),
        float(h.safety.fade_s),
        float(h.safety.ramp_s),
    )
    controller = AssistController(StreamingTCN(model, batch=2), rate, safety, lowpass_hz=float(h.controller.lowpass_hz))
    sim_motors: list[SimulatedAK80] = []
    extra: list[can.BusABC] = []
    imu: ImuReader
    if h.kind == "mock":
        assert world is not None
        channel = str(h.can.channel or virtual_channel())
        bus = can.Bus(interface="virtual", channel=channel)
        motor_bus = can.Bus(interface="virtual", channel=channel)  # the motors' side of the wire
        extra.append(motor_bus)
        sim_motors = [SimulatedAK80(motor_bus, spec.motor_id, ranges) for spec in specs]
        imu = GaitImuReader(world, rate, float(h.mass_kg))
    else:
        channel = str(h.can.channel)
        if not socketcan_is_up(channel):
            raise DeviceFault(
                f"CAN interface {channel} is down or missing. Bring it up with "
                f"`sudo ip link set {channel} up type can bitrate {int(h.can.bitrate)}` and check the wiring; "
                "exorun will not start the exoskeleton without it."
            )
        imu = _lab_imu(h)
        bus = can.Bus(interface=str(h.can.interface), channel=channel, bitrate=int(h.can.bitrate))
    log = None
    if h.can.log:
        log = can.Logger(str(_unused_log_path(run_dir / str(h.can.log))))
    motors = MotorPair(
        bus,
        specs,
        ranges,
        float(h.can.reply_timeout_s),
        float(cfg.motor.max_temperature_c),
        listeners=[log] if log else [],
        torque_limit_nm=safety.torque_limit_nm,
    )
    return ExoDevice(
        motors,
        controller,
        imu,
        rate,
        float(h.scale_max_pct),
        float(h.delay_max_s),
        realtime=bool(h.realtime),
        sim_motors=sim_motors,
        can_log=log,
        extra_buses=extra,
        kind=str(h.kind),
    )


def _unused_log_path(path: Path) -> Path:
    """`path`, or the first free `<stem>.resume-N<suffix>` beside it: the logger truncates what it
    opens, and a resumed run's CAN log must keep the traffic sent before the kill."""
    candidate, n = path, 0
    while candidate.exists() or candidate.is_symlink():  # a dangling link too: never write through it
        n += 1
        candidate = path.with_name(f"{path.stem}.resume-{n}{path.suffix}")
    return candidate


def _lab_imu(h: DictConfig) -> Any:
    target = h.get("imu", {}).get("_target_")
    if not target:
        raise ConfigError(
            "`hardware.imu._target_` is not set: exorun ships no driver for the exoskeleton's IMU/encoder board. "
            "Implement exorun.hardware.imu.ImuReader for it and pass hardware.imu._target_=your.module.Reader."
        )
    from hydra.utils import instantiate

    return instantiate(h.imu)
