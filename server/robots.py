"""Who is driving: every robot that streams to ``/v1/stream``, its newest pose, plan and costmap, and the
viewers that watch them (``/v1/robots/watch``).

One ``RobotRegistry`` lives on ``app.state.robots``; it is touched only from the event loop (the stream,
the watch socket and the ``/v1/robots`` routes are all async), so it needs no lock. It knows nothing of
WebSockets: a robot's connection is a ``Session`` (the stream handler reads the goals an operator sent
it from there), a viewer is a ``Watcher`` (a set of robot names with news, drained by the watch handler).

A viewer never queues updates: its ``Watcher`` holds at most one entry per robot, the robot's name, and
the message is built from the robot's state when the viewer is ready to take it, so a slow viewer skips
to the newest state instead of falling behind, and a thousand updates cost it no more memory than one.
"""

from __future__ import annotations

import asyncio
import itertools
import json
import logging
import math
import re
import threading
import time
from collections import OrderedDict, deque
from dataclasses import dataclass, field

from alignav.models.costmap import StreamCellCosts

log = logging.getLogger(__name__)

NAME_RE = re.compile(r"[A-Za-z0-9_.-]{1,64}")
MAX_INFO = 8
MAX_INFO_CHARS = 64
REPLACED_REASON = "replaced by a newer connection"
BAD_NAME_REASON = "bad robot name: use 1 to 64 characters of A-Z, a-z, 0-9, '_', '.', '-'"


def check_name(name: str) -> str:
    """``name`` if it is a valid robot name (1-64 characters of A-Z a-z 0-9 _ . -), else ValueError."""
    if not isinstance(name, str) or NAME_RE.fullmatch(name) is None:
        raise ValueError(f"a robot name is 1 to 64 characters of A-Z, a-z, 0-9, '_', '.', '-' (got {str(name)[:80]!r})")
    return name


def finite(x) -> float:
    if isinstance(x, bool) or not isinstance(x, int | float):
        raise ValueError(f"expected a number, got {type(x).__name__}")
    v = float(x)
    if not math.isfinite(v):
        raise ValueError("numbers must be finite")
    return v


def parse_pose(value) -> tuple[float, float, float]:
    """``[x, y, yaw]`` (odometry frame: m, m, rad), all finite."""
    if not isinstance(value, list | tuple) or len(value) != 3:
        raise ValueError("pose is [x, y, yaw] (odometry frame: m, m, rad)")
    x, y, yaw = (finite(v) for v in value)
    return x, y, yaw


def parse_info(value) -> dict[str, str | float]:
    """At most 8 entries; keys and strings at most 64 characters; values strings or finite numbers."""
    if not isinstance(value, dict):
        raise ValueError("info is an object {key: short string or number}")
    if len(value) > MAX_INFO:
        raise ValueError(f"info has {len(value)} entries (at most {MAX_INFO})")
    out: dict[str, str | float] = {}
    for k, v in value.items():
        if not isinstance(k, str) or not 1 <= len(k) <= MAX_INFO_CHARS:
            raise ValueError(f"info keys are 1 to {MAX_INFO_CHARS} characters")
        if isinstance(v, str):
            if len(v) > MAX_INFO_CHARS:
                raise ValueError(f"info[{k!r}] is over {MAX_INFO_CHARS} characters")
            out[k] = v
        else:
            try:
                out[k] = v if isinstance(v, int) and not isinstance(v, bool) else finite(v)
            except ValueError:
                raise ValueError(f"info[{k!r}] must be a short string or a finite number") from None
    return out


