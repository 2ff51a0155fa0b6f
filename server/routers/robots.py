"""The robots that stream to ``/v1/stream``, for viewers: a list, a watch stream of every robot's newest pose,
plan and costmap, and the operator's goals (forwarded to a robot's stream)."""

from __future__ import annotations

import asyncio
import logging

from fastapi import APIRouter, Request, WebSocket, WebSocketDisconnect, status

from alignav.store.errors import Conflict, NotFound

from ..auth import websocket_role
from ..deps import OperatorRole, ReaderRole
from ..schemas import GoalIn, GoalOut, RobotOut

log = logging.getLogger(__name__)
router = APIRouter(prefix="/v1/robots", tags=["robots"])


@router.get("", response_model=list[RobotOut])
async def robots(request: Request, _: ReaderRole) -> list[dict]:
    """Every robot streaming now, and those that stopped in the last minute (``connected: false``)."""
    return request.app.state.robots.robots()


@router.post("/{name}/goal", status_code=status.HTTP_202_ACCEPTED, response_model=GoalOut,
             responses={404: {"description": "unknown robot"}, 409: {"description": "the robot is not connected"},
                        422: {"description": "non-finite or missing x, y"}})
async def set_goal(name: str, body: GoalIn, request: Request, _: OperatorRole) -> GoalOut:
    """Send a robot a goal in its odometry frame: its stream gets ``{"type": "goal", "x", "y"}`` (a robot that
    does not understand it ignores it; what it then drives to shows in its ``goal``)."""
    try:
        request.app.state.robots.request_goal(name, body.x, body.y)
    except KeyError:
        raise NotFound(f"no robot {name!r} is streaming (GET /v1/robots lists them)") from None
    except ConnectionError:
        raise Conflict(f"robot {name!r} is not connected") from None
    return GoalOut(name=name, goal=[body.x, body.y])


@router.websocket("/watch")
async def watch(ws: WebSocket) -> None:
    """Every robot's newest state as ``{"type": "robot", ...}`` (one per known robot on connect, then one per
    update), ``{"type": "gone", "name"}`` when one is forgotten. A slow viewer skips to the newest state."""
    if websocket_role(ws, "robot", "operator") is None:
        await ws.close(code=1008, reason="a valid token is required (?token=...)")
        return
    registry = ws.app.state.robots
    await ws.accept()
    watcher = registry.watch()

    async def drain() -> None:  # a viewer has nothing to say; reading notices when it leaves
        try:
            while (await ws.receive())["type"] != "websocket.disconnect":
                pass
        except (WebSocketDisconnect, RuntimeError):
            pass

    reader = asyncio.create_task(drain())
    try:
        while not reader.done():
            news = asyncio.create_task(watcher.next())
            await asyncio.wait({news, reader}, return_when=asyncio.FIRST_COMPLETED)
            if not news.done():
                news.cancel()
                break
            await ws.send_text(registry.message(news.result()))
    except (WebSocketDisconnect, RuntimeError, OSError):
        pass
    finally:
        registry.unwatch(watcher)
        reader.cancel()
