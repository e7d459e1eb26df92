"""exorun.device.realtime: the real syscalls run in a child `python3 -c`, so the pytest process
keeps its own scheduler, affinity, memory and collector."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from exorun.device.realtime import RealtimeRequest, apply_realtime, rt_budget_warning

ROOT = Path(__file__).resolve().parent.parent
ROOT_ONLY = pytest.mark.skipif(os.geteuid() != 0, reason="needs root (CI runs as root)")


def in_child(body: str) -> dict:
    """Run `body` after importing the module in a fresh interpreter; it prints one JSON object."""
    code = "import gc, json, os, resource\nfrom exorun.device.realtime import *\n" + textwrap.dedent(body)
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


@ROOT_ONLY
def test_root_gets_fifo_pinning_locked_memory_and_a_frozen_gc():
    cpu = max(os.sched_getaffinity(0))
    out = in_child(f"""
        mode = apply_realtime(RealtimeRequest(priority=10, cpu={cpu}, lock_memory=True, gc_freeze=True))
        vmlck = [line for line in open("/proc/self/status") if line.startswith("VmLck")][0]
        seen = dict(fifo=os.sched_getscheduler(0) == os.SCHED_FIFO, prio=os.sched_getparam(0).sched_priority,
                    cpus=sorted(os.sched_getaffinity(0)), locked_kb=int(vmlck.split()[1]),
                    gc_enabled=gc.isenabled(), frozen=gc.get_freeze_count())
        reset_realtime()
        seen["after_reset"] = os.sched_getscheduler(0) == os.SCHED_OTHER
        print(json.dumps(dict(mode=mode.to_dict(), seen=seen, line=mode.summary_line())))
    """)
    mode, seen = out["mode"], out["seen"]
    assert seen["fifo"] and seen["prio"] == 10 and seen["after_reset"]
    assert seen["cpus"] == [cpu] and seen["locked_kb"] > 0
    assert not seen["gc_enabled"] and seen["frozen"] > 0
    assert mode["scheduler"] == "SCHED_FIFO" and mode["priority"] == 10 and mode["cpus"] == [cpu]
    assert mode["memory_locked"] and mode["gc"] == "frozen" and mode["refused"] == []
    assert out["line"].startswith(f"realtime: SCHED_FIFO 10, CPUs {cpu}, memory locked, gc frozen")


def test_refusals_are_recorded_with_what_to_change_not_raised():
    # Without the privilege for real: no RT priority and no lockable memory allowed, and a root
    # child gives up root too (setuid drops every capability); a non-root child is refused as is.
    out = in_child("""
        resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))
        resource.setrlimit(resource.RLIMIT_MEMLOCK, (0, 0))
        if os.geteuid() == 0:
            os.setuid(65534)
        mode = apply_realtime(RealtimeRequest(priority=80, lock_memory=True))
        print(json.dumps(dict(mode=mode.to_dict(), policy=os.sched_getscheduler(0), line=mode.summary_line())))
    """)
    mode = out["mode"]
    assert out["policy"] == os.SCHED_OTHER and mode["scheduler"] == "SCHED_OTHER"
    assert not mode["memory_locked"]
    fifo, mlock = sorted(mode["refused"], key=lambda line: not line.startswith("SCHED_FIFO"))
    assert fifo.startswith("SCHED_FIFO priority 80 refused (PermissionError")
    for change in ("run as root", "ulimit -r 80", "@exorun - rtprio 80", "chrt -f 80", "PREEMPT_RT"):
        assert change in fifo
    assert mlock.startswith("mlockall refused (") and "ulimit -l" in mlock and "memlock" in mlock
    assert " — refused: " in out["line"] and fifo in out["line"] and mlock in out["line"]


def test_cpu_pinning_shows_in_the_affinity():
    cpu = max(os.sched_getaffinity(0))
    out = in_child(f"""
        mode = apply_realtime(RealtimeRequest(cpu={cpu}))
        print(json.dumps(dict(mode=mode.to_dict(), cpus=sorted(os.sched_getaffinity(0)))))
    """)
    assert out["cpus"] == [cpu] and out["mode"]["cpus"] == [cpu] and out["mode"]["refused"] == []


def test_an_empty_request_changes_nothing_and_reads_the_kernel():
    before = (os.sched_getscheduler(0), os.sched_getaffinity(0))
    mode = apply_realtime(RealtimeRequest())
    assert (os.sched_getscheduler(0), os.sched_getaffinity(0)) == before
    assert mode.refused == () and not mode.memory_locked and mode.gc == "on"
    assert mode.cpus == tuple(sorted(before[1]))
    runtime = int(Path("/proc/sys/kernel/sched_rt_runtime_us").read_text())
    period = int(Path("/proc/sys/kernel/sched_rt_period_us").read_text())
    assert mode.rt_budget == (None if runtime < 0 else runtime / period)
    realtime = Path("/sys/kernel/realtime")
    expected = (realtime.exists() and realtime.read_text().strip() == "1") or "PREEMPT_RT" in os.uname().version
    assert mode.preempt_rt == expected
    assert json.loads(json.dumps(mode.to_dict()))["cpus"] == list(mode.cpus)


@pytest.mark.parametrize(
    ("kwargs", "field", "allowed"),
    [
        ({"priority": -1}, "`priority`", "1 to 99"),
        ({"priority": 100}, "`priority`", "1 to 99"),
        ({"priority": True}, "`priority`", "1 to 99"),
        ({"priority": 5.0}, "`priority`", "1 to 99"),
        ({"cpu": -1}, "`cpu`", "may run on"),
        ({"cpu": 10_000}, "`cpu`", "may run on"),
        ({"cpu": True}, "`cpu`", "may run on"),
        ({"lock_memory": 1}, "`lock_memory`", "true or false"),
        ({"gc_freeze": "yes"}, "`gc_freeze`", "true or false"),
        ({"slice_us": 50}, "`slice_us`", "100 to 100000"),
        ({"slice_us": 100_001}, "`slice_us`", "100 to 100000"),
        ({"slice_us": -1}, "`slice_us`", "100 to 100000"),
        ({"slice_us": 100.0}, "`slice_us`", "100 to 100000"),
        ({"slice_us": True}, "`slice_us`", "100 to 100000"),
    ],
)
def test_invalid_requests_name_the_field_and_range(kwargs, field, allowed):
    with pytest.raises(ValueError) as info:
        RealtimeRequest(**kwargs)
    assert field in str(info.value) and allowed in str(info.value)


def test_rt_budget_warning_thresholds():
    budget = 0.95  # the kernel's default 950000 / 1000000
    assert rt_budget_warning(0.0005, 0.001, budget) is None
    assert rt_budget_warning(0.00076, 0.001, budget) is None  # exactly 0.8 × budget
    message = rt_budget_warning(0.00093, 0.001, budget)  # the loop that stalled 44–48 ms
    assert message is not None and "93%" in message and "too tight" in message
    assert "Lower the loop rate" in message and "sched_rt_runtime_us" in message
    assert rt_budget_warning(0.00077, 0.001, budget) is not None
    assert rt_budget_warning(0.00093, 0.001, None) is None  # no throttle: nothing to hit
    with pytest.raises(ValueError, match="period_s"):
        rt_budget_warning(0.001, 0.0, budget)


def test_nice_is_granted_with_the_privilege_and_refused_without():
    out = in_child("""
        granted = apply_realtime(RealtimeRequest(nice=-5))
        seen = os.getpriority(os.PRIO_PROCESS, 0)
        resource.setrlimit(resource.RLIMIT_NICE, (0, 0))
        if os.geteuid() == 0:
            os.setuid(65534)
        refused = apply_realtime(RealtimeRequest(nice=-15))
        print(json.dumps(dict(granted=granted.to_dict(), seen=seen, refused=refused.to_dict(),
                              line=granted.summary_line())))
    """)
    if os.geteuid() == 0:
        assert out["seen"] == -5 and out["granted"]["nice"] == -5 and out["granted"]["refused"] == []
        assert "SCHED_OTHER nice -5" in out["line"]
    (line,) = out["refused"]["refused"]
    assert line.startswith("nice -15 refused (PermissionError") and "CAP_SYS_NICE" in line
    assert out["refused"]["nice"] > -15


def _kernel_at_least(major: int, minor: int) -> bool:
    release = os.uname().release.split("-")[0].split(".")
    return (int(release[0]), int(release[1])) >= (major, minor)


def test_a_short_slice_is_granted_on_eevdf_kernels_and_said_otherwise():
    out = in_child("""
        before = apply_realtime(RealtimeRequest())
        mode = apply_realtime(RealtimeRequest(nice=0, slice_us=100))
        print(json.dumps(dict(before=before.to_dict(), mode=mode.to_dict(), line=mode.summary_line(),
                              policy=os.sched_getscheduler(0))))
    """)
    mode = out["mode"]
    assert out["policy"] == os.SCHED_OTHER  # a slice is the ordinary scheduler's: no RT class asked for
    if _kernel_at_least(6, 12):  # EEVDF with per-task slices: granted and read back
        assert mode["slice_us"] == 100 and mode["refused"] == []
        assert out["before"]["slice_us"] not in (None, 100)  # the kernel's own default, read back as well
        assert "slice 100 µs" in out["line"]
    else:  # an older kernel (or a sandbox) ignores or refuses the request: said, never raised
        assert any("100 µs slice" in line for line in mode["refused"])


@ROOT_ONLY
def test_a_slice_never_drops_an_inherited_real_time_policy():
    # Started under `chrt -f` (priority 0: keep the inherited scheduler): asking for a slice, an
    # ordinary-scheduler setting, must not move the loop back to the ordinary scheduler.
    out = in_child("""
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(5))
        mode = apply_realtime(RealtimeRequest(slice_us=100))
        print(json.dumps(dict(mode=mode.to_dict(), policy=os.sched_getscheduler(0))))
    """)
    assert out["policy"] == os.SCHED_FIFO and out["mode"]["scheduler"] == "SCHED_FIFO"
    assert out["mode"]["priority"] == 5


def test_a_slice_problem_is_not_reported_once_sched_fifo_is_granted():
    # FIFO makes the ordinary scheduler's slice irrelevant: no line about it on a real-time start.
    out = in_child("""
        mode = apply_realtime(RealtimeRequest(priority=10, slice_us=100))
        print(json.dumps(dict(mode=mode.to_dict())))
    """)
    mode = out["mode"]
    if mode["scheduler"] == "SCHED_FIFO":
        assert not any("slice" in line for line in mode["refused"])
    else:  # FIFO refused (not root): then the slice is what the loop runs with, or says why not
        assert mode["slice_us"] == 100 or any("100 µs slice" in line for line in mode["refused"])
