"""A participant's persistent data: calibration and full interaction history."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from exorun.tracking.jsonl import JsonlWriter, read_jsonl


class ParticipantStore:
    """`<root>/<participant>/{calibration.json, history.jsonl}` on the local disk."""

    def __init__(self, root: str | Path, participant_id: str):
        self.dir = Path(root) / participant_id
        self.dir.mkdir(parents=True, exist_ok=True)
        self.history_path = self.dir / "history.jsonl"
        self.calibration_path = self.dir / "calibration.json"
        self._writer: JsonlWriter | None = None

    def history(self) -> list[dict[str, Any]]:
        """Every record once, in write order (duplicates from a crash-time retry dropped)."""
        seen: set[str] = set()
        out = []
        for rec in read_jsonl(self.history_path):
            if rec["record_id"] not in seen:
                seen.add(rec["record_id"])
                out.append(rec)
        return out

    def append(self, record: dict[str, Any]) -> None:
        if self._writer is None:
            self._writer = JsonlWriter(self.history_path)
        self._writer.append(record)

    def reconcile(self, session_records: list[dict[str, Any]]) -> int:
        """Append session records a crash left out of the history; returns how many."""
        known = {r["record_id"] for r in self.history()}
        missing = [r for r in session_records if r["record_id"] not in known]
        for rec in missing:
            self.append(rec)
        return len(missing)

    def calibration(self) -> dict[str, Any] | None:
        if not self.calibration_path.exists():
            return None
        return json.loads(self.calibration_path.read_text())

    def save_calibration(self, data: dict[str, Any]) -> None:
        tmp = self.calibration_path.with_suffix(".tmp")
        tmp.write_text(json.dumps(data, indent=2))
        os.replace(tmp, self.calibration_path)  # atomic: never a half-written calibration

    def append_questionnaire(self, answers: dict[str, Any]) -> None:
        with JsonlWriter(self.dir / "questionnaires.jsonl") as w:
            w.append(answers)

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
