"""Where cost queries run: a few long-lived threads that share the CPU's cores between them, and what
happens when more queries come than they can answer.

A query alone gets every core for torch's intra-op parallelism (lowest latency); when several run at
once each gets its share, so the non-torch parts of one (JPEG decode, bird's-eye warp, arc scoring,
single-threaded) overlap with the encoder of another instead of leaving a core idle. Threads live as
long as the app, so torch's per-thread OpenMP team is made once (a fresh thread per request measured
25-50% slower).

Under load, a plan for an old frame is worth less than none: a robot that sends frames faster than they
are planned wants its newest planned. So a query may name its robot (``key``): a later query of the
same robot supersedes one still waiting, which is answered at once (``Superseded``) instead of
planned. And the queue is bounded: past ``max_waiting`` queries waiting, a new one is refused at once
(``Overloaded``, 503 with Retry-After) rather than answered stale after everyone else's. A stream
(``/v1/stream``) holds one query at a time and drops its own old frames, so it is never refused.
"""

from __future__ import annotations

import asyncio
import os
import threading
from collections import Counter
from concurrent.futures import Future, ThreadPoolExecutor

from alignav.store.errors import Overloaded, Superseded


class InferencePool:
    """``lanes`` single-thread executors; a query goes to the first idle lane (so a lone robot always meets
    the same warm thread, measured 3-5 ms faster than alternating), else to the least loaded one."""

    def __init__(self, lanes: int | None = None, cores: int | None = None, max_waiting: int = 16):
        self.cores = cores or os.cpu_count() or 1
        self.lanes = [ThreadPoolExecutor(1, thread_name_prefix=f"alignav-inference-{i}")
                      for i in range(lanes or self.cores)]
        self.max_waiting = max_waiting
        self._lock = threading.Lock()
        self._queued = [0] * len(self.lanes)  # queries submitted to each lane and not finished
        self._running = 0
        self._waiting_of: dict[str, Future] = {}  # a robot's query that waits for a lane
        self.dropped: Counter[str] = Counter()  # queries answered without being run, by why

    @property
    def waiting(self) -> int:
        """Queries submitted and not started (the queue /metrics shows)."""
        with self._lock:
            return self._waiting()

    def _waiting(self) -> int:  # with the lock held
        return sum(self._queued) - self._running

    @property
    def running(self) -> int:
        with self._lock:
            return self._running

    def _run(self, lane: int, fn, *args):
        import torch
        with self._lock:
            self._running += 1
            share = max(1, self.cores // self._running)
        torch.set_num_threads(share)
        try:
            return fn(*args)
        finally:
            with self._lock:
                self._running -= 1
                self._queued[lane] -= 1

    def _forget_if_cancelled(self, lane: int, future: Future) -> None:
        if future.cancelled():  # never ran (superseded, or its client went away): _run did not count it off
            with self._lock:
                self._queued[lane] -= 1

    async def run(self, fn, *args, key: str | None = None, sheddable: bool = True):
        """``fn(*args)`` on a lane. key: the robot the query plans for (a later one of it supersedes this one
        while it waits); sheddable: refused with ``Overloaded`` when ``max_waiting`` queries wait already."""
        with self._lock:
            waiting = self._waiting()
            if sheddable and waiting >= self.max_waiting:
                self.dropped["overloaded"] += 1
                raise Overloaded(f"{waiting} cost queries are waiting already; try again in a moment")
            lane = min(range(len(self.lanes)), key=lambda i: (self._queued[i], i))
            self._queued[lane] += 1
            future = self.lanes[lane].submit(self._run, lane, fn, *args)
            future.add_done_callback(lambda f, lane=lane: self._forget_if_cancelled(lane, f))
            older = self._waiting_of.get(key) if key is not None else None
            if key is not None:
                self._waiting_of[key] = future
        if older is not None and older.cancel():  # cancel() succeeds only if it has not started
            self.dropped["superseded"] += 1
        try:
            return await asyncio.wrap_future(future)
        except asyncio.CancelledError:
            if future.cancelled() and not _task_cancelled():
                raise Superseded(f"a newer frame of robot {key!r} came before this one was planned: that one is "
                                 "planned instead") from None
            raise
        finally:
            with self._lock:
                if key is not None and self._waiting_of.get(key) is future:
                    del self._waiting_of[key]

    def shutdown(self) -> None:
        for ex in self.lanes:
            ex.shutdown(wait=False, cancel_futures=True)


def _task_cancelled() -> bool:
    """Whether the awaiting task itself is being cancelled (its client went away), not the query's future."""
    task = asyncio.current_task()
    return task is not None and task.cancelling() > 0
