"""VOILA's policies: learned from a demonstration in a world by a job, deployed and rolled back like cost models,
and driving robots: a camera frame (or a laser scan) in, a velocity command out, over HTTP or a WebSocket."""

from __future__ import annotations

import asyncio
import json
from typing import Annotated

from fastapi import APIRouter, Query, Request, WebSocket, WebSocketDisconnect, status
from fastapi.responses import FileResponse
from pydantic import ValidationError

from alignav.models.errors import AlignavError
from alignav.store.db import Policy, PolicyDeployment
from alignav.store.errors import BadInput

from ..auth import websocket_role
from ..deps import OperatorRole, ReaderRole, RobotRole, ServiceDep, read_body_limited, run_inference
from ..errors import status_of
from ..newest import NewestInput
from ..robots import BAD_NAME_REASON, NAME_RE, check_name, strict
from ..schemas import Accepted, ActOut, EpisodeOut, PolicyDeploymentIn, PolicyDeploymentOut, PolicyIn, PolicyOut, ScanIn

router = APIRouter(tags=["policies"])

Robot = Annotated[str, Query(pattern=f"^{NAME_RE.pattern}$", description="the robot driving: its drive's state is its own")]
ACT_BODY = {"requestBody": {"required": True, "content": {
    "image/jpeg": {"schema": {"type": "string", "format": "binary"}},
    "image/png": {"schema": {"type": "string", "format": "binary"}},
    "application/json": {"schema": ScanIn.model_json_schema()}}}}


def policy_out(p: Policy) -> PolicyOut:
    return PolicyOut(id=p.id, version=p.version, demonstration_id=p.demonstration_id, world=p.world, method=p.method,
                     config=p.config, state=p.state, metrics=p.metrics, job_id=p.job_id,
                     lineage={"demonstration_id": p.demonstration_id, "world": p.world, "method": p.method},
                     created_at=p.created_at)


def policy_deployment_out(d: PolicyDeployment) -> PolicyDeploymentOut:
    return PolicyDeploymentOut(seq=d.seq, policy_id=d.policy_id, action=d.action, previous_seq=d.previous_seq,
                               created_at=d.created_at)


@router.post("/v1/policies", status_code=status.HTTP_202_ACCEPTED, response_model=Accepted,
             responses={404: {"description": "unknown demonstration"}, 422: {"description": "unknown world or method"}})
def create_policy(body: PolicyIn, service: ServiceDep, _: OperatorRole) -> Accepted:
    """Queue VOILA's training: random rollouts and the autoencoder, then SAC rewarded by the demonstration's
    keypoint match density, in the named built-in world. The job checkpoints and resumes after a kill."""
    policy, job = service.policies.create_policy(body.demonstration_id, body.world, body.method, body.config.to_config())
    return Accepted(id=policy.id, job_id=job.id)


@router.get("/v1/policies", response_model=list[PolicyOut])
def list_policies(service: ServiceDep, _: ReaderRole) -> list[PolicyOut]:
    return [policy_out(p) for p in service.policies.list_policies()]


@router.get("/v1/policies/{policy_id}", response_model=PolicyOut, responses={404: {"description": "unknown ID"}})
def get_policy(policy_id: str, service: ServiceDep, _: ReaderRole) -> PolicyOut:
    return policy_out(service.policies.get_policy(policy_id))


@router.get("/v1/policies/{policy_id}/episodes", response_model=list[EpisodeOut],
            responses={404: {"description": "unknown ID"}})
def policy_episodes(policy_id: str, service: ServiceDep, _: ReaderRole) -> list[EpisodeOut]:
    """The training's episodes so far (the reward curve), while it trains and after."""
    return [EpisodeOut(**e) for e in service.policies.episodes(policy_id)]


@router.get("/v1/policies/{policy_id}/reward.png", response_class=FileResponse,
            responses={200: {"content": {"image/png": {}}}, 404: {"description": "unknown ID"},
                       409: {"description": "not trained yet"}})
def policy_reward_png(policy_id: str, service: ServiceDep, _: ReaderRole) -> FileResponse:
    return FileResponse(service.policies.reward_png(policy_id), media_type="image/png")


@router.post("/v1/policy-deployments", status_code=status.HTTP_201_CREATED, response_model=PolicyDeploymentOut,
             responses={404: {"description": "unknown policy"}, 409: {"description": "the policy is not trained"}})
def deploy_policy(body: PolicyDeploymentIn, service: ServiceDep, _: OperatorRole) -> PolicyDeploymentOut:
    """Robots drive with this policy from their next frame on (each starts a new drive)."""
    return policy_deployment_out(service.policies.deploy(body.policy_id))


@router.get("/v1/policy-deployments/active", response_model=PolicyDeploymentOut,
            responses={409: {"description": "no policy deployed"}})
def active_policy(service: ServiceDep, _: ReaderRole) -> PolicyDeploymentOut:
    return policy_deployment_out(service.policies.active())


