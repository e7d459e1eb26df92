"""The control loop in its own process, the sole owner of the CAN bus and the IMU reader.

The session holds a `LoopProcess` (a `Device`); the loop process runs `serve`, which builds the
device (`LoopSpec.build`, e.g. the real exoskeleton or the simulated rig), takes the real-time
settings it is allowed (`exorun.device.realtime`), and runs the ticks. They share:

- a `SetpointBoard` (scale, delay; the session's heartbeat) and a `TelemetryRing` (one row per
  tick) in lock-free shared memory (`exorun.device.channel`): in real time nothing the session
  does — Whisper, the VLM client, MLflow, the console — can block a tick;
- a pipe for everything else (state, statistics, checkpoints, stop). In real time the loop polls
  it between ticks and never waits on it; in accelerated time (`hardware=mock`), where the
  session's own steps decide when simulated time passes, each walk is a request on the pipe.

Safety across the boundary:
- the session dies (SIGKILL, a crash): the loop sees its parent change or the pipe close within
  one tick — or, for a session alive but frozen, its heartbeat older than `session_timeout_s` —
  and fades to zero torque and disables the motors, then exits;
- the loop process dies or stops publishing for `loop_timeout_s`: the session's next device call
  (and every wait while walking) raises `DeviceFault`, so the session aborts cleanly with its run
  directory resumable. The motors' firmware zeroes its command after its own CAN timeout.
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing as mp
import os
import signal
import sys
import threading
import time
import types
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from exorun.control.loop import timing_percentiles
from exorun.device.channel import COL, SetpointBoard, TelemetryRing
from exorun.device.realtime import RealtimeRequest, apply_realtime, rt_budget_warning
from exorun.errors import ConfigError, DeviceFault
from exorun.safety import clamp_params
from exorun.types import ImuWindow, Params

HEARTBEAT_PERIOD_S = 0.01
# Accelerated time: a request that runs no ticks (a checkpoint restore replays the gait) may take
# seconds; a loop silent for this long is stuck.
STALL_S = 30.0
TIMING_ROWS = 100_000  # the ticks the real-time timing percentiles cover (as LoopStats keeps)
_ERRORS: dict[str, type[Exception]] = {"ConfigError": ConfigError, "DeviceFault": DeviceFault, "ValueError": ValueError}


@dataclass(frozen=True)
class LoopSpec:
    """Everything the loop process needs, picklable (it crosses a spawn)."""

    build: Callable[..., tuple[Any, Any]]  # (*args) → (the device the session drives, its ExoDevice)
    args: tuple[Any, ...]
    realtime: bool
    rate_hz: float
    scale_max_pct: float
    delay_max_s: float
    rt: RealtimeRequest = field(default_factory=lambda: RealtimeRequest(0, None, False, False))
    session_timeout_s: float = 2.0
    loop_timeout_s: float = 0.5
    warn_missed_rate: float = 0.001
    startup_timeout_s: float = 120.0


class SessionLost(Exception):
    """The session died or went silent: the loop process stops its device safely and exits."""


# ---------------------------------------------------------------------------------------------
# the loop process
# ---------------------------------------------------------------------------------------------
def serve(conn: Any, board_raw: Any, ring_raw: tuple[Any, Any], capacity: int, spec: LoopSpec) -> None:
    """The loop process's main: build, enable, tick, and always leave zero torque behind."""
    # Out of the terminal's process group: Ctrl-C, Ctrl-backslash, Ctrl-Z and a hang-up are the session's
    # to act on (it stops us in order); the loop learns of the session's death from its own checks.
    os.setpgrp()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for sig in (signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT):  # a kill we can catch fades and disables
        signal.signal(sig, _terminate)
    parent_pid = os.getppid()
    try:
        device, exo = spec.build(*spec.args)
    except Exception as exc:  # refused before any torque: say what, in the session's terms
        _send(conn, ("error", _error_name(exc), str(exc)))
        return
    try:
        mode = apply_realtime(spec.rt) if spec.realtime else None
        if "torch" in sys.modules:  # a 2-thread pool took 100–500 ms per call under load
            sys.modules["torch"].set_num_threads(1)
        server = _Server(
            conn, SetpointBoard(board_raw), TelemetryRing(capacity, ring_raw), device, exo, spec, parent_pid
        )
    except BaseException as exc:
        device.__exit__(None, None, None)  # never enabled: this sends disable and closes the bus and log
        _send(conn, ("error", _error_name(exc), str(exc)))
        return
    _send(conn, ("built", {}))
    if not _await_enter(conn, parent_pid):  # the session went away before enabling
        device.__exit__(None, None, None)
        return
    try:
        device.__enter__()
    except Exception as exc:  # it has faded, disabled and closed its own
        _send(conn, ("error", _error_name(exc), str(exc)))
        return
    reason = "stopped by the session"
    try:
        info = {"pid": os.getpid(), "realtime": mode.to_dict() if mode else None}
        _send(conn, ("ready", {**info, "line": mode.summary_line() if mode else None}))
        reason = server.run()
    except SessionLost as exc:
        reason = str(exc)
    except BaseException as exc:  # anything at all: the motors still go to zero below
        reason = f"{type(exc).__name__}: {exc}"
    finally:
        try:
            device.__exit__(None, None, None)
        finally:
            _send(conn, ("stopped", {"reason": reason, "stats": exo.stats(), "state": device.state()}))


