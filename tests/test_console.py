"""The operator console, driven like a person would: a script over a pseudo-terminal."""

from __future__ import annotations

import json
import os
import pty
import re
import select
import subprocess
import time
from pathlib import Path

import pytest

from exorun.app.console import parse_likert, parse_tlx
from exorun.app.enroll import enroll
from exorun.records.jsonl import read_jsonl

from .conftest import exorun_cmd

ANSI = re.compile(r"\x1b\[[0-9;?]*[a-zA-Z]")


class Terminal:
    """A tiny expect: run a command on a pty, wait for text, type answers."""

    def __init__(self, args: list[str], cwd: Path):
        self.master, slave = pty.openpty()
        env = {**os.environ, "COLUMNS": "120", "TERM": "xterm"}
        self.proc = subprocess.Popen(args, cwd=cwd, stdin=slave, stdout=slave, stderr=slave, env=env, close_fds=True)
        os.close(slave)
        self.buffer = ""

    def expect(self, pattern: str, timeout: float = 60.0) -> str:
        deadline = time.monotonic() + timeout
        while True:
            clean = ANSI.sub("", self.buffer)
            m = re.search(pattern, clean)
            if m:
                self.buffer = clean[m.end() :]
                return clean[: m.end()]
            remaining = deadline - time.monotonic()
            if remaining <= 0 or (self.proc.poll() is not None and not self._read(0.2)):
                raise AssertionError(f"timed out waiting for {pattern!r}; screen:\n{clean[-2000:]}")
            self._read(min(remaining, 0.5))

    def _read(self, timeout: float) -> bool:
        r, _, _ = select.select([self.master], [], [], timeout)
        if not r:
            return False
        try:
            data = os.read(self.master, 65536).decode(errors="replace")
        except OSError:
            return False
        self.buffer += data
        return bool(data)

    def send(self, line: str) -> None:
        os.write(self.master, (line + "\n").encode())

    def wait(self, timeout: float = 60.0) -> int:
        end = time.monotonic() + timeout
        while self.proc.poll() is None and time.monotonic() < end:
            self._read(0.2)
        return self.proc.wait(timeout=1)


def test_parse_likert_and_tlx():
    assert parse_likert(" 5 ") == 5 and parse_likert("seven") == 7
    for bad in ("0", "8", "5.5", "", "good", "55"):
        with pytest.raises(ValueError, match="1 \\(strongly dislike\\) to 7"):
            parse_likert(bad)
    assert parse_tlx("35") == 35
    for bad in ("33", "105", "-5", "x"):
        with pytest.raises(ValueError):
            parse_tlx(bad)


def test_console_session_with_bad_input_abort_and_resume(tmp_path):
    data = tmp_path / "data"
    enroll("P07", data)
    args = [
        *exorun_cmd(),
        "participant=human",
        "user=human",
        "user.id=P07",
        f"store.dir={data}",
        "track.laps=1",
        "tracking=none",
        "hydra.run.dir=run",
    ]
    t = Terminal(args, tmp_path)
    t.expect(r"lap 1 · level ground walking")
    t.expect(r"\[e\] start an episode")
    t.send("x")  # not a key
    t.expect(r"Type e, n, p or a")
    t.send("e")
    t.expect(r"feedback \(typed\) >")
    t.send("it feels too weak, more help please")
    t.expect(r"Likert rating 1–7")
    t.send("nine")  # garbled rating
    t.expect(r"is not a rating")
    t.send("3")
    t.expect(r"iteration 1")
    t.expect(r"feedback \(typed\) >")  # rating < 5: the loop asks again
    t.send("still not enough help")
    t.expect(r"Likert rating 1–7")
    t.send("6")
    t.expect(r"lap 1 · ramp ascent")
    t.expect(r"\[e\] start an episode")
    t.send("p")
    t.expect(r"paused")
    t.send("r")
    t.expect(r"\[e\] start an episode")
    t.send("e")
    t.expect(r"feedback \(typed\) >")
    t.send("the push comes too late")
    t.expect(r"Likert rating 1–7")
    t.send("2")
    t.expect(r"feedback \(typed\) >")
    t.send(":abort")  # abort mid-episode
    t.expect(r"aborted by the operator")
    t.expect(r"Resume with: exorun resume=")
    assert t.wait() == 2
    records = read_jsonl(tmp_path / "run" / "interactions.jsonl")
    assert [r["likert"] for r in records] == [3, 6, 2]
    events = read_jsonl(tmp_path / "run" / "events.jsonl")
    assert events[-1]["dst"] == "aborted"

    # Resume: the interrupted episode continues at its next iteration.
    r = Terminal([*exorun_cmd(), "resume=run"], tmp_path)
    r.expect(r"lap 1 · ramp ascent")
    r.expect(r"feedback \(typed\) >")
    r.send("a bit later please")
    r.expect(r"Likert rating 1–7")
    r.send("5")
    for task in ("ramp descent", "stair ascent", "stair descent"):
        r.expect(f"lap 1 · {task}")
        r.expect(r"\[e\] start an episode")
        r.send("n")
    r.expect(r"NASA-TLX")
    for answer in ("40", "55", "33", "35", "60", "20", "10"):  # 33 is re-asked
        r.expect(r"> $|> ", timeout=30)
        r.send(answer)
    assert r.wait() == 0
    records = read_jsonl(tmp_path / "run" / "interactions.jsonl")
    assert [r["likert"] for r in records] == [3, 6, 2, 5]
    assert len({r["record_id"] for r in records}) == 4
    q = json.loads((tmp_path / "run" / "questionnaire.json").read_text())
    assert (q["mental_demand"], q["physical_demand"], q["temporal_demand"], q["frustration"]) == (40, 55, 35, 10)
    assert (data / "P07" / "questionnaires.jsonl").exists() and (data / "P07" / "calibration.json").exists()
    history = read_jsonl(data / "P07" / "history.jsonl")
    assert len(history) == 4  # the participant's data stays in the local store, by pseudonymous id


def test_human_participant_needs_enrollment_and_a_stable_store(cli, tmp_path):
    proc = cli("participant=human", "user=human", "user.id=P99", "tracking=none", check=False)
    assert proc.returncode == 2 and "store=lab" in proc.stderr
    proc = cli("participant=human", "user=human", "user.id=P99", "store=lab", "tracking=none", check=False)
    assert proc.returncode == 2 and "exorun-enroll P99" in proc.stderr
    proc = cli("participant=human", "user=human", "user.id=Jane Doe", "store=lab", "tracking=none", check=False)
    assert proc.returncode != 0
