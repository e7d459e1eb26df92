"""`hardware=mock`: the real device (`exorun.device.exo.ExoDevice`) on a simulated rig.

The rig is everything the device talks to: the motors' side of a private CAN bus (a loopback
pair, or python-can's virtual bus), two simulated AK80-9 behind one connection (`MotorBank`),
and the simulated wearer's gait (`GaitImuReader`), whose hip the motors move with. The device
calls `MockRig.step` between sending its commands and collecting the replies (its
`before_collect` hook), in accelerated simulated time.

When the world carries a `FeltBoard` (`exorun.sim.felt`), the rig also measures the assistance
the wearer feels, stride by stride, against the device's controller's own moment estimate, and
publishes it there for the simulated participant.

`MockExo` is the session's device: the real one by delegation, plus the simulated wearer's
gait walked so far, which decides where the gait stream stands, so a resumed session replays it.
"""

from __future__ import annotations

import uuid
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any, Literal

import can

from exorun.device.exo import ExoDevice, ahead_of_clock, malformed_checkpoint
from exorun.errors import DeviceFault
from exorun.hardware.loopback import LoopbackBus
from exorun.hardware.mit_codec import MotorRanges
from exorun.hardware.motor import MotorSpec
from exorun.interpret.schema import TASKS
from exorun.sim.felt import FeltMeter
from exorun.sim.gait_imu import GaitImuReader
from exorun.sim.motors import MotorBank, SimulatedAK80
from exorun.sim.world import Scene, SimWorld
from exorun.types import ImuWindow, Params

if TYPE_CHECKING:
    from exorun.control.loop import AssistController


# The felt meter, the controller whose estimate it compares with, and (motor, sign) right and left.
_FeltSources = tuple[FeltMeter, "AssistController", SimulatedAK80, float, SimulatedAK80, float]


def virtual_channel(prefix: str = "exorun") -> str:
    """A private virtual CAN channel per device, so parallel sessions never share a bus."""
    return f"{prefix}-{uuid.uuid4().hex[:12]}"


class MockRig:
    """The simulated motors and wearer on the far side of the device's CAN bus.

    `interface="loopback"`: the rig makes both ends of a `LoopbackBus` pair on `channel` and
    keeps the motors' end; the device talks on `device_bus`, and no frame is copied on the way
    (the device and the rig run in one thread of one process, which the loopback requires).
    `interface="virtual"`: python-can's virtual bus on `channel`, as before (every frame deep-
    copied per receiver); `device_bus` then opens the device's end on first use, or the device
    opens its own on the same channel.

    `controller`: the device's, whose moment estimate is the reference of what the wearer feels;
    needed (and read) only when the world carries a `FeltBoard`."""

    def __init__(
        self,
        world: SimWorld,
        specs: Sequence[MotorSpec],
        ranges: MotorRanges,
        rate_hz: float,
        mass_kg: float,
        channel: str,
        interface: Literal["virtual", "loopback"] = "virtual",
        controller: AssistController | None = None,
    ):
        if world.felt is not None and (controller is None or sorted(s.side for s in specs) != ["left", "right"]):
            raise ValueError("the felt assistance is measured against the device's controller, on both legs")
        self.specs = list(specs)
        self.rate_hz = rate_hz
        self.channel = channel
        self.interface = interface
        self._device_bus: can.BusABC | None = None
        if interface == "loopback":
            self.bus, self._device_bus = LoopbackBus.pair(channel)  # the motors' end, the device's
        elif interface == "virtual":
            self.bus = can.Bus(interface="virtual", channel=channel)  # the motors' side of the wire
        else:
            raise ValueError(f"the mock rig talks on a 'loopback' or 'virtual' bus, not {interface!r}")
        self.motors = [SimulatedAK80(self.bus, spec.motor_id, ranges) for spec in self.specs]
        self.bank = MotorBank(self.bus, self.motors)
        self.imu = GaitImuReader(world, rate_hz, mass_kg)
        self._dt = 1.0 / rate_hz
        # Per motor: its sign and whether it follows the right hip (resolved once, not per tick).
        self._drive = [(m, spec.sign, spec.side == "right") for m, spec in zip(self.motors, self.specs, strict=True)]
        # What the wearer feels (only when the world carries a board): the meter, the controller
        # whose estimate is its reference, and (motor, sign) per side, resolved once.
        self.felt: FeltMeter | None = None
        self._feel_from: _FeltSources | None = None
        if world.felt is not None and controller is not None:  # (checked above)
            side = {spec.side: (m, spec.sign) for m, spec in zip(self.motors, self.specs, strict=True)}
            self.felt = FeltMeter(world.felt)
            self._feel_from = (self.felt, controller, *side["right"], *side["left"])
        self._scene: Scene | None = None  # the scene the felt strides under way were walked in

    @property
    def device_bus(self) -> can.BusABC:
        """The device's end of the wire (the device shuts it down; `close` does too). On the
        virtual bus it is opened here on first use: an end nobody reads would queue every frame."""
        if self._device_bus is None:
            self._device_bus = can.Bus(interface="virtual", channel=self.channel)
        return self._device_bus

    @property
    def world(self) -> SimWorld:
        return self.imu.world

    def step(self, now_s: float) -> None:
        """Simulated physics between a command and its reply: the motors read the bus, answer,
        and move with the wearer's hip; with a board, the torque they delivered is felt."""
        angle_r, angle_l, velocity_r, velocity_l = self.imu.hip_sample()
        dt = self._dt
        self.bank.poll(now_s)
        for m, sign, right in self._drive:
            if right:
                m.step(dt, now_s, sign * angle_r, sign * velocity_r)
            else:
                m.step(dt, now_s, sign * angle_l, sign * velocity_l)
        if self._feel_from is not None:
            self._feel(self._feel_from, now_s, velocity_r, velocity_l)

    def _feel(self, sources: _FeltSources, now_s: float, velocity_r: float, velocity_l: float) -> None:
        """The torque each motor delivered this tick (hip frame) beside the controller's estimate."""
        felt, controller, right, sign_r, left, sign_l = sources
        scene = self.imu.world.scene
        if scene is not self._scene:  # a new task: the gait jumps, and the strides under way are void
            self._scene = scene
            felt.restart()
        reference_r, reference_l = controller.tau_bio.tolist()  # (right, left), as the controller orders them
        felt.sample(
            now_s, velocity_r, velocity_l, sign_r * right.torque_nm, sign_l * left.torque_nm, reference_r, reference_l
        )

    def close(self) -> None:
        self.bus.shutdown()
        if self._device_bus is not None:  # shutting an end down twice is harmless
            self._device_bus.shutdown()


