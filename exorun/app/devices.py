"""Build the session's device from config, whatever `hardware.kind` says: `sim` (the
decision-level `SimExo`), `mock` (the real device on the simulated rig) or `exo` (the real
device on socketcan).

For `mock` and `exo` the control loop runs in its own process (`hardware.loop.process`, the
default; `exorun.device.loop_process`): the session gets a `LoopProcess`, and the loop process
calls `build_mock_in_loop` / `build_exo_in_loop` here to build the device it alone owns. torch
and python-can load only where they are needed."""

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
    from exorun.device.loop_process import LoopProcess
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
    if bool(h.loop.process):
        return build_loop_process(cfg, world, run_dir)
    controller = build_controller(cfg)  # a bad weights file is refused before any bus is opened
    if h.kind == "mock":
        if world is None:
            raise ValueError("hardware=mock's wearer walks the simulated world")
        return build_mock(cfg, world, run_dir, controller)
    return build_exo(cfg, run_dir, controller)


def build_loop_process(cfg: DictConfig, world: SimWorld | None, run_dir: Path) -> LoopProcess:
    """The control loop in its own process, started and built (motors not yet enabled): a
    refused config (weights, limits, a CAN interface that is down) raises here."""
    from omegaconf import OmegaConf

    from exorun.device.loop_process import LoopProcess, LoopSpec
    from exorun.device.realtime import RealtimeRequest

    h, loop = cfg.hardware, cfg.hardware.loop
    # Plain data crosses the spawn: the hardware and motor groups, resolved.
    plain = {k: OmegaConf.to_container(cfg[k], resolve=True) for k in ("hardware", "motor")}
    if h.kind == "mock":
        if world is None:
            raise ValueError("hardware=mock's wearer walks the simulated world")
        build, args = build_mock_in_loop, (plain, world, str(run_dir))
        scene = lambda: (world.scene.task, world.scene.environment)  # noqa: E731  (the rig mirrors it)
    else:
        build, args, scene = build_exo_in_loop, (plain, str(run_dir)), None
    try:
        rt = RealtimeRequest(
            int(loop.priority),
            loop.cpu,
            bool(loop.lock_memory),
            bool(loop.gc_freeze),
            int(loop.nice),
            int(loop.get("slice_us", 0)),  # a run recorded before the key existed: the kernel's slice
        )
    except ValueError as exc:
        raise ConfigError(f"`hardware.loop`: {exc}") from None
    spec = LoopSpec(
        build,
        args,
        realtime=bool(h.realtime),
        rate_hz=float(h.rate_hz),
        scale_max_pct=float(h.scale_max_pct),
        delay_max_s=float(h.delay_max_s),
        rt=rt,
        session_timeout_s=float(loop.session_timeout_s),
        loop_timeout_s=float(loop.loop_timeout_s),
        warn_missed_rate=float(loop.warn_missed_rate),
    )
    return LoopProcess(spec, kind=str(h.kind), scene=scene).start()


def build_mock_in_loop(plain: dict[str, Any], world: SimWorld, run_dir: str) -> tuple[MockExo, ExoDevice]:
    """In the loop process: the real device on the simulated rig (and the device itself)."""
    from omegaconf import OmegaConf

    cfg = OmegaConf.create(plain)
    mock = build_mock(cfg, world, Path(run_dir), build_controller(cfg))
    return mock, mock.device


def build_exo_in_loop(plain: dict[str, Any], run_dir: str) -> tuple[ExoDevice, ExoDevice]:
    """In the loop process: the real device on socketcan."""
    from omegaconf import OmegaConf

    device = build_exo(OmegaConf.create(plain), Path(run_dir))
    return device, device


def build_mock(cfg: DictConfig, world: SimWorld, run_dir: Path, controller: AssistController) -> MockExo:
    """The real device on the simulated rig (`exorun.sim.rig`). On a private channel (the
    default) the two ends are a loopback pair, with no frame copied on the way; on a named
    `hardware.can.channel`, python-can's virtual bus, which another tool on that channel sees."""
    from exorun.sim.rig import MockExo, MockRig, virtual_channel

    h = cfg.hardware
    interface = "virtual" if h.can.channel else "loopback"
    channel = str(h.can.channel or virtual_channel())
    rig = MockRig(
        world,
        motor_specs(h),
        motor_ranges(cfg.motor),
        float(h.rate_hz),
        float(h.mass_kg),
        channel,
        interface=interface,
        controller=controller,  # what the wearer feels is measured against its estimate (world.felt)
    )
    try:
        device = build_exo(cfg, run_dir, controller, bus=rig.device_bus, imu=rig.imu, before_collect=rig.step)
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
    # The kernel stamps what socketcan receives with the wall-clock time (MotorPair keeps it);
    # other interfaces' hardware clocks need not be Unix time, and a simulated bus's never is.
    bus_stamps_rx = bus is None and str(h.can.interface) == "socketcan"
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
            bus_stamps_rx=bus_stamps_rx,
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
    from exorun.control.tcn import StreamingTCN, load_tcn_arrays
    from exorun.safety import SafetyConfig

    h = cfg.hardware
    path = weights_path(h.controller.weights)
    try:  # read without torch (a 2 s import): the loop process never loads it
        state, config, _meta = load_tcn_arrays(path)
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
        StreamingTCN.from_state(state, config, batch=2),
        float(h.rate_hz),
        safety,
        lowpass_hz=float(h.controller.lowpass_hz),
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
