"""Teleoperating the simulated robot among people, recorded as a social demonstration (a ROS 1 bag with
SCAND's topics: ``sim.scand_bag``).

An operator (the UI's Demonstrate tab, or anything that writes JSON lines to ``alignav sim teleop``'s stdin)
sends ``{"v": m/s, "omega": rad/s}`` to drive, ``{"tag": "narrow_doorway"}`` to tag the scene and
``{"stop": true}`` (or closes stdin) to end; the world runs in real time (the operator reacts to people
who walk at their own pace) and the robot holds the last command. The bag gets ``/odom`` at 20 Hz, ``/scan``
at 10 Hz, ``/joystick`` (the command as SCAND's stick axes), ``/cmd_vel``, the camera at 2 Hz and ``/tags``;
stdout gets a JSON line a fifth of a second with the robot's pose and the people's positions.
"""

from __future__ import annotations

import json
import logging
import queue
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from alignav.models.social import SCAN_RANGE_M

from .base_control import BaseController
from .people import PEOPLE_HZ, Crowd
from .robot import LASER_BEAMS, HuskyRobot
from .scand_bag import ScandBagWriter
from .scene import Scene
from .worlds import load_world

log = logging.getLogger(__name__)

MAX_SPEED_MPS = 1.0
MAX_OMEGA_RAD_S = 1.5
ODOM_HZ, SCAN_HZ, CAMERA_HZ, STATE_HZ = 20.0, 10.0, 2.0, 5.0


def clamp_command(msg: dict) -> tuple[float, float]:
    """(v, omega) from an operator's message, limited to what the robot can do; ValueError for anything else."""
    v, w = float(msg.get("v", 0.0)), float(msg.get("omega", 0.0))
    if not (np.isfinite(v) and np.isfinite(w)):
        raise ValueError(f"v and omega must be finite numbers, got {msg!r}")
    return float(np.clip(v, -MAX_SPEED_MPS / 2, MAX_SPEED_MPS)), float(np.clip(w, -MAX_OMEGA_RAD_S, MAX_OMEGA_RAD_S))


def teleop(world: str, out: str | Path, commands: queue.Queue, emit: Callable[[dict], None], seed: int = 0,
           max_s: float = 600.0, real_time: bool = True) -> dict:
    """Run the world with the operator's commands from ``commands`` until a stop (or ``max_s`` of sim time);
    write the bag at ``out``; returns a summary (duration, distance, tags)."""
    spec = load_world(world)
    rng = np.random.default_rng(seed)
    v = w = 0.0
    tags: list[str] = []
    with Scene(spec, seed=seed, renderer="tiny", photos=True) as scene, ScandBagWriter(out, robot="spot") as bag:
        robot = HuskyRobot(scene, spec.start.center, np.radians(spec.start.yaw_deg), rng)
        crowd = Crowd(scene, rng)
        base = BaseController(robot)
        per = {name: max(1, int(round(1.0 / (hz * robot.dt)))) for name, hz in
               (("people", PEOPLE_HZ), ("odom", ODOM_HZ), ("scan", SCAN_HZ), ("camera", CAMERA_HZ), ("state", STATE_HZ))}
        wall0, distance, last_xy, stopped = time.perf_counter(), 0.0, np.asarray(spec.start.center, float), False
        for k in range(int(max_s / robot.dt)):
            if k % per["people"] == 0:
                while True:
                    try:
                        msg = commands.get_nowait()
                    except queue.Empty:
                        break
                    if msg is None or msg.get("stop"):
                        stopped = True
                        break
                    if "tag" in msg:
                        tags.append(str(msg["tag"]))
                        bag.tag(_ns(robot.time_s), str(msg["tag"]))
                    if "v" in msg or "omega" in msg:
                        v, w = clamp_command(msg)
                        base.set(v, w)
                if stopped:
                    break
                x, y, _ = robot.true_pose()
                crowd.step(per["people"] * robot.dt, np.array([x, y]))
                if real_time:  # the operator sees the world at its own pace
                    ahead = robot.time_s - (time.perf_counter() - wall0)
                    if ahead > 0:
                        time.sleep(ahead)
            t = _ns(robot.time_s)
            if k % per["odom"] == 0:
                ox, oy, oyaw = (float(a) for a in robot.odom_pose)
                bag.odometry(t, ox, oy, oyaw, float(base.v), float(base.omega))
                bag.joy(t, [w / MAX_OMEGA_RAD_S, v / MAX_SPEED_MPS, 0.0, 0.0], [0] * 4)
                bag.cmd_vel(t, v, w)
            if k % per["scan"] == 0:
                ranges = robot.scan()
                bag.scan(t, np.where(np.isfinite(ranges), ranges, np.inf), -np.pi, 2 * np.pi / LASER_BEAMS, SCAN_RANGE_M)
            if k % per["camera"] == 0:
                ok, jpeg = cv2.imencode(".jpg", robot.render()[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, 80])
                if ok:
                    bag.image(t, jpeg.tobytes())
            if k % per["state"] == 0:
                x, y, yaw = robot.true_pose()
                distance += float(np.hypot(x - last_xy[0], y - last_xy[1]))
                last_xy = np.array([x, y])
                people = crowd.positions()
                emit({"t": round(robot.time_s, 2), "pose": [round(x, 3), round(y, 3), round(yaw, 3)],
                      "command": [v, w], "people": [[round(float(a), 2), round(float(b), 2)]
                                                    for a, b in people[np.isfinite(people[:, 0])]]})
            base.step()
        summary = {"world": world, "bag": str(out), "sim_seconds": round(robot.time_s, 2),
                   "distance_m": round(distance, 2), "tags": sorted(set(tags))}
    emit({"summary": summary})
    return summary


def _ns(t_s: float) -> int:
    return 1_000_000_000 + int(round(t_s * 1e9))  # bag time starts at 1 s: ROS 1 stamps must be positive


def read_commands(stream, commands: queue.Queue) -> None:
    """Fill ``commands`` from JSON lines (a thread's loop over stdin); a malformed line is logged and skipped;
    the end of the stream is a stop."""
    for line in stream:
        line = line.strip()
        if not line:
            continue
        try:
            msg = json.loads(line)
            if not isinstance(msg, dict):
                raise ValueError("not an object")
            if "v" in msg or "omega" in msg:
                clamp_command(msg)
        except ValueError as err:
            log.warning("teleop: ignored a line that is not a command (%s): %.80s", err, line)
            continue
        commands.put(msg)
    commands.put(None)
