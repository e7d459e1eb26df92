"""A CAN wire between exactly two ends in one process: `LoopbackBus.pair(channel)` → (a, b);
what one end sends, the other receives, in order, as the very same `can.Message`.

python-can's virtual bus deep-copies every frame for every receiver (≈ 40 µs a frame here,
most of a simulated control tick); a loopback pair hands the object itself over through a
deque. That is only sound under its contract:

- one process, one thread: nothing is locked, and no other thread can deliver a frame while
  an end waits, so `recv` on an empty end returns None at once for `timeout=0`, sleeps out any
  other finite timeout (as a quiet bus would) and refuses to wait forever;
- a message belongs to the receiver once sent: the sender must not change it afterwards (the
  receiver may: the device stamps the replies it logs), and the bus changes nothing in it, so
  timestamps, channel and direction arrive as the sender set them.
"""

from __future__ import annotations

import time
from collections import deque
from typing import Any

import can


class LoopbackBus(can.BusABC):
    """One end of a loopback pair (make both with `pair`); a real `can.BusABC` (filters,
    `recv`, context manager, `shutdown`)."""

    def __init__(self, channel: str, can_filters: can.typechecking.CanFilters | None = None, **kwargs: Any):
        """An end not yet connected to anything; `pair` connects two."""
        self.channel = channel
        self.channel_info = f"loopback {channel}"
        self._rx: deque[can.Message] = deque()  # what the peer sent, oldest first
        self._peer: LoopbackBus | None = None
        self._open = True
        super().__init__(channel, can_filters=can_filters, **kwargs)

    @classmethod
    def pair(cls, channel: str) -> tuple[LoopbackBus, LoopbackBus]:
        """Two connected ends of one wire."""
        a, b = cls(channel), cls(channel)
        a._peer, b._peer = b, a
        return a, b

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Hand `msg` to the other end (gone: the frame is lost, as on a wire nobody listens to)."""
        if not self._open:
            raise can.CanOperationError(f"{self.channel_info}: cannot send on a closed bus")
        peer = self._peer
        if peer is not None and peer._open:
            peer._rx.append(msg)

    def recv(self, timeout: float | None = None) -> can.Message | None:
        """The oldest waiting frame that passes the filters (those that do not are dropped), else
        python-can's generic wait (`_recv_internal`: None at once for timeout 0)."""
        rx = self._rx
        if self._open:
            while rx:
                msg = rx.popleft()
                if self._filters is None or self._matches_filters(msg):
                    return msg
        return super().recv(timeout)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if not self._open:
            raise can.CanOperationError(f"{self.channel_info}: cannot receive on a closed bus")
        if self._rx:
            return self._rx.popleft(), False
        if timeout is None:  # single thread: nothing could ever arrive
            raise can.CanOperationError(f"{self.channel_info}: recv() without a timeout on an empty loopback")
        if timeout > 0:
            time.sleep(timeout)  # a quiet bus for the whole timeout
        return None, False

    def shutdown(self) -> None:
        """Close this end: it neither sends nor receives, and what the peer sends is dropped."""
        super().shutdown()
        self._open = False
        self._rx.clear()

    @property
    def pending(self) -> int:
        """Frames sent by the peer and not yet received here."""
        return len(self._rx)
