"""Real-time settings for the control-loop process (the sole owner of the CAN bus).

`apply_realtime` asks the kernel for SCHED_FIFO, a CPU, locked memory, a frozen garbage
collector and, for the ordinary scheduler, a nice value and a short time slice, and reports what
it got: a refusal (no privilege, a limit, a container) is recorded
with what to change, never raised, so a session on an ordinary laptop still runs, just with
looser deadlines. It also reports whether the kernel is PREEMPT_RT and the RT throttle: a
SCHED_FIFO loop that uses more of each period than the throttle allows is stopped by the kernel
for the rest of its period (`rt_budget_warning`).

The slice is what keeps deadlines without real-time privilege. Linux's ordinary scheduler (EEVDF,
6.6 on) gives each task a virtual deadline one slice after it becomes eligible, and from 6.12 a task
may ask for its own slice (sched_setattr's sched_runtime, 0.1–100 ms): a loop that sleeps most of
its period and asks for 0.1 ms wakes with the earliest deadline and preempts the busy tasks at once.
Measured on the 2-core VM beside three CPU-bound processes at 200 Hz: the p99 wake-up delay went
from ≈ 4 ms (the default 1.4 ms slice, nice 0 or −10) to 0.1–0.4 ms. Nice alone changes a task's
share of the CPU, not how soon it runs after waking. A kernel before 6.12 ignores the request; the
slice read back says so.

Scheduler and affinity calls with pid 0 act on the calling thread (Linux): call
`apply_realtime` from the loop's own thread; threads it starts afterwards inherit both.
"""

from __future__ import annotations

import ctypes
import errno
import gc
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from exorun.safety import SLICE_MAX_US, SLICE_MIN_US

FIFO_MAX_PRIORITY = 99  # Linux: sched_get_priority_max(SCHED_FIFO)
# mlockall flags of x86, arm and most architectures (alpha, powerpc and sparc differ).
MCL_CURRENT, MCL_FUTURE = 1, 2
# sched_setattr/sched_getattr of 64-bit x86_64 and aarch64 userlands (the C library wraps neither
# in most versions). A 32-bit userland on a 64-bit kernel (32-bit Raspberry Pi OS) numbers them
# otherwise: `_syscalls` checks the pointer size too, and refuses rather than guess.
_SYSCALLS = {"x86_64": (314, 315), "aarch64": (274, 275)}
# Warn once a loop's compute share of its period passes this fraction of the RT budget: tick
# times jitter, and one long tick over the budget is enough to be throttled for the period.
BUDGET_WARN_FRACTION = 0.8
_RT_RUNTIME = Path("/proc/sys/kernel/sched_rt_runtime_us")
_RT_PERIOD = Path("/proc/sys/kernel/sched_rt_period_us")
_REALTIME_FLAG = Path("/sys/kernel/realtime")


@dataclass(frozen=True)
class RealtimeRequest:
    """What the control loop asks for; the defaults ask for nothing."""

    priority: int = 0  # SCHED_FIFO priority 1–99; 0: keep the inherited scheduler
    cpu: int | None = None  # pin the loop's thread to this CPU
    lock_memory: bool = False  # mlockall(MCL_CURRENT | MCL_FUTURE): no page faults mid-tick
    gc_freeze: bool = False  # collect, freeze, disable: no collector pause mid-tick
    nice: int = 0  # the ordinary scheduler's weight (−20…19): what counts when SCHED_FIFO is not used
    slice_us: int = 0  # the ordinary scheduler's slice for this thread (100–100000 µs); 0: the kernel's

    def __post_init__(self) -> None:
        if not _is_int(self.nice) or not -20 <= self.nice <= 19:
            raise ValueError(f"`nice` = {self.nice!r}: use a whole number from -20 (most CPU) to 19.")
        if not _is_int(self.slice_us) or not (self.slice_us == 0 or SLICE_MIN_US <= self.slice_us <= SLICE_MAX_US):
            raise ValueError(
                f"`slice_us` = {self.slice_us!r}: use a whole number of microseconds from {SLICE_MIN_US} to "
                f"{SLICE_MAX_US} (the ordinary scheduler's time slice), or 0 for the kernel's own."
            )
        if not _is_int(self.priority) or not 0 <= self.priority <= FIFO_MAX_PRIORITY:
            raise ValueError(
                f"`priority` = {self.priority!r}: use a whole number from 1 to {FIFO_MAX_PRIORITY} "
                "(SCHED_FIFO priority), or 0 to keep the inherited scheduler."
            )
        if self.cpu is not None:
            allowed = sorted(os.sched_getaffinity(0))
            if not _is_int(self.cpu) or self.cpu < 0 or self.cpu not in allowed:
                raise ValueError(
                    f"`cpu` = {self.cpu!r}: use one of the CPUs this process may run on, {_cpu_list(allowed)}, "
                    "or None to leave the affinity as it is."
                )
        for name in ("lock_memory", "gc_freeze"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"`{name}` = {getattr(self, name)!r}: use true or false.")


