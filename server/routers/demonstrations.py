"""Demonstrations for VOILA: a person's video of the route (or a bag with a camera topic) uploaded, or one filmed
in the simulator; their frames as a strip."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Request, Response, status
from fastapi.responses import FileResponse
from starlette.concurrency import run_in_threadpool

from alignav.store.db import Demonstration

from ..deps import UPLOAD_CONTENT, OperatorRole, ReaderRole, ServiceDep, answer_stored, received_upload
from ..schemas import Accepted, DemonstrationOut, FilmDemonstrationIn

router = APIRouter(prefix="/v1/demonstrations", tags=["demonstrations"])

Topic = Annotated[str | None, Query(max_length=255, description="a bag's image topic (needed when it has several)")]


def demonstration_out(d: Demonstration) -> DemonstrationOut:
    return DemonstrationOut(id=d.id, name=d.name, format=d.format, size_bytes=d.size_bytes, sha256=d.sha256,
                            frames=d.frames, width=d.width, height=d.height, topic=d.topic, world=d.world,
                            has_path=d.has_path, strip_url=f"/v1/demonstrations/{d.id}/strip.png", created_at=d.created_at)


@router.post("", status_code=status.HTTP_201_CREATED, response_model=DemonstrationOut,
             openapi_extra={"requestBody": {"required": True, "content": UPLOAD_CONTENT}},
             responses={200: {"description": "the same bytes were uploaded before: the stored demonstration",
                              "model": DemonstrationOut},
                        400: {"description": "not a readable video or bag, no frames, or too few"},
                        413: {"description": "over the upload limit"}})
async def upload_demonstration(request: Request, response: Response, service: ServiceDep, _: OperatorRole,
                               name: Annotated[str | None, Query(max_length=255)] = None, topic: Topic = None,
                               filename: Annotated[str | None, Query(max_length=255, description=(
                                   "the file's name, for its type (.mp4, .mov, .avi, .mkv); a multipart upload "
                                   "carries its own"))] = None) -> DemonstrationOut:
    """Upload a demonstration: a video (MP4, MOV, AVI, MKV) or a ROS bag with an image topic, raw or as a
    multipart file. Every frame is decoded once to check it; the frames are all VOILA learns from."""
    async with received_upload(request, service, ".demo") as (tmp, sent_name, digest):
        given = sent_name or filename or ""
        row, created = await run_in_threadpool(service.policies.add_demonstration, tmp, name or given, digest, given,
                                               topic)
    answer_stored(response, created, f"/v1/demonstrations/{row.id}")
    return demonstration_out(row)


@router.post("/film", status_code=status.HTTP_202_ACCEPTED, response_model=Accepted,
             responses={422: {"description": "unknown world or agent"}})
def film_demonstration(body: FilmDemonstrationIn, service: ServiceDep, _: OperatorRole) -> Accepted:
    """Queue the simulator to film one: ``id`` is the demonstration's once the job has succeeded."""
    demo_id, job = service.policies.record_demonstration(body.world, body.agent)
    return Accepted(id=demo_id, job_id=job.id)


@router.get("", response_model=list[DemonstrationOut])
def list_demonstrations(service: ServiceDep, _: ReaderRole) -> list[DemonstrationOut]:
    return [demonstration_out(d) for d in service.policies.list_demonstrations()]


@router.get("/{demonstration_id}", response_model=DemonstrationOut, responses={404: {"description": "unknown ID"}})
def get_demonstration(demonstration_id: str, service: ServiceDep, _: ReaderRole) -> DemonstrationOut:
    return demonstration_out(service.policies.get_demonstration(demonstration_id))


@router.get("/{demonstration_id}/strip.png", response_class=FileResponse,
            responses={200: {"content": {"image/png": {}}}, 404: {"description": "unknown ID"}})
def demonstration_strip(demonstration_id: str, service: ServiceDep, _: ReaderRole) -> FileResponse:
    """8 frames evenly spaced through it, side by side."""
    return FileResponse(service.policies.demonstration_strip(demonstration_id), media_type="image/png")


@router.get("/{demonstration_id}/path", response_model=list[list[float]],
            responses={404: {"description": "unknown ID, or no known path (only simulated ones have one)"}})
def demonstration_path(demonstration_id: str, service: ServiceDep, _: ReaderRole) -> list[list[float]]:
    """A simulated demonstration's true path, ``[[t_s, x_m, y_m, yaw_rad], ...]``: for evaluation and the UI
    (training never reads it)."""
    return service.policies.demonstration_path(demonstration_id)
