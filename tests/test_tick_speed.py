"""What makes a simulated control tick cheap, checked for behaviour (never for time): the float32
streaming TCN against torch, the torch-free weights loader, a step that allocates nothing, the
loopback CAN pair, and the fast codec, low-pass and assistance law against their reference
formulas, byte for byte and bit for bit."""

from __future__ import annotations

import math
import random
import subprocess
import sys
import time
import tracemalloc
import uuid
import zipfile

import can
import numpy as np
import pytest
import torch

from exorun.app.devices import weights_path
from exorun.control.assistance import assist_torque
from exorun.control.tcn import LowPass, StreamingTCN, TCNConfig, load_tcn, load_tcn_arrays, save_tcn
from exorun.hardware.loopback import LoopbackBus
from exorun.hardware.mit_codec import (
    Command,
    MotorRanges,
    NonFiniteCommand,
    Reply,
    TorqueCommands,
    pack_command,
    pack_reply,
    unpack_command,
    unpack_reply,
)
from exorun.hardware.motor import MotorPair, MotorSpec
from exorun.safety import HARD_TORQUE_LIMIT_NM, SCALE_MAX_PCT

DEMO = weights_path(None)


@pytest.fixture(scope="module")
def demo():
    return load_tcn(DEMO)[0]


def _gait_like(model, n: int, seed: int = 0) -> np.ndarray:
    """(2, 14, n) inputs around the model's own input statistics."""
    rng = np.random.default_rng(seed)
    mean, std = model.input_mean.numpy()[None, :, None], model.input_std.numpy()[None, :, None]
    return rng.normal(0, 1, (2, 14, n)) * std + mean


# -- the streaming TCN ----------------------------------------------------------------------------
def test_float32_stream_equals_the_torch_full_window(demo):
    x = _gait_like(demo, 400).astype(np.float32)
    with torch.no_grad():
        full = demo(torch.from_numpy(x)).numpy()
    state, cfg, _ = load_tcn_arrays(DEMO)
    stream = StreamingTCN.from_state(state, cfg, batch=2, dtype=np.float32)
    out = np.array([stream.step(x[:, :, t]) for t in range(x.shape[2])]).T
    assert out.dtype == np.float32 and np.abs(out - full).max() <= 1e-4


def test_float64_stream_from_arrays_equals_the_stream_from_the_model(demo):
    """The torch-free construction is the same controller: bit for bit, ring wrap-arounds included."""
    x = _gait_like(demo, 3 * StreamingTCN.RING + 7, seed=1)
    state, cfg, _ = load_tcn_arrays(DEMO)
    a, b = StreamingTCN(demo, batch=2, dtype=np.float64), StreamingTCN.from_state(state, cfg, 2, np.float64)
    outs = [(a.step(x[:, :, t]), b.step(x[:, :, t])) for t in range(x.shape[2])]
    assert all(np.array_equal(u, v) for u, v in outs)
    a.reset()  # a reset stream starts over: the same outputs again
    assert all(np.array_equal(a.step(x[:, :, t]), outs[t][0]) for t in range(10))


def test_a_step_with_out_allocates_nothing():
    state, cfg, _ = load_tcn_arrays(DEMO)
    stream = StreamingTCN.from_state(state, cfg, batch=2, dtype=np.float32)
    xs = np.random.default_rng(2).normal(0, 1, (1000, 2, 14))
    out = np.empty(2, np.float32)
    for x in xs[:100]:
        stream.step(x, out=out)
    tracemalloc.start()
    try:
        before = tracemalloc.take_snapshot()
        for x in xs:
            stream.step(x, out=out)
        after = tracemalloc.take_snapshot()
    finally:
        tracemalloc.stop()
    grown = [s for s in after.compare_to(before, "filename") if "tcn" in str(s.traceback) and s.size_diff > 0]
    assert grown == []


# -- the torch-free loader --------------------------------------------------------------------------
def test_the_torch_free_loader_reads_exactly_what_torch_load_reads():
    state, cfg, meta = load_tcn_arrays(DEMO)
    blob = torch.load(DEMO, map_location="cpu", weights_only=True)
    want = {k: v.numpy() for k, v in blob["state_dict"].items()}
    assert list(state) == list(want)
    assert all(state[k].dtype == want[k].dtype and np.array_equal(state[k], want[k]) for k in want)
    assert cfg == TCNConfig() and meta["synthetic"] is True


def test_the_loader_reads_a_file_save_tcn_just_wrote(tmp_path, demo):
    path = tmp_path / "copy.pt"
    save_tcn(demo.double(), path, {"note": "float64 copy"})
    state, _, meta = load_tcn_arrays(path)
    assert meta == {"note": "float64 copy"} and state["head.weight"].dtype == np.float64
    assert all(np.array_equal(state[k], v.numpy()) for k, v in demo.state_dict().items())
    demo.float()