@dataclass(frozen=True)
class RealtimeMode:
    """What the loop actually runs with, read back from the kernel after `apply_realtime`."""

    scheduler: str  # "SCHED_FIFO", "SCHED_OTHER", or another policy's name
    priority: int
    cpus: tuple[int, ...]
    memory_locked: bool
    gc: str  # "frozen" (by apply_realtime), "on", or "off" (disabled by someone else)
    refused: tuple[str, ...]  # one line per refused setting, saying what to change
    preempt_rt: bool
    rt_budget: float | None  # sched_rt_runtime_us / sched_rt_period_us; None: unknown or no throttle
    nice: int = 0  # the thread's nice value (what the ordinary scheduler weighs it by)
    slice_us: float | None = None  # the ordinary scheduler's slice read back; None: the kernel does not say

    def to_dict(self) -> dict[str, Any]:
        """For summary.json (tuples as lists)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    def summary_line(self) -> str:
        """One line for the console, once at start-up."""
        sched = (
            f"{self.scheduler} {self.priority}"
            if self.scheduler == "SCHED_FIFO"
            else f"{self.scheduler} nice {self.nice}" + (f" slice {self.slice_us:g} µs" if self.slice_us else "")
        )
        memory = "memory locked" if self.memory_locked else "memory not locked"
        kernel = "PREEMPT_RT kernel" if self.preempt_rt else "kernel not PREEMPT_RT"
        budget = "no RT throttle" if self.rt_budget is None else f"RT throttle {self.rt_budget:.0%}"
        line = f"realtime: {sched}, CPUs {_cpu_list(self.cpus)}, {memory}, gc {self.gc}; {kernel}, {budget}"
        return line + (" — refused: " + " | ".join(self.refused) if self.refused else "")


def apply_realtime(req: RealtimeRequest) -> RealtimeMode:
    """Try each requested setting on the calling thread; record refusals instead of raising."""
    refused: list[str] = []
    if req.cpu is not None:  # first: the memory touched below then is the pinned CPU's
        try:
            os.sched_setaffinity(0, {req.cpu})
        except OSError as exc:
            refused.append(
                f"CPU pinning to {req.cpu} refused ({_why(exc)}): pick a CPU of the allowed set "
                f"{_cpu_list(sorted(os.sched_getaffinity(0)))} (taskset, the container's cpuset)"
            )
    froze = False
    if req.gc_freeze:  # before mlockall: the collection frees pages that then need no locking
        gc.collect()
        gc.freeze()
        gc.disable()
        froze = True
    locked = False
    if req.lock_memory:
        try:
            _mlockall(MCL_CURRENT | MCL_FUTURE)
            locked = True
        except OSError as exc:
            refused.append(
                f"mlockall refused ({_why(exc)}): run as root (CAP_IPC_LOCK), or raise the locked-memory limit "
                "(`ulimit -l unlimited`, /etc/security/limits.conf `@exorun - memlock unlimited`)"
            )
    if req.nice:  # per thread on Linux (pid 0: the calling thread)
        try:
            os.setpriority(os.PRIO_PROCESS, 0, req.nice)
        except OSError as exc:
            refused.append(
                f"nice {req.nice} refused ({_why(exc)}): run as root (CAP_SYS_NICE), or allow it "
                f"(/etc/security/limits.conf `@exorun - nice {req.nice}`)"
            )
    # After nice, which it keeps; before FIFO, under which it waits in case FIFO is refused.
    slice_problem = _set_slice(req.slice_us) if req.slice_us else None
    if req.priority:  # last: everything above ran at normal priority
        p = req.priority
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(p))
            # Granted: the slice, an ordinary-scheduler setting, no longer matters; a kernel that
            # ignored it is not worth a line on every real-time start-up.
            slice_problem = None
        except OSError as exc:
            refused.append(
                f"SCHED_FIFO priority {p} refused ({_why(exc)}): run as root, or raise the limit (`ulimit -r {p}`, "
                f"/etc/security/limits.conf `@exorun - rtprio {p}`), or start under `chrt -f {p}` (a container also "
                "needs CAP_SYS_NICE); a PREEMPT_RT kernel keeps deadlines best"
            )
    if slice_problem:
        refused.append(slice_problem)
    policy = os.sched_getscheduler(0)
    return RealtimeMode(
        scheduler=_POLICIES.get(policy, f"policy {policy}"),
        priority=os.sched_getparam(0).sched_priority,
        cpus=tuple(sorted(os.sched_getaffinity(0))),
        memory_locked=locked,
        gc="frozen" if froze else ("on" if gc.isenabled() else "off"),
        refused=tuple(refused),
        preempt_rt=_preempt_rt(),
        rt_budget=_rt_budget(),
        nice=os.getpriority(os.PRIO_PROCESS, 0),
        slice_us=_slice_us(),
    )


def _syscalls() -> tuple[int, int] | None:
    if ctypes.sizeof(ctypes.c_void_p) != 8:
        return None
    return _SYSCALLS.get(os.uname().machine)


def _set_slice(slice_us: int) -> str | None:
    """Ask for this ordinary-scheduler slice; a line saying what to change when it is not granted."""
    calls = _syscalls()
    if calls is None:
        return f"a {slice_us} µs slice refused: sched_setattr is not known for this userland ({os.uname().machine})"
    if os.sched_getscheduler(0) != os.SCHED_OTHER:
        return None  # started under `chrt` (another policy: FIFO, RR, BATCH, IDLE): setting a slice would drop it
    nice = os.getpriority(os.PRIO_PROCESS, 0)
    attr = _SchedAttr(ctypes.sizeof(_SchedAttr), os.SCHED_OTHER, 0, nice, 0, slice_us * 1000)
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.syscall(calls[0], 0, ctypes.byref(attr), 0) != 0:
        code = ctypes.get_errno()
        return f"a {slice_us} µs slice refused ({os.strerror(code)}): the loop keeps the kernel's default slice"
    got = _slice_us()
    if got is None or abs(got - slice_us) > 0.5:
        return (
            f"a {slice_us} µs slice is not honoured by this kernel ({os.uname().release}; read back: "
            f"{'nothing' if got is None else f'{got:g} µs'}): custom slices need Linux 6.12 or later (EEVDF)"
        )
    return None


def _slice_us() -> float | None:
    """The calling thread's ordinary-scheduler slice (sched_getattr's sched_runtime), in µs; None
    where the kernel reports none (before 6.12, or another scheduler class)."""
    calls = _syscalls()
    if calls is None:
        return None
    attr = _SchedAttr()
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.syscall(calls[1], 0, ctypes.byref(attr), ctypes.sizeof(attr), 0) != 0:
        return None
    if attr.sched_policy != os.SCHED_OTHER or not attr.sched_runtime:
        return None
    return attr.sched_runtime / 1000


class _SchedAttr(ctypes.Structure):
    """struct sched_attr, SCHED_ATTR_SIZE_VER0 (48 bytes; the kernel accepts it from every version)."""

    _fields_ = [
        ("size", ctypes.c_uint32),
        ("sched_policy", ctypes.c_uint32),
        ("sched_flags", ctypes.c_uint64),
        ("sched_nice", ctypes.c_int32),
        ("sched_priority", ctypes.c_uint32),
        ("sched_runtime", ctypes.c_uint64),
        ("sched_deadline", ctypes.c_uint64),
        ("sched_period", ctypes.c_uint64),
    ]


def rt_budget_warning(tick_compute_s: float, period_s: float, budget: float | None) -> str | None:
    """A message when a SCHED_FIFO loop's compute share of its period nears the RT throttle, else None.

    Past the budget the kernel stops every RT thread until the throttle period ends: a loop
    using ≈93 % of a core at 1 kHz under the default 95 % budget stalled 44–48 ms."""
    if period_s <= 0:
        raise ValueError(f"`period_s` = {period_s!r}: the loop period must be positive (seconds).")
    if budget is None:
        return None
    share = tick_compute_s / period_s
    if share <= BUDGET_WARN_FRACTION * budget:
        return None
    return (
        f"the control loop computes {share:.0%} of each {period_s * 1e3:g} ms period ({tick_compute_s * 1e3:.3g} ms) "
        f"and the kernel lets SCHED_FIFO threads run {budget:.0%} of the time (sched_rt_runtime_us / "
        "sched_rt_period_us): the RT budget is too tight, one long tick gets the loop throttled for tens of "
        "milliseconds. Lower the loop rate or its work per tick, or raise /proc/sys/kernel/sched_rt_runtime_us "
        "(-1 removes the throttle: only with a watchdog that can stop a runaway loop)."
    )


def reset_realtime() -> None:
    """Return the calling thread to SCHED_OTHER (needs no privilege)."""
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


_POLICIES = {os.SCHED_OTHER: "SCHED_OTHER", os.SCHED_FIFO: "SCHED_FIFO", os.SCHED_RR: "SCHED_RR"}


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _cpu_list(cpus: tuple[int, ...] | list[int]) -> str:
    return ",".join(map(str, cpus)) or "none"


def _why(exc: OSError) -> str:
    return f"{type(exc).__name__}: {exc.strerror or exc}"


def _mlockall(flags: int) -> None:
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.mlockall(flags) != 0:
        code = ctypes.get_errno()
        raise OSError(code, f"{os.strerror(code)} ({errno.errorcode.get(code, code)})")


def _preempt_rt() -> bool:
    try:
        if _REALTIME_FLAG.read_text().strip() == "1":
            return True
    except OSError:
        pass  # absent on kernels without PREEMPT_RT
    return "PREEMPT_RT" in os.uname().version


def _rt_budget() -> float | None:
    try:
        runtime, period = int(_RT_RUNTIME.read_text()), int(_RT_PERIOD.read_text())
    except (OSError, ValueError):
        return None
    if runtime < 0 or period <= 0:  # -1: RT threads are never throttled
        return None
    return runtime / period
