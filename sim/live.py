"""A simulated robot that drives by the service, like a real one: camera frames, laser scans and its
odometry go to ``/v1/stream``; the plan that comes back sets the wheel speeds.

Each robot is its own process (``alignav sim drive --server URL --token T --world W``, or ``drive`` from
Python) with its own pybullet world, so two robots use two cores and rendering in one does not stall the
other. It names itself (``?robot=NAME``), sends its odometry pose and ``info`` {world, terrain under it}
with every control message, drives to the goals the server forwards from an operator
(``{"type": "goal", "x", "y"}``, odometry frame), reconnects when the server drops, and stops at
SIGTERM/SIGINT (its ``stop`` event) or after ``duration_s``. Viewers watch it through the server
(``/v1/robots/watch``), as they would watch a real robot.

It plans at ``plan_hz`` of sim time and keeps sim time no faster than wall time; if the machine cannot
keep up, the sim slows down rather than planning less often per metre driven. While it is not connected
its world stands still.

The odometry frame starts at the true start pose, so at the start it is the world frame: ``goal_xy`` and
the goals an operator sends are world coordinates as long as the odometry has not drifted.

In a world with people (``people:`` or ``replay:``) they walk beside the robot's physics, react to it, and
the robot sends the ones in its laser's range with every control message as a people tracker would
(``people``: positions and velocities in its base frame), so the server plans around them and gives way.
"""

from __future__ import annotations

import json
import logging
import os
import queue
import re
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from urllib.parse import urlencode, urlsplit

import cv2
import numpy as np

from alignav.models.costmap import to_base

from .base_control import BaseController
from .people import PEOPLE_HZ, Crowd, people_in_view
from .robot import LASER_RANGE_M, HuskyRobot, laser_angles
from .scene import Scene
from .worlds import load_world

log = logging.getLogger(__name__)

GOAL_RADIUS_M = 0.8
PLAN_TIMEOUT_S = 15.0  # no answer to a frame in this long: the connection is taken as dead


@dataclass(frozen=True)
class DriveConfig:
    server: str  # the alignav server: http(s)://HOST:PORT or ws(s)://HOST:PORT
    token: str  # a robot (or admin) token
    world: str  # built-in name or a world file
    name: str | None = None  # the robot's name on the server; default "<world>-<pid>"
    seed: int = 0  # textures, bumps, start pose and sensor noise
    goal_xy: tuple[float, float] | None = None  # odometry (= world at the start) frame, m; default the world's goal
    physics_hz: float = 200.0  # half the benchmarks' 400 Hz: half the physics' CPU time, for a live view
    renderer: str = "auto"
    duration_s: float | None = None  # wall seconds to drive; None: until stopped
    patrol: bool = True  # at the goal, head back to where it started (and so on), until given a new goal
    plan_hz: float = 8.0  # planning rate in sim time (Hz)
    jpeg_quality: int = 85
    profile: str = "husky-sim"
    reconnect_s: float = 2.0  # wait between connection attempts
    stop_with_parent: bool = False  # stop when the process that started it is gone (a UI's robots)


class Refused(Exception):
    """The server will not take this robot (bad token or name, or another connection took its name)."""


def start_pose(world, seed: int) -> tuple[float, float, float]:
    """A pose in the world's start area, drawn from ``seed`` (x, y in m, yaw in rad)."""
    rng = np.random.default_rng(seed)
    r = world.start.radius_m * np.sqrt(rng.uniform())
    a = rng.uniform(0, 2 * np.pi)
    x, y = world.start.center
    return float(x + r * np.cos(a)), float(y + r * np.sin(a)), float(np.radians(world.start.yaw_deg))


def default_name(world_name: str) -> str:
    """``<world>-<pid>``, cut to the server's alphabet and length."""
    return (re.sub(r"[^A-Za-z0-9_.-]", "_", world_name)[:50] or "sim") + f"-{os.getpid()}"


def stream_url(cfg: DriveConfig, name: str) -> str:
    """``ws://HOST:PORT/v1/stream?robot=NAME&costmap=true&profile=...&token=...`` from the server's URL."""
    parts = urlsplit(cfg.server if "://" in cfg.server else f"http://{cfg.server}")
    scheme = {"http": "ws", "https": "wss"}.get(parts.scheme, parts.scheme)
    query = urlencode({"robot": name, "costmap": "true", "profile": cfg.profile, "token": cfg.token})
    return f"{scheme}://{parts.netloc}{parts.path.rstrip('/')}/v1/stream?{query}"


def _scan_message(ranges: np.ndarray, angles: np.ndarray) -> dict:
    finite = np.where(np.isfinite(ranges), ranges, LASER_RANGE_M + 1.0)
    return {"angle_min": float(angles[0]), "angle_increment": float(angles[1] - angles[0]),
            "range_max": LASER_RANGE_M, "ranges": np.round(finite, 3).tolist()}


EventHook = Callable[..., None]  # on_event(kind, **fields): started, plan, error, reached, stopped