def strict(obj):
    """``obj`` with every non-finite float as None, as the HTTP API's JSON has it (RFC 8259 has no NaN or
    Infinity; an arc's clearance with no obstacle in sight is infinite)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: strict(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [strict(v) for v in obj]
    return obj


def odom_goal(pose: tuple[float, float, float], goal_base: tuple[float, float]) -> tuple[float, float]:
    """A base-frame goal of a robot at ``pose`` in the odometry frame."""
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    return x + c * goal_base[0] - s * goal_base[1], y + s * goal_base[0] + c * goal_base[1]


class Session:
    """One robot connection. The stream handler waits on ``wake``; it is set when an operator sent a goal
    (``take_goal``) or when a newer connection under the same name replaced this one (``replaced``)."""

    def __init__(self, name: str, wake: asyncio.Event | None = None):
        self.name = name
        self.wake = wake or asyncio.Event()
        self.replaced = False
        self.pending_goal: tuple[float, float] | None = None

    def take_goal(self) -> tuple[float, float] | None:
        goal, self.pending_goal = self.pending_goal, None
        return goal


class Watcher:
    """A viewer's "latest per robot" slots: the names of robots with news since it last sent, in the order
    their news came (newest last), at most one entry per robot."""

    def __init__(self):
        self.dirty: dict[str, None] = {}
        self.event = asyncio.Event()

    def mark(self, name: str) -> None:
        self.dirty.pop(name, None)  # re-inserted at the end: the newest news goes last
        self.dirty[name] = None
        self.event.set()

    def take(self) -> str | None:
        """The robot whose news is oldest, or None when there is none."""
        if not self.dirty:
            self.event.clear()
            return None
        name = next(iter(self.dirty))
        del self.dirty[name]
        return name

    async def next(self) -> str:
        while True:
            name = self.take()
            if name is not None:
                return name
            await self.event.wait()


@dataclass
class RobotState:
    name: str
    session: Session
    connected: bool = True
    connected_at: float = field(default_factory=time.time)
    last_seen: float = field(default_factory=time.time)
    pose: tuple[float, float, float] | None = None
    goal: tuple[float, float] | None = None
    goal_requested: tuple[float, float] | None = None
    info: dict = field(default_factory=dict)
    plan: dict | None = None
    costmap: dict | None = None
    plans: int = 0
    dropped: int = 0
    error: dict | None = None
    t: float = field(default_factory=time.time)
    version: int = 0
    costmap_times: deque = field(default_factory=deque)  # monotonic stamps of costmap updates in the window
    plan_times: deque = field(default_factory=deque)
    published: int = 0  # the version viewers were last told of
    flush: asyncio.TimerHandle | None = None  # a pose-only update held back for the plan that should follow
    forget: asyncio.TimerHandle | None = None


class RobotCells:
    """The cells each robot that posts frames to ``/v1/plan`` with its pose has costed, for the last ``keep``
    such robots: as on a stream, a robot's next frame encodes only the ground it has not costed yet."""

    def __init__(self, keep: int = 256):
        self.keep = keep
        self._cells: OrderedDict[str, StreamCellCosts] = OrderedDict()
        self._lock = threading.Lock()

    def of(self, name: str) -> StreamCellCosts:
        with self._lock:
            cells = self._cells.pop(name, None) or StreamCellCosts()
            self._cells[name] = cells  # most recently used last
            while len(self._cells) > self.keep:
                self._cells.popitem(last=False)
            return cells


