"""The device path: MIT codec vectors, driver ↔ simulated AK80-9 over python-can's virtual
bus, the controller, safety under faults, and the mock device in a session."""

from __future__ import annotations

import uuid

import can
import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from exorun.app.devices import weights_path
from exorun.control.assistance import DelayLine, ParamRamp, assist_torque
from exorun.control.loop import AssistController
from exorun.control.tcn import TCN, StreamingTCN, load_tcn
from exorun.errors import DeviceFault
from exorun.hardware.mit_codec import (
    ENTER_MOTOR_MODE,
    EXIT_MOTOR_MODE,
    SET_ZERO,
    Command,
    MotorRanges,
    Reply,
    pack_command,
    pack_reply,
    unpack_command,
    unpack_reply,
)
from exorun.hardware.motor import MotorFault, MotorPair, MotorSpec, MotorTimeout, OverTemperature
from exorun.safety import HARD_TORQUE_LIMIT_NM, SafetyConfig
from exorun.sim.motors import SimulatedAK80
from exorun.types import Params

V20 = MotorRanges(v_min=-25.64, v_max=25.64)
V11 = MotorRanges(v_min=-22.5, v_max=22.5)


# -- codec ------------------------------------------------------------------------------
@pytest.mark.parametrize("ranges", [MotorRanges(), V20, V11])
def test_all_zero_command_vector(ranges):
    assert pack_command(Command(), ranges).hex(" ") == "7f ff 7f f0 00 00 07 ff"


def test_known_vectors_and_special_frames():
    r = MotorRanges()
    full = Command(12.5, 50.0, 500.0, 5.0, 18.0)
    assert pack_command(full, r) == bytes.fromhex("ffffffffffffffff")
    low = Command(-12.5, -50.0, 0.0, 0.0, -18.0)
    assert pack_command(low, r) == bytes(8)
    assert ENTER_MOTOR_MODE.hex() == "fffffffffffffffc"
    assert EXIT_MOTOR_MODE.hex() == "fffffffffffffffd" and SET_ZERO.hex() == "fffffffffffffffe"


@pytest.mark.parametrize("ranges", [MotorRanges(), V11])
@pytest.mark.parametrize("frac", [0.0, 1e-6, 0.25, 0.5, 0.999, 1.0])
def test_round_trip_at_range_edges(ranges, frac):
    r = ranges

    def at(lo, hi):
        return lo + frac * (hi - lo)

    cmd = Command(
        at(r.p_min, r.p_max),
        at(r.v_min, r.v_max),
        at(r.kp_min, r.kp_max),
        at(r.kd_min, r.kd_max),
        at(r.t_min, r.t_max),
    )
    back = unpack_command(pack_command(cmd, r), r)
    for a, b, lo, hi, bits in zip(
        (cmd.position_rad, cmd.velocity_rad_s, cmd.kp, cmd.kd, cmd.torque_nm),
        (back.position_rad, back.velocity_rad_s, back.kp, back.kd, back.torque_nm),
        (r.p_min, r.v_min, r.kp_min, r.kd_min, r.t_min),
        (r.p_max, r.v_max, r.kp_max, r.kd_max, r.t_max),
        (16, 12, 12, 12, 12),
        strict=True,
    ):
        assert abs(a - b) <= (hi - lo) / (2**bits - 1) + 1e-9  # within one quantization step
    rep = Reply(3, cmd.position_rad, cmd.velocity_rad_s, cmd.torque_nm, 61, 2)
    got = unpack_reply(pack_reply(rep, r), r)
    assert (got.motor_id, got.temperature_c, got.error_code) == (3, 61, 2)
    assert abs(got.torque_nm - rep.torque_nm) <= 36 / 4095 + 1e-9


def test_out_of_range_inputs_saturate_and_bad_lengths_fail():
    r = MotorRanges()
    assert unpack_command(pack_command(Command(torque_nm=99.0), r), r).torque_nm == pytest.approx(18.0)
    with pytest.raises(ValueError):
        unpack_reply(b"\x00" * 6, r)


