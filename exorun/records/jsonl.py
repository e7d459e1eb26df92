"""Crash-safe JSON Lines: one record per line, flushed and fsynced before the next step.

Reading back is strict. A torn last line (no newline: a process killed mid-write) is
ignored, as the next writer repairs it; any other bad line (not UTF-8, not JSON, a NaN or
Infinity token, not an object, or failing the caller's check) raises `CorruptFileError`
naming the file, the line and the `exorun-doctor` command that quarantines it. Writing
refuses NaN/Infinity, so exorun never produces a file it would refuse to read.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from exorun.errors import CorruptFileError

# What the doctor's --fix does to a whole JSON file that fails its check, and why that is safe.
RENAMED_ON_FIX = {"calibration.json": "the next session recalibrates"}


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a parsed value; `key` is its JSON path ("/"-joined, "" for the whole value)."""

    key: str
    message: str

    def __str__(self) -> str:
        return f"{self.key}: {self.message}" if self.key else self.message


# A check returns every problem of one parsed object (empty when it is valid).
Check = Callable[[dict[str, Any]], list[Problem]]


@dataclass(frozen=True)
class Line:
    """One line of a JSONL file as `scan_jsonl` found it."""

    number: int  # 1-based
    raw: bytes  # byte-exact, without its newline
    record: dict[str, Any] | None  # None when the line is bad or torn
    problem: str | None  # what is wrong; None when the line is valid
    torn: bool = False  # the last line has no newline: an interrupted write, repaired by the next writer


class JsonlWriter:
    """Append-only writer; each `append` is durable on return (survives SIGKILL/power loss)."""

    def __init__(self, path: str | Path, fsync: bool = True):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        repair_torn_tail(self.path)
        self._fh = open(self.path, "a", encoding="utf-8")  # noqa: SIM115 - held for the session
        self._fsync = fsync

    def append(self, record: dict[str, Any]) -> None:
        self._fh.write(dumps(record, self.path, separators=(",", ":"), sort_keys=True) + "\n")
        self._fh.flush()
        if self._fsync:
            os.fsync(self._fh.fileno())

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.close()

    def __enter__(self) -> JsonlWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def dumps(data: Any, path: str | Path, **kwargs: Any) -> str:
    """`json.dumps` that refuses NaN/Infinity, naming the file and the key that held it."""
    try:
        return json.dumps(data, allow_nan=False, **kwargs)
    except ValueError:
        bad = next(_nonfinite_floats(data), None)
        if bad is None:
            raise
        key, value = bad
        raise ValueError(
            f"{path}: refusing to write {value!r} at {key or 'the top level'}; exorun never writes NaN or "
            "Infinity, because no JSON reader (exorun's included) accepts them back. Nothing was written."
        ) from None


def write_json_atomic(path: str | Path, data: dict[str, Any]) -> None:
    """Write a whole JSON file so a reader sees the old or the new version, never half of one."""
    path = Path(path)
    tmp = path.with_suffix(".tmp")
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(dumps(data, path, indent=2))
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def repair_torn_tail(path: Path) -> None:
    """Drop a partial last line left by a process killed mid-write."""
    if not path.exists() or path.stat().st_size == 0:
        return
    with open(path, "rb+") as fh:
        data = fh.read()
        if data.endswith(b"\n"):
            return
        cut = data.rfind(b"\n") + 1
        fh.truncate(cut)


def read_jsonl(path: str | Path, check: Check | None = None) -> list[dict[str, Any]]:
    """All complete records; a torn trailing line is ignored, any other bad line raises `CorruptFileError`."""
    return list(iter_jsonl(path, check))


def iter_jsonl(path: str | Path, check: Check | None = None) -> Iterator[dict[str, Any]]:
    for _number, record in iter_numbered(path, check):
        yield record


def iter_numbered(path: str | Path, check: Check | None = None) -> Iterator[tuple[int, dict[str, Any]]]:
    """(1-based line number, record) of every complete record, checked like `read_jsonl`."""
    path = Path(path)
    for line in scan_jsonl(path, check):
        if line.torn:
            return
        if line.problem is not None:
            raise corrupt_file_error(path, line.number, line.problem)
        assert line.record is not None
        yield line.number, line.record


def scan_jsonl(path: str | Path, check: Check | None = None) -> Iterator[Line]:
    """Every non-blank line with what is wrong with it (the doctor lists them all; readers stop at one)."""
    path = Path(path)
    if not path.exists():
        return
    chunks = path.read_bytes().split(b"\n")
    last = len(chunks) - 1  # split leaves b"" after a final newline; anything else there is torn
    for index, raw in enumerate(chunks):
        if not raw.strip():
            continue
        number = index + 1
        if index == last:
            yield Line(number, raw, None, None, torn=True)
            return
        try:
            record = parse_object(raw)
        except ValueError as exc:
            yield Line(number, raw, None, str(exc))
            continue
        problems = check(record) if check is not None else []
        if problems:
            yield Line(number, raw, None, describe(problems))
        else:
            yield Line(number, raw, record, None)


