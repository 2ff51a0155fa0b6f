"""The job ledger: every job's row in the metadata DB and the state machine it follows.

    queued --claim--> running --finish--> succeeded | failed | cancelled
      |                 |  \\--reap (heartbeat stopped)--> queued again (attempts left) | failed
      \\--cancel------> cancelled          (a running job asked to cancel stops at its next heartbeat)

A job is claimed by exactly one worker run (its run token), reports progress through a heartbeat, and is
re-queued or failed by ``reap_stale`` when its worker dies. Every transition is one conditional UPDATE, so
two processes racing for the same job change it once. A job that ends other than succeeded fails the
dataset or model it was building. Jobs reach a worker through the ``enqueue`` callable (the queue lives in
``workers/``); the queue carries only job IDs.
"""

from __future__ import annotations

import socket
import uuid
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from sqlalchemy import func, select, update
from sqlalchemy.orm import Session, sessionmaker

from .db import Dataset, Job, Model, Policy, SocialPlanner, new_id, now
from .errors import Conflict, JobCancelled, JobLost, NotFound, QueueUnavailable

if TYPE_CHECKING:
    from .service import Limits

JOB_STATES = ("queued", "running", "succeeded", "failed", "cancelled")
FINAL_STATES = ("succeeded", "failed", "cancelled")