# -- driver ↔ simulated motor ---------------------------------------------------------------
@pytest.fixture
def rig():
    ch = f"t-{uuid.uuid4().hex}"
    host = can.Bus(interface="virtual", channel=ch)
    sims = [SimulatedAK80(can.Bus(interface="virtual", channel=ch), i, V20) for i in (1, 2)]
    pair = MotorPair(host, [MotorSpec(1, "left", -1.0), MotorSpec(2, "right", 1.0)], V20, reply_timeout_s=0.01)
    yield pair, sims
    for b in [host, *(s.bus for s in sims)]:
        b.shutdown()


def _exchange(pair, sims, now=0.0):
    for s in sims:
        s.poll(now)
        s.step(0.005, now)
    return pair.collect()


def test_enable_command_disable_zero(rig):
    pair, sims = rig
    pair.enable()
    replies = _exchange(pair, sims)
    assert set(replies) == {1, 2} and all(s.enabled for s in sims)
    pair.send_torques({"left": 2.0, "right": 3.0})
    _exchange(pair, sims, 0.005)
    assert sims[0].torque_nm == pytest.approx(-2.0, abs=0.01) and sims[1].torque_nm == pytest.approx(3.0, abs=0.01)
    pair.set_zero()
    replies = _exchange(pair, sims, 0.01)  # the reply to the zero frame reports the new zero
    assert replies[1].position_rad == pytest.approx(0.0, abs=25 / 65535)
    pair.disable()
    _exchange(pair, sims, 0.015)
    assert not any(s.enabled for s in sims) and all(s.torque_nm == 0.0 for s in sims)


def test_driver_timeouts_and_typed_faults(rig):
    pair, sims = rig
    pair.enable()
    _exchange(pair, sims)
    sims[1].drop_replies = 1
    pair.send_torques({})
    with pytest.raises(MotorTimeout, match="0x2"):
        _exchange(pair, sims)
    for code in range(2, 7):
        sims[0].error_code = code
        pair.send_torques({})
        with pytest.raises(MotorFault) as err:
            _exchange(pair, sims)
        assert err.value.code == code and "torque zeroed" in str(err.value)
    sims[0].error_code = 1
    pair.send_torques({})
    with pytest.raises(OverTemperature):
        _exchange(pair, sims)
    sims[0].error_code = 0
    sims[1].overheat(95.0)
    pair.send_torques({})
    with pytest.raises(OverTemperature, match="95"):
        _exchange(pair, sims)


def test_firmware_zeroes_command_after_can_timeout(rig):
    pair, sims = rig
    pair.enable()
    pair.send_torques({"right": 5.0})
    _exchange(pair, sims)
    sims[1].step(0.005, 0.05)
    assert sims[1].torque_nm == pytest.approx(5.0, abs=0.01)
    sims[1].step(0.005, 0.2)  # no frame for 200 ms > 100 ms firmware timeout
    assert sims[1].torque_nm == 0.0 and sims[1].timed_out


def test_heating_with_current(rig):
    pair, sims = rig
    pair.enable()
    t0 = sims[1].temperature_c
    for i in range(2000):
        pair.send_torques({"right": 10.0})
        _exchange(pair, sims, i * 0.005)
    assert sims[1].temperature_c > t0 + 1.0


# -- controller ---------------------------------------------------------------------------
def test_streaming_equals_full_window_on_demo_weights():
    model, meta = load_tcn(weights_path(None))
    assert meta["synthetic"] is True and "DEMO" in meta["description"]
    model = model.double()
    rng = np.random.default_rng(0)
    x = (
        rng.normal(0, 1, (2, 14, 400)) * model.input_std.numpy()[None, :, None]
        + model.input_mean.numpy()[None, :, None]
    )
    with torch.no_grad():
        full = model(torch.from_numpy(x)).numpy()
    stream = StreamingTCN(model, batch=2)
    out = np.array([stream.step(x[:, :, t]) for t in range(x.shape[2])]).T
    assert np.abs(out - full).max() <= 1e-5
    with torch.no_grad():  # a 187-sample window (the receptive field) gives the same last value
        win = model(torch.from_numpy(x[:, :, -187:])).numpy()[:, -1]
    assert np.abs(win - out[:, -1]).max() <= 1e-5


def test_tcn_architecture_matches_reference():
    m = TCN()
    assert m.cfg.receptive_field == 187 and len(m.blocks) == 5
    assert m.blocks[4].convs[0].dilation == (16,) and m.blocks[0].convs[0].kernel_size == (4,)


