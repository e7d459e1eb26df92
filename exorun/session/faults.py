"""Test-only fault injection, attached to a session as a record listener (never by the session).

`SigkillAfterRecords(n)` SIGKILLs the process the moment the run's interactions.jsonl holds n
records, before the participant's history has the last one: the worst moment for a kill, which
a resume must repair (`ParticipantStore.reconcile`). Config: `debug.sigkill_after_records`.
"""

from __future__ import annotations

import os
import signal

from exorun.records.interaction import Interaction
from exorun.session.ports import RecordListener


class SigkillAfterRecords:
    def __init__(self, records: int):
        self.records = records

    def __call__(self, record: Interaction, count: int) -> None:
        if count == self.records:
            os.kill(os.getpid(), signal.SIGKILL)


def injected_faults(sigkill_after_records: int | None) -> list[RecordListener]:
    """The record listeners `debug.*` asks for (none when it asks for none)."""
    return [] if sigkill_after_records is None else [SigkillAfterRecords(int(sigkill_after_records))]
