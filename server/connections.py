"""uvicorn's HTTP/1.1 protocol with a deadline on request headers.

uvicorn (h11) waits for a request's headers as long as the client likes: a connection that sends half a
request line holds its socket and memory for good, and a few hundred of them are a denial of service.
Here a connection waiting for headers (a new one, or a kept-alive one that started the next request)
is closed once ``header_timeout_s`` passes without the whole header block. Bodies have their own deadline
(``server.guard``); idle kept-alive connections, uvicorn's ``timeout_keep_alive``.
"""

from __future__ import annotations

import asyncio
import logging

import h11
from uvicorn.protocols.http.h11_impl import H11Protocol

log = logging.getLogger(__name__)


class HeaderDeadlineH11(H11Protocol):
    header_timeout_s = 30.0  # set per server by ``with_header_timeout``

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        super().connection_made(transport)
        self._header_timer: asyncio.TimerHandle | None = self.loop.call_later(self.header_timeout_s, self._headers_late)

    def data_received(self, data: bytes) -> None:
        super().data_received(data)
        waiting = self.conn.their_state is h11.IDLE and not self.transport.is_closing()
        if waiting and self._header_timer is None:
            self._header_timer = self.loop.call_later(self.header_timeout_s, self._headers_late)
        elif not waiting:
            self._cancel_header_timer()

    def connection_lost(self, exc: Exception | None) -> None:
        self._cancel_header_timer()
        super().connection_lost(exc)

    def _cancel_header_timer(self) -> None:
        if self._header_timer is not None:
            self._header_timer.cancel()
            self._header_timer = None

    def _headers_late(self) -> None:
        self._header_timer = None
        if self.conn.their_state is h11.IDLE and not self.transport.is_closing():
            log.info("%s: request headers unfinished after %.0f s; connection closed",
                     f"{self.client[0]}:{self.client[1]}" if self.client else "a client", self.header_timeout_s)
            self.transport.close()


def with_header_timeout(seconds: float) -> type[HeaderDeadlineH11]:
    return type("HeaderDeadlineH11", (HeaderDeadlineH11,), {"header_timeout_s": float(seconds)})
