"""Safety under bad values: NaN/±inf and out-of-envelope limits are refused at the config
and again at the device; whatever the controller computes, no CAN frame ever carries more
than the torque limit; the device statistics report what the frames actually carried."""

from __future__ import annotations

import math
import uuid

import can
import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from exorun.app.devices import weights_path
from exorun.control.loop import AssistController, ControlLoop
from exorun.control.tcn import StreamingTCN, load_tcn
from exorun.errors import DeviceFault
from exorun.hardware.mit_codec import Command, MotorRanges, NonFiniteCommand, pack_command, unpack_command
from exorun.hardware.motor import CommandOutOfEnvelope, MotorPair, MotorSpec, check_device_limits
from exorun.safety import SafetyConfig, clamp_params
from exorun.sim.motors import SimulatedAK80
from exorun.types import Params

V20 = MotorRanges(v_min=-25.64, v_max=25.64)
LSB_NM = (V20.t_max - V20.t_min) / 4095  # one 12-bit step of the torque field
MODEL, _ = load_tcn(weights_path(None))
N_INPUTS = 14


# -- the codec and the driver refuse what they must never send -----------------------------
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_codec_never_encodes_a_non_finite_value(bad):
    with pytest.raises(NonFiniteCommand):
        pack_command(Command(torque_nm=bad), V20)
    with pytest.raises(NonFiniteCommand):
        pack_command(Command(position_rad=bad), V20)


@pytest.mark.parametrize(
    ("limit", "temp", "timeout"),
    [
        (math.nan, 80, 0.005),
        (10.5, 80, 0.005),
        (0.0, 80, 0.005),
        (-1, 80, 0.005),
        (10, math.nan, 0.005),
        (10, 1000, 0.005),
        (10, 80, math.inf),
        (10, 80, 0.0),
    ],
)
def test_device_refuses_limits_outside_its_envelope(limit, temp, timeout):
    with pytest.raises(DeviceFault):
        check_device_limits(V20, limit, temp, timeout)


def test_torque_limit_is_capped_by_the_motor_range():
    weak = MotorRanges(t_min=-6.0, t_max=6.0)
    check_device_limits(weak, 6.0, 80, 0.005)
    with pytest.raises(DeviceFault, match=r"<= 6\.0"):
        check_device_limits(weak, 8.0, 80, 0.005)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"torque_limit_nm": math.nan},
        {"torque_limit_nm": 18.0},
        {"watchdog_s": math.nan},
        {"watchdog_s": 0.0},
        {"fade_s": math.inf},
        {"ramp_s": -1.0},
        {"ramp_s": math.nan},
    ],
)
def test_safety_config_refuses_bad_limits(kwargs):
    with pytest.raises(DeviceFault):
        SafetyConfig(**kwargs)


@pytest.mark.parametrize(
    ("scale_max_pct", "delay_max_s"),
    [
        *[(bad, 0.3) for bad in (math.nan, math.inf, 0.0, -5.0, 30.5)],
        *[(30.0, bad) for bad in (math.nan, 0.0, -0.1, 0.31)],
    ],
)
def test_exo_device_refuses_an_envelope_beyond_the_hard_one(scale_max_pct, delay_max_s):
    """Refused at construction, never trimmed: `apply`'s clamp and a checkpoint's check trust it."""
    from exorun.device.exo import ExoDevice

    bus = can.Bus(interface="virtual", channel=f"env-{uuid.uuid4().hex}")
    try:
        pair = MotorPair(bus, [MotorSpec(1, "left", -1.0), MotorSpec(2, "right", 1.0)], V20)
        ctl = AssistController(StreamingTCN(MODEL, batch=2), 200.0, SafetyConfig())
        with pytest.raises(DeviceFault, match="refused by the device"):
            ExoDevice(pair, ctl, _ZeroImu(), 200.0, scale_max_pct, delay_max_s, realtime=False)
        ExoDevice(pair, ctl, _ZeroImu(), 200.0, 30.0, 0.3, realtime=False)  # the hard envelope itself is fine
    finally:
        bus.shutdown()


class _ZeroImu:
    def read(self, now_s: float) -> tuple:
        return np.zeros(N_INPUTS), np.zeros(N_INPUTS), now_s, np.zeros(3)


def test_motor_ranges_must_be_finite_and_ordered():
    with pytest.raises(ValueError):
        MotorRanges(t_min=math.nan)
    with pytest.raises(ValueError):
        MotorRanges(t_min=5.0, t_max=-5.0)


def test_clamp_refuses_non_finite_parameters():
    assert clamp_params(Params(99.0, -1.0), 30.0, 0.3) == Params(30.0, 0.0)
    for bad in (Params(math.nan, 0.1), Params(10.0, math.inf)):
        with pytest.raises(DeviceFault):
            clamp_params(bad, 30.0, 0.3)