class JobLedger:
    def __init__(self, sessions: sessionmaker, limits: Limits, enqueue: Callable[[str], None] | None = None,
                 on_failed: Callable[[Job], None] | None = None):
        self.sessions = sessions
        self.limits = limits
        self.enqueue = enqueue  # set by workers.queue.JobQueue; None: jobs are only recorded (tests, tools)
        self.on_failed = on_failed  # called with a job the reaper failed (its partial output goes)

    # ------------------------------------------------------------------ creating and queueing
    def create(self, s: Session, kind: str, target_id: str, params: dict | None = None) -> Job:
        """A queued job, added to the caller's transaction (with the row it works on); ``submit`` it after commit."""
        job = Job(id=new_id("job"), kind=kind, target_id=target_id, params=params or {}, state="queued",
                  message="queued", progress=0.0, attempts=0, cancel_requested=False)
        s.add(job)
        return job

    def submit(self, job_id: str) -> None:
        """Hand a committed job to the queue; if the queue cannot take it, the job is failed and QueueUnavailable raised."""
        if self.enqueue is None:
            return
        try:
            self.enqueue(job_id)
        except Exception as err:  # redis down, disk full: the job exists but no worker will see it
            with self.sessions.begin() as s:
                s.execute(update(Job).where(Job.id == job_id).values(state="failed", finished_at=now(),
                                                                      message=f"queue unavailable: {err}"))
            raise QueueUnavailable(f"the job queue is unavailable ({err.__class__.__name__}); try again") from None

    # ------------------------------------------------------------------ reading
    def live_targets(self) -> set[str]:
        """IDs of what queued and running jobs build: their scratch space under ``work/`` must stay."""
        with self.sessions() as s:
            return set(s.scalars(select(Job.target_id).where(Job.state.in_(("queued", "running")))))

    def get(self, job_id: str) -> Job:
        with self.sessions() as s:
            job = s.get(Job, job_id)
        if job is None:
            raise NotFound(f"no job {job_id!r}")
        return job

    def recent(self, state: str | None = None, limit: int = 100) -> list[Job]:
        """The newest jobs first, optionally only those in ``state``."""
        with self.sessions() as s:
            q = select(Job).order_by(Job.created_at.desc()).limit(limit)
            if state is not None:
                q = q.where(Job.state == state)
            return list(s.scalars(q))

    def counts(self) -> dict[str, int]:
        """How many jobs are in each state (every state named, 0 included)."""
        with self.sessions() as s:
            rows = s.execute(select(Job.state, func.count()).group_by(Job.state)).all()
        return {state: 0 for state in JOB_STATES} | {state: int(n) for state, n in rows}

    # ------------------------------------------------------------------ transitions
    def cancel(self, job_id: str) -> Job:
        """A queued job is cancelled at once; a running one is asked to stop (its next heartbeat raises JobCancelled)."""
        with self.sessions.begin() as s:
            job = s.get(Job, job_id)
            if job is None:
                raise NotFound(f"no job {job_id!r}")
            if job.state in FINAL_STATES:
                raise Conflict(f"job {job_id} has already {job.state}")
            if job.state == "queued":
                job.state, job.message, job.finished_at = "cancelled", "cancelled before it started", now()
                self._fail_target(s, job)
            else:
                job.cancel_requested, job.message = True, "cancelling"
        return self.get(job_id)

    def claim(self, job_id: str, worker: str | None = None) -> Job | None:
        """Mark a queued job running for this run; None when it is not queued (cancelled, taken, unknown)."""
        token = uuid.uuid4().hex
        with self.sessions.begin() as s:
            done = s.execute(update(Job).where(Job.id == job_id, Job.state == "queued").values(
                state="running", run_token=token, attempts=Job.attempts + 1, heartbeat_at=now(), started_at=now(),
                worker=worker or socket.gethostname(), message="started"))
        if done.rowcount != 1:
            return None
        return self.get(job_id)

    def heartbeat(self, job: Job, progress: float | None = None, message: str | None = None) -> None:
        """Record liveness (and progress); raises JobLost if the claim was taken, JobCancelled if asked to stop."""
        values: dict[str, Any] = {"heartbeat_at": now()}
        if progress is not None:
            values["progress"] = float(min(max(progress, 0.0), 1.0))
        if message is not None:
            values["message"] = message[:500]
        with self.sessions.begin() as s:
            done = s.execute(update(Job).where(Job.id == job.id, Job.run_token == job.run_token,
                                               Job.state == "running").values(**values))
            if done.rowcount != 1:
                raise JobLost(f"job {job.id} is no longer held by this run")
            cancel = s.scalar(select(Job.cancel_requested).where(Job.id == job.id))
        if cancel:
            raise JobCancelled(f"job {job.id} was cancelled")

    def finish(self, job: Job, state: str, message: str) -> bool:
        """Record how this run ended; False when the run no longer held the job (nothing changed)."""
        if state not in FINAL_STATES:
            raise ValueError(f"a job finishes as one of {FINAL_STATES}, not {state!r}")
        values: dict[str, Any] = {"state": state, "message": message[:2000], "finished_at": now()}
        if state == "succeeded":
            values["progress"] = 1.0
        with self.sessions.begin() as s:
            done = s.execute(update(Job).where(Job.id == job.id, Job.run_token == job.run_token).values(**values))
            if done.rowcount == 1 and state != "succeeded":
                self._fail_target(s, job)
        return done.rowcount == 1

    def reap_stale(self) -> list[str]:
        """Running jobs whose heartbeat stopped: re-queue (returned, and enqueued again) or fail them."""
        stale_s, max_attempts = self.limits.stale_after_s, self.limits.max_attempts
        cutoff = now() - stale_s
        with self.sessions() as s:
            stale = list(s.scalars(select(Job).where(Job.state == "running", Job.heartbeat_at < cutoff)))
        requeued = []
        for job in stale:
            again = job.attempts < max_attempts
            values: dict[str, Any] = (
                {"state": "queued", "run_token": None,
                 "message": f"worker {job.worker} lost (no heartbeat for {stale_s:.0f} s); "
                            f"re-queued for attempt {job.attempts + 1} of {max_attempts}"}
                if again else
                {"state": "failed", "finished_at": now(),
                 "message": f"worker {job.worker} lost (no heartbeat for {stale_s:.0f} s) "
                            f"on attempt {job.attempts} of {max_attempts}"})
            with self.sessions.begin() as s:
                done = s.execute(update(Job).where(Job.id == job.id, Job.run_token == job.run_token,
                                                   Job.state == "running").values(**values))
                if done.rowcount == 1 and not again:
                    self._fail_target(s, job)
            if done.rowcount == 1 and again:
                requeued.append(job.id)
            elif done.rowcount == 1 and self.on_failed is not None:
                self.on_failed(job)
        for job_id in requeued:
            try:
                self.submit(job_id)
            except QueueUnavailable:
                pass  # marked failed by submit
        return requeued

    @staticmethod
    def _fail_target(s: Session, job: Job) -> None:
        """A job that did not succeed fails what it was building, if that is still pending."""
        if job.kind == "build_dataset":
            s.execute(update(Dataset).where(Dataset.id == job.target_id, Dataset.state == "pending").values(state="failed"))
        elif job.kind in ("train_model", "adapt_model"):
            s.execute(update(Model).where(Model.id == job.target_id, Model.state == "pending").values(state="failed"))
        elif job.kind == "train_policy":
            s.execute(update(Policy).where(Policy.id == job.target_id, Policy.state == "pending").values(state="failed"))
        elif job.kind == "train_social_planner":
            s.execute(update(SocialPlanner).where(SocialPlanner.id == job.target_id, SocialPlanner.state == "pending")
                      .values(state="failed"))
        if job.kind == "adapt_model":  # its adaptation dataset was being built by the same job
            s.execute(update(Dataset).where(Dataset.id == job.params.get("dataset_id"), Dataset.state == "pending")
                      .values(state="failed"))
