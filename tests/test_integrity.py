"""Every file exorun reads back is validated; `exorun-doctor` finds and quarantines what is bad.

The CLI tests run the installed `exorun` / `exorun-doctor` on real files: a session started
on a damaged store must stop with one paragraph naming the file, the line and the doctor,
before any policy learns from it; after `exorun-doctor --fix` the session runs again.
"""

from __future__ import annotations

import base64
import fcntl
import json
import math
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from exorun.errors import CorruptFileError
from exorun.records.jsonl import JsonlWriter, read_json, read_jsonl, scan_jsonl
from exorun.records.store import ParticipantStore
from exorun.records.validate import (
    JSON_CHECKS,
    JSONL_CHECKS,
    MAX_BASELINE_PITCH_DEG,
    TLX_SCALES,
    check_calibration,
    check_record,
)
from tests.conftest import exorun_cmd

REPO = Path(__file__).resolve().parent.parent
BAD = 2  # 0-based index of the line every JSONL corruption damages: "line 3" in messages


def doctor_cmd() -> list[str]:
    exe = shutil.which("exorun-doctor")
    return [exe] if exe else [sys.executable, "-m", "exorun.app.doctor"]


def run(cmd: list[str], cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)


def session(cwd: Path, store: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    return run([*exorun_cmd(), "store=shared", f"store.dir={store}", "tracking=none", *extra], cwd)


def doctor(cwd: Path, *args: str | Path) -> subprocess.CompletedProcess[str]:
    return run([*doctor_cmd(), *map(str, args)], cwd)


def run_dirs(cwd: Path) -> list[Path]:
    return sorted((cwd / "outputs").glob("*/*_p1_f3"))


@pytest.fixture(scope="module")
def clean_store(tmp_path_factory) -> Path:
    """A shared store after one real session: p1's calibration and a history of real records."""
    cwd = tmp_path_factory.mktemp("first")
    store = cwd / "store"
    proc = session(cwd, store)
    assert proc.returncode == 0, proc.stderr
    assert len((store / "p1" / "history.jsonl").read_bytes().splitlines()) > BAD + 2
    return store


@pytest.fixture
def store(clean_store, tmp_path) -> Path:
    dst = tmp_path / "store"
    shutil.copytree(clean_store, dst)
    return dst


# -- corruptions: each damages one file of participant p1 ------------------------------------------
def _edit_line(path: Path, edit: Callable[[bytes], bytes]) -> None:
    lines = path.read_bytes().split(b"\n")
    lines[BAD] = edit(lines[BAD])
    path.write_bytes(b"\n".join(lines))


def _edit_record(path: Path, edit: Callable[[dict], None], allow_nan: bool = False) -> None:
    def _apply(raw: bytes) -> bytes:
        rec = json.loads(raw)
        edit(rec)
        return json.dumps(rec, allow_nan=allow_nan).encode()

    _edit_line(path, _apply)


def _set(key: str, value: object) -> Callable[[dict], None]:
    def _edit(rec: dict) -> None:
        if "/" in key:
            outer, inner = key.split("/")
            rec[outer][inner] = value
        else:
            rec[key] = value

    return _edit


def _calibration(value: str) -> Callable[[Path], None]:
    def _write(p: Path) -> None:
        text = (p / "calibration.json").read_text()
        data = json.loads(text)
        old = json.dumps(data["baseline_pitch_deg"])
        (p / "calibration.json").write_text(text.replace(old, value, 1))

    return _write


HISTORY_CORRUPTIONS: dict[str, Callable[[Path], None]] = {
    "garbage_bytes": lambda h: _edit_line(h, lambda raw: b"\x00\x13\x7f}{garbage" + raw[:20]),
    "invalid_utf8": lambda h: _edit_line(h, lambda raw: raw.replace(b'"transcript":"', b'"transcript":"\xff\xfe', 1)),
    "missing_record_id": lambda h: _edit_record(h, lambda rec: rec.pop("record_id")),
    "likert_99": lambda h: _edit_record(h, _set("likert", 99)),
    "scale_500": lambda h: _edit_record(h, _set("params_after/scale_pct", 500.0)),
    "nan_token": lambda h: _edit_record(h, _set("pelvis_pitch_deg", math.nan), allow_nan=True),
    "not_an_object": lambda h: _edit_line(h, lambda raw: b"[1, 2, 3]"),
    "reward_inconsistent": lambda h: _edit_record(h, _set("reward", 1.0)),
}
CALIBRATION_CORRUPTIONS = {"nan": "NaN", "infinity": "Infinity", "1e6": "1e6", "overflow": "1e400"}
EXPECTED_WORDS = {
    "invalid_utf8": "UTF-8",
    "garbage_bytes": "JSON",
    "missing_record_id": "record_id",
    "likert_99": "likert",
    "scale_500": "scale_pct",
    "nan_token": "NaN",
    "not_an_object": "not an object",
    "reward_inconsistent": "reward",
}


def assert_one_paragraph_refusal(proc: subprocess.CompletedProcess[str], file: Path, line: int) -> None:
    out = proc.stdout + proc.stderr
    assert proc.returncode == 2, out
    assert "Traceback" not in out and "unexpected" not in out, out
    assert "\n\n" not in proc.stderr.strip(), proc.stderr  # one paragraph
    first = proc.stderr.strip().splitlines()[0]
    assert "CorruptFileError" in first, first
    assert f"{file} line {line}" in first, first
    assert "exorun-doctor" in first and "--fix" in first, first


@pytest.mark.parametrize("name", sorted(HISTORY_CORRUPTIONS))
def test_damaged_history_stops_the_session_then_doctor_fixes_it(name, store, tmp_path):
    history = store / "p1" / "history.jsonl"
    original = history.read_bytes().split(b"\n")
    HISTORY_CORRUPTIONS[name](history)
    damaged = history.read_bytes()

    proc = session(tmp_path, store)
    assert_one_paragraph_refusal(proc, history, BAD + 1)
    assert EXPECTED_WORDS[name] in proc.stderr.splitlines()[0]
    assert history.read_bytes() == damaged  # nothing appended: no record was made or learned from
    (run_dir,) = run_dirs(tmp_path)
    made = run_dir / "interactions.jsonl"
    assert not made.exists() or not made.read_bytes()

    check = doctor(tmp_path, store)
    assert check.returncode == 1, check.stdout + check.stderr
    assert f"p1/history.jsonl line {BAD + 1}:" in check.stdout
    assert history.read_bytes() == damaged  # checking changes nothing

    fix = doctor(tmp_path, store, "--fix")
    assert fix.returncode == 0, fix.stdout + fix.stderr
    bad_line = damaged.split(b"\n")[BAD]
    (entry,) = read_jsonl(store / "p1" / "history.quarantine.jsonl")
    assert entry["file"] == "history.jsonl" and entry["line"] == BAD + 1 and entry["reason"]
    kept = base64.b64decode(entry["text_base64"]) if "text_base64" in entry else entry["text"].encode()
    assert kept == bad_line  # byte-exact
    assert history.read_bytes().split(b"\n") == original[:BAD] + original[BAD + 1 :]

    again = session(tmp_path, store)
    assert again.returncode == 0, again.stderr
    assert len(read_jsonl(history, check_record)) > len(original) - 2  # the session learned and appended
    assert doctor(tmp_path, store).returncode == 0


@pytest.mark.parametrize("name", sorted(CALIBRATION_CORRUPTIONS))
def test_bad_calibration_stops_the_session_then_doctor_quarantines_it(name, store, tmp_path):
    cal = store / "p1" / "calibration.json"
    history = store / "p1" / "history.jsonl"
    _calibration(CALIBRATION_CORRUPTIONS[name])(store / "p1")
    damaged, history_before = cal.read_bytes(), history.read_bytes()
    line = next(i for i, t in enumerate(damaged.decode().splitlines(), 1) if "baseline_pitch_deg" in t)

    proc = session(tmp_path, store)
    assert_one_paragraph_refusal(proc, cal, line)
    assert "baseline_pitch_deg" in proc.stderr
    assert history.read_bytes() == history_before

    fix = doctor(tmp_path, store / "p1", "--fix")
    assert fix.returncode == 0, fix.stdout + fix.stderr
    assert not cal.exists()
    assert (store / "p1" / "calibration.json.quarantine").read_bytes() == damaged

    again = session(tmp_path, store)
    assert again.returncode == 0, again.stderr
    assert abs(read_json(cal, check_calibration)["baseline_pitch_deg"]) <= MAX_BASELINE_PITCH_DEG
    events = read_jsonl(run_dirs(tmp_path)[-1] / "events.jsonl")
    assert events[0]["dst"] == "calibrate"  # recalibrated, the quarantined baseline unused


def test_torn_last_line_is_repaired_and_the_session_proceeds(store, tmp_path):
    history = store / "p1" / "history.jsonl"
    before = read_jsonl(history)
    with open(history, "ab") as fh:
        fh.write(b'{"record_version":1,"record_id":"p1-f3-x/L1/T0/I1","lik')  # killed mid-write

    note = doctor(tmp_path, store)
    assert note.returncode == 0, note.stdout  # harmless: reported as a note, not a problem
    assert "torn last line" in note.stdout

    proc = session(tmp_path, store)
    assert proc.returncode == 0, proc.stderr
    after = read_jsonl(history, check_record)
    assert after[: len(before)] == before and len(after) > len(before)
    assert b"lik{" not in history.read_bytes() and history.read_bytes().endswith(b"\n")


def test_damaged_run_files_stop_a_resume(store, tmp_path):
    assert session(tmp_path, store).returncode == 0
    (run_dir,) = run_dirs(tmp_path)
    interactions, progress = run_dir / "interactions.jsonl", run_dir / "progress.jsonl"

    _edit_record(interactions, _set("likert", 0))
    proc = run([*exorun_cmd(), f"resume={run_dir}"], tmp_path)
    assert_one_paragraph_refusal(proc, interactions, BAD + 1)

    assert doctor(tmp_path, run_dir, "--fix").returncode == 0
    _edit_record(progress, _set("params", {"scale_pct": -5.0, "delay_s": 0.1}))
    proc = run([*exorun_cmd(), f"resume={run_dir}"], tmp_path)
    assert_one_paragraph_refusal(proc, progress, BAD + 1)


def test_doctor_on_clean_directories_exits_0(clean_store, tmp_path):
    assert session(tmp_path, tmp_path / "store").returncode == 0
    for target in (clean_store, run_dirs(tmp_path)[0], tmp_path / "outputs", tmp_path):
        proc = doctor(tmp_path, target)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert "nothing wrong" in proc.stdout
    assert doctor(tmp_path, tmp_path / "outputs", "--fix").returncode == 0


def test_doctor_without_exorun_files_exits_2(tmp_path):
    (tmp_path / "empty").mkdir()
    assert doctor(tmp_path, tmp_path / "empty").returncode == 2
    assert doctor(tmp_path, tmp_path / "missing").returncode == 2


def test_doctor_refuses_to_fix_a_directory_a_session_holds(store, tmp_path):
    history = store / "p1" / "history.jsonl"
    HISTORY_CORRUPTIONS["likert_99"](history)
    damaged = history.read_bytes()
    with open(store / "p1" / ".exorun.lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # what a running session holds
        proc = doctor(tmp_path, store, "--fix")
        assert proc.returncode == 2, proc.stdout + proc.stderr
        assert "refusing" in proc.stderr and ".exorun.lock" in proc.stderr
        assert "\n\n" not in proc.stderr.strip()
        assert history.read_bytes() == damaged
        assert not (store / "p1" / "history.quarantine.jsonl").exists()
        assert doctor(tmp_path, store).returncode == 1  # checking needs no lock
    assert doctor(tmp_path, store, "--fix").returncode == 0


def test_doctor_reports_but_does_not_change_files_it_cannot_rebuild(store, tmp_path):
    assert session(tmp_path, store).returncode == 0
    (run_dir,) = run_dirs(tmp_path)
    (run_dir / "summary.json").write_text('{"session_id": ')
    (run_dir / "events.jsonl").write_bytes(b"not json\n" + (run_dir / "events.jsonl").read_bytes())
    proc = doctor(tmp_path, tmp_path, "--fix")
    assert proc.returncode == 1, proc.stdout  # summary.json is left for `exorun resume`
    assert "summary.json line 1" in proc.stdout and f"exorun resume={run_dir}" in proc.stdout
    assert (run_dir / "summary.json").read_text() == '{"session_id": '
    assert read_jsonl(run_dir / "events.quarantine.jsonl")[0]["text"] == "not json"
    assert read_jsonl(run_dir / "events.jsonl")  # the rest still parses


# -- the reader and writer themselves, in-process ------------------------------------------------------
def test_reader_names_file_and_line_for_each_kind_of_damage(tmp_path):
    path = tmp_path / "x.jsonl"
    cases = {
        b"\xff\n": "UTF-8",
        b"{oops\n": "not valid JSON",
        b'{"a": NaN}\n': "a: NaN",
        b'{"a": [1, -Infinity]}\n': "a/1: -Infinity",
        b'{"a": 1e999}\n': "1e999",
        b'"text"\n': "string, not an object",
    }
    for bad, words in cases.items():
        path.write_bytes(b'{"a": 1}\n\n' + bad + b'{"a": 2}\n')
        with pytest.raises(CorruptFileError) as info:
            read_jsonl(path)
        message = str(info.value)
        assert f"{path} line 3" in message and words in message, message
        assert "exorun-doctor" in message and "\n" not in message


def test_reader_applies_the_check_and_ignores_only_a_torn_tail(tmp_path):
    path = tmp_path / "x.jsonl"
    path.write_bytes(b'{"a": 1}\n{"a": 2}\n{"a": ')
    assert read_jsonl(path) == [{"a": 1}, {"a": 2}]
    assert [line.torn for line in scan_jsonl(path)] == [False, False, True]

    def positive(rec: dict) -> list:
        return check_calibration({"baseline_pitch_deg": 0.0, "samples": rec["a"] - 1, "duration_s": 1.0})

    with pytest.raises(CorruptFileError, match=r"line 1 is invalid: samples: 0 is less than the minimum of 1"):
        read_jsonl(path, check=positive)


def test_writer_refuses_nan_naming_file_and_key(tmp_path):
    path = tmp_path / "w.jsonl"
    with JsonlWriter(path) as w:
        w.append({"ok": 1.5})
        with pytest.raises(ValueError, match=r"w\.jsonl: refusing to write nan at latency_s/asr"):
            w.append({"latency_s": {"asr": float("nan")}})
        with pytest.raises(ValueError, match="inf at 0"):
            w.append([float("inf")])  # type: ignore[arg-type]
    assert read_jsonl(path) == [{"ok": 1.5}]


def test_store_refuses_to_save_what_it_would_refuse_to_read(tmp_path):
    store = ParticipantStore(tmp_path, "p9")
    for baseline in (1e6, float("nan"), -46.0):
        with pytest.raises(ValueError):
            store.save_calibration({"baseline_pitch_deg": baseline, "samples": 100, "duration_s": 1.0})
    assert store.calibration() is None
    store.save_calibration({"baseline_pitch_deg": -44.5, "samples": 100, "duration_s": 1.0})
    assert store.calibration() == {"baseline_pitch_deg": -44.5, "samples": 100, "duration_s": 1.0}
    (tmp_path / "p9" / "calibration.json").write_text('{"baseline_pitch_deg": 1, "samples": 0, "duration_s": 0}')
    with pytest.raises(CorruptFileError, match=r"calibration\.json line 1 is invalid: .*samples"):
        store.calibration()


def test_record_check_catches_what_the_schema_cannot(clean_store):
    rec = read_jsonl(clean_store / "p1" / "history.jsonl")[0]
    assert check_record(rec) == []
    assert [p.key for p in check_record({**rec, "reward": rec["reward"] + 0.5})] == ["reward"]
    assert [p.key for p in check_record({**rec, "iteration": rec["iteration"] + 1})] == ["record_id"]
    assert [p.key for p in check_record({**rec, "likert": 8})] == ["likert"]
    assert [p.key for p in check_record({**rec, "params_before": {"scale_pct": 15, "delay_s": 0.31}})] == [
        "params_before/delay_s"
    ]


def test_docs_describe_the_checked_files_and_ranges():
    doc = (REPO / "docs" / "records.md").read_text()
    assert "Reading records back: validation and exorun-doctor" in doc
    for name in [*JSONL_CHECKS, *JSON_CHECKS]:
        assert f"`{name}`" in doc, name
    assert f"±{MAX_BASELINE_PITCH_DEG:.0f}°" in doc
    assert "`history.quarantine.jsonl`" in doc and "`calibration.json.quarantine`" in doc


def test_tlx_check_knows_the_questionnaire_the_console_asks():
    from exorun.app.console import NASA_TLX

    assert tuple(key for key, _ in NASA_TLX) == TLX_SCALES


def test_fix_on_a_read_only_store_is_one_paragraph_and_a_retry_does_not_duplicate(store, tmp_path):
    history = store / "p1" / "history.jsonl"
    _edit_line(history, lambda raw: b"\xff\xfe not json")
    quarantine = store / "p1" / "history.quarantine.jsonl"
    # an earlier --fix that died after writing the quarantine entry, before the rewrite
    assert doctor(tmp_path, store, "--fix").returncode == 0
    entry = quarantine.read_bytes()
    shutil.copy(history, tmp_path / "fixed.jsonl")
    lines = history.read_bytes().split(b"\n")
    lines.insert(BAD, b"\xff\xfe not json")
    history.write_bytes(b"\n".join(lines))
    assert doctor(tmp_path, store, "--fix").returncode == 0
    assert quarantine.read_bytes() == entry  # the same line, the same bytes: quarantined once
    assert history.read_bytes() == (tmp_path / "fixed.jsonl").read_bytes()
    # a read-only store: one paragraph, exit 2, nothing changed
    history.write_bytes(b"\n".join(lines))
    before = history.read_bytes()
    ro = tmp_path / "ro"
    ro.mkdir()
    if subprocess.run(["mount", "--bind", "-o", "ro", str(store), str(ro)], capture_output=True).returncode != 0:
        pytest.skip("cannot make a read-only bind mount here")
    try:
        subprocess.run(["mount", "-o", "remount,ro,bind", str(ro)], check=False)
        proc = doctor(tmp_path, ro, "--fix")
    finally:
        subprocess.run(["umount", "-l", str(ro)], check=False)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert "could not fix" in proc.stderr and "--fix` again" in proc.stderr
    assert history.read_bytes() == before
