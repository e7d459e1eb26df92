"""`threads`: how many threads the numerical libraries of a session's process may start.

numpy's BLAS (OpenBLAS here) and torch start one thread per core by default. A session's matrices
are tiny (a bandit's 16×16 refit, a controller step), so extra threads only cost: with two threads
on a busy two-core machine one refit took 19–25 ms against 1.2 ms with one, and two sweep or
study workers each starting two threads oversubscribe two cores. So one thread by default; a lab
with large models and idle cores may raise it, and `threads=null` leaves each library's own
default (and the OMP_NUM_THREADS-style variables) alone. Whisper's pool is `asr.cpu_threads`, the
control loop's process pins its own to one (exorun.device.loop_process).
"""

from __future__ import annotations

import os
import sys

VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
_applied: int | None = None


def apply(threads: int | None) -> None:
    """Limit this process's BLAS/OpenMP pools (threadpoolctl: those numpy has already started) and
    torch's, and export the limit for libraries loaded later and child processes. Idempotent."""
    global _applied
    if threads is None or threads == _applied:
        return
    for var in VARIABLES:
        os.environ[var] = str(threads)
    from threadpoolctl import threadpool_limits

    threadpool_limits(threads)
    if "torch" in sys.modules:  # imported later, torch reads OMP_NUM_THREADS itself
        sys.modules["torch"].set_num_threads(threads)
    _applied = threads
