"""Recordings: ROS 1 .bag or ROS 2 MCAP uploads, as the raw body or a multipart file field."""

from __future__ import annotations

import hashlib

from fastapi import APIRouter, Request, Response, status
from starlette.concurrency import run_in_threadpool
from starlette.requests import Request as StarletteRequest

from alignav.store.db import Recording
from alignav.store.errors import BadInput

from ..deps import ReaderRole, RobotRole, ServiceDep, spool_body_limited
from ..schemas import RecordingOut

router = APIRouter(prefix="/v1/recordings", tags=["recordings"])

UPLOAD_BODY = {"requestBody": {"required": True, "content": {
    "application/octet-stream": {"schema": {"type": "string", "format": "binary"}},
    "multipart/form-data": {"schema": {"type": "object", "properties": {"file": {"type": "string", "format": "binary"}},
                                       "required": ["file"]}}}}}


def recording_out(r: Recording) -> RecordingOut:
    return RecordingOut(id=r.id, name=r.name, format=r.format, size_bytes=r.size_bytes, sha256=r.sha256,
                        topics=r.topics, created_at=r.created_at)


async def _replay_form_file(request: Request, raw_path, out_path) -> tuple[str, str]:
    """Parse a spooled multipart body; copy its first file to ``out_path``; return its name and sha256."""
    def chunks():
        with open(raw_path, "rb") as f:
            while chunk := f.read(1 << 20):
                yield chunk
    it = chunks()

    async def receive():
        chunk = next(it, None)
        return {"type": "http.request", "body": chunk or b"", "more_body": chunk is not None}
    form = await StarletteRequest(request.scope, receive).form(max_files=1, max_fields=10)
    try:
        upload = next((v for v in form.values() if hasattr(v, "filename")), None)
        if upload is None:
            raise BadInput("the multipart body has no file field")
        h = hashlib.sha256()
        with open(out_path, "wb") as f:
            while chunk := upload.file.read(1 << 20):
                h.update(chunk)
                f.write(chunk)
        return upload.filename or "recording", h.hexdigest()
    finally:
        await form.close()


@router.post("", status_code=status.HTTP_201_CREATED, response_model=RecordingOut, openapi_extra=UPLOAD_BODY,
             responses={200: {"description": "the same bytes were uploaded before: the stored recording",
                              "model": RecordingOut},
                        400: {"description": "not a readable bag"}, 413: {"description": "over the upload limit"}})
async def upload_recording(request: Request, response: Response, service: ServiceDep, _: RobotRole,
                           name: str | None = None) -> RecordingOut:
    """Upload a bag; it is read once through to check it, then stored. ``name`` labels it."""
    limit = service.limits.max_upload_bytes
    tmp = service.artifacts.temp_file(".upload")
    try:
        if request.headers.get("content-type", "").startswith("multipart/form-data"):
            raw = service.artifacts.temp_file(".multipart")
            try:
                await spool_body_limited(request, limit, raw)
                filename, digest = await _replay_form_file(request, raw, tmp)
            finally:
                raw.unlink(missing_ok=True)
        else:
            digest = await spool_body_limited(request, limit, tmp)
            filename = "recording"
        row, created = await run_in_threadpool(service.add_recording, tmp, name or filename, digest)
    finally:
        tmp.unlink(missing_ok=True)
    if not created:
        response.status_code = status.HTTP_200_OK
    response.headers["Location"] = f"/v1/recordings/{row.id}"
    return recording_out(row)


@router.get("", response_model=list[RecordingOut])
def list_recordings(service: ServiceDep, _: ReaderRole) -> list[RecordingOut]:
    return [recording_out(r) for r in service.list_recordings()]


@router.get("/{recording_id}", response_model=RecordingOut, responses={404: {"description": "unknown ID"}})
def get_recording(recording_id: str, service: ServiceDep, _: ReaderRole) -> RecordingOut:
    return recording_out(service.get_recording(recording_id))
