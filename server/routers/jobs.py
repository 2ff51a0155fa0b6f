"""Jobs: state, progress and message of each queued piece of work; cancellation."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, HTTPException, status

from alignav.store.db import Job

from ..deps import ReaderRole, ServiceDep
from ..schemas import JobOut

router = APIRouter(prefix="/v1/jobs", tags=["jobs"])

# Who may cancel a job: the roles that may start its kind (the routes that create them admit the same).
CANCELLED_BY = {"build_dataset": {"admin"}, "train_model": {"admin"}, "adapt_model": {"operator", "admin"},
                "fit_utility": {"operator", "admin"}}


def job_out(j: Job) -> JobOut:
    return JobOut(id=j.id, kind=j.kind, target_id=j.target_id, state=j.state, progress=j.progress, message=j.message,
                  attempts=j.attempts, worker=j.worker, created_at=j.created_at, started_at=j.started_at, finished_at=j.finished_at)


@router.get("", response_model=list[JobOut])
def list_jobs(service: ServiceDep, _: ReaderRole,
              state: Literal["queued", "running", "succeeded", "failed", "cancelled"] | None = None) -> list[JobOut]:
    return [job_out(j) for j in service.jobs.recent(state)]


@router.get("/{job_id}", response_model=JobOut, responses={404: {"description": "unknown ID"}})
def get_job(job_id: str, service: ServiceDep, _: ReaderRole) -> JobOut:
    return job_out(service.jobs.get(job_id))


@router.post("/{job_id}/cancel", response_model=JobOut,
             responses={403: {"description": "this role may not start, so not cancel, a job of this kind"},
                        404: {"description": "unknown ID"}, 409: {"description": "the job has already ended"}})
def cancel_job(job_id: str, service: ServiceDep, role: ReaderRole) -> JobOut:
    """A queued job is cancelled at once; a running one stops at its next progress report. Only a role that
    may start a job of its kind may cancel it (a robot cancels nothing; an operator its fits and adaptations)."""
    kind = service.jobs.get(job_id).kind
    if role not in CANCELLED_BY.get(kind, {"admin"}):
        raise HTTPException(status.HTTP_403_FORBIDDEN, f"a {role} token may not cancel a {kind} job")
    return job_out(service.jobs.cancel(job_id))