_TERMINATED: list[int] = []


def _terminate(signum: int, frame: Any) -> None:
    """SIGTERM: noted here, acted on between ticks (never mid-exchange on the bus)."""
    _TERMINATED.append(signum)


def _await_enter(conn: Any, parent_pid: int) -> bool:
    """Wait for the session to enter the device (True) or to stop or die first (False)."""
    while os.getppid() == parent_pid and not _TERMINATED:
        try:
            if conn.poll(0.05):
                return conn.recv()[0] == "enter"
        except (EOFError, OSError):
            return False
    return False


class _Server:
    def __init__(
        self,
        conn: Any,
        board: SetpointBoard,
        ring: TelemetryRing,
        device: Any,
        exo: Any,
        spec: LoopSpec,
        parent_pid: int,
    ):
        self.conn, self.board, self.ring = conn, board, ring
        self.device, self.exo, self.spec = device, exo, spec
        self.parent_pid = parent_pid
        self.seq = 0  # no setpoint yet: the device starts at zero assistance
        self.lost: str | None = None
        self.stop = False
        # (reply id, hip-frame sign, torque column, temperature column) per motor
        self.sides = [
            (m.motor_id, m.sign, COL[f"torque_meas_{m.side}_nm"], COL[f"temperature_{m.side}_c"])
            for m in exo.motors.motors
        ]
        exo.loop.after_tick = self.after_tick

    def run(self) -> str:
        if self.spec.realtime:
            self.exo.loop.run_paced()
        else:
            self._serve_requests()
        return self.lost or "stopped by the session"

    # -- per tick ---------------------------------------------------------------------------
    def after_tick(self, now_s: float) -> bool:
        loop = self.exo.loop
        self._publish(now_s)
        if not self.spec.realtime:
            if loop.stats.ticks % 64 == 0 and self._session_lost():
                raise SessionLost(self.lost)
            return True
        self.exo.now_s = now_s
        if self._session_lost():
            return False
        sp = self.board.read()
        if sp.seq != self.seq:
            self.seq = sp.seq
            if loop.faulted is None:  # a faulted loop keeps zero torque whatever is asked
                self.exo.apply(Params(sp.scale_pct, sp.delay_s))  # clamped here again
        if self.conn.poll():
            self._handle_one()
        return not (self.stop or self.lost)

    def _publish(self, now_s: float) -> None:
        loop, replies = self.exo.loop, self.exo.motors.last
        row = self.ring.slot()
        row[COL["t_s"]] = now_s
        row[COL["torque_cmd_right_nm"] : COL["torque_cmd_left_nm"] + 1] = loop.torque
        for motor_id, sign, torque_col, temperature_col in self.sides:
            reply = replies.get(motor_id)
            row[torque_col] = sign * reply.torque_nm if reply else math.nan
            row[temperature_col] = reply.temperature_c if reply else math.nan
        row[COL["pelvis_acc_x"] : COL["pelvis_acc_z"] + 1] = loop.pelvis
        row[COL["imu_fresh"]] = loop.imu_fresh
        row[COL["compute_s"]] = loop.stats.compute_s[-1]
        row[COL["latency_s"]] = loop.stats.latency_s[-1] if self.spec.realtime and loop.stats.latency_s else 0.0
        row[COL["missed_total"]] = loop.stats.missed
        row[COL["faulted"]] = loop.faulted is not None
        row[COL["scale_pct"] : COL["delay_s"] + 1] = self.exo.controller.ramp.value(now_s)
        self.ring.publish()

    def _session_lost(self) -> bool:
        if self.lost:
            return True
        if _TERMINATED:
            self.lost = "the loop process was sent SIGTERM; torque faded to zero and the motors disabled"
        elif os.getppid() != self.parent_pid:
            self.lost = "the session process died; torque faded to zero and the motors disabled"
        elif self.spec.realtime and time.monotonic() - self.board.last_beat_s > self.spec.session_timeout_s:
            # Real time only: there the wearer walks with assistance between the session's calls.
            # In accelerated time nothing ticks between requests, and a session busy holding the
            # GIL (an import, a collection) is not a dead one; its death still shows in getppid.
            self.lost = (
                f"the session's heartbeat stopped for more than {self.spec.session_timeout_s} s; "
                "torque faded to zero and the motors disabled"
            )
        return self.lost is not None

    # -- requests -----------------------------------------------------------------------------
    def _serve_requests(self) -> None:
        while not self.stop:
            if self.conn.poll(0.02):
                self._handle_one()
            elif self._session_lost():
                return

    def _handle_one(self) -> None:
        try:
            op, args = self.conn.recv()
        except (EOFError, OSError):
            self.lost = "the session's end of the pipe closed; torque faded to zero and the motors disabled"
            if not self.spec.realtime:
                raise SessionLost(self.lost) from None
            return
        if op == "stop":
            self.stop = True
            return
        try:
            reply = ("ok", getattr(self, f"_op_{op}")(*args))
        except SessionLost:
            raise
        except Exception as exc:
            reply = ("raise", _error_name(exc), str(exc))
        _send(self.conn, reply)

    def _op_apply(self, params: Params) -> Params:
        return self.device.apply(params)

    def _op_walk(self, duration_s: float, label: str, scene: Any) -> None:
        self._sync(scene)
        self.device.walk(duration_s, label)

    def _op_read_pelvis_imu(self, duration_s: float, label: str, scene: Any) -> ImuWindow:
        self._sync(scene)
        return self.device.read_pelvis_imu(duration_s, label)

    def _op_scene(self, scene: Any) -> None:
        self._sync(scene)

    def _op_state(self) -> dict[str, Any]:
        return self.device.state()

    def _op_stats(self) -> dict[str, Any]:
        if self.spec.realtime:  # between ticks: the counters only; the session has the timings
            return self.exo.loop.stats.summary(percentiles=False)
        return self.device.stats()

    def _op_checkpoint(self) -> dict[str, Any] | None:
        return self.device.checkpoint()

    def _op_restore(self, saved: dict[str, Any]) -> None:
        self.device.restore(saved)

    def _sync(self, scene: Any) -> None:
        if scene is not None:
            self.device.sync_scene(scene)