def _refused(path) -> str:
    with pytest.raises(ValueError) as err:
        load_tcn_arrays(path)
    assert str(path) in str(err.value)
    return str(err.value)


def test_the_loader_refuses_what_is_not_a_tcn_file_naming_it(tmp_path):
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a zip at all")
    _refused(junk)
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(DEMO.read_bytes()[:5000])
    _refused(truncated)
    code = tmp_path / "code.pt"  # a pickled module: globals a state_dict never names
    torch.save({"state_dict": torch.nn.Linear(2, 1), "config": "{}", "metadata": "{}"}, code)
    assert "refusing global" in _refused(code)
    other = tmp_path / "other.pt"  # a well-formed pickle of something else
    torch.save({"weights": torch.zeros(3)}, other)
    _refused(other)
    wrong = tmp_path / "wrong.pt"  # the right format, the wrong architecture for its config
    torch.save({"state_dict": {"input_mean": torch.zeros(3)}, "config": "{}", "metadata": "{}"}, wrong)
    _refused(wrong)
    empty = tmp_path / "empty.pt"
    with zipfile.ZipFile(empty, "w") as z:
        z.writestr("x/readme", "nothing")
    _refused(empty)


def test_the_controller_imports_without_torch():
    code = (
        "import sys\n"
        "import exorun.control.tcn as t, exorun.control.loop\n"
        "from exorun.app.devices import weights_path\n"
        "state, cfg, _ = t.load_tcn_arrays(weights_path(None))\n"
        "t.StreamingTCN.from_state(state, cfg, 2).step(__import__('numpy').zeros((2, 14)))\n"
        "assert 'torch' not in sys.modules, 'torch was imported'\n"
        "assert t.TCN.__name__ == 'TCN' and 'torch' in sys.modules  # and the torch names load on demand\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr


# -- the loopback CAN pair ------------------------------------------------------------------------
def _msg(i: int, ts: float = 0.0) -> can.Message:
    return can.Message(arbitration_id=i, data=bytes([i] * 8), is_extended_id=False, timestamp=ts)


def test_loopback_delivers_in_order_both_ways_the_same_objects():
    a, b = LoopbackBus.pair("t")
    sent = [_msg(i, ts=10.0 + i) for i in range(5)]
    for m in sent:
        a.send(m)
    b.send(_msg(9, ts=1.5))
    assert a.recv(timeout=0) is not None and a.recv(timeout=0) is None  # b's one frame, then nothing
    got = [b.recv(timeout=0) for _ in range(5)]
    assert all(g is s for g, s in zip(got, sent, strict=True))  # handed over, not copied
    assert [g.timestamp for g in got] == [10.0 + i for i in range(5)]  # and left as sent
    assert b.recv(timeout=0) is None and a.recv(timeout=0) is None  # nothing comes back to the sender
    for bus in (a, b):
        bus.shutdown()


def test_loopback_timeouts_filters_and_shutdown():
    a, b = LoopbackBus.pair("t")
    t0 = time.monotonic()
    assert b.recv(timeout=0.02) is None and time.monotonic() - t0 >= 0.015  # a quiet bus for the timeout
    with pytest.raises(can.CanOperationError):
        b.recv()  # one thread: waiting forever on an empty end would hang
    b.set_filters([{"can_id": 2, "can_mask": 0x7FF, "extended": False}])
    for i in (1, 2, 3):
        a.send(_msg(i))
    assert b.recv(timeout=0).arbitration_id == 2 and b.recv(timeout=0) is None
    b.shutdown()
    a.send(_msg(4))  # nobody listening: the frame is lost, as on a wire
    with pytest.raises(can.CanOperationError):
        b.recv(timeout=0)
    with pytest.raises(can.CanOperationError):
        b.send(_msg(5))
    a.shutdown()
    a.shutdown()  # twice is harmless
    with pytest.raises(can.CanOperationError):
        a.send(_msg(6))


def test_the_driver_and_simulated_motors_talk_over_a_loopback_pair():
    from exorun.sim.motors import MotorBank, SimulatedAK80

    host, motors_end = LoopbackBus.pair("drv")
    ranges = MotorRanges(v_min=-25.64, v_max=25.64)
    sims = [SimulatedAK80(motors_end, i, ranges) for i in (1, 2)]
    bank = MotorBank(motors_end, sims)
    pair = MotorPair(host, [MotorSpec(1, "left", -1.0), MotorSpec(2, "right", 1.0)], ranges, reply_timeout_s=0.01)
    pair.enable()
    bank.poll(0.0)
    assert set(pair.collect()) == {1, 2} and all(s.enabled for s in sims)
    sent = pair.send_torques({"left": 2.0, "right": 3.0})
    bank.poll(0.005)
    for s in sims:
        s.step(0.005, 0.005)
    replies = pair.collect()
    assert sims[0].command.torque_nm == pytest.approx(-2.0, abs=0.01) and sent["right"] == pytest.approx(3.0, abs=0.01)
    assert set(replies) == {1, 2} and sims[1].torque_nm == pytest.approx(3.0, abs=0.01)  # (replies: before the step)
    host.shutdown()
    motors_end.shutdown()


@pytest.mark.parametrize("interface", ["loopback", "virtual"])
def test_the_mock_rig_hands_out_the_devices_end(interface):
    from exorun.app.factory import build_world
    from exorun.sim.rig import MockRig
    from tests.conftest import _compose

    world = build_world(_compose(["tracking=none"], {}))
    ranges = MotorRanges(v_min=-25.64, v_max=25.64)
    specs = [MotorSpec(1, "left", -1.0), MotorSpec(2, "right", 1.0)]
    rig = MockRig(world, specs, ranges, 200.0, 70.0, f"rig-{uuid.uuid4().hex}", interface=interface)
    assert type(rig.device_bus) is (LoopbackBus if interface == "loopback" else type(can.Bus("x", interface="virtual")))
    pair = MotorPair(rig.device_bus, specs, ranges, reply_timeout_s=0.05)
    try:
        pair.enable()
        rig.imu.read(0.0)
        rig.step(0.0)
        assert set(pair.collect()) == {1, 2}
    finally:
        rig.close()
    with pytest.raises(can.CanOperationError):
        pair.enable()  # closing the rig closed the device's end too


# -- the fast codec, low-pass and assistance law: the reference formulas, bit for bit -------------
def _ref_uint(x: float, lo: float, hi: float, bits: int) -> int:
    if not math.isfinite(x):
        raise NonFiniteCommand("non-finite")
    x = min(hi, max(lo, x))
    return int((x - lo) * ((1 << bits) - 1) / (hi - lo))


def _ref_float(u: int, lo: float, hi: float, bits: int) -> float:
    return u * (hi - lo) / ((1 << bits) - 1) + lo


def _ref_pack_command(c: Command, r: MotorRanges) -> bytes:
    p = _ref_uint(c.position_rad, r.p_min, r.p_max, 16)
    v = _ref_uint(c.velocity_rad_s, r.v_min, r.v_max, 12)
    kp = _ref_uint(c.kp, r.kp_min, r.kp_max, 12)
    kd = _ref_uint(c.kd, r.kd_min, r.kd_max, 12)
    t = _ref_uint(c.torque_nm, r.t_min, r.t_max, 12)
    return bytes(
        [
            p >> 8,
            p & 0xFF,
            v >> 4,
            ((v & 0xF) << 4) | (kp >> 8),
            kp & 0xFF,
            kd >> 4,
            ((kd & 0xF) << 4) | (t >> 8),
            t & 0xFF,
        ]
    )


def _ref_pack_reply(rep: Reply, r: MotorRanges) -> bytes:
    p = _ref_uint(rep.position_rad, r.p_min, r.p_max, 16)
    v = _ref_uint(rep.velocity_rad_s, r.v_min, r.v_max, 12)
    t = _ref_uint(rep.torque_nm, r.t_min, r.t_max, 12)
    temp = min(255, max(0, int(rep.temperature_c) + r.temperature_offset_c))
    return bytes(
        [
            rep.motor_id & 0xFF,
            p >> 8,
            p & 0xFF,
            v >> 4,
            ((v & 0xF) << 4) | (t >> 8),
            t & 0xFF,
            temp,
            rep.error_code & 0xFF,
        ]
    )


def _ref_unpack_command(d: bytes, r: MotorRanges) -> Command:
    p, v = (d[0] << 8) | d[1], (d[2] << 4) | (d[3] >> 4)
    kp, kd, t = ((d[3] & 0xF) << 8) | d[4], (d[5] << 4) | (d[6] >> 4), ((d[6] & 0xF) << 8) | d[7]
    return Command(
        _ref_float(p, r.p_min, r.p_max, 16),
        _ref_float(v, r.v_min, r.v_max, 12),
        _ref_float(kp, r.kp_min, r.kp_max, 12),
        _ref_float(kd, r.kd_min, r.kd_max, 12),
        _ref_float(t, r.t_min, r.t_max, 12),
    )


def _ref_unpack_reply(d: bytes, r: MotorRanges) -> Reply:
    p, v, t = (d[1] << 8) | d[2], (d[3] << 4) | (d[4] >> 4), ((d[4] & 0xF) << 8) | d[5]
    return Reply(
        d[0],
        _ref_float(p, r.p_min, r.p_max, 16),
        _ref_float(v, r.v_min, r.v_max, 12),
        _ref_float(t, r.t_min, r.t_max, 12),
        d[6] - r.temperature_offset_c,
        d[7],
    )


RANGES = [MotorRanges(), MotorRanges(v_min=-25.64, v_max=25.64), MotorRanges(t_min=-5.0, t_max=5.0, kp_max=100.0)]


def _value(rng: random.Random, lo: float, hi: float) -> float:
    """Mostly uniform in range; often exactly a limit, a hair inside or beyond it, or far out."""
    pick = rng.random()
    edges = [lo, hi, math.nextafter(lo, math.inf), math.nextafter(hi, -math.inf), lo - 1e-12, hi + 1e-12, -0.0]
    if pick < 0.3:
        return rng.choice(edges)
    if pick < 0.4:
        return rng.choice([lo - rng.random() * 100, hi + rng.random() * 100, -1e300, 1e300])
    return rng.uniform(lo, hi)


def test_the_fast_codec_equals_the_reference_byte_for_byte():
    rng = random.Random(0)
    for _ in range(20_000):
        r = rng.choice(RANGES)
        cmd = Command(
            _value(rng, r.p_min, r.p_max),
            _value(rng, r.v_min, r.v_max),
            _value(rng, r.kp_min, r.kp_max),
            _value(rng, r.kd_min, r.kd_max),
            _value(rng, r.t_min, r.t_max),
        )
        frame = pack_command(cmd, r)
        assert frame == _ref_pack_command(cmd, r)
        assert TorqueCommands(r).pack(cmd.torque_nm) == (
            _ref_pack_command(Command(torque_nm=cmd.torque_nm), r),
            _ref_unpack_command(_ref_pack_command(Command(torque_nm=cmd.torque_nm), r), r).torque_nm,
        )
        rep = Reply(
            rng.randrange(256),
            cmd.position_rad,
            cmd.velocity_rad_s,
            cmd.torque_nm,
            rng.randrange(-60, 300),
            rng.randrange(256),
        )
        assert pack_reply(rep, r) == _ref_pack_reply(rep, r)
        raw = bytes(rng.randrange(256) for _ in range(8))
        assert unpack_command(raw, r) == _ref_unpack_command(raw, r)
        assert unpack_reply(raw, r) == _ref_unpack_reply(raw, r) == unpack_reply(bytearray(raw), r)
    for bad in (math.nan, math.inf, -math.inf):
        with pytest.raises(NonFiniteCommand):
            TorqueCommands(RANGES[0]).pack(bad)
        with pytest.raises(NonFiniteCommand):
            pack_reply(Reply(1, bad, 0.0, 0.0, 30, 0), RANGES[0])


def test_the_low_pass_is_the_transposed_direct_form_bit_for_bit():
    f = LowPass(6.0, 200.0, 2)
    b, a, z = f.b.copy(), f.a.copy(), np.zeros((2, 2))
    for x in np.random.default_rng(3).normal(0, 40, (500, 2)):
        for inp in (x, x.astype(np.float32)):
            want = b[0] * inp + z[0]
            z[0] = b[1] * inp - a[0] * want + z[1]
            z[1] = b[2] * inp - a[1] * want
            got = f.step(inp)
            assert got.dtype == want.dtype and np.array_equal(got, want) and np.array_equal(f.z, z)


def test_assist_torque_is_the_clipped_scaled_finite_moment_bit_for_bit():
    rng = random.Random(4)
    specials = [math.nan, math.inf, -math.inf, 0.0, -0.0, 1e308, -1e308]
    for _ in range(5000):
        tau = np.array([rng.choice(specials) if rng.random() < 0.3 else rng.uniform(-300, 300) for _ in range(2)])
        scale, limit = rng.uniform(-50, 80), rng.choice([10.0, 5.0, -3.0, 99.0, rng.uniform(0, 12)])
        want = np.clip(
            min(SCALE_MAX_PCT, max(0.0, scale)) / 100.0 * np.nan_to_num(tau, nan=0.0, posinf=0.0, neginf=0.0),
            -min(abs(limit), HARD_TORQUE_LIMIT_NM),
            min(abs(limit), HARD_TORQUE_LIMIT_NM),
        )
        got = assist_torque(tau, scale, limit)
        assert np.array_equal(got, want) and np.array_equal(np.signbit(got), np.signbit(want))