# -- the property: random finite and non-finite parameters through the real loop ----------
class _Rig:
    """Control loop → MIT codec → virtual CAN → two simulated AK80-9; a bus listener decodes
    every command frame, independently of the loop's own bookkeeping."""

    def __init__(self, limit_nm: float, inputs: np.ndarray):
        ch = f"safety-{uuid.uuid4().hex}"
        self.buses = [can.Bus(interface="virtual", channel=ch) for _ in range(3)]
        self.sims = [SimulatedAK80(self.buses[i + 1], i + 1, V20) for i in range(2)]
        specs = [MotorSpec(1, "left", -1.0), MotorSpec(2, "right", 1.0)]
        self.sent_nm: list[float] = []
        self.pair = MotorPair(self.buses[0], specs, V20, 0.01, 80.0, torque_limit_nm=limit_nm)
        self.pair.clock = lambda: 0.0
        send = self.pair._send

        def spy(motor_id: int, data: bytes) -> None:
            if data[:7] != b"\xff" * 7:  # a torque command, not a special frame
                self.sent_nm.append(unpack_command(data, V20).torque_nm)
            send(motor_id, data)

        self.pair._send = spy  # type: ignore[method-assign]
        ctl = AssistController(StreamingTCN(MODEL, batch=2), 200.0, SafetyConfig(limit_nm, 0.05, 0.02, 0.0))
        self.inputs = inputs
        self.loop = ControlLoop(ctl, self.pair, self._read, 200.0, sleep=None, before_collect=self._world)

    def _read(self, now_s: float) -> tuple:
        row = self.inputs[int(now_s * 200) % len(self.inputs)]
        return row, row, now_s, np.zeros(3)

    def _world(self, now_s: float) -> None:
        for s in self.sims:
            s.poll(now_s)

    def close(self) -> None:
        for b in self.buses:
            b.shutdown()


finite_or_not = st.one_of(
    st.floats(allow_nan=False, allow_infinity=False, min_value=-1e6, max_value=1e6),
    st.sampled_from([math.nan, math.inf, -math.inf]),
)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    limit_nm=st.one_of(st.floats(min_value=0.1, max_value=10.0), st.sampled_from([math.nan, math.inf, 0.0, 12.0])),
    scale_pct=finite_or_not,
    delay_s=finite_or_not,
    gain=st.one_of(st.floats(min_value=-1e4, max_value=1e4), st.sampled_from([math.nan, math.inf])),
    glitch_tick=st.integers(min_value=0, max_value=80),
)
def test_commanded_torque_never_exceeds_the_limit(limit_nm, scale_pct, delay_s, gain, glitch_tick):
    valid_limit = math.isfinite(limit_nm) and 0 < limit_nm <= 10.0
    rng = np.random.default_rng(0)
    inputs = rng.normal(size=(50, N_INPUTS)) * (gain if math.isfinite(gain) else 1.0)
    if not math.isfinite(gain):
        inputs[glitch_tick % 50, 0] = gain  # one sensor glitch
    if not valid_limit:
        with pytest.raises(DeviceFault):
            _Rig(limit_nm, inputs)
        return
    rig = _Rig(limit_nm, inputs)
    try:
        rig.loop.c.ramp.set_target(scale_pct, delay_s, 0.0)  # straight into the controller, no clamp
        now = rig.loop.run_for(0.5, 0.0, realtime=False)
        rig.loop.fade_out(now)
    finally:
        rig.close()
    assert rig.sent_nm, "the loop sent no command"
    assert max(abs(t) for t in rig.sent_nm) <= limit_nm  # the frames' bytes, decoded
    # the statistics report what the frames carried (each side's sign aside)
    assert rig.loop.stats.max_torque_nm == pytest.approx(max(abs(t) for t in rig.sent_nm), abs=1e-9)
    if not math.isfinite(gain):
        assert rig.loop.faulted and "not finite" in rig.loop.faulted
        assert abs(rig.sent_nm[-1]) <= LSB_NM  # and it ended at zero torque


def test_refused_command_faults_and_sends_zero():
    rig = _Rig(5.0, np.zeros((1, N_INPUTS)))
    try:
        with pytest.raises(CommandOutOfEnvelope):
            rig.pair.send_torques({"right": 7.0})
        assert rig.sent_nm == []  # nothing went out, not even the valid side
        rig.loop._command(np.array([math.nan, 1.0]), 0.0)
        assert rig.loop.faulted and "refused torque command nan" in rig.loop.faulted
        assert [abs(t) <= LSB_NM for t in rig.sent_nm] == [True, True]
    finally:
        rig.close()


