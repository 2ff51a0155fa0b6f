"""The classical planner C of chapter 5: a move_base-like global planner on an inflated costmap from the
laser, and a dynamic-window local planner that follows its plan; optionally a social layer around people.

In the robot's frame (x ahead, y left, metres), on a square grid centred on the robot:

1. ``obstacle_grid``: laser hits marked in the grid;
2. ``inflated_costs``: lethal within the robot's radius of a hit, then exp(-scaling (d - radius)) out to
   the inflation radius (costmap_2d's inflation layer, costs in [0, 1), lethal = inf);
3. ``social_costs`` (the ``classical_social`` variant): a Gaussian around each person, longer ahead of
   them in the direction they walk;
4. ``global_plan``: Dijkstra from the robot to the goal over the costs (navfn), steps weighted
   1 + cost_weight x cost, lethal cells impassable;
5. ``dwa_command``: sample (v, omega) in the dynamic window, roll each out for the horizon, keep the one
   whose rollout stays off lethal cells and ends nearest the plan's look-ahead point (dwa_local_planner);
   a look-ahead point far to the side or behind is first turned to on the spot.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class ClassicalSettings:
    half_size_m: float = 12.0  # the grid spans +-half_size around the robot
    resolution_m: float = 0.1
    robot_radius_m: float = 0.3  # inscribed radius: closer to a hit than this is a collision
    inflation_m: float = 0.55  # move_base's default inflation radius
    cost_scaling_per_m: float = 10.0  # exp(-scaling (d - radius)) decay of the inflation cost
    cost_weight: float = 5.0  # a step through cost c counts 1 + cost_weight c of its length
    social_amplitude: float = 0.9  # peak cost of the social layer (below lethal)
    social_sigma_m: float = 0.45  # its spread beside and behind a person
    social_ahead_s: float = 1.0  # ahead of a walking person it reaches speed x this further
    max_speed_mps: float = 1.0
    max_omega_rad_s: float = 1.5
    accel_mps2: float = 1.0
    accel_omega_rad_s2: float = 3.0
    horizon_s: float = 2.0  # the local planner's rollout
    rollout_dt_s: float = 0.1
    lookahead_m: float = 2.0  # the point on the global plan the local planner heads for
    clearance_weight: float = 1.0
    speed_weight: float = 0.3
    rotate_in_place_rad: float = 0.9  # the look-ahead point further round than this: turn on the spot first


# The Husky's 0.99 x 0.67 m chassis as a circle for the planner: between its inscribed (0.34) and
# circumscribed (0.6) radii, so it plans through a 1.4 m door. The simulator's robot and the service plan with it.
HUSKY_PLANNING = ClassicalSettings(robot_radius_m=0.5, inflation_m=1.0, cost_scaling_per_m=4.0)


def grid_shape(s: ClassicalSettings) -> int:
    return int(round(2 * s.half_size_m / s.resolution_m))


def to_cell(points_base: np.ndarray, s: ClassicalSettings) -> np.ndarray:
    """Base-frame points ``[N, 2]`` -> (row, col) ``[N, 2]`` int (row along y, col along x; may be off-grid)."""
    rc = np.floor((np.asarray(points_base)[:, ::-1] + s.half_size_m) / s.resolution_m)
    return rc.astype(np.int64)


def to_point(rc: np.ndarray, s: ClassicalSettings) -> np.ndarray:
    return (np.asarray(rc)[:, ::-1] + 0.5) * s.resolution_m - s.half_size_m


def obstacle_grid(points_base: np.ndarray, s: ClassicalSettings) -> np.ndarray:
    """bool ``[n, n]``: True where a laser hit lies."""
    n = grid_shape(s)
    grid = np.zeros((n, n), bool)
    rc = to_cell(np.asarray(points_base, dtype=np.float64).reshape(-1, 2), s)
    ok = (rc >= 0).all(1) & (rc < n).all(1)
    grid[rc[ok, 0], rc[ok, 1]] = True
    return grid


def inflated_costs(hits: np.ndarray, s: ClassicalSettings) -> np.ndarray:
    """float ``[n, n]``: inf within the robot's radius of a hit, exp(-scaling (d - radius)) out to the
    inflation radius, 0 beyond."""
    free = (~hits).astype(np.uint8)
    d = cv2.distanceTransform(free, cv2.DIST_L2, 5) * s.resolution_m if hits.any() else np.full(hits.shape, np.inf)
    cost = np.where(d < s.inflation_m, np.exp(-s.cost_scaling_per_m * np.maximum(d - s.robot_radius_m, 0.0)) * 0.99, 0.0)
    return np.where(d < s.robot_radius_m, np.inf, cost)


def person_costs(points: np.ndarray, people: np.ndarray, amplitude: float, sigma_m: float, ahead_s: float
                 ) -> np.ndarray:
    """float ``[P]``: the social cost at ``points [P, 2]`` of the people ``(x, y, vx, vy) [N, 4]`` (one frame, m and
    m/s): around each an asymmetric Gaussian of peak ``amplitude``, spread ``sigma_m`` beside and behind them and
    ``sigma_m + speed x ahead_s`` ahead of them in the direction they walk; the highest person's cost counts."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    out = np.zeros(len(points))
    for x, y, vx, vy in np.asarray(people, dtype=np.float64).reshape(-1, 4):
        speed = float(np.hypot(vx, vy))
        heading = np.arctan2(vy, vx) if speed > 0.05 else 0.0
        dx, dy = points[:, 0] - x, points[:, 1] - y
        along = dx * np.cos(heading) + dy * np.sin(heading)
        across = -dx * np.sin(heading) + dy * np.cos(heading)
        sigma_along = np.where(along > 0, sigma_m + speed * ahead_s, sigma_m)
        out = np.maximum(out, amplitude * np.exp(-0.5 * ((along / sigma_along) ** 2 + (across / sigma_m) ** 2)))
    return out


