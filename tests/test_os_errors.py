"""Operating-system errors are an operator's problem, not a traceback: a full disk, a
read-only or unwritable location, a file where a directory should be, a closed console.
Each is one paragraph saying what happened, what is safe and how to resume."""

from __future__ import annotations

import contextlib
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

from exorun.app.enroll import enroll
from exorun.records.jsonl import read_jsonl
from tests.conftest import exorun_cmd

STABLE = ("record_id", "session_id", "timestamp", "latency_s", "interpreter", "speech")


@contextlib.contextmanager
def tmpfs(path: Path, *options: str) -> Iterator[Path]:
    """A small tmpfs of our own (the CI runs as root); skipped only where mounting is not allowed."""
    path.mkdir(parents=True, exist_ok=True)
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", ",".join(options), "tmpfs", str(path)], capture_output=True)
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {proc.stderr.decode().strip()}")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], check=False)


def _one_paragraph(proc: subprocess.CompletedProcess) -> None:
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout and "unexpected" not in proc.stderr


def _stable(records: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in STABLE} for r in records]


def test_full_disk_is_one_paragraph_and_resumable(cli, tmp_path):
    cli("tracking=none", "track.laps=1", "hydra.run.dir=ref")
    with tmpfs(tmp_path / "small", "size=64k") as disk:
        proc = cli("tracking=none", "track.laps=1", f"hydra.run.dir={disk}/r", check=False)
        _one_paragraph(proc)
        assert "No space left on device" in proc.stderr and "free some space" in proc.stderr
        assert f"exorun resume={disk}/r" in proc.stderr
        on_disk = len(read_jsonl(disk / "r" / "interactions.jsonl"))
        assert ("No interaction had been recorded" in proc.stderr) == (on_disk == 0)
        subprocess.run(["mount", "-o", "remount,size=16m", str(disk)], check=True)  # space freed
        cli(f"resume={disk}/r")
        resumed = read_jsonl(disk / "r" / "interactions.jsonl")
    assert _stable(resumed) == _stable(read_jsonl(tmp_path / "ref" / "interactions.jsonl"))


def test_read_only_location_and_files_in_the_way(cli, tmp_path):
    with tmpfs(tmp_path / "ro", "ro", "size=64k") as ro:
        proc = cli("tracking=none", f"hydra.run.dir={ro}/r", check=False)
        _one_paragraph(proc)
        assert "read-only or no permission" in proc.stderr and "hydra.run.dir=" in proc.stderr
    (tmp_path / "outputs").write_text("not a directory")
    proc = cli("tracking=none", check=False)
    _one_paragraph(proc)
    assert "is a file where a directory is expected" in proc.stderr
    (tmp_path / "outputs").unlink()
    (tmp_path / "store").write_text("not a directory")
    proc = cli("tracking=none", "store=shared", f"store.dir={tmp_path / 'store'}", check=False)
    _one_paragraph(proc)
    assert "a file stands where a directory is expected" in proc.stderr
    assert not list(tmp_path.glob("outputs/**/session.json"))


def test_closed_console_input_stops_the_session_cleanly(tmp_path):
    data = tmp_path / "data"
    enroll("P07", data)
    args = ["participant=human", "user=human", "user.id=P07", f"store.dir={data}", "tracking=none", "hydra.run.dir=h"]
    proc = subprocess.run(
        [*exorun_cmd(), *args], cwd=tmp_path, stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=120
    )
    _one_paragraph(proc)
    assert "console's input was closed" in proc.stderr and "torque faded to zero" in proc.stderr
    assert f"exorun resume={tmp_path / 'h'}" in proc.stderr
    assert read_jsonl(tmp_path / "h" / "events.jsonl")[-1]["dst"] == "aborted"
