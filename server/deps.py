"""Dependencies the routes declare: the service, the caller's role, size-limited request bodies."""

from __future__ import annotations

import hashlib
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Annotated

from fastapi import Depends, Request, Response, status
from starlette.requests import Request as StarletteRequest

from alignav.store.errors import BadInput, TooLarge
from alignav.store.service import Service

from .auth import allow


def get_service(request: Request) -> Service:
    return request.app.state.service


ServiceDep = Annotated[Service, Depends(get_service)]
RobotRole = Annotated[str, Depends(allow("robot"))]
OperatorRole = Annotated[str, Depends(allow("operator"))]
AdminRole = Annotated[str, Depends(allow())]
ReaderRole = Annotated[str, Depends(allow("robot", "operator"))]


async def run_inference(app, fn, *args, robot: str | None = None, sheddable: bool = True):
    """Run a cost query on the app's inference threads (``server.inference``: a robot's newer query
    supersedes its waiting one; past the waiting limit a sheddable query is refused)."""
    return await app.state.inference.run(fn, *args, key=robot, sheddable=sheddable)


def _too_large(limit: int) -> TooLarge:
    return TooLarge(f"the body is over the limit of {limit} bytes ({limit / (1 << 20):.0f} MiB)")


async def _chunks_within(request: Request, limit: int):
    """The body's chunks, refusing (413) as soon as it is known to pass ``limit`` bytes: at once from the
    declared Content-Length, else while it streams in."""
    try:
        declared = int(request.headers["content-length"])
    except (KeyError, ValueError):
        declared = None
    if declared is not None and declared > limit:
        raise _too_large(limit)
    size = 0
    async for chunk in request.stream():
        size += len(chunk)
        if size > limit:
            raise _too_large(limit)
        yield chunk


async def read_body_limited(request: Request, limit: int) -> bytes:
    """The whole body in memory (a camera frame), at most ``limit`` bytes."""
    return b"".join([chunk async for chunk in _chunks_within(request, limit)])


async def spool_body_limited(request: Request, limit: int, path: Path) -> str:
    """Stream the body to ``path`` (never all in memory), at most ``limit`` bytes; returns its sha256."""
    h = hashlib.sha256()
    try:
        with open(path, "wb") as f:
            async for chunk in _chunks_within(request, limit):
                h.update(chunk)
                f.write(chunk)
    except BaseException:
        path.unlink(missing_ok=True)
        raise
    return h.hexdigest()


UPLOAD_CONTENT = {  # an upload's body in the OpenAPI schema: raw bytes, or a multipart form with a file field
    "application/octet-stream": {"schema": {"type": "string", "format": "binary"}},
    "multipart/form-data": {"schema": {"type": "object", "properties": {"file": {"type": "string", "format": "binary"}},
                                       "required": ["file"]}}}


def answer_stored(response: Response, created: bool, location: str) -> None:
    """An upload's answer: 201 with its ``Location``, or 200 (and the same Location) where the same bytes were
    stored before (uploads are deduplicated by sha256)."""
    if not created:
        response.status_code = status.HTTP_200_OK
    response.headers["Location"] = location


@asynccontextmanager
async def received_upload(request: Request, service: Service, suffix: str) -> AsyncIterator[tuple[Path, str, str]]:
    """An uploaded file (the raw body, or a multipart form's first file) spooled to a scratch file within the
    upload limit: yields (path, the client's file name or "", sha256); the scratch file is removed afterwards."""
    limit = service.limits.max_upload_bytes
    tmp = service.artifacts.temp_file(suffix)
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
            filename = ""
        yield tmp, filename, digest
    finally:
        tmp.unlink(missing_ok=True)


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
        return upload.filename or "", h.hexdigest()
    finally:
        await form.close()


