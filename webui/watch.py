"""The server's robot watch stream (``WS /v1/robots/watch``) in a background thread.

The server sends one ``{"type": "robot", ...}`` per known robot on connect, then one per change, and
``{"type": "gone", "name"}`` when it forgets one. Two threads: one receives and keeps only each robot's
newest message, the other hands those to ``on_message``; so drawing never holds up the socket, and a view
slower than the robots skips to their newest state instead of falling behind. The connection is opened
again (after ``retry_s``) when it drops; ``on_status`` hears about it in one line.
"""

from __future__ import annotations

import json
import logging
import threading
from collections.abc import Callable

log = logging.getLogger(__name__)


class RobotWatch:
    def __init__(self, url: str, on_message: Callable[[dict], None], on_status: Callable[[str], None] = lambda _: None,
                 retry_s: float = 2.0):
        self.url = url
        self.on_message = on_message
        self.on_status = on_status
        self.retry_s = retry_s
        self.connected = threading.Event()
        self._stop = threading.Event()
        self._news = threading.Event()
        self._lock = threading.Lock()
        self._pending: dict[str, dict] = {}  # robot name -> its newest message not handed on yet
        self._ws = None
        self._threads = [threading.Thread(target=self._receive, daemon=True, name="robot-watch"),
                         threading.Thread(target=self._dispatch, daemon=True, name="robot-draw")]

    def start(self) -> RobotWatch:
        for t in self._threads:
            t.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._news.set()
        ws = self._ws
        if ws is not None:
            ws.close()
        for t in self._threads:
            t.join(timeout=5)

    def _receive(self) -> None:
        from websockets.exceptions import InvalidStatus, WebSocketException
        from websockets.sync.client import connect

        while not self._stop.is_set():
            try:
                with connect(self.url, max_size=None, open_timeout=10, close_timeout=2) as ws:
                    self._ws = ws
                    self.connected.set()
                    self.on_status("watching the server's robots")
                    for text in ws:
                        self._keep(json.loads(text))
                if not self._stop.is_set():
                    self.on_status("the server closed the robot watch; reconnecting")
            except InvalidStatus as err:
                self.on_status(f"the server refused the robot watch (HTTP {err.response.status_code})")
            except (OSError, WebSocketException, TimeoutError, ValueError) as err:
                if not self._stop.is_set():
                    self.on_status(f"robot watch lost ({type(err).__name__}: {err}); reconnecting")
            finally:
                self._ws = None
                self.connected.clear()
            self._stop.wait(self.retry_s)

    def _keep(self, msg: dict) -> None:
        name = msg.get("name")
        if not isinstance(name, str):
            return
        with self._lock:
            self._pending.pop(name, None)  # re-inserted last: robots are handed on in the order of their news
            self._pending[name] = msg
        self._news.set()

    def _dispatch(self) -> None:
        while not self._stop.is_set():
            self._news.wait()
            self._news.clear()
            with self._lock:
                batch, self._pending = list(self._pending.values()), {}
            for msg in batch:
                try:
                    self.on_message(msg)
                except Exception:  # one robot's odd message must not stop the view of every robot
                    log.warning("robot %s: message not drawn", msg.get("name"), exc_info=True)
