"""The device interface the session drives: apply parameters, read the pelvis IMU, and
always leave zero torque behind (context manager)."""

from __future__ import annotations

from typing import Any, Protocol

from exorun.types import ImuWindow, Params


class Device(Protocol):
    def __enter__(self) -> Device: ...

    def __exit__(self, *exc: object) -> None: ...

    def apply(self, params: Params) -> Params:
        """Apply (after clamping to the safe range); returns what was applied."""

    def read_pelvis_imu(self, duration_s: float, label: str) -> ImuWindow: ...

    def walk(self, duration_s: float, label: str) -> None:
        """The participant walks with the current parameters (the control loop runs)."""

    def stats(self) -> dict[str, Any]:
        """Control-loop statistics for the session summary (empty without a loop)."""

    def state(self) -> dict[str, Any]: ...

    def checkpoint(self) -> dict[str, Any] | None:
        """What a resumed session needs to continue exactly here (None: cannot be replayed)."""

    def restore(self, checkpoint: dict[str, Any]) -> None:
        """Continue from a checkpoint taken by an earlier process of the same run."""