class RobotRegistry:
    """Each robot's newest state and the viewers that watch them.

    ``keep_s``: how long a disconnected robot is still listed before it is forgotten (a ``gone`` message);
    ``window_s``: the window of ``rate_hz`` (costmap updates per second) and ``plan_hz``; ``hold_s``: how
    long the pose of a control message of a planning robot (one that had a plan in the last second) waits
    for its frame's plan before viewers are told of it alone. A frame's control message and its plan thus
    reach viewers as one update, whose costmap belongs to its pose, instead of two."""

    def __init__(self, keep_s: float = 60.0, window_s: float = 5.0, hold_s: float = 0.25):
        self.keep_s, self.window_s, self.hold_s = keep_s, window_s, hold_s
        self._robots: dict[str, RobotState] = {}
        self._watchers: set[Watcher] = set()
        self._default_names = itertools.count(1)
        self._cache: dict[str, tuple[int, str]] = {}  # name -> (version, message text)

    # ------------------------------------------------------------ robots
    def default_name(self) -> str:
        while True:
            name = f"robot-{next(self._default_names)}"
            if name not in self._robots:
                return name

    def connect(self, name: str, wake: asyncio.Event | None = None) -> tuple[Session, Session | None]:
        """A new connection under ``name`` (checked); it replaces any connection under that name (last one
        wins). Returns the new session and the one it replaced, if any: that one is marked ``replaced`` and
        woken, and its stream handler closes its socket."""
        check_name(name)
        session = Session(name, wake)
        old = self._robots.get(name)
        replaced = None
        if old is not None:
            if old.forget is not None:
                old.forget.cancel()
            if old.connected:
                replaced = old.session
                replaced.replaced = True
                replaced.wake.set()
                log.info("robot %s: a newer connection replaces the old one", name)
        now = time.time()
        state = RobotState(name, session, connected_at=now, last_seen=now)  # a fresh entry: the last one wins
        self._robots[name] = state
        self._cache.pop(name, None)
        log.info("robot %s connected", name)
        self._changed(state)
        return session, replaced

    def _current(self, session: Session) -> RobotState | None:
        state = self._robots.get(session.name)
        return state if state is not None and state.session is session and state.connected else None

    def control(self, session: Session, goal_base: tuple[float, float] | None = None,
                pose: tuple[float, float, float] | None = None, info: dict | None = None) -> None:
        """A robot's (already validated) control message: its pose, its goal in its base frame, its info."""
        state = self._current(session)
        if state is None:
            return
        state.last_seen = time.time()
        if pose is not None:
            state.pose = pose
            if goal_base is not None:
                goal = odom_goal(pose, goal_base)
                state.goal = goal if all(math.isfinite(v) for v in goal) else None
        if info is not None:
            state.info = info
        self._bump(state)
        if state.plan_times and time.monotonic() - state.plan_times[-1] < 1.0:
            if state.flush is None:
                state.flush = asyncio.get_running_loop().call_later(self.hold_s, self._flush, session)
        else:
            self._publish(state)

    def _flush(self, session: Session) -> None:
        state = self._robots.get(session.name)
        if state is not None and state.session is session:
            state.flush = None
            if state.version != state.published:  # no plan came to take it along
                self._publish(state)

    def seen(self, session: Session) -> None:
        """A message (a frame) from the robot that changes nothing viewers see."""
        state = self._current(session)
        if state is not None:
            state.last_seen = time.time()

    def planned(self, session: Session, result: dict, dropped: int = 0, pose=None, seq: int | None = None,
                stamp=None) -> None:
        """A plan answered to the robot (the service's dict; with ``costmap`` when asked for); ``pose``: the
        pose sent with the frame's control message."""
        state = self._current(session)
        if state is None:
            return
        now, mono = time.time(), time.monotonic()
        state.last_seen = now
        state.plan = strict({k: result.get(k) for k in ("arcs", "chosen", "command", "latency_ms", "model_version",
                                                        "model_id", "people", "social")})
        state.plan.update(seq=seq, stamp=stamp, pose=list(pose) if pose is not None else None, t=now)
        state.plans += 1
        state.dropped += dropped
        state.plan_times.append(mono)
        if result.get("costmap") is not None:
            state.costmap = strict(result["costmap"])
            state.costmap_times.append(mono)
        self._trim(state.plan_times, mono)  # unread, the windows still hold only their last window_s
        self._trim(state.costmap_times, mono)
        state.error = None  # the plan came through: whatever went wrong before is over
        self._changed(state)

    def failed(self, session: Session, status: int, detail: str, dropped: int = 0) -> None:
        """An error answered to the robot."""
        state = self._current(session)
        if state is None:
            return
        state.last_seen = time.time()
        state.dropped += dropped
        state.error = {"status": int(status), "detail": str(detail)[:500]}
        self._changed(state)

    def disconnect(self, session: Session) -> None:
        """The connection ended. A replaced session changes nothing; otherwise the robot shows
        ``connected: false`` for ``keep_s`` and is then forgotten, unless it came back in the meantime."""
        state = self._robots.get(session.name)
        if state is None or state.session is not session or not state.connected:
            return
        state.connected = False
        state.last_seen = time.time()
        log.info("robot %s disconnected (forgotten in %g s unless it comes back)", session.name, self.keep_s)
        self._changed(state)
        state.forget = asyncio.get_running_loop().call_later(self.keep_s, self._forget, session)

    def _forget(self, session: Session) -> None:
        state = self._robots.get(session.name)
        if state is None or state.session is not session or state.connected:
            return
        del self._robots[session.name]
        self._cache.pop(session.name, None)
        log.info("robot %s forgotten", session.name)
        for w in self._watchers:
            w.mark(session.name)

    def request_goal(self, name: str, x: float, y: float) -> None:
        """Forward an operator's goal (odometry frame) to the robot's stream. KeyError: unknown robot;
        ConnectionError: known but not connected."""
        state = self._robots.get(name)
        if state is None:
            raise KeyError(name)
        if not state.connected:
            raise ConnectionError(name)
        state.session.pending_goal = (x, y)
        state.session.wake.set()
        state.goal_requested = (x, y)
        self._changed(state)

    # ------------------------------------------------------------ views
    def names(self) -> list[str]:
        return list(self._robots)

    def _trim(self, stamps: deque, now: float) -> None:
        while stamps and stamps[0] < now - self.window_s:
            stamps.popleft()

    def _rate(self, stamps: deque, state: RobotState) -> float:
        now = time.monotonic()
        self._trim(stamps, now)
        if not stamps:
            return 0.0
        # Over the window, or over the time since the robot connected when that is shorter (at least 1 s).
        span = min(self.window_s, max(1.0, time.time() - state.connected_at))
        return round(len(stamps) / span, 2)

    def summary(self, name: str) -> dict | None:
        """What ``GET /v1/robots`` lists of one robot (None: unknown)."""
        s = self._robots.get(name)
        if s is None:
            return None
        plan = s.plan or {}
        return {"name": s.name, "connected": s.connected, "last_seen": s.last_seen, "connected_at": s.connected_at,
                "pose": list(s.pose) if s.pose is not None else None,
                "goal": list(s.goal) if s.goal is not None else None,
                "goal_requested": list(s.goal_requested) if s.goal_requested is not None else None,
                "info": dict(s.info), "rate_hz": self._rate(s.costmap_times, s), "plan_hz": self._rate(s.plan_times, s),
                "model_version": plan.get("model_version"), "latency_ms": plan.get("latency_ms"),
                "people": len(plan["people"]) if plan.get("people") is not None else None,
                "plans": s.plans, "dropped": s.dropped, "error": s.error}

    def robots(self) -> list[dict]:
        return [self.summary(name) for name in self._robots]

    def message(self, name: str) -> str:
        """The watch message for ``name`` now: its whole newest state, or ``gone`` when it was forgotten
        (strict JSON, built once per change of the robot)."""
        s = self._robots.get(name)
        if s is None:
            return json.dumps({"type": "gone", "name": name})
        cached = self._cache.get(name)
        if cached is not None and cached[0] == s.version:
            return cached[1]
        summary = self.summary(name)
        msg = strict({"type": "robot", **summary, "t": s.t, "plan": s.plan, "costmap": s.costmap})
        text = json.dumps(msg, allow_nan=False, separators=(",", ":"))
        self._cache[name] = (s.version, text)
        return text

    def watch(self) -> Watcher:
        """A new viewer; it is sent every known robot first."""
        w = Watcher()
        for name in self._robots:
            w.mark(name)
        self._watchers.add(w)
        return w

    def unwatch(self, w: Watcher) -> None:
        self._watchers.discard(w)

    @property
    def watchers(self) -> int:
        return len(self._watchers)

    @staticmethod
    def _bump(state: RobotState) -> None:
        state.version += 1
        state.t = time.time()

    def _publish(self, state: RobotState) -> None:
        state.published = state.version
        for w in self._watchers:
            w.mark(state.name)

    def _changed(self, state: RobotState) -> None:
        self._bump(state)
        self._publish(state)