def test_delay_line_and_ramp():
    d = DelayLine(0.3, 200.0, 1)
    for i in range(100):
        d.push(np.array([float(i)]))
    assert d.read(0.0)[0] == 99 and d.read(0.05)[0] == pytest.approx(89.0)
    r = ParamRamp(10.0, 0.1, ramp_s=1.0)
    r.set_target(20.0, 0.2, now_s=0.0)
    assert r.value(0.5) == pytest.approx([15.0, 0.15]) and r.value(2.0) == pytest.approx([20.0, 0.2])


@settings(max_examples=60, deadline=None)
@given(
    taus=st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=2, max_size=2),
    scale=st.floats(-100, 200, allow_nan=False),
)
def test_assist_torque_never_exceeds_limit(taus, scale):
    out = assist_torque(np.array(taus), scale)
    assert np.all(np.abs(out) <= HARD_TORQUE_LIMIT_NM)


@pytest.fixture(scope="module")
def demo_model():
    return load_tcn(weights_path(None))[0]


@settings(max_examples=25, deadline=None)
@given(changes=st.lists(st.tuples(st.floats(-50, 80), st.floats(-1, 1), st.integers(1, 60)), min_size=1, max_size=8))
def test_torque_limit_holds_under_random_parameter_changes(demo_model, changes):
    ctrl = AssistController(StreamingTCN(demo_model), 200.0, SafetyConfig(ramp_s=0.1))
    rng = np.random.default_rng(1)
    now = 0.0
    for scale, delay, ticks in changes:
        ctrl.ramp.set_target(min(30, max(0, scale)), min(0.3, max(0, delay)), now)
        for _ in range(ticks):
            x = rng.normal(0, 50, (2, 14))  # wild inputs: the estimate may be anything
            torque = ctrl.step(x[0], x[1], now)
            assert np.all(np.abs(torque) <= 10.0)
            now += 0.005


# -- the mock device: safety under faults --------------------------------------------------
@pytest.fixture
def mock_device(make_cfg, tmp_path):
    """`hardware=mock` in the test's own process (`hardware.loop.process=false`), so faults can be
    injected into the rig: a MockExo (`.device`, the real ExoDevice; `.rig`, the simulated motors
    and wearer). The loop process runs this very object (tests/test_loop_process.py)."""
    from exorun.app.devices import build_device
    from exorun.app.factory import build_world

    def _make(*overrides):
        cfg = make_cfg("hardware=mock", "hardware.can.log=null", "hardware.loop.process=false", *overrides)
        world = build_world(cfg)
        return build_device(cfg, world, tmp_path), world

    return _make


def _commanded(mock):
    return [s.command.torque_nm for s in mock.rig.motors]


@pytest.mark.parametrize("fault", ["drop", "error", "overheat", "imu", "exception", "sigint"])
def test_every_fault_ends_with_zero_torque_within_bounded_ticks(mock_device, fault):
    mock, _ = mock_device()
    dev, rig = mock.device, mock.rig
    with pytest.raises((DeviceFault, RuntimeError, KeyboardInterrupt)), mock:
        mock.apply(Params(30.0, 0.0))
        mock.walk(2.0, "warm")
        assert max(abs(t) for t in _commanded(mock)) > 0.5  # assistance is flowing
        t_inject = dev.now_s
        if fault == "drop":
            rig.motors[0].drop_replies = 10**6
        elif fault == "error":
            rig.motors[1].error_code = 2
        elif fault == "overheat":
            rig.motors[1].overheat(120.0)
        elif fault == "imu":
            rig.imu.silent = True
        elif fault in ("exception", "sigint"):
            exc = RuntimeError("controller bug") if fault == "exception" else KeyboardInterrupt()

            def boom(*a):
                raise exc

            dev.controller.step = boom
        mock.walk(1.0, "fault")
    if fault not in ("exception", "sigint"):
        # Detected within the watchdog (50 ms) plus two ticks, and torque zeroed from then on.
        t_fault = float(dev.loop.stats.faults[0].split("s ")[0].removeprefix("t="))
        assert dev.loop.faulted and t_fault - t_inject <= 0.05 + 2 * 0.005
    assert all(abs(t) < 1e-9 for t in _commanded(mock) if t is not None)  # last command: zero torque
    assert not any(s.enabled for s in rig.motors) and not dev.enabled  # and motors disabled


