"""The social-force model of walking people (Helbing and Molnar 1995; the elliptical repulsion of Johansson,
Helbing and Shukla 2007; groups after Moussaid et al. 2010), vectorised over the crowd.

Each person i is pulled towards their goal at their preferred speed and pushed away from other people,
from walls and obstacles, and from the robot; members of a group are drawn back to their group's
centre. One force function a term, each on arrays (``[N, 2]`` positions in metres, velocities in m/s,
accelerations in m/s^2), so the crowd steps as a handful of numpy operations whatever its size.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SocialForceParams:
    relaxation_s: float = 0.5  # tau: how fast a person returns to their preferred velocity
    person_potential_m2ps2: float = 2.1  # V0 of the repulsive potential V0 exp(-b / sigma) between two people
    person_range_m: float = 0.3  # sigma
    anticipation_s: float = 2.0  # Delta t: how far ahead the relative motion shapes the ellipse b
    anisotropy: float = 0.35  # lambda: weight of what is behind a person (1 = all around alike)
    wall_strength_mps2: float = 10.0
    wall_range_m: float = 0.2
    robot_strength_mps2: float = 4.0  # people give a robot more room than each other
    robot_range_m: float = 0.5
    group_strength_mps2: float = 1.0  # cohesion towards the group's centre
    group_slack_m: float = 0.6  # a member this close to the others' centre feels no pull
    max_speed_factor: float = 1.3  # speeds are capped at this times the preferred speed
    arrive_m: float = 0.3  # within this of the goal a person stops


@dataclass
class CrowdState:
    """Positions and velocities ``[N, 2]``, goals ``[N, 2]``, preferred speeds and radii ``[N]`` (m/s, m),
    group ids ``[N]`` (-1: walks alone)."""

    position: np.ndarray
    velocity: np.ndarray
    goal: np.ndarray
    speed_mps: np.ndarray
    radius_m: np.ndarray
    group: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.position)
        for name in ("position", "velocity", "goal"):
            a = np.asarray(getattr(self, name), dtype=np.float64)
            if a.shape != (n, 2) or not np.all(np.isfinite(a)):
                raise ValueError(f"crowd {name} must be finite [{n}, 2], got shape {a.shape}")
            setattr(self, name, a)
        for name in ("speed_mps", "radius_m"):
            a = np.asarray(getattr(self, name), dtype=np.float64)
            if a.shape != (n,) or not np.all(np.isfinite(a)) or np.any(a <= 0):
                raise ValueError(f"crowd {name} must be positive [{n}], got {a!r}")
            setattr(self, name, a)
        self.group = np.asarray(self.group, dtype=np.int64).reshape(n)


def goal_force(s: CrowdState, p: SocialForceParams) -> np.ndarray:
    """(v0 e - v) / tau: towards the goal at the preferred speed; towards standing still once arrived."""
    to_goal = s.goal - s.position
    dist = np.linalg.norm(to_goal, axis=1, keepdims=True)
    desired = np.where(dist > p.arrive_m, to_goal / np.maximum(dist, 1e-9) * s.speed_mps[:, None], 0.0)
    return (desired - s.velocity) / p.relaxation_s


def _heading(s: CrowdState) -> np.ndarray:
    """Unit walking direction: the velocity, or the way to the goal for someone standing."""
    v = np.where(np.linalg.norm(s.velocity, axis=1, keepdims=True) > 1e-3, s.velocity, s.goal - s.position)
    return v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-9)


def circle_repulsion(s: CrowdState, centres: np.ndarray, radii: np.ndarray, strength: float, range_m: float,
                     anisotropy: float, skip_self: bool) -> np.ndarray:
    """A exp((r_i + r_j - d_ij) / B) n_ij, weighted by lambda + (1 - lambda)(1 + cos phi) / 2 where phi is the
    angle between i's heading and the direction to j (what is ahead matters more). ``centres [M, 2]``."""
    if len(centres) == 0 or len(s.position) == 0:
        return np.zeros_like(s.position)
    diff = s.position[:, None, :] - centres[None, :, :]  # [N, M, 2], from j to i
    dist = np.maximum(np.linalg.norm(diff, axis=2), 1e-6)
    normal = diff / dist[..., None]
    magnitude = strength * np.exp((s.radius_m[:, None] + radii[None, :] - dist) / range_m)
    cos_phi = -(normal * _heading(s)[:, None, :]).sum(2)
    magnitude = magnitude * (anisotropy + (1 - anisotropy) * (1 + cos_phi) / 2)
    if skip_self:
        np.fill_diagonal(magnitude, 0.0)
    return (magnitude[..., None] * normal).sum(1)