class _Driver:
    """The robot, its world and what it is driving to; ``run`` drives over one connection."""

    def __init__(self, cfg: DriveConfig, stop: threading.Event, on_event: EventHook | None, goals: queue.Queue | None):
        self.cfg, self.stop, self.goals = cfg, stop, goals
        self.on_event = on_event or (lambda kind, **kw: None)
        self.world = load_world(cfg.world)
        self.name = cfg.name or default_name(self.world.name)
        self.scene = Scene(self.world, seed=cfg.seed, renderer=cfg.renderer)
        x, y, yaw = start_pose(self.world, cfg.seed)
        self.robot = HuskyRobot(self.scene, (x, y), yaw, np.random.default_rng(cfg.seed), physics_hz=cfg.physics_hz)
        w = self.world
        self.crowd = Crowd(self.scene, np.random.default_rng(cfg.seed)) if w.has_people else None
        self.steps_per_people = max(1, int(round(1.0 / (PEOPLE_HZ * self.robot.dt))))
        default_goal = cfg.goal_xy or (w.goal.center if w.goal is not None else (x + 5.0, y))
        self.goal = np.asarray(default_goal, dtype=float)
        self.other_end = np.array([x, y])
        self.reached = False
        self.angles = laser_angles()
        self.steps = max(1, int(round(1.0 / (cfg.plan_hz * self.robot.dt))))
        self.deadline = None if cfg.duration_s is None else time.monotonic() + cfg.duration_s
        self.parent = os.getppid() if cfg.stop_with_parent else None
        self.seq = 0
        self.last_error: tuple | None = None

    def done(self) -> bool:
        if self.parent is not None and os.getppid() != self.parent:
            log.info("robot %s: the process that started it is gone", self.name)
            self.stop.set()
        return self.stop.is_set() or (self.deadline is not None and time.monotonic() >= self.deadline)

    def set_goal(self, xy) -> None:
        goal = np.asarray(xy, dtype=float)
        if goal.shape != (2,) or not np.isfinite(goal).all():
            log.warning("robot %s: ignoring a goal that is not two finite numbers: %r", self.name, xy)
            return
        self.goal, self.other_end, self.reached = goal, np.asarray(self.robot.odom_pose[:2], dtype=float), False
        log.info("robot %s: new goal (%.2f, %.2f) (odometry frame)", self.name, *goal)

    def _server_message(self, text) -> dict | None:
        """A message from the server: goals are taken here; anything else is returned."""
        try:
            msg = json.loads(text)
        except (TypeError, ValueError):
            return None
        if not isinstance(msg, dict):
            return None
        if msg.get("type") == "goal":
            try:
                self.set_goal((msg["x"], msg["y"]))
            except (KeyError, TypeError, ValueError):
                log.warning("robot %s: a goal message without numbers x, y: %s", self.name, str(text)[:200])
            return None
        return msg

    def _poll(self, ws) -> None:
        """Goals that came while it was not waiting for a plan (from the server, or the legacy queue)."""
        while self.goals is not None:
            try:
                cmd = self.goals.get_nowait()
            except queue.Empty:
                break
            self.set_goal(cmd)
        while True:
            try:
                text = ws.recv(timeout=0)
            except TimeoutError:
                return
            msg = self._server_message(text)
            if msg is not None:
                log.debug("robot %s: unexpected %s message while not planning", self.name, msg.get("type"))

    def _await_answer(self, ws) -> dict | None:
        """The server's answer to the frame just sent (a plan or an error); None when told to stop first."""
        give_up = time.monotonic() + PLAN_TIMEOUT_S
        while not self.done():
            try:
                text = ws.recv(timeout=0.5)
            except TimeoutError:
                if time.monotonic() > give_up:
                    raise TimeoutError(f"no answer to frame {self.seq} in {PLAN_TIMEOUT_S:g} s") from None
                continue
            msg = self._server_message(text)
            if msg is not None and msg.get("type") in ("plan", "error"):
                return msg
        return None

    def _error(self, status, detail) -> None:
        if (status, detail) != self.last_error:  # the same error over and over is logged once
            log.warning("robot %s: server answered %s: %s", self.name, status, detail)
            self.last_error = (status, detail)
        self.on_event("error", status=status, detail=detail)

    def run(self, ws) -> None:
        """Drive over ``ws`` until stopped (returns) or the connection fails (raises)."""
        base = BaseController(self.robot)  # the plans' arcs are driven through the base's yaw-rate loop
        robot, cfg, crowd = self.robot, self.cfg, self.crowd
        k = 0
        while not self.done():
            cycle0 = time.perf_counter()
            self._poll(ws)
            pose = tuple(float(v) for v in robot.odom_pose)
            true_pose = robot.true_pose()
            goal_base = to_base(self.goal[None], pose)[0]
            terrain = self.scene.terrain_name_at(*true_pose[:2])
            control = {"goal_x": float(goal_base[0]), "goal_y": float(goal_base[1]), "stamp": self.seq,
                       "pose": list(pose), "info": {"world": self.world.name, "terrain": terrain}}
            sent = False
            if np.linalg.norm(goal_base) < GOAL_RADIUS_M:
                base.set(0.0, 0.0)
                ws.send(json.dumps(control))  # standing still: its pose still reaches the viewers
                if not self.reached:
                    self.reached = True
                    log.info("robot %s reached its goal (%.2f, %.2f)", self.name, *self.goal)
                    self.on_event("reached", pose=true_pose, goal=self.goal.tolist())
                    if cfg.patrol:
                        self.goal, self.other_end = self.other_end, self.goal
                        self.reached = False
            else:
                self.seq += 1
                control["stamp"] = self.seq
                control["scan"] = _scan_message(robot.scan(), self.angles)
                if crowd is not None:
                    control["people"] = np.round(people_in_view(crowd, pose), 3).tolist()
                ok, jpeg = cv2.imencode(".jpg", robot.render()[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, cfg.jpeg_quality])
                t_send = time.perf_counter()
                ws.send(json.dumps(control))
                ws.send(jpeg.tobytes())
                sent = True
            # As on a real robot, the wheels keep turning while the plan is computed: physics runs during the
            # round trip and the new command applies from the next period (one period of command latency).
            for _ in range(self.steps):
                if crowd is not None and k % self.steps_per_people == 0:
                    crowd.step(self.steps_per_people * robot.dt, np.asarray(robot.true_pose()[:2]))
                base.step()
                k += 1
            if sent:
                msg = self._await_answer(ws)
                if msg is None:
                    break
                round_trip_ms = (time.perf_counter() - t_send) * 1000
                if msg["type"] == "plan":
                    base.set(msg["command"]["v"], msg["command"]["omega"])
                    if self.last_error is not None:
                        log.info("robot %s: planning again", self.name)
                        self.last_error = None
                    self.on_event("plan", pose=true_pose, goal=self.goal.tolist(), arcs=msg["arcs"], chosen=msg["chosen"],
                                  command=msg["command"], latency_ms=msg["latency_ms"], round_trip_ms=round_trip_ms,
                                  model_version=msg.get("model_version"), costmap=msg.get("costmap") or {},
                                  terrain=terrain)
                else:
                    base.set(0.0, 0.0)
                    self._error(msg.get("status"), msg.get("detail"))
                    if msg.get("status") == 409:  # nothing deployed yet: ask again in a moment
                        self.stop.wait(1.0)
            # Sim time never runs ahead of wall time, so the view shows the robot at its real speed.
            spare = self.steps * robot.dt - (time.perf_counter() - cycle0)
            if spare > 0:
                self.stop.wait(spare)
        base.set(0.0, 0.0)

    def close(self) -> None:
        self.scene.close()


