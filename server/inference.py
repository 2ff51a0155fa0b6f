"""Where cost queries run: a few long-lived threads that share the CPU's cores between them.

A query alone gets every core for torch's intra-op parallelism (lowest latency); when several run at
once each gets its share, so the non-torch parts of one (JPEG decode, bird's-eye warp, arc scoring,
single-threaded) overlap with the encoder of another instead of leaving a core idle. Threads live as
long as the app, so torch's per-thread OpenMP team is made once (a fresh thread per request measured
25-50% slower).
"""

from __future__ import annotations

import asyncio
import os
import threading
from concurrent.futures import ThreadPoolExecutor


class InferencePool:
    """``lanes`` single-thread executors; a query goes to the first idle lane (so a lone robot always meets
    the same warm thread, measured 3-5 ms faster than alternating), else to the least loaded one."""

    def __init__(self, lanes: int | None = None, cores: int | None = None):
        self.cores = cores or os.cpu_count() or 1
        self.lanes = [ThreadPoolExecutor(1, thread_name_prefix=f"alignav-inference-{i}")
                      for i in range(lanes or self.cores)]
        self._lock = threading.Lock()
        self._queued = [0] * len(self.lanes)  # queries submitted to each lane and not finished
        self._running = 0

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

    async def run(self, fn, *args):
        with self._lock:
            lane = min(range(len(self.lanes)), key=lambda i: (self._queued[i], i))
            self._queued[lane] += 1
        return await asyncio.get_running_loop().run_in_executor(self.lanes[lane], self._run, lane, fn, *args)

    def shutdown(self) -> None:
        for ex in self.lanes:
            ex.shutdown(wait=False, cancel_futures=True)