@router.get("/v1/policy-deployments", response_model=list[PolicyDeploymentOut])
def policy_history(service: ServiceDep, _: ReaderRole) -> list[PolicyDeploymentOut]:
    """Newest first."""
    return [policy_deployment_out(d) for d in service.policies.deployment_history()]


@router.post("/v1/policy-deployments/rollback", status_code=status.HTTP_201_CREATED, response_model=PolicyDeploymentOut,
             responses={409: {"description": "nothing earlier to return to"}})
def rollback_policy(service: ServiceDep, _: OperatorRole) -> PolicyDeploymentOut:
    return policy_deployment_out(service.policies.rollback())


def _scan_of(body: bytes) -> list[float]:
    try:
        return ScanIn.model_validate_json(body).scan
    except ValidationError as err:
        raise BadInput(f"a scan is {{\"scan\": [ranges in m, finite]}}: {err.errors()[0]['msg']}") from None


@router.post("/v1/act", response_model=ActOut, openapi_extra=ACT_BODY,
             responses={400: {"description": "not a decodable frame of the policy's aspect, or not a scan"},
                        409: {"description": "no policy deployed; or superseded by a newer frame of the robot"},
                        413: {"description": "frame over 8 MiB"}, 422: {"description": "a scan of the wrong length"},
                        503: {"description": "too many queries waiting: try again after Retry-After"}})
async def act(request: Request, service: ServiceDep, _: RobotRole, robot: Robot, reset: bool = False) -> ActOut:
    """The deployed policy's command for the robot's newest camera frame (JPEG/PNG of the camera it learned
    with: its aspect ratio and field of view; another size is scaled) or, for the LiDAR policy, its laser scan
    (JSON ``{"scan": [...]}``). ``reset``: this frame starts a new drive (a new route, a new start)."""
    body = await read_body_limited(request, service.limits.max_frame_bytes)
    scan = _scan_of(body) if request.headers.get("content-type", "").startswith("application/json") else None
    return await run_inference(request.app, service.policies.act_for, robot, None if scan is not None else body, scan,
                               reset, robot=f"act:{robot}")


@router.websocket("/v1/act/stream")
async def act_stream(ws: WebSocket, robot: str) -> None:
    """A robot driving with the deployed policy: a binary JPEG per frame (or a text ``{"scan": [...]}`` for the
    LiDAR policy; ``{"reset": true}`` starts a new drive), each answered ``{"type": "command", "seq", ...}`` as
    ``POST /v1/act`` answers. Frames that arrive while one is driven are dropped but the newest, and counted."""
    if websocket_role(ws, "robot") is None:
        await ws.close(code=1008, reason="a valid robot token is required (?token=...)")
        return
    try:
        check_name(robot)
    except ValueError:
        await ws.close(code=1008, reason=BAD_NAME_REASON)
        return
    service = ws.app.state.service
    await ws.accept()
    inputs = NewestInput()  # ("frame" | "scan", value): the newest wins
    reset = {"asked": False}  # a reset asked for applies to the next input driven

    async def receive() -> None:
        try:
            while True:
                msg = await ws.receive()
                if msg["type"] == "websocket.disconnect":
                    break
                if msg.get("text") is not None:
                    try:
                        parsed = json.loads(msg["text"])
                        if not isinstance(parsed, dict):
                            raise ValueError("a text message is a JSON object")
                        if parsed.get("reset"):
                            reset["asked"] = True
                        if "scan" not in parsed:
                            continue
                        item = ("scan", ScanIn.model_validate(parsed).scan)
                    except (ValueError, ValidationError) as err:
                        await ws.send_json({"type": "error", "status": 422, "detail": f"bad message: {str(err)[:300]}"})
                        continue
                elif msg.get("bytes") is not None:
                    if len(msg["bytes"]) > service.limits.max_frame_bytes:
                        await ws.send_json({"type": "error", "status": 413, "detail": "frame over 8 MiB"})
                        continue
                    item = ("frame", msg["bytes"])
                else:
                    continue
                inputs.put(item)
        except (WebSocketDisconnect, RuntimeError):
            pass
        finally:
            inputs.close()

    receiver = asyncio.create_task(receive())
    try:
        while True:
            await inputs.ready.wait()
            inputs.ready.clear()
            if inputs.closed.is_set():
                break
            item, seq, dropped = inputs.take()
            if item is None:
                continue
            kind, value = item
            start_afresh, reset["asked"] = reset["asked"], False
            try:
                result = await run_inference(ws.app, service.policies.act_for, robot, value if kind == "frame" else None,
                                             value if kind == "scan" else None, start_afresh, sheddable=False)
            except AlignavError as err:
                await ws.send_json({"type": "error", "status": status_of(err), "seq": seq, "dropped": dropped,
                                    "detail": str(err)})
                continue
            await ws.send_json(strict({"type": "command", "seq": seq, "dropped": dropped, **result}))
    except (WebSocketDisconnect, RuntimeError):
        pass
    finally:
        receiver.cancel()
