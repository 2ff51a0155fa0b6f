"""Drivers: who holds the joystick in a simulated run.

``ExploreDriver`` is the thesis's unconstrained experience: an operator driving around at varied
speed and curvature. It sweeps between the two ends of the world's long axis (so each leg crosses
the whole world), with curvature and speed that wander randomly, keeps inside the bounds and away
from obstacles. ``WaypointDriver`` follows a list of points by pure pursuit. Drivers see the true
pose (they stand in for a person), never the terrain.
"""

from __future__ import annotations

import numpy as np

from alignav.models.geometry import wrap_angle

from .worlds import WorldSpec

MAX_OMEGA_RAD_S = 1.2


class ExploreDriver:
    """Random exploration. margin_m: how close to the world's edge the robot centre may go."""

    def __init__(self, spec: WorldSpec, rng: np.random.Generator, margin_m: float = 0.9,
                 speed_range_mps: tuple[float, float] = (0.5, 1.1)):
        self.spec = spec
        self.rng = rng
        self.margin = margin_m
        self.speed_range = speed_range_mps
        self.long_axis = 0 if spec.size_m[0] >= spec.size_m[1] else 1
        self.target: np.ndarray | None = None
        self.toward_high_end = True
        self.curv_noise = 0.0
        self.speed = float(np.mean(speed_range_mps))

    def _new_target(self, pose: np.ndarray) -> np.ndarray:
        size = np.array(self.spec.size_m)
        lo, hi = np.full(2, self.margin), size - self.margin
        t = self.rng.uniform(lo, hi)
        a = self.long_axis
        end_band = min(0.5, (hi[a] - lo[a]) / 4)  # legs end close to the edge, so end areas are driven over
        t[a] = self.rng.uniform(hi[a] - end_band, hi[a]) if self.toward_high_end else self.rng.uniform(lo[a], lo[a] + end_band)
        self.toward_high_end = not self.toward_high_end
        return t

    def __call__(self, pose: np.ndarray, dt: float) -> tuple[float, float]:
        pose = np.asarray(pose, dtype=float)
        if self.target is None:
            self.toward_high_end = pose[self.long_axis] < self.spec.size_m[self.long_axis] / 2
            self.target = self._new_target(pose)
        if np.linalg.norm(self.target - pose[:2]) < 0.6:
            self.target = self._new_target(pose)
        # Wandering curvature and speed (Ornstein-Uhlenbeck processes).
        self.curv_noise += -self.curv_noise * dt / 2.0 + self.rng.normal(0.0, 0.6 * np.sqrt(dt))
        self.speed += -(self.speed - np.mean(self.speed_range)) * dt / 3.0 + self.rng.normal(0.0, 0.25 * np.sqrt(dt))
        self.speed = float(np.clip(self.speed, *self.speed_range))
        heading = np.arctan2(self.target[1] - pose[1], self.target[0] - pose[0])
        desired = heading + self._repulsion_heading(pose)
        err = float(wrap_angle(desired - pose[2]))
        omega = 1.5 * err + self.curv_noise * self.speed
        speed = self.speed * (0.5 if abs(err) > 1.0 else 1.0)
        return speed, float(np.clip(omega, -MAX_OMEGA_RAD_S, MAX_OMEGA_RAD_S))

    def _repulsion_heading(self, pose: np.ndarray) -> float:
        """Heading correction (rad) away from obstacles ahead and the world's edges."""
        push = np.zeros(2)
        for o in self.spec.obstacles:
            d = pose[:2] - np.array(o.center)
            dist = np.linalg.norm(d) - o.footprint_radius() - 0.6
            if dist < 1.5:
                push += d / (np.linalg.norm(d) + 1e-9) * (1.5 - max(dist, 0.0)) * 2.0
        size = np.array(self.spec.size_m)
        for axis in range(2):
            if pose[axis] < self.margin:
                push[axis] += (self.margin - pose[axis]) * 3.0
            if pose[axis] > size[axis] - self.margin:
                push[axis] -= (pose[axis] - size[axis] + self.margin) * 3.0
        if not push.any():
            return 0.0
        forward = np.array([np.cos(pose[2]), np.sin(pose[2])])
        combined = forward + push
        return float(wrap_angle(np.arctan2(combined[1], combined[0]) - pose[2]))


class WaypointDriver:
    """Pure pursuit through waypoints (m); stops at the last. lookahead_m: the carrot distance."""

    def __init__(self, waypoints: list[tuple[float, float]], speed_mps: float = 0.8, lookahead_m: float = 1.0,
                 goal_tolerance_m: float = 0.3):
        if len(waypoints) < 1:
            raise ValueError("the waypoint driver needs at least one waypoint")
        self.points = np.asarray(waypoints, dtype=float)
        self.speed = speed_mps
        self.lookahead = lookahead_m
        self.tolerance = goal_tolerance_m
        self.index = 0
        self.done = False

    def __call__(self, pose: np.ndarray, dt: float) -> tuple[float, float]:
        pose = np.asarray(pose, dtype=float)
        while self.index < len(self.points) - 1 and np.linalg.norm(self.points[self.index] - pose[:2]) < self.lookahead:
            self.index += 1
        target = self.points[self.index]
        dist = np.linalg.norm(target - pose[:2])
        if self.index == len(self.points) - 1 and dist < self.tolerance:
            self.done = True
            return 0.0, 0.0
        err = float(wrap_angle(np.arctan2(target[1] - pose[1], target[0] - pose[0]) - pose[2]))
        speed = self.speed * max(0.2, np.cos(err)) * min(1.0, dist / 0.5 + 0.3)
        return float(speed), float(np.clip(2.0 * err, -MAX_OMEGA_RAD_S, MAX_OMEGA_RAD_S))
