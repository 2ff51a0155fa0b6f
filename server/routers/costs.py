"""Cost queries of robots and simulators: a costmap or a plan per camera frame, over HTTP or a WebSocket."""

from __future__ import annotations

import asyncio
import json
import math
from typing import Annotated

import numpy as np
from fastapi import APIRouter, Query, Request, WebSocket, WebSocketDisconnect

from alignav.models.errors import AlignavError
from alignav.models.planner import scan_to_points

from ..auth import websocket_role
from ..deps import ReaderRole, RobotRole, ServiceDep, read_body_limited, run_inference
from ..errors import status_of
from ..schemas import CostmapOut, PlanOut

router = APIRouter(tags=["costs"])

FRAME_BODY = {"requestBody": {"required": True, "content": {
    "image/jpeg": {"schema": {"type": "string", "format": "binary"}},
    "image/png": {"schema": {"type": "string", "format": "binary"}}}}}
ERRORS = {400: {"description": "not a decodable JPEG/PNG of the profile's size"},
          409: {"description": "nothing deployed yet"}, 413: {"description": "frame over 8 MiB"},
          422: {"description": "unknown profile, non-finite number"}}
Profile = Annotated[str, Query(max_length=100, description="robot profile (camera intrinsics and mount)")]
GoalM = Annotated[float, Query(allow_inf_nan=False, ge=-1000, le=1000, description="goal in the frame's base frame, m")]


@router.post("/v1/costmap", response_model=CostmapOut, openapi_extra=FRAME_BODY, responses=ERRORS)
async def costmap(request: Request, service: ServiceDep, _: RobotRole, profile: Profile = "husky-sim",
                  raw: bool = False) -> CostmapOut:
    """The terrain costmap of the ground in view (Nav2 values; 255 where the camera does not see)."""
    frame = await read_body_limited(request, service.limits.max_frame_bytes)
    return await run_inference(request.app, service.costmap_for, frame, profile, raw)


@router.post("/v1/models/{model_id}/costmap", response_model=CostmapOut, openapi_extra=FRAME_BODY,
             responses=ERRORS | {404: {"description": "unknown model"}, 409: {"description": "no fitted utility"}})
async def model_costmap(model_id: str, request: Request, service: ServiceDep, _: ReaderRole,
                        profile: Profile = "husky-sim") -> CostmapOut:
    """A preview: the costmap of a frame under this model's newest ranking, whether or not it is deployed."""
    frame = await read_body_limited(request, service.limits.max_frame_bytes)
    return await run_inference(request.app, service.costmap_for, frame, profile, False, model_id)


@router.post("/v1/plan", response_model=PlanOut, openapi_extra=FRAME_BODY, responses=ERRORS)
async def plan(request: Request, service: ServiceDep, _: RobotRole, goal_x: GoalM, goal_y: GoalM,
               profile: Profile = "husky-sim", costmap: bool = False) -> PlanOut:
    """Score the sampled arcs on the frame's terrain costs and the goal; the chosen arc and command (v, omega)."""
    frame = await read_body_limited(request, service.limits.max_frame_bytes)
    return await run_inference(request.app, service.plan_for, frame, profile, (goal_x, goal_y), None, costmap)


def _finite(x) -> float:
    v = float(x)
    if not math.isfinite(v):
        raise ValueError("numbers must be finite")
    return v


def _parse_control(text: str) -> dict:
    """The client's JSON text message: goal (base frame, m), stamp, optional laser scan."""
    msg = json.loads(text)
    if not isinstance(msg, dict):
        raise ValueError("a control message is a JSON object {goal_x, goal_y, stamp}")
    out = {"goal": (_finite(msg["goal_x"]), _finite(msg["goal_y"])), "stamp": msg.get("stamp"), "obstacles": None}
    scan = msg.get("scan")
    if scan is not None:
        ranges = np.asarray(scan["ranges"], dtype=float)
        angles = _finite(scan["angle_min"]) + _finite(scan["angle_increment"]) * np.arange(len(ranges))
        out["obstacles"] = scan_to_points(ranges, angles, _finite(scan.get("range_max", 8.0)))  # drops NaN/inf
    return out


@router.websocket("/v1/stream")
async def stream(ws: WebSocket, profile: str = "husky-sim", costmap: bool = False) -> None:
    """Text ``{goal_x, goal_y, stamp[, scan]}`` then a binary JPEG per frame; each planned frame is answered
    with its plan. Frames that arrive while a plan is computed are dropped but the newest, and counted."""
    if websocket_role(ws, "robot") is None:
        await ws.close(code=1008, reason="a valid robot token is required (?token=...)")
        return
    service = ws.app.state.service
    sent = ws.app.state.metrics.stream_messages
    await ws.accept()
    latest: dict = {"frame": None, "seq": 0, "dropped": 0, "control": None}
    ready = asyncio.Event()
    closed = asyncio.Event()

    async def receive() -> None:
        try:
            while True:
                msg = await ws.receive()
                if msg["type"] == "websocket.disconnect":
                    break
                if msg.get("text") is not None:
                    try:
                        latest["control"] = _parse_control(msg["text"])
                    except (ValueError, KeyError, TypeError) as err:
                        await ws.send_json({"type": "error", "status": 422, "detail": f"bad control message: {err}"})
                elif msg.get("bytes") is not None:
                    data = msg["bytes"]
                    if len(data) > service.limits.max_frame_bytes:
                        await ws.send_json({"type": "error", "status": 413, "detail": "frame over 8 MiB"})
                        continue
                    if latest["frame"] is not None:
                        latest["dropped"] += 1  # the newest frame wins
                    latest["frame"], latest["seq"] = data, latest["seq"] + 1
                    ready.set()
        except WebSocketDisconnect:
            pass
        finally:
            closed.set()
            ready.set()

    receiver = asyncio.create_task(receive())
    try:
        while True:
            await ready.wait()
            ready.clear()
            if closed.is_set():
                break
            frame, seq, dropped, control = latest["frame"], latest["seq"], latest["dropped"], latest["control"]
            latest["frame"], latest["dropped"] = None, 0
            if frame is None:
                continue
            if control is None:
                await ws.send_json({"type": "error", "status": 422, "seq": seq,
                                    "detail": "send {goal_x, goal_y, stamp} before the first frame"})
                continue
            try:
                result = await run_inference(ws.app, service.plan_for, frame, profile, control["goal"],
                                                 control["obstacles"], costmap)
                await ws.send_json({"type": "plan", "seq": seq, "stamp": control["stamp"], "dropped": dropped,
                                    **result})
                sent.labels("plan").inc()
            except AlignavError as err:
                await ws.send_json({"type": "error", "status": status_of(err), "seq": seq, "detail": str(err)})
                sent.labels("error").inc()
    except (WebSocketDisconnect, RuntimeError):
        pass
    finally:
        receiver.cancel()