def parse_object(raw: bytes) -> dict[str, Any]:
    """One JSON object from bytes, or ValueError saying (in words) what is wrong with them."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"is not valid UTF-8 (byte 0x{raw[exc.start]:02x} at column {exc.start + 1})") from None
    try:
        value, nonfinite = _loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"is not valid JSON ({exc.msg} at column {exc.colno})") from None
    if not isinstance(value, dict):
        raise ValueError(f"is a JSON {_json_type(value)}, not an object")
    if nonfinite:
        raise ValueError(describe(nonfinite))
    return value


def read_json(path: str | Path, check: Check | None = None) -> dict[str, Any]:
    """A whole JSON file holding one object, checked; anything wrong raises `CorruptFileError`."""
    path = Path(path)
    value, line, problem = inspect_json(path, check)
    if problem is not None:
        raise corrupt_file_error(path, line, problem)
    assert value is not None
    return value


def inspect_json(path: Path, check: Check | None = None) -> tuple[dict[str, Any] | None, int | None, str | None]:
    """(the object, None, None) for a valid file, else (None, the line where known, what is wrong)."""
    data = path.read_bytes()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        return None, data.count(b"\n", 0, exc.start) + 1, "is not valid UTF-8"
    try:
        value, problems = _loads(text)
    except json.JSONDecodeError as exc:
        return None, exc.lineno, f"is not valid JSON ({exc.msg} column {exc.colno})"
    if not isinstance(value, dict):
        return None, 1, f"is a JSON {_json_type(value)}, not an object"
    if not problems and check is not None:
        problems = check(value)
    if problems:
        return None, _line_of_key(text, problems[0].key), describe(problems)
    return value, None, None


def describe(problems: list[Problem], most: int = 3) -> str:
    """The first few problems as one clause; the doctor lists every line, so a hint of the rest is enough."""
    text = "; ".join(str(p) for p in problems[:most])
    return text + (f" (and {len(problems) - most} more)" if len(problems) > most else "")


def quarantine_path(path: Path) -> Path:
    """Where `exorun-doctor --fix` moves the bad lines of a JSONL file: `history.jsonl` → `history.quarantine.jsonl`."""
    return path.with_name(f"{path.stem}.quarantine.jsonl")


def recovery_advice(path: Path) -> str:
    where = path.parent
    check = f"Run `exorun-doctor {where}` to check, then `exorun-doctor {where} --fix`"
    if path.suffix == ".jsonl":
        return f"{check} to move the bad lines to {quarantine_path(path).name} beside it (nothing is deleted)."
    if path.name in RENAMED_ON_FIX:
        return f"{check} to rename it to {path.name}.quarantine ({RENAMED_ON_FIX[path.name]}; nothing is deleted)."
    return f"Run `exorun-doctor {where}` to check; it says how to recover this file (nothing was changed)."


def corrupt_file_error(path: Path, line: int | None, what: str) -> CorruptFileError:
    where = f"{path} line {line}" if line is not None else str(path)
    return CorruptFileError(
        f"{where} {what if what.startswith('is ') else 'is invalid: ' + what}. exorun stopped before using "
        f"this file, so nothing was learned from it. {recovery_advice(path)}"
    )


class _NonFinite:
    """Stands in for a NaN/Infinity token (or an overflowing number) so its key can be reported."""

    def __init__(self, token: str):
        self.token = token


def _loads(text: str) -> tuple[Any, list[Problem]]:
    """Parse JSON; every NaN, Infinity or overflowing number comes back as a problem at its key."""
    found = False

    def constant(token: str) -> _NonFinite:
        nonlocal found
        found = True
        return _NonFinite(token)

    def number(token: str) -> float | _NonFinite:
        value = float(token)
        return value if math.isfinite(value) else constant(token)

    value = json.loads(text, parse_constant=constant, parse_float=number)
    if not found:
        return value, []
    return value, [
        Problem(key, f"{token} is not a finite number (exorun never writes NaN or Infinity)")
        for key, token in _markers(value)
    ]


def _markers(value: Any, key: str = "") -> Iterator[tuple[str, str]]:
    if isinstance(value, _NonFinite):
        yield key, value.token
    elif isinstance(value, dict):
        for k, v in value.items():
            yield from _markers(v, f"{key}/{k}" if key else str(k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _markers(v, f"{key}/{i}" if key else str(i))


def _nonfinite_floats(value: Any, key: str = "") -> Iterator[tuple[str, float]]:
    if isinstance(value, float) and not math.isfinite(value):
        yield key, value
    elif isinstance(value, dict):
        for k, v in value.items():
            yield from _nonfinite_floats(v, f"{key}/{k}" if key else str(k))
    elif isinstance(value, list | tuple):
        for i, v in enumerate(value):
            yield from _nonfinite_floats(v, f"{key}/{i}" if key else str(i))


def _line_of_key(text: str, key: str) -> int | None:
    """1-based line of the first `"<last key segment>"` in the text: where an editor should look."""
    name = key.rsplit("/", 1)[-1]
    if not name:
        return None
    needle = json.dumps(name)
    for number, line in enumerate(text.splitlines(), start=1):
        if needle in line:
            return number
    return None


def _json_type(value: Any) -> str:
    names = {list: "array", str: "string", bool: "boolean", int: "number", float: "number", type(None): "null"}
    return names.get(type(value), type(value).__name__)
