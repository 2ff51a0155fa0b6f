"""Dependencies the routes declare: the service, the caller's role, size-limited request bodies."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Annotated

from fastapi import Depends, Request

from alignav.store.errors import TooLarge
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
