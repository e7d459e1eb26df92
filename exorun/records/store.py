"""A participant's persistent data: calibration and full interaction history.

Both are validated on read (`exorun.records.validate`): a damaged or out-of-range file
raises `CorruptFileError` naming the file and line, so no policy learns from it and no
pitch is measured against a nonsense baseline.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from exorun.records.interaction import Interaction
from exorun.records.jsonl import JsonlWriter, describe, read_json, write_json_atomic
from exorun.records.lock import DirLock
from exorun.records.validate import check_calibration, read_interactions


class ParticipantStore:
    """`<root>/<participant>/{calibration.json, history.jsonl}` on the local disk."""

    def __init__(self, root: str | Path, participant_id: str, exclusive: bool = False):
        self.dir = Path(root) / participant_id
        self.dir.mkdir(parents=True, exist_ok=True)
        self.history_path = self.dir / "history.jsonl"
        self.calibration_path = self.dir / "calibration.json"
        self._writer: JsonlWriter | None = None
        # A session writes its participant's store alone (until close()); a second one is refused.
        self._lock = DirLock(self.dir, "participant store").acquire() if exclusive else None

    def history(self) -> list[Interaction]:
        """Every record once, in write order (duplicates from a crash-time retry dropped)."""
        seen: set[str] = set()
        out = []
        for rec in read_interactions(self.history_path):
            if rec.record_id not in seen:
                seen.add(rec.record_id)
                out.append(rec)
        return out

    def append(self, record: Interaction) -> None:
        if self._writer is None:
            self._writer = JsonlWriter(self.history_path)
        self._writer.append(record.to_dict())

    def reconcile(self, session_records: list[Interaction]) -> int:
        """Append session records a crash left out of the history; returns how many."""
        known = {r.record_id for r in self.history()}
        missing = [r for r in session_records if r.record_id not in known]
        for rec in missing:
            self.append(rec)
        return len(missing)

    def calibration(self) -> dict[str, Any] | None:
        if not self.calibration_path.exists():
            return None
        return read_json(self.calibration_path, check=check_calibration)

    def save_calibration(self, data: dict[str, Any]) -> None:
        # Refuse what the next session would refuse to read: fail now, at the measurement.
        problems = check_calibration(data)
        if problems:
            raise ValueError(
                f"calibration not saved to {self.calibration_path}: {describe(problems)}; "
                "check the pelvis IMU's mounting and recalibrate"
            )
        write_json_atomic(self.calibration_path, data)  # atomic: never a half-written calibration

    def append_questionnaire(self, answers: dict[str, Any]) -> None:
        with JsonlWriter(self.dir / "questionnaires.jsonl") as w:
            w.append(answers)

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
        if self._lock is not None:
            self._lock.release()