def drive(cfg: DriveConfig, stop: threading.Event | None = None, on_event: EventHook | None = None,
          goals: queue.Queue | None = None) -> int:
    """Drive by the server until ``stop`` is set or ``cfg.duration_s`` has passed, reconnecting whenever the
    connection fails. Returns 0, or 2 when the server refused the robot (bad token or name, or a newer
    connection took its name). ``on_event(kind, **fields)`` hears what happens (for in-process callers);
    ``goals``: a queue of goals (x, y) from the caller, besides those the server forwards."""
    from websockets.exceptions import ConnectionClosed, InvalidStatus, WebSocketException
    from websockets.sync.client import connect

    stop = stop or threading.Event()
    driver = _Driver(cfg, stop, on_event, goals)
    name = driver.name
    url = stream_url(cfg, name)
    shown = url.split("token=")[0] + "token=..."
    log.info("robot %s in %s (renderer %s) driving to (%.2f, %.2f) by %s", name, driver.world.name,
             driver.scene.renderer, *driver.goal, shown)
    driver.on_event("started", world=driver.world.name, pose=driver.robot.true_pose(), goal=driver.goal.tolist(),
                    renderer=driver.scene.renderer)
    status, attempts = 0, 0
    try:
        while not driver.done():
            try:
                with connect(url, max_size=None, open_timeout=5, close_timeout=2) as ws:
                    attempts = 0
                    log.info("robot %s connected", name)
                    driver.run(ws)
            except InvalidStatus as err:
                code = err.response.status_code
                if code in (401, 403):
                    log.error("robot %s: the server refused the stream (HTTP %d): is the token a robot token?", name, code)
                    raise Refused(f"HTTP {code}") from None
                log.warning("robot %s: the server answered HTTP %d; retrying", name, code)
            except ConnectionClosed as err:
                rcvd = err.rcvd
                if rcvd is not None and rcvd.code == 1008:
                    log.error("robot %s: the server closed the stream: %s", name, rcvd.reason)
                    raise Refused(rcvd.reason) from None
                log.warning("robot %s: the connection closed (%s); reconnecting", name, err)
            except (OSError, WebSocketException, TimeoutError) as err:
                attempts += 1
                if attempts == 1 or attempts % 30 == 0:
                    log.warning("robot %s: no stream (%s: %s); retrying every %g s", name, type(err).__name__, err,
                                cfg.reconnect_s)
            driver.robot.command(0.0, 0.0)
            if not driver.done():
                stop.wait(cfg.reconnect_s)
    except Refused as err:
        driver.on_event("error", status=0, detail=f"refused: {err}")
        status = 2
    finally:
        driver.on_event("stopped")
        driver.close()
        log.info("robot %s stopped", name)
    return status