def social_costs(people_base: np.ndarray, s: ClassicalSettings) -> np.ndarray:
    """float ``[n, n]``: ``person_costs`` of the people ``(x, y, vx, vy)`` (base frame) at every cell's centre."""
    n = grid_shape(s)
    if len(np.asarray(people_base).reshape(-1, 4)) == 0:
        return np.zeros((n, n))
    axis = (np.arange(n) + 0.5) * s.resolution_m - s.half_size_m
    gx, gy = np.meshgrid(axis, axis)  # [row = y, col = x]
    centres = np.column_stack([gx.ravel(), gy.ravel()])
    return person_costs(centres, people_base, s.social_amplitude, s.social_sigma_m, s.social_ahead_s).reshape(n, n)


def global_plan(cost: np.ndarray, goal_base: np.ndarray, s: ClassicalSettings) -> np.ndarray:
    """Dijkstra's cheapest path ``[K, 2]`` (base frame, m) from the robot to the goal (a goal off the grid is
    brought onto its edge on the line to it); empty when every way is blocked."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra
    n = cost.shape[0]
    goal = np.asarray(goal_base, dtype=np.float64)
    limit = s.half_size_m - s.resolution_m
    if np.abs(goal).max() > limit:
        goal = goal * limit / np.abs(goal).max()
    start_rc, goal_rc = to_cell(np.zeros((1, 2)), s)[0], to_cell(goal[None], s)[0]
    c = cost.copy()
    c[start_rc[0], start_rc[1]] = 0.0  # the robot's own cell is where it stands, whatever it costs
    passable = np.isfinite(c)
    idx = np.arange(n * n).reshape(n, n)
    src, dst, w = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        r0, r1, c0, c1 = max(0, -dr), n - max(0, dr), max(0, -dc), n - max(0, dc)
        a, b = idx[r0:r1, c0:c1], idx[r0 + dr:r1 + dr, c0 + dc:c1 + dc]
        ok = passable[r0:r1, c0:c1] & passable[r0 + dr:r1 + dr, c0 + dc:c1 + dc]
        ca, cb = c[r0:r1, c0:c1][ok], c[r0 + dr:r1 + dr, c0 + dc:c1 + dc][ok]
        step = s.resolution_m * np.hypot(dr, dc) * (1 + s.cost_weight * 0.5 * (ca + cb))
        src.append(a[ok])
        dst.append(b[ok])
        w.append(step)
    src_a, dst_a, w_a = np.concatenate(src), np.concatenate(dst), np.concatenate(w)
    graph = coo_matrix((w_a, (src_a, dst_a)), shape=(n * n, n * n)).tocsr()
    start, end = int(idx[start_rc[0], start_rc[1]]), int(idx[goal_rc[0], goal_rc[1]])
    dist, pred = dijkstra(graph, directed=False, indices=start, return_predecessors=True)
    if not np.isfinite(dist[end]):
        return np.zeros((0, 2))
    cells = [end]
    while cells[-1] != start:
        cells.append(int(pred[cells[-1]]))
    rc = np.array(cells[::-1])
    return to_point(np.column_stack([rc // n, rc % n]), s)


def rollouts(v0: float, omega0: float, s: ClassicalSettings, n_v: int = 7, n_omega: int = 15
             ) -> tuple[np.ndarray, np.ndarray]:
    """The dynamic window's commands ``[K, 2]`` (v, omega) reachable in one rollout step from (v0, omega0)
    (one control period of 0.25 s, at the acceleration limits) and their rollouts ``[K, T, 2]`` (base frame)."""
    period = 0.25
    vs = np.linspace(max(0.0, v0 - s.accel_mps2 * period), min(s.max_speed_mps, v0 + s.accel_mps2 * period), n_v)
    ws = np.linspace(max(-s.max_omega_rad_s, omega0 - s.accel_omega_rad_s2 * period),
                     min(s.max_omega_rad_s, omega0 + s.accel_omega_rad_s2 * period), n_omega)
    cmd = np.array([(v, w) for v in vs for w in ws])
    t = np.arange(1, int(round(s.horizon_s / s.rollout_dt_s)) + 1) * s.rollout_dt_s
    v, w = cmd[:, :1], cmd[:, 1:]
    theta = w * t[None]
    safe_w = np.where(np.abs(w) > 1e-6, w, 1.0)
    x = np.where(np.abs(w) > 1e-6, v / safe_w * np.sin(theta), v * t[None])
    y = np.where(np.abs(w) > 1e-6, v / safe_w * (1 - np.cos(theta)), 0.0)
    return cmd, np.stack([x, y], axis=2)


def lookahead_point(plan: np.ndarray, s: ClassicalSettings) -> np.ndarray:
    """The first plan point at least lookahead_m along it from the robot (its end if shorter)."""
    seg = np.linalg.norm(np.diff(plan, axis=0), axis=1)
    along = np.concatenate([[0.0], np.cumsum(seg)])
    return plan[min(int(np.searchsorted(along, s.lookahead_m)), len(plan) - 1)]


def dwa_command(cost: np.ndarray, plan: np.ndarray, velocity: tuple[float, float], s: ClassicalSettings
                ) -> tuple[np.ndarray, np.ndarray]:
    """(v, omega) and its rollout ``[T, 2]``: among the dynamic window's rollouts that stay off lethal
    cells, the one ending nearest the plan's look-ahead point, dearer through inflated cells, a little
    cheaper for speed. (0, 0) and an empty rollout when none is safe or there is no plan."""
    if len(plan) < 2:
        return np.zeros(2), np.zeros((0, 2))
    cmd, traj = rollouts(float(velocity[0]), float(velocity[1]), s)
    n = cost.shape[0]
    rc = to_cell(traj.reshape(-1, 2), s)
    inside = (rc >= 0).all(1) & (rc < n).all(1)
    flat = np.zeros(len(rc))
    flat[inside] = cost[rc[inside, 0], rc[inside, 1]]
    c = flat.reshape(traj.shape[:2])
    target = lookahead_point(plan, s)
    bearing = float(np.arctan2(target[1], target[0]))
    if abs(bearing) > s.rotate_in_place_rad:
        turn = float(np.clip(2.0 * bearing, -s.max_omega_rad_s, s.max_omega_rad_s))
        return np.array([0.0, turn]), np.zeros((0, 2))
    score = (np.linalg.norm(traj[:, -1] - target, axis=1) + s.clearance_weight * c.max(1)
             - s.speed_weight * cmd[:, 0])
    score = np.where(np.isfinite(c).all(1), score, np.inf)
    if not np.isfinite(score).any():
        return np.zeros(2), np.zeros((0, 2))
    k = int(np.argmin(score))
    return cmd[k], traj[k]


def classical_step(scan_points_base: np.ndarray, goal_base: np.ndarray, velocity: tuple[float, float],
                   s: ClassicalSettings = ClassicalSettings(), people_base: np.ndarray | None = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One planning cycle of C: the global plan ``[K, 2]``, the command (v, omega) and its rollout; with
    ``people_base`` (x, y, vx, vy per person) the social layer is added (``classical_social``)."""
    cost = inflated_costs(obstacle_grid(scan_points_base, s), s)
    if people_base is not None:
        cost = np.maximum(cost, social_costs(people_base, s))
    plan = global_plan(cost, goal_base, s)
    command, rollout = dwa_command(cost, plan, velocity, s)
    return plan, command, rollout
