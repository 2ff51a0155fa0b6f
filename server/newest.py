"""The newest input of a streaming client, for handlers that answer one input at a time: an input that
arrives while the previous one is being answered replaces any still waiting (which is counted as dropped),
so a robot that sends faster than it is served gets its newest frame answered, never a backlog."""

from __future__ import annotations

import asyncio
from typing import Any


class NewestInput:
    """One slot: ``put`` from the receiving task, ``take`` from the answering one; ``ready`` is set when there
    is something to take or the client went away (``close``)."""

    def __init__(self, ready: asyncio.Event | None = None):
        self.ready = ready or asyncio.Event()
        self.closed = asyncio.Event()
        self._item: Any = None
        self._seq = 0
        self._dropped = 0

    def put(self, item: Any) -> None:
        if self._item is not None:
            self._dropped += 1
        self._item, self._seq = item, self._seq + 1
        self.ready.set()

    def take(self) -> tuple[Any, int, int]:
        """(the newest input or None, its sequence number, how many were dropped before it); the slot empties."""
        item, seq, dropped = self._item, self._seq, self._dropped
        self._item, self._dropped = None, 0
        return item, seq, dropped

    def close(self) -> None:
        self.closed.set()
        self.ready.set()
