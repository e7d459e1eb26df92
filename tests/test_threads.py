"""`threads`: a session's process limits its BLAS/OpenMP/torch pools as configured."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from exorun.app.config import compose_config, validate
from exorun.errors import ConfigError

PROBE = """
import sys, numpy
from threadpoolctl import threadpool_info
from exorun.app.threads import apply
before = max(p["num_threads"] for p in threadpool_info())
apply({threads})
after = {{p["internal_api"]: p["num_threads"] for p in threadpool_info()}}
import os
print(before, sorted(set(after.values())), os.environ.get("OPENBLAS_NUM_THREADS"))
"""


def _probe(threads: object) -> str:
    env = {k: v for k, v in os.environ.items() if not k.endswith("_NUM_THREADS")}
    out = subprocess.run(
        [sys.executable, "-c", PROBE.format(threads=threads)], capture_output=True, text=True, env=env, timeout=60
    )
    assert out.returncode == 0, out.stderr
    return out.stdout.split()


def test_one_thread_limits_the_pools_numpy_already_started() -> None:
    before, after, exported = _probe(1)
    assert after == "[1]" and exported == "1"
    assert int(before) >= 1  # the library's own default (a thread per core)


def test_null_leaves_the_libraries_alone() -> None:
    words = _probe(None)
    assert words[-1] == "None"  # nothing exported


def test_the_default_is_one_and_bad_values_are_refused() -> None:
    assert compose_config([]).threads == 1
    validate(compose_config(["threads=null"]))
    for bad in ("threads=0", "threads=1.5", "threads=many"):
        with pytest.raises(ConfigError, match="threads"):
            validate(compose_config([bad]))
