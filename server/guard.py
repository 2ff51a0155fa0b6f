"""Request bodies under a size cap and a read deadline, before any route sees them.

A JSON body is read here whole, up to ``max_json_bytes`` (413 past it: no route reads more than a list
of IDs or a ranking), and handed on. Any body, JSON or bytes, must keep arriving: a client that declares
``Content-Length: 1000`` and sends 10 bytes is answered 408 and dropped after ``body_timeout_s`` without
a new chunk, instead of holding its connection (and a task) for good. Connections whose headers never
finish are uvicorn's to drop (``server.serve``'s header timeout): the app is not called before them.
"""

from __future__ import annotations

import asyncio
import json
import logging

from starlette.types import ASGIApp, Message, Receive, Scope, Send

log = logging.getLogger(__name__)


class BodyTimeout(Exception):
    """No body chunk arrived within the deadline."""


async def _answer(send: Send, status: int, detail: str) -> None:
    body = json.dumps({"detail": detail}).encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
                            (b"connection", b"close")]})
    await send({"type": "http.response.body", "body": body})


class RequestGuard:
    def __init__(self, app: ASGIApp, max_json_bytes: int, body_timeout_s: float):
        self.app, self.max_json_bytes, self.body_timeout_s = app, max_json_bytes, body_timeout_s

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = dict(scope["headers"])
        started = False

        async def send_tracking(message: Message) -> None:
            nonlocal started
            started = started or message["type"] == "http.response.start"
            await send(message)

        body_done = False

        async def receive_within_deadline() -> Message:
            # Only while the body is arriving: afterwards the app may wait on receive() for the disconnect.
            nonlocal body_done
            if body_done:
                return await receive()
            try:
                message = await asyncio.wait_for(receive(), self.body_timeout_s)
            except TimeoutError:
                raise BodyTimeout from None
            body_done = message["type"] != "http.request" or not message.get("more_body", False)
            return message

        try:
            if headers.get(b"content-type", b"").split(b";")[0].strip() == b"application/json":
                message = await self._read_json(headers, receive_within_deadline, send)
                if message is None:
                    return

                async def replay() -> Message:
                    nonlocal message
                    if message is not None:
                        out, message = message, None
                        return out
                    return await receive()  # after the body: the disconnect, whenever it comes
                await self.app(scope, replay, send_tracking)
            else:
                await self.app(scope, receive_within_deadline, send_tracking)
        except BodyTimeout:
            log.info("%s %s: no body data for %.0f s; dropped", scope["method"], scope["path"][:200], self.body_timeout_s)
            if not started:
                await _answer(send, 408, f"the request body stopped arriving (nothing for {self.body_timeout_s:.0f} s)")

    async def _read_json(self, headers: dict, receive: Receive, send: Send) -> Message | None:
        """The whole JSON body as one message, or None once 413 is answered."""
        limit = self.max_json_bytes
        too_large = f"a JSON body is at most {limit} bytes"
        try:
            if int(headers.get(b"content-length", b"0")) > limit:
                await _answer(send, 413, too_large)
                return None
        except ValueError:
            pass  # a malformed length is the server's (h11's) to refuse
        chunks, size = [], 0
        while True:
            message = await receive()
            if message["type"] != "http.request":
                return message  # a disconnect: the route sees it as the client gone
            chunks.append(message.get("body", b""))
            size += len(chunks[-1])
            if size > limit:
                await _answer(send, 413, too_large)
                return None
            if not message.get("more_body", False):
                return {"type": "http.request", "body": b"".join(chunks), "more_body": False}