def test_mock_session_reports_the_torque_its_frames_carried(make_cfg, run_session):
    # 7 N·m is off the codec's 12-bit grid: a truncated negative command would decode past it
    cfg = make_cfg(
        "hardware=mock",
        "track.laps=1",
        "session.trial_walk_s=1.0",
        "session.task_walk_s=0.5",
        "hardware.safety.torque_limit_nm=7",
    )
    result, _ = run_session(cfg)
    ranges = MotorRanges(
        *cfg.motor.p_range_rad,
        *cfg.motor.v_range_rad_s,
        *cfg.motor.kp_range,
        *cfg.motor.kd_range,
        *cfg.motor.t_range_nm,
    )
    frames = [f for f in can.BLFReader(str(result.run_dir / "can.blf")) if f.arbitration_id in (1, 2)]
    commands = [bytes(f.data) for f in frames if bytes(f.data[:7]) != b"\xff" * 7 and not f.is_rx]
    carried = max(abs(unpack_command(c, ranges).torque_nm) for c in commands)
    reported = result.summary["device"]["max_abs_torque_nm"]
    assert reported > 0.5 and reported == pytest.approx(carried, abs=1e-9)
    assert reported <= float(cfg.hardware.safety.torque_limit_nm)


# -- the CLI: one paragraph, exit 2, nothing written ---------------------------------------
@pytest.mark.parametrize(
    "override",
    [
        "hardware.safety.torque_limit_nm=nan",
        "hardware.safety.watchdog_s=nan",
        "motor.max_temperature_c=nan",
        "motor.max_temperature_c=1000",
        "motor.t_range_nm=[-18,inf]",
        "hardware.can.reply_timeout_s=inf",
        "hardware.motors=[]",
        "hardware.rate_hz=nan",
        "hardware.safety.ramp_s=-inf",
        "hardware.safety.fade_s=nan",
        "bandit.alpha=nan",
        "bandit.ridge=inf",
        "session.trial_walk_s=nan",
        "session.initial_scale_pct=inf",
        "user.body.sway_deg=nan",
        "hardware.can.log=../../escape.blf",
        "hardware.can.interface=abc",
        "hardware.controller.weights=/etc/hostname",
        "camera.size=100000",
        "user.body.task_lean_deg.ramp_ascent=abc",
        "user.perception.noise_sd=1e308",
        "model.steep_deg=-100",
        "ui.progress=abc",
    ],
)
def test_bad_values_are_one_paragraph_exit_2_and_nothing_written(cli, tmp_path, override):
    key = override.split("=")[0]
    proc = cli("hardware=mock", "tracking=none", override, check=False)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and proc.stderr.count("\n") <= 2
    assert f"`{key}" in proc.stderr
    assert not (tmp_path / "outputs").exists() or not any((tmp_path / "outputs").rglob("*")), "a directory was left"


@settings(max_examples=300, deadline=None)
@given(
    t_min=st.floats(min_value=-30.0, max_value=-5.0),
    t_max=st.floats(min_value=5.0, max_value=30.0),
    frac=st.floats(min_value=0.01, max_value=1.0),
    side=st.sampled_from([1.0, -1.0]),
)
@example(t_min=-11.963570613722865, t_max=5.0, frac=0.9999999999999999, side=1.0)  # once found by hypothesis
def test_no_frame_decodes_past_the_limit_for_any_range(t_min, t_max, frac, side):
    """The firmware's truncating codec and float rounding could put a frame a hair past the
    limit (7.0022 N·m for a 7 N·m limit); the driver encodes one step toward zero instead."""
    ranges = MotorRanges(t_min=t_min, t_max=t_max)
    limit = frac * min(10.0, -t_min, t_max)
    bus = can.Bus(interface="virtual", channel=f"lim-{uuid.uuid4().hex}")
    try:
        pair = MotorPair(bus, [MotorSpec(1, "left", -1.0), MotorSpec(2, "right", 1.0)], ranges, torque_limit_nm=limit)
        data, reported = pair._pack_within_limit(side * limit)
        decoded = unpack_command(data, ranges).torque_nm
        assert reported == decoded
    finally:
        bus.shutdown()
    # Never past the limit; and no further below it than the truncation step plus the one step back
    # (1e-9: the float arithmetic of those two steps, found by hypothesis at t_max = limit = 5 N·m).
    assert abs(decoded) <= limit and abs(decoded - side * limit) <= 2 * (t_max - t_min) / 4095 + 1e-9


@pytest.mark.parametrize(
    "motors",
    [
        [MotorSpec(1, "left", 2.0), MotorSpec(2, "right", 1.0)],  # a sign of 2 doubles the torque
        [MotorSpec(1, "left", -1.0), MotorSpec(1, "right", 1.0)],  # one CAN id for both
        [MotorSpec(1, "left", -1.0), MotorSpec(2, "left", 1.0)],  # two left motors
        [MotorSpec(1, "left", -1.0)],
    ],
)
def test_driver_refuses_a_bad_motor_list(motors):
    bus = can.Bus(interface="virtual", channel=f"ml-{uuid.uuid4().hex}")
    try:
        with pytest.raises(DeviceFault, match="motor list"):
            MotorPair(bus, motors, V20)
    finally:
        bus.shutdown()
