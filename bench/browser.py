"""A real browser for UI tests and the live-view benchmark: Debian's ``chromium`` (headless, software
WebGL) driven by Playwright with ``executable_path``, so nothing is downloaded.

``SceneMessages`` counts what the page's viser WebSocket actually receives. A viser frame is
``[8 bytes size][8 bytes compressed size][zstd msgpack][binary buffers]``; each scene update in the
msgpack names the node it changes; the UI moves a robot's costmap node (``/costmaps/NAME``, the robot's
name on the server) to the pose of every new costmap, so counting that node's ``SetPositionMessage`` in
every frame the page receives counts the costmap updates that reached the view.
"""

from __future__ import annotations

import shutil
import threading
import time
from contextlib import contextmanager
from pathlib import Path

CHROMIUM_ARGS = ["--no-sandbox", "--use-gl=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist"]


def chromium_path() -> str:
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        raise RuntimeError("chromium is not installed (scripts/setup.sh installs Debian's chromium)")
    return exe


def viser_metadata(frame: bytes) -> bytes:
    """The msgpack metadata of one viser WebSocket frame (the binary buffers after it are left out)."""
    import zstandard

    if len(frame) < 16:
        return b""
    size = int.from_bytes(frame[:8], "little")
    compressed = int.from_bytes(frame[8:16], "little")
    try:
        return zstandard.ZstdDecompressor().decompress(frame[16:16 + compressed], max_output_size=size)
    except zstandard.ZstdError:
        return b""


def viser_messages(frame: bytes) -> list:
    import msgspec

    meta = viser_metadata(frame)
    try:
        return msgspec.msgpack.decode(meta).get("messages", []) if meta else []
    except msgspec.DecodeError:
        return []


class SceneMessages:
    """Times at which the page received each watched scene message: ``{node name: message type}``, e.g.
    ``{"/costmaps/r0": "SetPositionMessage"}``. Create it before ``page.goto``: it hooks the page's
    WebSockets as they open."""

    def __init__(self, page, watch: dict[str, str]):
        self.watch = dict(watch)
        self.times: dict[str, list[float]] = {n: [] for n in watch}
        self.last: dict[str, dict] = {}  # the newest message seen per name
        self._lock = threading.Lock()
        page.on("websocket", self._attach)

    def _attach(self, ws) -> None:
        ws.on("framereceived", self._frame)

    def _frame(self, payload) -> None:
        if not isinstance(payload, bytes):
            return
        now = time.monotonic()
        for msg in viser_messages(payload):
            if isinstance(msg, dict) and self.watch.get(msg.get("name")) == msg.get("type"):
                with self._lock:
                    self.times[msg["name"]].append(now)
                    self.last[msg["name"]] = msg

    def count(self, name: str, since: float = 0.0) -> int:
        with self._lock:
            return sum(1 for t in self.times[name] if t >= since)

    def rate_hz(self, name: str, start: float, end: float) -> float:
        with self._lock:
            n = sum(1 for t in self.times[name] if start <= t <= end)
        return n / (end - start)


@contextmanager
def browser_page(width: int = 1600, height: int = 1000):
    """A fresh page of a headless chromium (attach listeners, then ``page.goto``)."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium_path(), headless=True, args=CHROMIUM_ARGS)
        try:
            page = browser.new_context(viewport={"width": width, "height": height}).new_page()
            yield page
        finally:
            browser.close()


def dismiss_software_webgl_notice(page, timeout_ms: float = 10_000) -> bool:
    """Close viser's "Software WebGL rendering detected" notification (it covers the view's top-left corner in
    screenshots); False when it did not show up within ``timeout_ms``."""
    notice = page.locator(".mantine-Notification-root", has_text="Software WebGL rendering detected")
    try:
        notice.locator("button").first.click(timeout=timeout_ms)
    except Exception:  # Playwright's TimeoutError: no such notice (a GPU, or another viser)
        return False
    return True


def screenshot(page, out: Path) -> Path:
    out.parent.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(out))
    return out
