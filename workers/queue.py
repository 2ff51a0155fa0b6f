"""The job queue: Huey, on SQLite (embedded, one machine) or Redis (several machines), behind one API.

The queue carries only job IDs; what a job is and how far it got lives in the metadata DB (the
service layer), so the queue can lose nothing that matters: a job whose message is lost with a
killed worker is found by the reaper through its stopped heartbeat and enqueued again.

    queue URL            backend
    (empty)              SQLite file DATA_DIR/queue.db
    sqlite:///PATH       SQLite file PATH
    redis://HOST:PORT/N  Redis
"""

from __future__ import annotations

import logging
import os
import socket
import threading
from pathlib import Path

from huey import RedisHuey, SqliteHuey

from alignav.store.background import record_background_error
from alignav.store.service import Service

from .jobs import run_job

log = logging.getLogger(__name__)

TASK_NAME = "alignav.run_job"


def make_huey(queue_url: str, data_dir: str | Path):
    if not queue_url:
        return SqliteHuey("alignav", filename=str(Path(data_dir) / "queue.db"), results=False)
    if queue_url.startswith("sqlite:///"):
        return SqliteHuey("alignav", filename=queue_url[len("sqlite:///"):], results=False)
    if queue_url.startswith(("redis://", "rediss://", "unix://")):
        return RedisHuey("alignav", url=queue_url, results=False)
    raise ValueError(f"queue URL {queue_url!r}: use sqlite:///PATH or redis://HOST:PORT/DB (or nothing)")


class JobQueue:
    """Huey plus the one task it runs (``run_job`` by job ID) for one service."""

    def __init__(self, service: Service, queue_url: str = "", worker_name: str | None = None):
        self.service = service
        self.huey = make_huey(queue_url, service.data_dir)
        self.worker_name = worker_name or f"{socket.gethostname()}:{os.getpid()}"
        self._task = self.huey.task(name=TASK_NAME)(self._run)
        service.jobs.enqueue = self.enqueue

    def _run(self, job_id: str) -> None:
        run_job(self.service, job_id, self.worker_name)

    def enqueue(self, job_id: str) -> None:
        self._task(job_id)

    def start_threads(self, workers: int, stop: threading.Event) -> list[threading.Thread]:
        """In-process consumers (``alignav serve``): threads that dequeue and run jobs until ``stop``."""
        threads = [threading.Thread(target=self._consume, args=(stop,), daemon=True, name=f"alignav-worker-{i}")
                   for i in range(workers)]
        for t in threads:
            t.start()
        return threads

    def _consume(self, stop: threading.Event) -> None:
        while not stop.is_set():
            try:
                task = self.huey.dequeue()
            except Exception:  # queue backend unreachable for a moment
                record_background_error("queue consumer", log)
                stop.wait(1.0)
                continue
            if task is None:
                stop.wait(0.3)
                continue
            self.huey.execute(task)

    def run_consumer(self, workers: int) -> None:
        """A standalone consumer (``alignav worker``): Huey's own, with its signal handling; blocks. An idle one
        polls at most a second apart (Huey's default backs off to 10 s, and a job queued then waited that long)."""
        self.huey.create_consumer(workers=workers, worker_type="thread", periodic=False, max_delay=1.0).run()


def start_reaper(service: Service, stop: threading.Event, every_s: float = 5.0) -> threading.Thread:
    """Re-queue or fail jobs whose worker died (any process may run one; the DB update decides once)."""
    def loop() -> None:
        while not stop.wait(every_s):
            try:
                service.jobs.reap_stale()
            except Exception:  # DB busy: next round
                record_background_error("reaper", log)
    t = threading.Thread(target=loop, daemon=True, name="alignav-reaper")
    t.start()
    return t
