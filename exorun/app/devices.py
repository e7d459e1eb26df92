"""Build the session's device from config, whatever `hardware.kind` says: `sim` (the
decision-level `SimExo`), `mock` (the real device on the simulated rig) or `exo` (the real
device on socketcan). torch and python-can load only for the two that need them."""

from __future__ import annotations

from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

from omegaconf import DictConfig

from exorun.errors import ConfigError, DeviceFault

if TYPE_CHECKING:
    import can

    from exorun.control.loop import AssistController
    from exorun.device.base import Device
    from exorun.device.exo import ExoDevice
    from exorun.hardware.imu import ImuReader
    from exorun.hardware.mit_codec import MotorRanges
    from exorun.hardware.motor import MotorSpec
    from exorun.sim.rig import MockExo
    from exorun.sim.world import SimWorld

DEMO_WEIGHTS = "tcn_synthetic_demo.pt"


def build_device(cfg: DictConfig, world: SimWorld | None, run_dir: Path) -> Device:
    """The device `cfg.hardware` names; `world` (the simulated one) may be None for `exo`."""
    h = cfg.hardware
    if h.kind == "sim":
        from exorun.sim.device import SimExo

        if world is None:
            raise ValueError("hardware=sim reads the simulated world")
        return SimExo(world, float(h.imu_rate_hz), float(h.scale_max_pct), float(h.delay_max_s))
    run_dir.mkdir(parents=True, exist_ok=True)
    controller = build_controller(cfg)  # a bad weights file is refused before any bus is opened
    if h.kind == "mock":
        if world is None:
            raise ValueError("hardware=mock's wearer walks the simulated world")
        return build_mock(cfg, world, run_dir, controller)
    return build_exo(cfg, run_dir, controller)


def build_mock(cfg: DictConfig, world: SimWorld, run_dir: Path, controller: AssistController) -> MockExo:
    """The real device on the simulated rig (`exorun.sim.rig`), over a private virtual bus."""
    import can

    from exorun.sim.rig import MockExo, MockRig, virtual_channel

    h = cfg.hardware
    channel = str(h.can.channel or virtual_channel())
    bus = can.Bus(interface="virtual", channel=channel)
    try:
        rig = MockRig(world, motor_specs(h), motor_ranges(cfg.motor), float(h.rate_hz), float(h.mass_kg), channel)
    except BaseException:  # refused: the bus it would have talked on is closed too
        bus.shutdown()
        raise
    try:
        device = build_exo(cfg, run_dir, controller, bus=bus, imu=rig.imu, before_collect=rig.step)
    except BaseException:
        rig.close()
        raise
    return MockExo(device, rig)


def build_exo(
    cfg: DictConfig,
    run_dir: Path,
    controller: AssistController | None = None,
    *,
    bus: can.BusABC | None = None,
    imu: ImuReader | None = None,
    before_collect: Callable[[float], None] | None = None,
) -> ExoDevice:
    """The real device. On `bus` and `imu` when given (the mock rig's, with its `before_collect`);
    else on `hardware.can` (socketcan, refused while the interface is down) with the lab's IMU."""
    import can

    from exorun.device.exo import ExoDevice, socketcan_is_up
    from exorun.hardware.motor import MotorPair

    h = cfg.hardware
    controller = controller or build_controller(cfg)
    if bus is None:
        channel = str(h.can.channel)
        if not socketcan_is_up(channel):
            raise DeviceFault(
                f"CAN interface {channel} is down or missing. Bring it up with "
                f"`sudo ip link set {channel} up type can bitrate {int(h.can.bitrate)}` and check the wiring; "
                "exorun will not start the exoskeleton without it."
            )
        imu = _lab_imu(h)
        bus = can.Bus(interface=str(h.can.interface), channel=channel, bitrate=int(h.can.bitrate))
    assert imu is not None, "a bus was given without the IMU reader beside it"
    log = None
    try:
        if h.can.log:
            log = can.Logger(str(_unused_log_path(run_dir / str(h.can.log))))
        motors = MotorPair(
            bus,
            motor_specs(h),
            motor_ranges(cfg.motor),
            float(h.can.reply_timeout_s),
            float(cfg.motor.max_temperature_c),
            listeners=[log] if log else [],
            torque_limit_nm=controller.safety.torque_limit_nm,
        )
        return ExoDevice(
            motors,
            controller,
            imu,
            float(h.rate_hz),
            float(h.scale_max_pct),
            float(h.delay_max_s),
            realtime=bool(h.realtime),
            can_log=log,
            before_collect=before_collect,
        )
    except BaseException:  # refused: nothing is left open
        if log is not None:
            log.stop()
        bus.shutdown()
        raise


def build_controller(cfg: DictConfig) -> AssistController:
    """The TCN biotorque controller and its safety limits from `hardware`."""
    from exorun.control.loop import AssistController
    from exorun.control.tcn import StreamingTCN, load_tcn
    from exorun.safety import SafetyConfig

    h = cfg.hardware
    path = weights_path(h.controller.weights)
    try:
        model, _meta = load_tcn(path)
    except Exception as exc:  # not a TCN checkpoint (or a damaged one): say which file, not the unpickler
        raise ConfigError(
            f"`hardware.controller.weights` = {path} is not a TCN checkpoint exorun can load "
            f"({type(exc).__name__}: {str(exc)[:200]}). Save one with exorun.control.tcn.save_tcn."
        ) from None
    safety = SafetyConfig(
        float(h.safety.torque_limit_nm),
        float(h.safety.watchdog_s),
        float(h.safety.fade_s),
        float(h.safety.ramp_s),
    )
    return AssistController(
        StreamingTCN(model, batch=2), float(h.rate_hz), safety, lowpass_hz=float(h.controller.lowpass_hz)
    )


def motor_specs(h: DictConfig) -> list[MotorSpec]:
    from exorun.hardware.motor import MotorSpec

    return [MotorSpec(int(m.id), str(m.side), float(m.sign)) for m in h.motors]


def motor_ranges(m: DictConfig) -> MotorRanges:
    from exorun.hardware.mit_codec import MotorRanges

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
