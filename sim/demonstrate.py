"""VOILA's demonstrations: a person walking the route filming with a phone, or the robot's own camera.

``walker``: a phone held at about 1.4 m (the thesis: 4 ft against the robot's 0.8 ft), 65 degrees
across, 320 x 240, carried along the world's route at walking speed with a gait: the camera bobs once
per step (about 1.8 steps a second), sways sideways once per stride, and its heading, pitch and roll
wander by a degree or two. ``robot``: the camera VOILA's robot learns with (``voila_camera``: 0.3 m
up at the front of its 0.5 m base, level, 80 degrees across), driven along the same route at 0.6 m/s
without a gait: the "without mismatch" demonstration.

Corners are rounded (a walker does not turn on the spot) and the heading follows the path's tangent
a little behind it. The frames are all a demonstration carries; the true path is returned beside them
for evaluation only.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from alignav.models.errors import WorldSpecError
from alignav.models.geometry import CameraModel, rotation_rpy, transform

from .scene import Scene
from .worlds import WorldSpec

AGENTS = ("walker", "robot")
FRAME_RATE_HZ = 10.0


def pinhole(width: int, height: int, hfov_deg: float) -> np.ndarray:
    """3x3 intrinsics of a ``width`` x ``height`` camera ``hfov_deg`` across, principal point at the centre."""
    f = width / 2.0 / np.tan(np.radians(hfov_deg) / 2.0)
    return np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0.0, 0.0, 1.0]])


def phone_camera(height_m: float = 1.4, width: int = 320, height: int = 240) -> CameraModel:
    """A phone held in front of a walker: ``height_m`` up, pitched down 5 degrees, 65 degrees across."""
    return CameraModel.from_mount(pinhole(width, height, 65.0), width, height, [0.25, 0.0, height_m],
                                  [0.0, float(np.radians(5.0)), 0.0])


def voila_camera(width: int = 320, height: int = 240) -> CameraModel:
    """The forward camera VOILA's robot sees with: 0.3 m up at the front of the base, level, 80 degrees across."""
    return CameraModel.from_mount(pinhole(width, height, 80.0), width, height, [0.25, 0.0, 0.30], [0.0, 0.0, 0.0])


@dataclass(frozen=True)
class Gait:
    """How a walking person moves a phone (metres, degrees, hertz)."""

    speed_mps: float = 1.3
    step_hz: float = 1.8
    bob_m: float = 0.03
    sway_m: float = 0.025
    jitter_deg: float = 1.5  # standard deviation of the slow wander of heading, pitch and roll


def route_path(spec: WorldSpec, corner_radius_m: float = 0.8, step_m: float = 0.02) -> np.ndarray:
    """Points ``[N, 2]`` every ``step_m`` along the world's route with each corner rounded to an arc."""
    route = np.asarray(spec.route, dtype=float)
    if len(route) < 2:
        raise WorldSpecError(f"world {spec.name!r} has no route (at least 2 waypoints) to demonstrate")
    pts = [route[0]]
    for a, b, c in zip(route[:-2], route[1:-1], route[2:]):
        d1, d2 = b - a, c - b
        n1, n2 = np.linalg.norm(d1), np.linalg.norm(d2)
        if n1 < 1e-9 or n2 < 1e-9:
            continue
        u1, u2 = d1 / n1, d2 / n2
        turn = np.arccos(np.clip(u1 @ u2, -1.0, 1.0))
        cut = min(corner_radius_m * np.tan(turn / 2.0), n1 / 2.0, n2 / 2.0)  # where the arc leaves each leg
        p, q = b - u1 * cut, b + u2 * cut
        for s in np.linspace(0.0, 1.0, 9):  # a quadratic Bezier through the corner: smooth enough to walk
            pts.append((1 - s) ** 2 * p + 2 * (1 - s) * s * b + s ** 2 * q)
    pts.append(route[-1])
    pts = np.array(pts)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    keep = np.concatenate([[True], seg > 1e-9])
    s, pts = s[keep], pts[keep]
    fine = np.arange(0.0, s[-1], step_m)
    return np.column_stack([np.interp(fine, s, pts[:, 0]), np.interp(fine, s, pts[:, 1])])


def _wander(rng: np.random.Generator, n: int, sigma: float, smooth: int = 15) -> np.ndarray:
    """A slow random wander of standard deviation ``sigma`` (smoothed white noise)."""
    x = np.convolve(rng.normal(0.0, 1.0, n + 2 * smooth), np.ones(smooth) / smooth, mode="same")[smooth:smooth + n]
    return x / (x.std() + 1e-9) * sigma


def demo_poses(spec: WorldSpec, agent: str, seed: int = 0, gait: Gait | None = None,
               robot_speed_mps: float = 0.6) -> np.ndarray:
    """The agent's camera-carrier poses, one per frame at 10 Hz: ``[T, 7]`` rows (t, x, y, z_offset, yaw, pitch,
    roll), angles in radians; z_offset is the gait's bob added to the camera's mounted height."""
    if agent not in AGENTS:
        raise ValueError(f"agent must be one of {AGENTS}, got {agent!r}")
    gait = gait or Gait()
    rng = np.random.default_rng(seed)
    path = route_path(spec)
    speed = gait.speed_mps if agent == "walker" else robot_speed_mps
    n = max(2, int(len(path) * 0.02 / speed * FRAME_RATE_HZ))
    idx = np.linspace(0, len(path) - 1, n).round().astype(int)
    xy = path[idx]
    ahead = path[np.minimum(idx + 15, len(path) - 1)] - path[np.maximum(idx - 10, 0)]  # tangent, smoothed
    yaw = np.unwrap(np.arctan2(ahead[:, 1], ahead[:, 0]))
    t = np.arange(n) / FRAME_RATE_HZ
    out = np.zeros((n, 7))
    out[:, 0], out[:, 1:3], out[:, 4] = t, xy, yaw
    if agent == "walker":
        phase = 2 * np.pi * gait.step_hz * t + rng.uniform(0, 2 * np.pi)
        out[:, 3] = gait.bob_m * np.sin(phase)
        sway = gait.sway_m * np.sin(phase / 2.0)  # once per stride (two steps)
        out[:, 1] += -np.sin(yaw) * sway
        out[:, 2] += np.cos(yaw) * sway
        j = np.radians(gait.jitter_deg)
        out[:, 4] += _wander(rng, n, j)
        out[:, 5] = _wander(rng, n, j)
        out[:, 6] = _wander(rng, n, j)
    return out


def camera_for(agent: str) -> CameraModel:
    return phone_camera() if agent == "walker" else voila_camera()


def render_demo(scene: Scene, agent: str, poses: np.ndarray, camera: CameraModel | None = None) -> Iterator[np.ndarray]:
    """The demonstration's frames (RGB uint8), one per pose row."""
    camera = camera or camera_for(agent)
    for _, x, y, dz, yaw, pitch, roll in poses:
        carrier = transform(rotation_rpy(roll, pitch, yaw), [x, y, dz])
        yield scene.render(camera, carrier)
