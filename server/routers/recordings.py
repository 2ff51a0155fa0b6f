"""Recordings: ROS 1 .bag or ROS 2 MCAP uploads, as the raw body or a multipart file field."""

from __future__ import annotations

from fastapi import APIRouter, Request, Response, status
from starlette.concurrency import run_in_threadpool

from alignav.store.db import Recording

from ..deps import UPLOAD_CONTENT, ReaderRole, RobotRole, ServiceDep, answer_stored, received_upload
from ..schemas import RecordingOut

router = APIRouter(prefix="/v1/recordings", tags=["recordings"])

UPLOAD_BODY = {"requestBody": {"required": True, "content": UPLOAD_CONTENT}}


def recording_out(r: Recording) -> RecordingOut:
    return RecordingOut(id=r.id, name=r.name, format=r.format, size_bytes=r.size_bytes, sha256=r.sha256,
                        topics=r.topics, created_at=r.created_at)


@router.post("", status_code=status.HTTP_201_CREATED, response_model=RecordingOut, openapi_extra=UPLOAD_BODY,
             responses={200: {"description": "the same bytes were uploaded before: the stored recording",
                              "model": RecordingOut},
                        400: {"description": "not a readable bag"}, 413: {"description": "over the upload limit"}})
async def upload_recording(request: Request, response: Response, service: ServiceDep, _: RobotRole,
                           name: str | None = None) -> RecordingOut:
    """Upload a bag; it is read once through to check it, then stored. ``name`` labels it."""
    async with received_upload(request, service, ".upload") as (tmp, filename, digest):
        row, created = await run_in_threadpool(service.add_recording, tmp, name or filename or "recording", digest)
    answer_stored(response, created, f"/v1/recordings/{row.id}")
    return recording_out(row)


@router.get("", response_model=list[RecordingOut])
def list_recordings(service: ServiceDep, _: ReaderRole) -> list[RecordingOut]:
    return [recording_out(r) for r in service.list_recordings()]


@router.get("/{recording_id}", response_model=RecordingOut, responses={404: {"description": "unknown ID"}})
def get_recording(recording_id: str, service: ServiceDep, _: ReaderRole) -> RecordingOut:
    return recording_out(service.get_recording(recording_id))