class MockExo:
    """The `Device` the session drives for `hardware=mock`: `device` does all the work, `rig`
    answers it; this adds the wearer's gait to the checkpoint and closes the rig on exit."""

    def __init__(self, device: ExoDevice, rig: MockRig):
        self.device = device
        self.rig = rig
        # The simulated wearer's walking so far as (task, control ticks) runs: the gait stream's
        # position is a function of it, so a resumed session replays it (see `restore`).
        self.walked: list[tuple[str, int]] = []

    # -- lifecycle ------------------------------------------------------------------------
    def __enter__(self) -> MockExo:
        try:
            self.device.__enter__()  # on failure it has already faded, disabled and closed its own
        except BaseException:
            self.rig.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            self.device.__exit__(*exc)
        finally:
            self.rig.close()

    # -- what the session does ----------------------------------------------------------
    def apply(self, params: Params) -> Params:
        return self.device.apply(params)

    def walk(self, duration_s: float, label: str) -> None:
        with self._walking():
            self.device.walk(duration_s, label)

    def read_pelvis_imu(self, duration_s: float, label: str) -> ImuWindow:
        with self._walking():
            return self.device.read_pelvis_imu(duration_s, label)

    def state(self) -> dict[str, Any]:
        return {**self.device.state(), "kind": "mock"}

    def sync_scene(self, scene: tuple[str, str]) -> None:
        """Mirror the session's simulated world (task, environment) in the loop process's copy,
        whose gait the wearer walks: the session's world changes task as the study goes on."""
        task, environment = scene
        world = self.rig.world
        if (world.scene.task, world.scene.environment) != (task, environment):
            world.enter(task, environment)

    def stats(self) -> dict[str, Any]:
        return self.device.stats()

    # -- resume ---------------------------------------------------------------------------
    def checkpoint(self) -> dict[str, Any] | None:
        """The device's clock, ramp and counters, with the gait walked so far (None in real time)."""
        saved = self.device.checkpoint()
        if saved is None:
            return None
        stats = saved.pop("stats")
        return {**saved, "walked": [list(run) for run in self.walked], "stats": stats}

    def restore(self, saved: dict[str, Any]) -> None:
        """Continue a fresh mock from `checkpoint()`'s state. The gait is replayed through the IMU
        reader (no control loop: fast); the device takes the rest (`ExoDevice.resume`). Everything
        is checked before anything changes: a refused checkpoint leaves the device as it was."""
        if self.walked:
            raise RuntimeError("a device restores a checkpoint only before it has walked")
        checked = self.device.read_checkpoint(saved)
        try:
            walked = [(str(task), int(ticks)) for task, ticks in saved["walked"]]
        except (KeyError, TypeError, ValueError) as exc:
            raise malformed_checkpoint(exc) from None
        # Every tick walked advanced the clock by 1 / rate_hz: a longer gait was never walked here.
        if sum(t for _, t in walked) > checked.t_s * self.device.rate_hz + len(walked):
            raise ahead_of_clock(checked.t_s)
        if any(ticks < 0 or task not in TASKS for task, ticks in walked):
            raise DeviceFault(
                f"refusing a device checkpoint with a gait no wearer walks ({walked}); torque stays at zero"
            )
        # The same bound as the gait's: one run of ticks per run walked.
        self.device.resume(checked, slack_ticks=len(walked))
        world, imu = self.rig.world, self.rig.imu
        for task, ticks in walked:
            world.enter(task, world.scene.environment)
            for _ in range(ticks):
                imu.read(0.0)
            self.walked.append((task, ticks))

    # -- internals ------------------------------------------------------------------------
    @contextmanager
    def _walking(self) -> Iterator[None]:
        """Note the ticks the device's loop ran on the current task; a fault the device reports
        after running (DeviceFault) does not undo what was walked."""
        before = self.device.loop.stats.ticks
        try:
            yield
        except DeviceFault:
            self._note_walk(self.device.loop.stats.ticks - before)
            raise
        self._note_walk(self.device.loop.stats.ticks - before)

    def _note_walk(self, ticks: int) -> None:
        if ticks == 0:  # refused before the loop ran: nothing walked
            return
        task = self.rig.world.scene.task
        if self.walked and self.walked[-1][0] == task:
            ticks += self.walked.pop()[1]
        self.walked.append((task, ticks))
