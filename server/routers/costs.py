"""Cost queries of robots and simulators: a costmap or a plan per camera frame, over HTTP or a WebSocket."""

from __future__ import annotations

import asyncio
import json
import math
from typing import Annotated

import numpy as np
from fastapi import APIRouter, Query, Request, WebSocket, WebSocketDisconnect

from alignav.models.costmap import StreamCellCosts
from alignav.models.errors import AlignavError
from alignav.models.planner import GiveWay, scan_to_points
from alignav.store.errors import InvalidRequest
from alignav.store.social_planners import parse_numbers, parse_scan

from ..auth import websocket_role
from ..deps import ReaderRole, RobotRole, ServiceDep, read_body_limited, run_inference
from ..errors import status_of
from ..newest import NewestInput
from ..robots import BAD_NAME_REASON, NAME_RE, REPLACED_REASON, check_name, parse_info, parse_pose, strict
from ..schemas import CostmapOut, PlanOut

router = APIRouter(tags=["costs"])

FRAME_BODY = {"requestBody": {"required": True, "content": {
    "image/jpeg": {"schema": {"type": "string", "format": "binary"}},
    "image/png": {"schema": {"type": "string", "format": "binary"}}}}}
ERRORS = {400: {"description": "not a decodable JPEG/PNG of the profile's size"},
          409: {"description": "nothing deployed yet"}, 413: {"description": "frame over 8 MiB"},
          422: {"description": "unknown profile, non-finite number"}}
Profile = Annotated[str, Query(max_length=100, description="robot profile (camera intrinsics and mount)")]
RobotName = Annotated[str | None, Query(pattern=f"^{NAME_RE.pattern}$",
                                        description="the robot sending the frame (its newest waiting frame wins)")]
PoseM = Annotated[float | None, Query(allow_inf_nan=False, ge=-1e6, le=1e6,
                                      description="the frame's odometry pose: x, y (m), yaw (rad)")]
GOAL_LIMIT_M = 1000.0  # a goal further than this on either axis is refused, on HTTP and on the stream alike
GoalM = Annotated[float, Query(allow_inf_nan=False, ge=-GOAL_LIMIT_M, le=GOAL_LIMIT_M,
                               description="goal in the frame's base frame, m")]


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


@router.post("/v1/plan", response_model=PlanOut, openapi_extra=FRAME_BODY,
             responses=ERRORS | {409: {"description": "nothing deployed yet; or superseded: a newer frame of the same "
                                                      "robot came before this one was planned"},
                                 503: {"description": "too many queries waiting: try again after Retry-After"}})
async def plan(request: Request, service: ServiceDep, _: RobotRole, goal_x: GoalM, goal_y: GoalM,
               profile: Profile = "husky-sim", costmap: bool = False, robot: RobotName = None,
               x: PoseM = None, y: PoseM = None, yaw: PoseM = None) -> PlanOut:
    """Score the sampled arcs on the frame's terrain costs and the goal; the chosen arc and command (v, omega).
    ``robot`` names the sender: while its query waits for the planner, a newer one of it takes its place
    (the older is answered 409 at once), so a robot that sends faster than it is served gets its newest
    frame planned, not a backlog. With its odometry pose (``x``, ``y``, ``yaw``: all three, and ``robot``)
    the ground it has costed already keeps its cost, as on a stream, and only new cells are encoded."""
    pose = None if x is None and y is None and yaw is None else (x, y, yaw)
    if pose is not None and (None in pose or robot is None):
        raise InvalidRequest("a pose is x, y and yaw together, with the robot's name (robot=NAME)")
    frame = await read_body_limited(request, service.limits.max_frame_bytes)
    cells = request.app.state.robot_cells.of(robot) if pose is not None and robot is not None else None
    return await run_inference(request.app, service.plan_for, frame, profile, (goal_x, goal_y), None, costmap,
                               cells, pose, robot=robot)


def _finite(x) -> float:
    v = float(x)
    if not math.isfinite(v):
        raise ValueError("numbers must be finite")
    return v


def _goal(x) -> float:
    v = _finite(x)
    if abs(v) > GOAL_LIMIT_M:
        raise ValueError(f"goal_x and goal_y are within {GOAL_LIMIT_M:g} m (as on POST /v1/plan)")
    return v


MAX_PEOPLE = 64  # tracked people in one control message
PEOPLE_RANGE_M, PEOPLE_SPEED_MPS = 50.0, 5.0  # a tracked person further or faster than this is refused