def _send(conn: Any, msg: tuple[Any, ...]) -> None:
    with contextlib.suppress(BrokenPipeError, EOFError, OSError):  # the session is gone: nobody to tell
        conn.send(msg)


def _error_name(exc: BaseException) -> str:
    if isinstance(exc, ConfigError):
        return "ConfigError"
    if isinstance(exc, ValueError):
        return "ValueError"
    return "DeviceFault"


# ---------------------------------------------------------------------------------------------
# the session's side
# ---------------------------------------------------------------------------------------------
class LoopProcess:
    """The `Device` the session drives when the control loop runs in its own process."""

    def __init__(
        self,
        spec: LoopSpec,
        kind: str,
        scene: Callable[[], Any] | None = None,
        notify: Callable[[str], None] | None = None,
        capacity: int = 16_384,
    ):
        """`scene()`: what the simulated rig must mirror before each walk (None on the real
        device); `notify(text)`: one-line notices for the operator (stderr by default)."""
        self.spec = spec
        self.kind = kind
        self.scene = scene
        self.notify = notify or (lambda text: print(f"exorun: {text}", file=sys.stderr, flush=True))
        self.board = SetpointBoard()
        self.ring = TelemetryRing(capacity)
        self.params = Params(0.0, 0.0)
        self.proc: Any = None
        self.conn: Any = None
        self.info: dict[str, Any] = {}
        self.final: dict[str, Any] | None = None
        self._beating = threading.Event()
        self._beat_thread: threading.Thread | None = None
        self._missed_seen = 0.0
        self._rows_seen = 0
        self._last_warning_s = -math.inf
        self._budget_warned = False
        self._fault_rows = False
        self._unread: list[np.ndarray] = []
        self._window: list[np.ndarray] = []
        self._scene_sent: Any = None
        self._timing: list[np.ndarray] = []  # (compute_s, latency_s) per tick read, real time

    # -- lifecycle ------------------------------------------------------------------------------
    def start(self) -> LoopProcess:
        """Spawn the loop process and wait until it has built the device (weights loaded, limits
        checked, bus open; motors not yet enabled): a refused config raises here, as ConfigError."""
        ctx = mp.get_context("spawn")
        self.conn, child = ctx.Pipe()
        self.board.beat()
        with _single_threaded_pools(), _main_module_hidden():
            self.proc = ctx.Process(
                target=serve,
                args=(child, self.board.raw, self.ring.raw, self.ring.capacity, self.spec),
                name="exorun-control-loop",
                daemon=True,
            )
            self.proc.start()
        child.close()  # only the loop holds its end: its death closes the pipe for us
        self._beating.set()
        self._beat_thread = threading.Thread(target=self._beat, name="exorun-heartbeat", daemon=True)
        self._beat_thread.start()
        try:
            self._await("built", self.spec.startup_timeout_s, "starting")
        except BaseException:
            self._shutdown()
            raise
        return self

    def __enter__(self) -> LoopProcess:
        """Enable the motors (the loop process waits for both replies) and start ticking."""
        if self.proc is None:
            self.start()
        _send(self.conn, ("enter", ()))
        try:
            self.info = self._await("ready", self.spec.startup_timeout_s, "enabling the motors")
        except BaseException:
            self._shutdown()
            raise
        if self.info.get("line"):
            self.notify(f"control loop (pid {self.info['pid']}): {self.info['line']}")
        return self

    def __exit__(self, *exc: object) -> None:
        """Stop the loop (it fades, disables and closes the CAN log) and wait for it to exit."""
        self._shutdown()

    def _shutdown(self) -> None:
        try:
            if self.proc is not None and self.proc.is_alive():
                _send(self.conn, ("stop", ()))
                try:
                    msg = self._await("stopped", 10.0, "stopping")
                    self.final = msg
                except DeviceFault:
                    pass
                self.proc.join(5.0)
                if self.proc.is_alive():  # it did not stop in time: the firmware's CAN timeout zeroes torque
                    self.proc.kill()
                    self.proc.join(5.0)
        finally:
            self._beating.clear()
            if self.conn is not None:
                self.conn.close()
                self.conn = None

    def _beat(self) -> None:
        while self._beating.is_set():
            self.board.beat()
            time.sleep(HEARTBEAT_PERIOD_S)

    # -- what the session does ----------------------------------------------------------------
    def apply(self, params: Params) -> Params:
        if not self.spec.realtime:
            self.params = self._call("apply", params)
            return self.params
        self._drain()
        self._check_loop()
        safe = clamp_params(params, self.spec.scale_max_pct, self.spec.delay_max_s)
        if safe != self.params:
            self.board.write(safe.scale_pct, safe.delay_s)  # the loop clamps again when it reads it
        self.params = safe
        return safe

    def walk(self, duration_s: float, label: str) -> None:
        if not self.spec.realtime:
            self._call("walk", duration_s, label, self._scene())
            return
        self._mirror_scene()
        self._wait(duration_s)

    def read_pelvis_imu(self, duration_s: float, label: str) -> ImuWindow:
        if not self.spec.realtime:
            return self._call("read_pelvis_imu", duration_s, label, self._scene())
        self._mirror_scene()
        self._drain()
        rows = self._wait(duration_s, keep=True)
        samples = rows[rows[:, COL["imu_fresh"]] == 1.0][:, COL["pelvis_acc_x"] : COL["pelvis_acc_z"] + 1]
        if not len(samples):
            raise DeviceFault("the pelvis IMU delivered no samples; torque zeroed")
        return ImuWindow(samples, self.spec.rate_hz)

    def state(self) -> dict[str, Any]:
        if self._alive():
            return {**self._call("state"), "kind": self.kind}
        return {**(self.final or {}).get("state", {"enabled": False}), "kind": self.kind}

    def stats(self) -> dict[str, Any]:
        """The loop's counters; in real time the timing percentiles come from the telemetry this
        side has read (the last `TIMING_ROWS` ticks), so the loop never sorts between ticks."""
        stats = self._call("stats") if self._alive() else dict((self.final or {}).get("stats", {}))
        if self.spec.realtime and self._timing:
            timing = np.concatenate(self._timing)[-TIMING_ROWS:]
            stats |= timing_percentiles(timing[:, 0], timing[:, 1])
        return {**stats, "process": self._process_info()}

    def checkpoint(self) -> dict[str, Any] | None:
        return self._call("checkpoint")

    def restore(self, checkpoint: dict[str, Any]) -> None:
        self._call("restore", checkpoint)

    # -- telemetry ----------------------------------------------------------------------------
    def telemetry(self) -> np.ndarray:
        """The telemetry rows since the last call, at most the ring's capacity, oldest first
        (columns: `exorun.device.channel.COLUMNS`)."""
        self._drain()
        rows = np.concatenate(self._unread) if self._unread else np.zeros((0, len(COL)))
        self._unread.clear()
        return rows[-self.ring.capacity :]

    def _drain(self) -> np.ndarray:
        rows = self.ring.drain()
        if len(rows):
            self._watch_deadlines(rows)
            self._fault_rows = bool(rows[-1, COL["faulted"]])
            self._unread.append(rows)
            if self.spec.realtime:
                self._timing.append(rows[:, [COL["compute_s"], COL["latency_s"]]])
                if sum(len(t) for t in self._timing) > 2 * TIMING_ROWS:
                    self._timing[:] = [np.concatenate(self._timing)[-TIMING_ROWS:]]
            if sum(len(r) for r in self._unread) > 2 * self.ring.capacity:  # nobody is reading: keep the newest
                self._unread[:] = [np.concatenate(self._unread)[-self.ring.capacity :]]
        return rows

    def _watch_deadlines(self, rows: np.ndarray) -> None:
        """Per second of ticks: a live warning (at most every 10 s) when the share of missed
        deadlines exceeds `warn_missed_rate`, and once when the loop's median compute nears the
        kernel's RT throttle under SCHED_FIFO."""
        if not self.spec.realtime:
            return
        self._window.append(rows)
        self._rows_seen += len(rows)
        if self._rows_seen < self.spec.rate_hz:
            return
        window = np.concatenate(self._window)
        self._window.clear()
        missed = float(window[-1, COL["missed_total"]])
        rate = (missed - self._missed_seen) / self._rows_seen
        self._missed_seen, self._rows_seen = missed, 0
        now = time.monotonic()
        if rate > self.spec.warn_missed_rate and now - self._last_warning_s >= 10.0:
            self.notify(
                f"warning: the control loop missed {rate:.1%} of its deadlines in the last "
                f"{len(window) / self.spec.rate_hz:.1f} s at {self.spec.rate_hz:.0f} Hz "
                f"(p99 latency {np.percentile(window[:, COL['latency_s']], 99) * 1e3:.1f} ms); "
                "the device summary says which real-time settings it runs with"
            )
            self._last_warning_s = now
        mode = self.info.get("realtime") or {}
        if not self._budget_warned and mode.get("scheduler") == "SCHED_FIFO":
            median_s = float(np.median(window[:, COL["compute_s"]]))
            text = rt_budget_warning(median_s, 1.0 / self.spec.rate_hz, mode.get("rt_budget"))
            if text:
                self.notify(f"warning: {text}")
                self._budget_warned = True

    # -- internals ------------------------------------------------------------------------------
    def _scene(self) -> Any:
        return self.scene() if self.scene is not None else None

    def _mirror_scene(self) -> None:
        """Real time: tell the rig when the simulated world's task changed (no-op on the device)."""
        scene = self._scene()
        if scene is not None and scene != self._scene_sent:
            self._call("scene", scene)
            self._scene_sent = scene

    def _alive(self) -> bool:
        return self.proc is not None and self.proc.is_alive() and self.conn is not None

    def _process_info(self) -> dict[str, Any]:
        return {
            "pid": self.info.get("pid"),
            "realtime": self.info.get("realtime"),
            "telemetry_dropped_rows": self.ring.dropped,
            "stopped": (self.final or {}).get("reason"),
        }

    def _wait(self, duration_s: float, keep: bool = False) -> np.ndarray:
        """Let `duration_s` of real time pass while the loop ticks, watching it; the rows seen
        when `keep`."""
        end = time.monotonic() + duration_s
        kept: list[np.ndarray] = []
        while (remaining := end - time.monotonic()) > 0:
            time.sleep(min(0.02, remaining))
            rows = self._drain()
            if keep:
                kept.append(rows)
            self._check_loop()
        return np.concatenate(kept) if kept else np.zeros((0, len(COL)))

    def _check_loop(self) -> None:
        """DeviceFault when the loop process died, stopped publishing, or faulted (as of the
        telemetry last drained: the caller drains, so no row it keeps goes elsewhere)."""
        if not self._alive():
            raise self._loop_gone()
        age = self.ring.last_row_age_s
        if self.ring.written and age > self.spec.loop_timeout_s:
            raise DeviceFault(
                f"the control loop (pid {self.proc.pid}) published nothing for {age:.2f} s "
                f"(limit {self.spec.loop_timeout_s} s); stopping the session"
            )
        if self._fault_rows:
            fault = self._call("state").get("fault")
            raise DeviceFault(f"device fault: {fault}; torque faded to zero, motors will be disabled")

    def _loop_gone(self) -> DeviceFault:
        self._read_last_words()
        code = self.proc.exitcode if self.proc is not None else None
        if code is not None and code < 0:
            how = f"was killed by signal {-code} ({signal.Signals(-code).name})"
        elif code is None:
            how = "stopped"
        else:
            how = f"exited (status {code})"
        reason = (self.final or {}).get("reason")
        return DeviceFault(
            f"the control-loop process (pid {self.info.get('pid')}) {how}"
            + (f": {reason}" if reason else "")
            + "; without its commands the motors' firmware zeroes torque after its CAN timeout. "
            "The run directory is kept for resume."
        )

    def _read_last_words(self) -> None:
        """The loop's "stopped" message (why it stopped), if it left one before exiting."""
        try:
            while self.final is None and self.conn is not None and self.conn.poll(0):
                msg = self.conn.recv()
                if msg[0] == "stopped":
                    self.final = msg[1]
        except (EOFError, OSError):
            pass

    def _call(self, op: str, *args: Any) -> Any:
        if not self._alive():
            raise self._loop_gone()
        _send(self.conn, (op, args))
        kind, *rest = self._await("reply", None, op)
        self._drain()
        if kind == "ok":
            return rest[0]
        name, text = rest
        raise _ERRORS.get(name, DeviceFault)(text)

    def _await(self, what: str, timeout_s: float | None, doing: str) -> Any:
        """The loop's next message of this kind, watching that it is alive meanwhile. A reply has
        no deadline of its own (an accelerated walk takes what it takes), but a loop that neither
        answers nor ticks for `loop_timeout_s` (real time) or `STALL_S` (accelerated) is stuck."""
        start = time.monotonic()
        deadline = math.inf if timeout_s is None else start + timeout_s
        stall_s = self.spec.loop_timeout_s if self.spec.realtime else STALL_S
        while True:
            try:
                ready = self.conn.poll(0.05)
                msg = self.conn.recv() if ready else None
            except (EOFError, OSError):  # the loop's end closed: it has exited or is exiting
                self.proc.join(1.0)
                raise self._loop_gone() from None
            if msg is not None:
                kind = msg[0]
                if kind == "error":
                    raise _ERRORS.get(msg[1], DeviceFault)(msg[2])
                if kind == "stopped":
                    self.final = msg[1]
                    if what == "stopped":
                        return msg[1]
                    raise self._loop_gone()
                if kind == what and what in ("built", "ready"):
                    return msg[1]
                if what == "reply" and kind in ("ok", "raise"):
                    return msg
                continue
            if not self.proc.is_alive() and not (ready or self.conn.poll(0)):
                raise self._loop_gone()
            now = time.monotonic()
            if now > deadline:
                raise DeviceFault(f"the control-loop process did not answer within {timeout_s} s while {doing}")
            if what == "reply" and now - start > stall_s and self.ring.last_row_age_s > stall_s:
                raise DeviceFault(
                    f"the control-loop process (pid {self.proc.pid}) neither answered nor ticked for {stall_s} s "
                    f"while {doing}; stopping the session"
                )


@contextmanager
def _main_module_hidden() -> Iterator[None]:
    """Spawn would re-run the session's main script in the loop process (and refuse when that
    script starts the device at import, as a short analysis script does). The loop needs nothing
    from it: while it starts, `__main__` is an empty module."""
    main = sys.modules["__main__"]
    sys.modules["__main__"] = types.ModuleType("__main__")
    try:
        yield
    finally:
        sys.modules["__main__"] = main


@contextmanager
def _single_threaded_pools() -> Iterator[None]:
    """The spawned loop inherits the environment at start: its BLAS/OpenMP pools get one thread
    (a tick's matrices are small; a pool's wake-ups under load cost more than they save)."""
    keys = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
    saved = {k: os.environ.get(k) for k in keys}
    os.environ.update({k: "1" for k in keys})
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