def test_fault_zeroes_torque_within_the_watchdog(mock_device):
    mock, _ = mock_device()
    dev = mock.device
    with mock:
        mock.apply(Params(30.0, 0.0))
        mock.walk(2.0, "warm")
        mock.rig.motors[0].drop_replies = 10**6
        start = dev.loop.stats.ticks
        zero_tick = None
        for _i in range(100):
            dev.loop.tick(dev.now_s)
            dev.loop.stats.ticks += 1
            dev.now_s += 0.005
            if zero_tick is None and np.all(dev.loop.torque == 0):
                zero_tick = dev.loop.stats.ticks - start
        assert zero_tick is not None and zero_tick <= round(0.05 * 200) + 2


def test_mock_calibration_through_the_imu_path(mock_device):
    from exorun.perception.pitch import calibrate_baseline_deg

    mock, world = mock_device("user=p1")
    world.enter("level_ground_walking", "indoor")
    with mock:
        baseline = calibrate_baseline_deg(mock.read_pelvis_imu(10.0, "cal"))
    assert baseline == pytest.approx(world.body.resting_tilt_deg, abs=0.3)
    assert mock.device.loop.stats.max_torque_nm <= 10.0


def test_mock_session_end_to_end_with_can_log(make_cfg, run_session):
    result, _ = run_session(make_cfg("hardware=mock", "track.laps=1", "session.trial_walk_s=1.0"))
    dev = result.summary["device"]
    assert dev["ticks"] > 1000 and dev["max_abs_torque_nm"] <= 10.0 and not dev["faults"]
    frames = list(can.BLFReader(str(result.run_dir / "can.blf")))
    assert len(frames) >= 4 * dev["ticks"] * 0.9  # 2 commands + 2 replies per tick
    assert bytes(frames[0].data) == ENTER_MOTOR_MODE
    assert EXIT_MOTOR_MODE in [bytes(f.data) for f in frames[-4:]]  # the session ended disabled


def test_exo_refuses_to_start_when_can_is_down(cli, tmp_path):
    proc = cli(
        "hardware=exo",
        "hardware.can.channel=can-exorun-test0",
        "tracking=none",
        "hydra.run.dir=r",
        check=False,
    )
    assert proc.returncode == 2 and "ip link set can-exorun-test0 up type can bitrate 1000000" in proc.stderr
    assert not (tmp_path / "r" / "interactions.jsonl").exists()


def test_a_single_dropped_reply_is_ridden_out(mock_device):
    """One lost CAN reply is shorter than the watchdog: assistance continues, no fault."""
    mock, _ = mock_device()
    with mock:
        mock.apply(Params(20.0, 0.1))
        mock.walk(0.5, "warm")
        mock.rig.motors[1].drop_replies = 1
        mock.walk(0.5, "after")
        assert mock.device.loop.faulted is None and mock.rig.motors[1].enabled
        assert max(abs(t) for t in _commanded(mock)) > 0.1


# -- the real device knows no simulation ----------------------------------------------------
class _Plant:
    """A stand-in for the motors, written here, not in exorun.sim: it answers every frame on the
    motors' side of a virtual bus and notes the torques commanded."""

    def __init__(self, channel: str, ranges: MotorRanges):
        self.bus = can.Bus(interface="virtual", channel=channel)
        self.ranges = ranges
        self.frames: list[bytes] = []
        self.torques_nm: list[float] = []
        self.calls = 0

    def answer(self, now_s: float) -> None:
        self.calls += 1
        while (msg := self.bus.recv(timeout=0.0)) is not None:
            data = bytes(msg.data)
            self.frames.append(data)
            if data[:7] != b"\xff" * 7:
                self.torques_nm.append(unpack_command(data, self.ranges).torque_nm)
            reply = Reply(msg.arbitration_id, 0.0, 0.0, 0.0, 30, 0)
            self.bus.send(can.Message(arbitration_id=0, data=pack_reply(reply, self.ranges), is_extended_id=False))


class _WavingImu:
    """The controller's inputs as a slow sine on every channel: an `ImuReader`, nothing more."""

    def read(self, now_s: float) -> tuple[np.ndarray, np.ndarray, float | None, np.ndarray]:
        x = np.full(14, np.sin(2 * np.pi * now_s))
        return x, -x, now_s, np.array([-9.81, 0.0, 0.0])