def _people(value) -> np.ndarray:
    """``people``: the robot's tracked people, ``[[x, y, vx, vy], ...]`` in its base frame (m, m/s)."""
    if not isinstance(value, list) or len(value) > MAX_PEOPLE:
        raise ValueError(f"people is a list of at most {MAX_PEOPLE} [x, y, vx, vy] (base frame, m and m/s)")
    if not all(isinstance(p, list) and len(p) == 4 for p in value):
        raise ValueError("each of people is [x, y, vx, vy] (base frame, m and m/s)")
    out = np.array([[_finite(v) for v in p] for p in value], dtype=np.float64).reshape(-1, 4)
    if np.any(np.abs(out[:, :2]) > PEOPLE_RANGE_M) or np.any(np.abs(out[:, 2:]) > PEOPLE_SPEED_MPS):
        raise ValueError(f"a tracked person is within {PEOPLE_RANGE_M:g} m and slower than {PEOPLE_SPEED_MPS:g} m/s")
    return out


def _parse_control(text: str) -> dict:
    """The client's JSON text message: goal (base frame, m), stamp, optional laser scan, tracked people (base
    frame), pose (odometry frame) and info. All of it is checked before any of it is used: a bad message
    changes nothing."""
    msg = json.loads(text)
    if not isinstance(msg, dict):
        raise ValueError("a control message is a JSON object {goal_x, goal_y, stamp}")
    out = {"goal": (_goal(msg["goal_x"]), _goal(msg["goal_y"])), "stamp": msg.get("stamp"), "obstacles": None,
           "pose": None, "info": None, "people": None, "social": None}
    stamp = out["stamp"]
    if isinstance(stamp, float) and not math.isfinite(stamp):
        raise ValueError("numbers must be finite")
    scan = msg.get("scan")
    if scan is not None:
        ranges = np.asarray(scan["ranges"], dtype=float)
        angles = _finite(scan["angle_min"]) + _finite(scan["angle_increment"]) * np.arange(len(ranges))
        out["obstacles"] = scan_to_points(ranges, angles, _finite(scan.get("range_max", 8.0)))  # drops NaN/inf
    if msg.get("people") is not None:
        out["people"] = _people(msg["people"])
    if msg.get("pose") is not None:
        out["pose"] = parse_pose(msg["pose"])
    if msg.get("info") is not None:
        out["info"] = parse_info(msg["info"])
    if msg.get("social") is not None:
        out["social"] = _social(msg["social"], out["pose"])
    return out


def _social(value, pose) -> dict:
    """``social``: ``{"scan": [SCAN_BEAMS ranges], "velocity": [v, omega]}`` for the deployed social planner,
    which plans with the message's goal, pose and people too (a pose is needed: the scans' history is kept by it)."""
    if not isinstance(value, dict) or set(value) - {"scan", "velocity"}:
        raise ValueError("social is {scan: [ranges, m], velocity: [v, omega]}")
    if pose is None:
        raise ValueError("social planning needs the message's pose (odometry: x, y, yaw)")
    try:
        scan = parse_scan(value.get("scan"))
        velocity = parse_numbers(value.get("velocity", [0.0, 0.0]), 2, "social.velocity", "(v m/s, omega rad/s)", 100.0)
    except InvalidRequest as err:
        raise ValueError(str(err)) from None
    return {"scan": [None if math.isinf(r) else float(r) for r in scan], "velocity": velocity.tolist()}


async def _social_plan(app, service, robot: str, control: dict) -> dict:
    """``plan_for``'s answer (as ``POST /v1/social-plan``'s) for a stream message that carried ``social``, or
    ``{"error": {status, detail}}`` (nothing deployed, say): the terrain plan is answered either way."""
    people = control["people"].tolist() if control["people"] is not None else None
    stamp = control["stamp"] if isinstance(control["stamp"], (int, float)) and not isinstance(control["stamp"], bool) else None
    try:
        return await run_inference(app, service.social.plan_for, robot, control["social"]["scan"], list(control["goal"]),
                                   control["social"]["velocity"], list(control["pose"]), people, stamp, sheddable=False)
    except AlignavError as err:
        return {"error": {"status": status_of(err), "detail": str(err)}}


