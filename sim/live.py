"""A simulated robot that drives by the service, like a real one: camera frames and laser scans go to
``/v1/stream``; the plan that comes back sets the wheel speeds.

Each robot is its own process (``run_live_robot``) with its own pybullet world, so two robots use two
cores and rendering in one does not stall the other. It plans at ``plan_hz`` of sim time and keeps sim
time no faster than wall time; if the machine cannot keep up, the sim slows down rather than
planning less often per metre driven. What it sees and what it was told goes back to its parent over
a queue (``reports``); goals and stop requests come in over another (``commands``).
"""

from __future__ import annotations

import json
import os
import queue
import time
from dataclasses import dataclass

import cv2
import numpy as np

from alignav.models.costmap import to_base

from .base_control import BaseController
from .robot import LASER_RANGE_M, HuskyRobot, laser_angles
from .scene import Scene
from .worlds import load_world

GOAL_RADIUS_M = 0.8


@dataclass(frozen=True)
class LiveRobotConfig:
    name: str
    world: str  # built-in name or a world file
    stream_url: str  # ws://host:port/v1/stream?costmap=true&token=ROBOT_TOKEN
    seed: int = 0
    plan_hz: float = 8.0  # planning rate in sim time (Hz)
    physics_hz: float = 200.0  # half the benchmarks' 400 Hz: half the physics' CPU time, for a live view
    jpeg_quality: int = 85
    renderer: str = "auto"
    goal_xy: tuple[float, float] | None = None  # world frame (m); default: the world's goal
    patrol: bool = True  # at the goal, head back to where it started (and so on), until given a new goal


def start_pose(world, seed: int) -> tuple[float, float, float]:
    """A pose in the world's start area, drawn from ``seed`` (x, y in m, yaw in rad)."""
    rng = np.random.default_rng(seed)
    r = world.start.radius_m * np.sqrt(rng.uniform())
    a = rng.uniform(0, 2 * np.pi)
    x, y = world.start.center
    return float(x + r * np.cos(a)), float(y + r * np.sin(a)), float(np.radians(world.start.yaw_deg))


def _scan_message(ranges: np.ndarray, angles: np.ndarray) -> dict:
    finite = np.where(np.isfinite(ranges), ranges, LASER_RANGE_M + 1.0)
    return {"angle_min": float(angles[0]), "angle_increment": float(angles[1] - angles[0]),
            "range_max": LASER_RANGE_M, "ranges": np.round(finite, 3).tolist()}


def _drain(commands, state: dict, robot_xy) -> None:
    while True:
        try:
            cmd = commands.get_nowait()
        except queue.Empty:
            return
        if "goal" in cmd:
            state["goal"] = np.asarray(cmd["goal"], dtype=float)
            state["other_end"] = np.asarray(robot_xy, dtype=float)
            state["reached"] = False
        if cmd.get("stop"):
            state["stop"] = True


def run_live_robot(cfg: LiveRobotConfig, reports, commands) -> None:
    """The robot's process: drive until told to stop (or the parent process is gone)."""
    from websockets.exceptions import WebSocketException
    from websockets.sync.client import connect

    parent = os.getppid()
    world = load_world(cfg.world)
    scene = Scene(world, seed=cfg.seed, renderer=cfg.renderer)
    x, y, yaw = start_pose(world, cfg.seed)
    robot = HuskyRobot(scene, (x, y), yaw, np.random.default_rng(cfg.seed), physics_hz=cfg.physics_hz)
    default_goal = cfg.goal_xy or (world.goal.center if world.goal is not None else (x + 5.0, y))
    state = {"goal": np.asarray(default_goal, dtype=float), "stop": False, "reached": False,
             "other_end": np.array([x, y])}
    angles = laser_angles()
    steps = max(1, int(round(1.0 / (cfg.plan_hz * robot.dt))))
    report = lambda kind, **kw: reports.put({"robot": cfg.name, "kind": kind, "t": time.time(), **kw})  # noqa: E731
    report("started", world=world.name, pose=robot.true_pose(), goal=state["goal"].tolist(), renderer=scene.renderer)
    try:
        while not state["stop"] and os.getppid() == parent:
            try:
                with connect(cfg.stream_url, max_size=None, open_timeout=10, close_timeout=2) as ws:
                    _drive(ws, cfg, robot, scene, state, angles, steps, commands, report, parent)
            except (OSError, WebSocketException, TimeoutError) as err:
                robot.command(0.0, 0.0)
                report("error", status=0, detail=f"stream: {type(err).__name__}: {err}")
                time.sleep(2.0)
    finally:
        report("stopped")
        scene.close()


def _drive(ws, cfg, robot, scene, state, angles, steps, commands, report, parent) -> None:
    seq, sent = 0, False
    base = BaseController(robot)  # the plans' arcs are driven through the base's yaw-rate loop
    while not state["stop"] and os.getppid() == parent:
        cycle0 = time.perf_counter()
        _drain(commands, state, robot.true_pose()[:2])
        pose = tuple(float(v) for v in robot.odom_pose)
        true_pose = robot.true_pose()
        goal_base = to_base(state["goal"][None], pose)[0]
        if np.linalg.norm(goal_base) < GOAL_RADIUS_M:
            base.set(0.0, 0.0)
            if not state["reached"]:
                state["reached"] = True
                report("reached", pose=true_pose, goal=state["goal"].tolist())
                if cfg.patrol:
                    state["goal"], state["other_end"] = state["other_end"], state["goal"]
                    state["reached"] = False
        else:
            seq += 1
            ok, jpeg = cv2.imencode(".jpg", robot.render()[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, cfg.jpeg_quality])
            t_send = time.perf_counter()
            ws.send(json.dumps({"goal_x": float(goal_base[0]), "goal_y": float(goal_base[1]), "stamp": seq,
                                "scan": _scan_message(robot.scan(), angles)}))
            ws.send(jpeg.tobytes())
            sent = True
        # As on a real robot, the wheels keep turning while the plan is computed: physics runs during the
        # round trip and the new command applies from the next period (one period of command latency).
        for _ in range(steps):
            base.step()
        if sent:
            sent = False
            msg = json.loads(ws.recv(timeout=15))
            round_trip_ms = (time.perf_counter() - t_send) * 1000
            if msg.get("type") == "plan":
                base.set(msg["command"]["v"], msg["command"]["omega"])
                report("plan", pose=true_pose, goal=state["goal"].tolist(), arcs=msg["arcs"], chosen=msg["chosen"],
                       command=msg["command"], latency_ms=msg["latency_ms"], round_trip_ms=round_trip_ms,
                       model_version=msg.get("model_version"), costmap=msg.get("costmap") or {},
                       terrain=scene.terrain_name_at(*true_pose[:2]))
            else:
                base.set(0.0, 0.0)
                report("error", status=msg.get("status"), detail=msg.get("detail"))
                if msg.get("status") == 409:  # nothing deployed yet: ask again in a moment
                    time.sleep(1.0)
        # Sim time never runs ahead of wall time, so the view shows the robot at its real speed.
        spare = steps * robot.dt - (time.perf_counter() - cycle0)
        if spare > 0:
            time.sleep(spare)