def _sim_objects(root: object) -> list[str]:
    """Every object reachable from `root` (attributes, containers, bound methods and closures)
    whose class is defined in exorun.sim."""
    found, seen, todo = [], set(), [root]
    while todo:
        obj = todo.pop()
        if id(obj) in seen or isinstance(obj, str | bytes | int | float | bool | type(None) | np.ndarray):
            continue
        seen.add(id(obj))
        if type(obj).__module__.startswith("exorun.sim"):
            found.append(type(obj).__qualname__)
        if isinstance(obj, dict):
            todo.extend([*obj.keys(), *obj.values()])
        elif isinstance(obj, list | tuple | set | frozenset):
            todo.extend(obj)
        if hasattr(obj, "__self__"):  # a bound method
            todo.append(obj.__self__)
        for cell in getattr(obj, "__closure__", None) or ():
            todo.append(cell.cell_contents)
        if type(obj).__module__.startswith(("exorun", "can")) and hasattr(obj, "__dict__"):
            todo.extend(vars(obj).values())
    return found


def test_the_real_device_runs_against_a_plant_hook_with_no_simulation_inside(demo_model):
    from exorun.device.exo import ExoDevice

    ch = f"plant-{uuid.uuid4().hex}"
    plant = _Plant(ch, V20)
    specs = [MotorSpec(1, "left", -1.0), MotorSpec(2, "right", 1.0)]
    pair = MotorPair(can.Bus(interface="virtual", channel=ch), specs, V20)
    controller = AssistController(StreamingTCN(demo_model, batch=2), 200.0, SafetyConfig(ramp_s=0.1))
    dev = ExoDevice(pair, controller, _WavingImu(), 200.0, 30.0, 0.3, realtime=False, before_collect=plant.answer)
    try:
        assert _sim_objects(dev) == []
        with dev:
            assert dev.apply(Params(40.0, 0.5)) == Params(30.0, 0.3)  # clamped to the envelope
            dev.walk(1.0, "plant")
            assert dev.loop.faulted is None and dev.enabled
            assert dev.checkpoint()["t_s"] == pytest.approx(1.0)
        assert dev.stats()["ticks"] == 200 and not dev.stats()["faults"]
    finally:
        plant.bus.shutdown()
    assert plant.frames[0] == ENTER_MOTOR_MODE and plant.frames[-1] == EXIT_MOTOR_MODE  # answered after both
    assert plant.calls == 200 + round(0.05 * 200) + 2  # every tick, the fade, enable and disable
    assert max(abs(t) for t in plant.torques_nm) > 0.1 and max(abs(t) for t in plant.torques_nm) <= 10.0
    assert abs(plant.torques_nm[-1]) < 0.01 and not dev.enabled  # faded to zero, then disabled


def test_the_mock_is_the_real_device_on_a_simulated_rig(mock_device):
    """The simulation reaches the real device only through its IMU reader and its hook (and the
    walk above finds them there: it would find them inside the plant-driven device too)."""
    from exorun.device.exo import ExoDevice

    mock, _ = mock_device()
    assert type(mock.device) is ExoDevice
    assert mock.device.imu is mock.rig.imu and mock.device.before_collect == mock.rig.step
    assert {"GaitImuReader", "MockRig", "SimulatedAK80", "MotorBank"} <= set(_sim_objects(mock.device))
    with mock:
        mock.walk(0.5, "rig")
    assert mock.walked == [("level_ground_walking", 100)]


def test_a_failing_can_log_never_keeps_a_motor_from_its_command_or_disable(mock_device):
    """A log that raises on every frame (a pulled disk): the loop faults to zero torque and both
    motors still get their disable, and the bus is shut down."""

    class BrokenLog(can.Listener):
        def on_message_received(self, msg):
            raise OSError(5, "Input/output error")

    mock, _ = mock_device()
    with pytest.raises(DeviceFault, match="CAN log"), mock:
        mock.apply(Params(30.0, 0.0))
        mock.walk(1.0, "warm")
        mock.device.motors.listeners.append(BrokenLog())
        mock.walk(1.0, "log breaks")
    assert all(not m.enabled and m.command.torque_nm == 0.0 for m in mock.rig.motors)