@router.websocket("/v1/stream")
async def stream(ws: WebSocket, profile: str = "husky-sim", costmap: bool = False, robot: str | None = None) -> None:
    """Text ``{goal_x, goal_y, stamp[, scan, people, pose, info]}`` then a binary JPEG per frame; each planned
    frame is answered with its plan. ``people``: the robot's tracked people ``[[x, y, vx, vy], ...]`` (base
    frame), planned around with their social cost and given way to (the terrain and people planner).
    Frames that arrive while a plan is computed are dropped but the newest, and counted.
    With a pose (odometry, the frame's), the ground the stream has costed keeps its cost and only cells newly
    in view, or seen much nearer, are encoded (``cells_encoded`` of ``cells_in_view``).
    ``robot=NAME`` names the robot for viewers (``/v1/robots``); an operator's goal comes as ``{"type": "goal"}``.
    ``social``: ``{"scan": [ranges], "velocity": [v, omega]}`` (with a pose) asks the deployed social planner too:
    the plan's answer then has a ``social`` block as ``POST /v1/social-plan`` answers (or ``{"error"}``)."""
    if websocket_role(ws, "robot") is None:
        await ws.close(code=1008, reason="a valid robot token is required (?token=...)")
        return
    service = ws.app.state.service
    registry = ws.app.state.robots
    sent = ws.app.state.metrics.stream_messages
    await ws.accept()
    name = registry.default_name() if robot is None else robot
    try:
        check_name(name)
    except ValueError:
        await ws.close(code=1008, reason=BAD_NAME_REASON)
        return
    latest: dict = {"control": None}  # the newest control message; each frame is planned with the one before it
    frames = NewestInput()  # (frame, its control): the newest frame wins
    cells = StreamCellCosts()  # the cells this robot's frames have costed: with a pose, only new ones are encoded
    give_way = GiveWay()  # how long it has stood for its tracked people
    session, _ = registry.connect(name, frames.ready)  # a connection it replaced is woken and closes itself

    async def error(status: int, detail: str, **extra) -> None:
        registry.failed(session, status, detail, extra.pop("dropped", 0))
        await ws.send_json({"type": "error", "status": status, **extra, "detail": detail})
        sent.labels("error").inc()

    async def receive() -> None:
        try:
            while True:
                msg = await ws.receive()
                if msg["type"] == "websocket.disconnect":
                    break
                if msg.get("text") is not None:
                    try:
                        control = _parse_control(msg["text"])
                    except (ValueError, KeyError, TypeError) as err:
                        await error(422, f"bad control message: {err}")
                        continue
                    latest["control"] = control
                    registry.control(session, control["goal"], control["pose"], control["info"])
                elif msg.get("bytes") is not None:
                    data = msg["bytes"]
                    registry.seen(session)
                    if len(data) > service.limits.max_frame_bytes:
                        await error(413, "frame over 8 MiB")
                        continue
                    frames.put((data, latest["control"]))
        except (WebSocketDisconnect, RuntimeError):
            pass
        finally:
            frames.close()

    receiver = asyncio.create_task(receive())
    try:
        while True:
            await frames.ready.wait()
            frames.ready.clear()
            if session.replaced:
                await ws.close(code=1008, reason=REPLACED_REASON)
                break
            if frames.closed.is_set():
                break
            goal = session.take_goal()
            if goal is not None:
                await ws.send_json({"type": "goal", "x": goal[0], "y": goal[1]})
                sent.labels("goal").inc()
            item, seq, dropped = frames.take()
            if item is None:
                continue
            frame, control = item
            if control is None:
                await error(422, "send {goal_x, goal_y, stamp} before the first frame", seq=seq, dropped=dropped)
                continue
            try:
                result = await run_inference(ws.app, service.plan_for, frame, profile, control["goal"],
                                             control["obstacles"], costmap, cells, control["pose"], control["people"],
                                             give_way, sheddable=False)
            except AlignavError as err:
                await error(status_of(err), str(err), seq=seq, dropped=dropped)
                continue
            if control["social"] is not None:  # the social planner beside the terrain plan, on the same message
                result["social"] = await _social_plan(ws.app, service, name, control)
            registry.planned(session, result, dropped, control["pose"], seq, control["stamp"])
            await ws.send_json(strict({"type": "plan", "seq": seq, "stamp": control["stamp"], "dropped": dropped, **result}))
            sent.labels("plan").inc()
    except (WebSocketDisconnect, RuntimeError):
        pass
    finally:
        receiver.cancel()
        registry.disconnect(session)
