"""Recording a simulated run into a ROS 2 bag, at the rates a real Husky publishes.

Physics runs at 400 Hz of sim time; the IMU is sampled at 200 Hz, odometry and wheel joint states at
50 Hz, the camera (JPEG) with its CameraInfo and the evaluation-only ``/sim/terrain`` at 10 Hz, and
the laser scan at 10 Hz, and the driver decides at 20 Hz. One seed fixes the world's textures and bumps, the start pose, the
driver and the sensor noise, so the same seed writes the same bag.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from alignav.models.errors import WorldSpecError

from .bagwriter import BagWriter
from .drivers import ExploreDriver, WaypointDriver
from .robot import LASER_BEAMS, LASER_MIN_RANGE_M, LASER_RANGE_M, WHEEL_NAMES, HuskyRobot
from .scene import Scene
from .worlds import WorldSpec

EPOCH_NS = 1_700_000_000 * 1_000_000_000  # sim time 0 in the bag's clock
PHYSICS_HZ = 400
IMU_HZ = 200
ODOM_HZ = 50
CAMERA_HZ = 10
DRIVER_HZ = 20
DRIVERS = ("explore", "waypoints")


@dataclass
class RecordingSummary:
    path: str
    world: str
    seed: int
    sim_seconds: float
    wall_seconds: float
    renderer: str
    render_seconds: float
    counts: dict[str, int]


def start_pose(spec: WorldSpec, rng: np.random.Generator) -> tuple[tuple[float, float], float]:
    """A pose drawn in the world's start area (uniform in the disc, heading within 10 degrees)."""
    r = spec.start.radius_m * np.sqrt(rng.uniform())
    a = rng.uniform(0, 2 * np.pi)
    xy = (spec.start.center[0] + r * np.cos(a), spec.start.center[1] + r * np.sin(a))
    return xy, float(np.radians(spec.start.yaw_deg) + rng.normal(0.0, np.radians(5.0)))


def make_driver(kind: str, spec: WorldSpec, rng: np.random.Generator):
    if kind == "explore":
        return ExploreDriver(spec, rng)
    if kind == "waypoints":
        points = list(spec.route) or ([spec.start.center, spec.goal.center] if spec.goal else [])
        if not points:
            raise WorldSpecError(f"world {spec.name!r} has neither a route nor a goal for the waypoint driver")
        return WaypointDriver(points)
    raise ValueError(f"driver must be one of {DRIVERS}, got {kind!r}")


def record(spec: WorldSpec, duration_s: float, seed: int, out: str | Path, driver: str = "explore",
           renderer: str = "auto", progress: bool = True, jpeg_quality: int = 90) -> RecordingSummary:
    """Drive in ``spec`` for ``duration_s`` of sim time and write every sensor to the bag at ``out``."""
    if not (duration_s > 0 and np.isfinite(duration_s)):
        raise ValueError("duration must be a positive number of seconds")
    rng = np.random.default_rng(seed)
    wall0 = time.perf_counter()
    render_s = 0.0
    counts = {"camera": 0, "imu": 0, "odom": 0, "joint_states": 0}
    out = Path(out)
    with Scene(spec, seed=seed, renderer=renderer) as scene:
        xy, yaw = start_pose(spec, rng)
        robot = HuskyRobot(scene, xy, yaw, rng, physics_hz=PHYSICS_HZ)
        drive = make_driver(driver, spec, rng)
        cam = robot.camera
        steps = int(round(duration_s * PHYSICS_HZ))
        every = {k: PHYSICS_HZ // hz for k, hz in (("imu", IMU_HZ), ("odom", ODOM_HZ), ("camera", CAMERA_HZ),
                                                   ("driver", DRIVER_HZ))}
        bar = tqdm(total=round(duration_s, 1), unit="sim s", disable=not progress, desc=f"recording {spec.name}",
                   bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} sim s [{elapsed}<{remaining}]")
        with BagWriter(out) as bag:
            for k in range(steps):
                if k % every["driver"] == 0:
                    robot.command(*drive(np.array(robot.true_pose()), 1.0 / DRIVER_HZ))
                robot.step()
                stamp = EPOCH_NS + int(round((k + 1) * 1e9 / PHYSICS_HZ))
                if (k + 1) % every["imu"] == 0:
                    m = robot.imu()
                    bag.imu(stamp, m.orientation_xyzw, m.angular_velocity, m.linear_acceleration)
                    counts["imu"] += 1
                if (k + 1) % every["odom"] == 0:
                    (x, y, th), (vx, vy, w) = robot.odom_pose, robot.odom_twist
                    bag.odometry(stamp, x, y, th, vx, vy, w)
                    j = robot.joint_states()
                    bag.joint_states(stamp, WHEEL_NAMES, j.position, j.velocity, j.effort)
                    counts["odom"] += 1
                    counts["joint_states"] += 1
                if (k + 1) % every["camera"] == 0:
                    t0 = time.perf_counter()
                    img = robot.render()
                    render_s += time.perf_counter() - t0
                    ok, jpeg = cv2.imencode(".jpg", cv2.cvtColor(img, cv2.COLOR_RGB2BGR),
                                            [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality])
                    bag.image(stamp, jpeg.tobytes())
                    bag.camera_info(stamp, cam.K, cam.width, cam.height)
                    ranges = robot.scan()
                    bag.scan(stamp, ranges, -np.pi, 2 * np.pi / LASER_BEAMS, LASER_MIN_RANGE_M, LASER_RANGE_M,
                             1.0 / CAMERA_HZ)
                    tx, ty, _ = robot.true_pose()
                    bag.terrain(stamp, scene.terrain_name_at(tx, ty))
                    counts["camera"] += 1
                    bar.update(round(1.0 / CAMERA_HZ, 1))
        bar.close()
        used = scene.renderer
    return RecordingSummary(str(out), spec.name, seed, steps / PHYSICS_HZ, time.perf_counter() - wall0, used,
                            render_s, counts)
