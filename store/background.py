"""Errors in background threads (job heartbeats, the reaper, queue consumers, jobs that hit a bug): each is
logged with its traceback and counted by where it happened, and ``/metrics`` exports the counts, so a worker
that keeps failing quietly shows up on a dashboard instead of in nobody's terminal."""

from __future__ import annotations

import logging
import threading
from collections import Counter

_lock = threading.Lock()
_counts: Counter[str] = Counter()


def record_background_error(where: str, logger: logging.Logger) -> None:
    """Call inside an ``except`` block: logs the exception being handled and counts it under ``where``."""
    logger.exception("background error in %s", where)
    with _lock:
        _counts[where] += 1


def background_error_counts() -> dict[str, int]:
    """Errors counted so far in this process, by where they happened."""
    with _lock:
        return dict(_counts)