def person_repulsion(s: CrowdState, p: SocialForceParams) -> np.ndarray:
    """-grad V0 exp(-b / sigma) over every other person j, with the ellipse of specification II:
    2b = sqrt((|d| + |d - y|)^2 - |y|^2), d = x_i - x_j, y = (v_j - v_i) Delta t. Two people on a collision
    course see each other nearer than they are and turn aside early (a circular potential lets them meet
    head on); weighted for what is ahead as ``circle_repulsion``."""
    n = len(s.position)
    if n < 2:
        return np.zeros_like(s.position)
    d = s.position[:, None, :] - s.position[None, :, :]
    y = (s.velocity[None, :, :] - s.velocity[:, None, :]) * p.anticipation_s
    nd = np.maximum(np.linalg.norm(d, axis=2), 1e-6)
    dy = d - y
    ndy = np.maximum(np.linalg.norm(dy, axis=2), 1e-6)
    b = 0.5 * np.sqrt(np.maximum((nd + ndy) ** 2 - (y * y).sum(2), 1e-12))
    grad_b = ((nd + ndy) / (4 * b))[..., None] * (d / nd[..., None] + dy / ndy[..., None])
    magnitude = p.person_potential_m2ps2 / p.person_range_m * np.exp(-b / p.person_range_m)
    cos_phi = -((d / nd[..., None]) * _heading(s)[:, None, :]).sum(2)
    magnitude = magnitude * (p.anisotropy + (1 - p.anisotropy) * (1 + cos_phi) / 2)
    np.fill_diagonal(magnitude, 0.0)
    return (magnitude[..., None] * grad_b).sum(1)


def nearest_on_segments(points: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """The nearest point ``[N, M, 2]`` of each segment ``[M, 2, 2]`` (start, end) to each point ``[N, 2]``."""
    a, b = segments[:, 0], segments[:, 1]
    ab = b - a
    t = ((points[:, None, :] - a[None]) * ab[None]).sum(2) / np.maximum((ab * ab).sum(1), 1e-12)[None]
    return a[None] + np.clip(t, 0.0, 1.0)[..., None] * ab[None]


def wall_repulsion(s: CrowdState, segments: np.ndarray, p: SocialForceParams) -> np.ndarray:
    """A_w exp((r_i - d) / B_w) away from the nearest point of each wall or obstacle edge ``[M, 2, 2]``."""
    if len(segments) == 0 or len(s.position) == 0:
        return np.zeros_like(s.position)
    diff = s.position[:, None, :] - nearest_on_segments(s.position, segments)
    dist = np.maximum(np.linalg.norm(diff, axis=2), 1e-6)
    magnitude = p.wall_strength_mps2 * np.exp((s.radius_m[:, None] - dist) / p.wall_range_m)
    return (magnitude[..., None] * diff / dist[..., None]).sum(1)


def group_cohesion(s: CrowdState, p: SocialForceParams) -> np.ndarray:
    """Towards the centre of the rest of one's group, once farther from it than the slack."""
    force = np.zeros_like(s.position)
    for g in np.unique(s.group[s.group >= 0]):
        members = np.flatnonzero(s.group == g)
        if len(members) < 2:
            continue
        total = s.position[members].sum(0)
        others_centre = (total[None] - s.position[members]) / (len(members) - 1)
        to_centre = others_centre - s.position[members]
        dist = np.linalg.norm(to_centre, axis=1, keepdims=True)
        pull = np.clip(dist - p.group_slack_m, 0.0, None) / np.maximum(dist, 1e-9)
        force[members] = p.group_strength_mps2 * pull * to_centre
    return force


def social_force_step(s: CrowdState, dt_s: float, p: SocialForceParams = SocialForceParams(),
                      segments: np.ndarray | None = None, robot_xy: np.ndarray | None = None,
                      robot_radius_m: float = 0.35, moving: np.ndarray | None = None) -> CrowdState:
    """One explicit Euler step of ``dt_s`` seconds. ``segments [M, 2, 2]``: walls and obstacle edges;
    ``robot_xy``: the robot's centre (people avoid it); ``moving [N]``: who the model moves (the others, e.g.
    people replayed from a recording, push but are not pushed). Speeds are capped at max_speed_factor x v0."""
    force = goal_force(s, p) + person_repulsion(s, p) + group_cohesion(s, p)
    if segments is not None:
        force += wall_repulsion(s, np.asarray(segments, dtype=np.float64).reshape(-1, 2, 2), p)
    if robot_xy is not None:
        force += circle_repulsion(s, np.asarray(robot_xy, dtype=np.float64).reshape(1, 2), np.array([robot_radius_m]),
                                  p.robot_strength_mps2, p.robot_range_m, p.anisotropy, False)
    velocity = s.velocity + dt_s * force
    speed = np.linalg.norm(velocity, axis=1, keepdims=True)
    cap = (p.max_speed_factor * s.speed_mps)[:, None]
    velocity = np.where(speed > cap, velocity * cap / np.maximum(speed, 1e-9), velocity)
    mask = np.ones(len(s.position), bool) if moving is None else np.asarray(moving, bool)
    velocity = np.where(mask[:, None], velocity, s.velocity)
    position = np.where(mask[:, None], s.position + dt_s * velocity, s.position)
    return CrowdState(position, velocity, s.goal, s.speed_mps, s.radius_m, s.group)


def box_segments(center: tuple[float, float], size_xy: tuple[float, float], yaw_rad: float) -> np.ndarray:
    """A box footprint's four edges ``[4, 2, 2]`` (m)."""
    hx, hy = size_xy[0] / 2, size_xy[1] / 2
    corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    corners = corners @ np.array([[c, s], [-s, c]]) + np.asarray(center)
    return np.stack([corners, np.roll(corners, -1, axis=0)], axis=1)
