"""The preference-aligned sampling planner (chapter 4): constant-curvature arcs scored by geometry and terrain.

Steps, each a function below:
1. ``sample_arcs``: K arcs of curvature in [-k_max, k_max], N + 1 points each, in the base frame.
2. ``arc_clearance``: distance from each arc point to the laser's obstacle points; an arc is cut where
   the robot would touch one (or, if it already does, where it would come nearer still), and discarded
   when what is left is shorter than the minimum horizon.
3. ``terrain_term``: J_terrain = discounted mean of the terrain cost C along the arc (gamma^i weights);
   the points past where an obstacle cuts the arc count at ``blocked_cost``.
4. ``geometric_term``: J_geom from progress towards the goal and clearance to obstacles. Progress is
   measured by the straight-line distance to the goal, or, where the caller has a map of the terrain
   seen so far, by a terrain-weighted cost-to-go (``cost_to_go``, Dijkstra from the goal), so that
   among arcs of equal terrain cost the robot takes the side of an unwanted area that is cheaper to
   go round instead of following its edge away from the goal. ``clearance_penalty`` makes the cells near
   laser hits dearer in that cost-to-go, so a way round squeezed between a wall and unwanted terrain
   counts for more than an open one.
5. ``choose_arc``: J = alpha J_geom + (1 - alpha) J_terrain, plus a small commitment cost for turning away
   from the last chosen curvature (two ways round an area that score alike would otherwise alternate plan by
   plan, and the robot would drive straight at the area between them); lowest wins.
6. ``time_optimal_command``: the 1-D time-optimal speed along the chosen arc (accelerate, cruise,
   brake to stop at the goal) and omega = v * curvature; close to a goal that lies far off the heading
   the robot turns in place instead (no arc is tight enough, and it would orbit the goal).
7. Among people (a tracker's positions and velocities): ``with_people`` adds their social cost to the
   terrain's, and ``choose_arc`` stands for them where they box it in (``waits_for_people``) or where it
   would turn away with one near; ``GiveWay`` bounds how long it stands at a time.
Units: metres, seconds, radians; costs in [0, 1].
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from .classical import person_costs

PERSON_POINTS_M = 0.6  # laser points this near a tracked person's centre are that person (bodies up to 0.35 m)


@dataclass(frozen=True)
class PlannerSettings:
    n_arcs: int = 31
    max_curvature_per_m: float = 0.6
    horizon_m: float = 5.0  # arc length
    min_horizon_m: float = 2.5  # arcs blocked sooner are discarded (unless all are)
    n_points: int = 11  # N + 1 points along an arc, 0.5 m apart
    gamma: float = 0.8
    alpha: float = 0.07  # weight of J_geom; 1 = geometric-only
    robot_radius_m: float = 0.6
    clearance_soft_m: float = 1.2  # clearance below this is penalised
    progress_weight: float = 1.0
    clearance_weight: float = 0.3
    unknown_cost: float = 0.5  # terrain cost assumed where nothing was seen
    footprint_half_width_m: float = 0.6  # terrain is sampled under the wheels and a margin past them, not only the centre
    max_speed_mps: float = 0.9
    max_accel_mps2: float = 0.6
    max_omega_rad_s: float = 1.2
    final_approach_m: float = 2.0  # this close, a goal more than turn_in_place_rad off the heading is turned to
    turn_in_place_rad: float = 1.0  # in place: the arcs' radius cannot reach it, and the robot would orbit
    cost_to_go_weight: float = 4.0  # a step over the costliest terrain counts as 1 + this many metres per metre
    commitment_weight: float = 0.1  # cost of turning away from the last chosen curvature, per full curvature range
    cost_to_go_clearance: float = 1.0  # in the cost-to-go, a cell within robot radius of a laser hit costs this much more
    blocked_cost: float = 0.5  # terrain cost of an arc's points past where an obstacle cuts it
    escape_tolerance_m: float = 0.05  # pressed nearer than the radius, arcs may come this much nearer (laser jitter)
    stall_mark_radius_m: float = 0.4  # arcs are cut this near a stall mark (a spot where the wheels spun; not a wall)
    rotations: int = 7  # headings (besides the current one) a turn in place may face, evenly round the circle
    rotation_cost_per_rad: float = 0.1  # what turning in place adds to J, per radian turned
    rotate_above: float = 0.6  # a turn in place is considered only when the best arc's J is above this
    # Among people (``with_people``): a social cost added to the terrain's (the classical planner's layer). Its
    # peak is below a two-rank world's step from the preferred terrain (cost 0) to the other (1): beside a person
    # the robot keeps to the preferred terrain, giving what room it has there.
    people_cost: float = 0.6
    people_sigma_m: float = 0.45  # the cost's spread beside and behind a person
    people_ahead_s: float = 1.0  # ahead of a walking person it reaches their speed x this further
    give_way_m: float = 3.0  # a person this near: the robot stands where it would otherwise turn in place

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class Plan:
    curvatures: np.ndarray  # [K] 1/m
    lengths: np.ndarray  # [K] free length (m)
    points: np.ndarray  # [K, N+1, 2] base frame
    terrain: np.ndarray  # [K] J_terrain
    goal: np.ndarray  # [K] progress term
    clearance: np.ndarray  # [K] clearance term (min distance, m)
    total: np.ndarray  # [K] J (inf for discarded arcs)
    chosen: int
    v: float
    omega: float

    def as_json(self) -> dict:
        return {"arcs": [{"curvature": float(k), "length": float(ln), "terrain_cost": float(t), "goal_cost": float(g),
                          "clearance_m": float(c), "total": float(j) if np.isfinite(j) else None}
                         for k, ln, t, g, c, j in zip(self.curvatures, self.lengths, self.terrain, self.goal,
                                                      self.clearance, self.total)],
                "chosen": int(self.chosen), "command": {"v": self.v, "omega": self.omega}}


@dataclass
class GiveWay:
    """How long a robot has stood for people. It may stand for them (``choose_arc``'s ``people_xy``) for up to
    ``limit_s`` at a time; past that it plans as if they were the world (a turn in place is allowed again)
    until it drives on: someone standing in its way is not waited for for ever."""
    limit_s: float = 4.0
    since_s: float = float("inf")  # when the current stand began (inf: driving)

    def may_wait(self, now_s: float) -> bool:
        return now_s - self.since_s < self.limit_s

    def planned(self, v: float, omega: float, now_s: float) -> bool:
        """Note the command planned at ``now_s``; True where it stands (v = omega = 0)."""
        standing = v == 0.0 and omega == 0.0
        if standing:
            self.since_s = min(self.since_s, now_s)
        elif v > 0:
            self.since_s = float("inf")
        return standing


def sample_arcs(s: PlannerSettings) -> tuple[np.ndarray, np.ndarray]:
    """Curvatures ``[K]`` and points ``[K, N+1, 2]`` of arcs from the origin heading +x, s from 0 to the horizon."""
    k = np.linspace(-s.max_curvature_per_m, s.max_curvature_per_m, s.n_arcs)
    arc_s = np.linspace(0.0, s.horizon_m, s.n_points)
    ks, ss = k[:, None], arc_s[None, :]
    small = np.abs(ks) < 1e-9
    safe_k = np.where(small, 1.0, ks)
    x = np.where(small, ss, np.sin(safe_k * ss) / safe_k)
    y = np.where(small, 0.0, (1 - np.cos(safe_k * ss)) / safe_k)
    return k, np.stack([x, y], axis=-1)


def nearest_distances(points: np.ndarray, obstacles: np.ndarray) -> np.ndarray:
    """Distance (m) from each of ``points [P, 2]`` to the nearest of ``obstacles [M, 2]`` (M >= 1): a k-d tree,
    about 10 times faster than all P x M distances for a laser scan's few hundred points."""
    from scipy.spatial import cKDTree
    return cKDTree(obstacles).query(points, k=1)[0]


def arc_clearance(points: np.ndarray, obstacles: np.ndarray, s: PlannerSettings, radius_m: float | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per arc: free length (m), min clearance (m) over the free part, and the per-point distances.
    radius_m: how near an arc may come to the obstacles (m); None: the robot's radius."""
    k, n = points.shape[:2]
    if len(obstacles) == 0:
        return np.full(k, s.horizon_m), np.full(k, np.inf), np.full((k, n), np.inf)
    d = nearest_distances(points.reshape(-1, 2), obstacles).reshape(k, n)  # [K, N+1]
    # Already nearer than the radius (a slip on rough ground pushed the robot against a wall): an arc is cut
    # only where it comes nearer still. Else every arc is cut at its start, the robot is "boxed in", and
    # turning in place is what a body flush against a wall cannot do: it would stay there for good.
    limit = min(s.robot_radius_m if radius_m is None else radius_m, float(d[0, 0]) - s.escape_tolerance_m)
    blocked = d < limit
    first = np.where(blocked.any(1), blocked.argmax(1), n)
    step = s.horizon_m / (n - 1)
    free = np.clip((first - 1) * step, 0.0, s.horizon_m)
    mask = np.arange(n)[None, :] < first[:, None]
    clearance = np.where(mask, d, np.inf).min(1)
    return free, clearance, d


def terrain_term(costs: np.ndarray, s: PlannerSettings) -> np.ndarray:
    """Discounted mean of per-point costs ``[K, N+1]`` (NaN = unseen, taken as ``unknown_cost``)."""
    c = np.where(np.isfinite(costs), costs, s.unknown_cost)
    w = s.gamma ** np.arange(costs.shape[1])[None, :] * np.ones_like(c)
    return (w * c).sum(1) / np.maximum(w.sum(1), 1e-9)


def cost_to_go(cost: np.ndarray, goal_rc: tuple[int, int], resolution_m: float, unknown_cost: float,
               terrain_weight: float, penalty: np.ndarray | None = None) -> np.ndarray:
    """Distance (m) from every cell of a cost grid to the goal cell, each step weighted by
    1 + terrain_weight * (mean cost of the two cells); NaN (unseen) cells cost ``unknown_cost``. 8-connected."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra
    rows, cols = cost.shape
    c = np.where(np.isfinite(cost), cost, unknown_cost).astype(np.float64)
    if penalty is not None:  # e.g. ``clearance_penalty``
        c = c + penalty
    idx = np.arange(rows * cols).reshape(rows, cols)
    src, dst, w = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        r0, r1 = max(0, -dr), rows - max(0, dr)
        c0, c1 = max(0, -dc), cols - max(0, dc)
        a, b = idx[r0:r1, c0:c1], idx[r0 + dr:r1 + dr, c0 + dc:c1 + dc]
        step = resolution_m * np.hypot(dr, dc) * (1 + terrain_weight * 0.5 * (c[r0:r1, c0:c1] + c[r0 + dr:r1 + dr, c0 + dc:c1 + dc]))
        src += [a.ravel(), b.ravel()]
        dst += [b.ravel(), a.ravel()]
        w += [step.ravel(), step.ravel()]
    graph = coo_matrix((np.concatenate(w), (np.concatenate(src), np.concatenate(dst))), shape=(rows * cols,) * 2).tocsr()
    gr, gc = int(np.clip(goal_rc[0], 0, rows - 1)), int(np.clip(goal_rc[1], 0, cols - 1))
    return dijkstra(graph, indices=int(idx[gr, gc])).reshape(rows, cols)


def clearance_penalty(hits: np.ndarray, resolution_m: float, s: PlannerSettings) -> np.ndarray:
    """Per cell of a grid of laser hits (True where the laser met something), the cost-to-go's extra cost
    for driving there: ``cost_to_go_clearance`` within the robot's radius of a hit, falling to 0 at the soft
    clearance. So that of two ways round, the one between a wall and an unwanted area, where one slip
    leaves the preferred terrain, counts as dearer than an open one."""
    from scipy.ndimage import distance_transform_edt
    if s.cost_to_go_clearance <= 0 or not hits.any():
        return np.zeros(hits.shape)
    d = distance_transform_edt(~hits) * resolution_m
    span = max(s.clearance_soft_m - s.robot_radius_m, 1e-6)
    return s.cost_to_go_clearance * np.clip(1 - (d - s.robot_radius_m) / span, 0, 1)


def geometric_term(points: np.ndarray, free_m: np.ndarray, clearance_m: np.ndarray, goal_xy: np.ndarray,
                   s: PlannerSettings, distance_at: Callable[[np.ndarray], np.ndarray] | None = None
                   ) -> tuple[np.ndarray, np.ndarray]:
    """J_geom in [0, 1] and the progress part: where the arc's free end leaves the robot relative to the goal.

    distance_at: distance to the goal (m) of base-frame points (a cost-to-go); None: the straight line."""
    n = points.shape[1]
    step = s.horizon_m / (n - 1)
    end_idx = np.clip(np.round(free_m / step).astype(int), 0, n - 1)
    ends = points[np.arange(len(points)), end_idx]
    if distance_at is None:
        d0 = float(np.linalg.norm(goal_xy))
        d_end = np.linalg.norm(ends - goal_xy, axis=1)
    else:
        d = distance_at(np.vstack([np.zeros((1, 2)), ends]))
        d0, d_end = float(d[0]), d[1:]
        d_end = np.where(np.isfinite(d_end), d_end, d0 + s.horizon_m)
    reach = min(s.horizon_m, d0)
    progress = np.clip((d_end - (d0 - reach)) / (2 * s.horizon_m), 0.0, 1.0)
    span = max(s.clearance_soft_m - s.robot_radius_m, 1e-6)
    clear = np.clip(1.0 - (clearance_m - s.robot_radius_m) / span, 0.0, 1.0)
    total = (s.progress_weight * progress + s.clearance_weight * clear) / (s.progress_weight + s.clearance_weight)
    return total, progress


def footprint_costs(points: np.ndarray, curvatures: np.ndarray, cost_at: Callable[[np.ndarray], np.ndarray],
                    half_width_m: float) -> np.ndarray:
    """Per arc point, the worst cost under the robot's centre and its two sides (NaN only where all are unseen)."""
    seg = np.diff(points, axis=1)
    heading = np.arctan2(seg[..., 1], seg[..., 0])
    heading = np.concatenate([heading[:, :1], heading], axis=1)  # [K, N+1]
    normal = np.stack([-np.sin(heading), np.cos(heading)], axis=-1)
    samples = [points, points + half_width_m * normal, points - half_width_m * normal]
    costs = np.stack([cost_at(p.reshape(-1, 2)).reshape(points.shape[:2]) for p in samples])
    all_nan = np.all(~np.isfinite(costs), axis=0)
    worst = np.max(np.where(np.isfinite(costs), costs, -np.inf), axis=0)
    return np.where(all_nan, np.nan, worst)


def with_people(cost_at: Callable[[np.ndarray], np.ndarray] | None, people: np.ndarray, s: PlannerSettings
                ) -> Callable[[np.ndarray], np.ndarray]:
    """Step 3 among people: the terrain cost (``cost_at``, None: none known) plus the social cost of the people
    ``(x, y, vx, vy) [N, 4]`` (base frame) at base-frame points. Unseen ground keeps NaN unless a person's cost
    reaches it, where it counts at ``unknown_cost`` plus theirs."""
    def at(points: np.ndarray) -> np.ndarray:
        terrain = cost_at(points) if cost_at is not None else np.full(len(points), np.nan)
        social = person_costs(points, people, s.people_cost, s.people_sigma_m, s.people_ahead_s)
        return np.where(np.isnan(terrain) & (social > 0.01), s.unknown_cost, terrain) + social
    return at


def waits_for_people(pts: np.ndarray, goal_xy: np.ndarray, obstacles_xy: np.ndarray, people_xy: np.ndarray,
                     s: PlannerSettings, person_radius_m: float) -> bool:
    """Boxed in (no arc long enough): True where the laser points within ``person_radius_m`` of a person's
    centre ``people_xy [N, 2]`` are what blocks, so an arc would be free without them: the robot gives way,
    standing, until they pass, instead of turning away."""
    if len(people_xy) == 0:
        return False
    near = np.min(np.linalg.norm(obstacles_xy[:, None] - people_xy[None], axis=-1), axis=1) < person_radius_m \
        if len(obstacles_xy) else np.zeros(0, bool)
    free, _, _ = arc_clearance(pts, obstacles_xy[~near], s)
    return bool(long_enough(free, goal_xy, s).any())


def time_optimal_command(curvature: float, distance_to_goal_m: float, s: PlannerSettings) -> tuple[float, float]:
    """Speed (m/s) that can still stop at the goal with max deceleration, capped by max speed and turn rate."""
    v = min(s.max_speed_mps, np.sqrt(2.0 * s.max_accel_mps2 * max(distance_to_goal_m, 0.0)))
    if abs(curvature) > 1e-9:
        v = min(v, s.max_omega_rad_s / abs(curvature))
    return float(v), float(v * curvature)


def choose_arc(goal_xy: np.ndarray, obstacles_xy: np.ndarray, cost_at: Callable[[np.ndarray], np.ndarray] | None,
               s: PlannerSettings = PlannerSettings(),
               distance_at: Callable[[np.ndarray], np.ndarray] | None = None,
               previous_curvature: float | None = None, previous_turn: float | None = None,
               marks_xy: np.ndarray | None = None, people_xy: np.ndarray | None = None) -> Plan:
    """Plan one step. goal_xy: goal in the base frame (m); obstacles_xy: laser points ``[M, 2]`` in the base frame;
    cost_at: terrain cost of base-frame points ``[P, 2]`` (NaN unseen), None for geometric-only;
    distance_at: cost-to-go (m) of base-frame points for the progress term, None for the straight line;
    previous_turn: the last plan's turn in place (rad/s, + left), None if it drove: boxed in, it keeps its side;
    marks_xy: stall marks ``[S, 2]`` in the base frame, where the robot's wheels spun (``score_arcs``);
    people_xy: tracked people's centres ``[N, 2]`` in the base frame (their cost is in ``cost_at``, ``with_people``):
    boxed in by them (``waits_for_people``), or about to turn in place with one within ``give_way_m``, the robot
    stands and waits."""
    goal_xy = np.asarray(goal_xy, dtype=float)
    obstacles_xy = np.asarray(obstacles_xy, dtype=float).reshape(-1, 2)
    k, pts = sample_arcs(s)
    free, clearance, j_geom, progress, j_terrain, total = score_arcs(pts, k, goal_xy, obstacles_xy, cost_at, s,
                                                                    distance_at, marks_xy)
    if previous_curvature is not None and s.commitment_weight > 0:
        total = total + s.commitment_weight * np.abs(k - previous_curvature) / (2 * s.max_curvature_per_m)
    distance, bearing = float(np.linalg.norm(goal_xy)), float(np.arctan2(goal_xy[1], goal_xy[0]))
    if distance < s.final_approach_m and abs(bearing) > s.turn_in_place_rad:
        best = int(np.argmin(np.abs(k - np.sign(bearing) * s.max_curvature_per_m)))
        return Plan(k, free, pts, j_terrain, progress, clearance, total, best, 0.0,
                    float(np.sign(bearing)) * 0.6 * s.max_omega_rad_s)
    ok = long_enough(free, goal_xy, s)
    total = np.where(ok, total, np.inf)
    if not ok.any() and people_xy is not None and waits_for_people(pts, goal_xy, obstacles_xy,
                                                                   np.asarray(people_xy).reshape(-1, 2), s,
                                                                   PERSON_POINTS_M):
        return Plan(k, free, pts, j_terrain, progress, clearance, total, int(np.argmin(np.abs(k))), 0.0, 0.0)
    if not ok.any():  # boxed in: turn in place towards the goal's side. (Towards the most open arc, as
        # before, dithered left-right-left facing a wall with the goal behind: which arc is most open flips.)
        # Already turning, the same side until an arc opens: boxed in by stall marks with the goal ahead, the
        # goal's side flips as the heading crosses its bearing.
        side = float(np.sign(previous_turn)) if previous_turn else float(np.sign(bearing) or 1.0)
        best = int(np.argmin(np.abs(k - side * s.max_curvature_per_m)))
        return Plan(k, free, pts, j_terrain, progress, clearance, total, best, 0.0, side * s.max_omega_rad_s * 0.5)
    best = int(np.argmin(total))
    turn = best_rotation(pts, k, goal_xy, obstacles_xy, cost_at, s, distance_at, float(total[best]), marks_xy)
    if turn is not None and people_xy is not None and len(people_xy) \
            and np.min(np.linalg.norm(np.asarray(people_xy).reshape(-1, 2), axis=1)) < s.give_way_m:
        # Turning away because the people near make every way ahead dear: stand for them instead (turned
        # away, the robot drove off from its goal over cheap ground and the progress term never turned it back).
        return Plan(k, free, pts, j_terrain, progress, clearance, total, best, 0.0, 0.0)
    if turn is not None:
        return Plan(k, free, pts, j_terrain, progress, clearance, total, best, 0.0,
                    float(np.sign(turn)) * 0.6 * s.max_omega_rad_s)
    v, w = time_optimal_command(float(k[best]), float(np.linalg.norm(goal_xy)), s)
    return Plan(k, free, pts, j_terrain, progress, clearance, total, best, v, w)


def score_arcs(pts: np.ndarray, k: np.ndarray, goal_xy: np.ndarray, obstacles_xy: np.ndarray,
               cost_at: Callable[[np.ndarray], np.ndarray] | None, s: PlannerSettings,
               distance_at: Callable[[np.ndarray], np.ndarray] | None, marks_xy: np.ndarray | None = None):
    """Free length, clearance, J_geom, progress, J_terrain and J of arcs ``pts [K, N+1, 2]`` in the base frame.
    marks_xy: stall marks ``[S, 2]`` (base frame): they cut arcs at ``stall_mark_radius_m``, as laser points do
    at the robot's radius, and do not count in the clearance."""
    free, clearance, _ = arc_clearance(pts, obstacles_xy, s)
    if marks_xy is not None and len(marks_xy):
        free = np.minimum(free, arc_clearance(pts, marks_xy, s, s.stall_mark_radius_m)[0])
    j_geom, progress = geometric_term(pts, free, clearance, goal_xy, s, distance_at)
    if cost_at is None or s.alpha >= 1.0:
        return free, clearance, j_geom, progress, np.zeros(len(k)), j_geom.copy()
    step = s.horizon_m / (s.n_points - 1)
    free_points = (np.arange(s.n_points)[None, :] * step <= free[:, None] + 1e-9).astype(float)
    costs = footprint_costs(pts, k, cost_at, s.footprint_half_width_m)
    # Past where an obstacle cuts it the arc cannot be driven: those points count at ``blocked_cost``, or an
    # arc cut short over good ground (a tight turn into the fence) would look as cheap as a whole one.
    j_terrain = terrain_term(np.where(free_points > 0, costs, s.blocked_cost), s)
    return free, clearance, j_geom, progress, j_terrain, s.alpha * j_geom + (1 - s.alpha) * j_terrain


def long_enough(free_m: np.ndarray, goal_xy: np.ndarray, s: PlannerSettings) -> np.ndarray:
    """Arcs whose free length reaches the minimum horizon (or the goal, if nearer): the ones that may be chosen."""
    return free_m >= min(s.min_horizon_m, float(np.linalg.norm(goal_xy))) - 1e-9


def best_rotation(pts: np.ndarray, k: np.ndarray, goal_xy: np.ndarray, obstacles_xy: np.ndarray,
                  cost_at: Callable[[np.ndarray], np.ndarray] | None, s: PlannerSettings,
                  distance_at: Callable[[np.ndarray], np.ndarray] | None, forward_total: float,
                  marks_xy: np.ndarray | None = None) -> float | None:
    """The turn in place (rad, + left) whose arcs ``pts`` (``sample_arcs``) from the new heading, plus
    ``rotation_cost_per_rad`` per radian, beat the best arc from this one; None if none does. A robot cornered
    between a fence and unwanted ground has no arc but through that ground (the tightest turns hit the fence),
    where a skid-steer can turn on the spot."""
    if s.rotations <= 0 or cost_at is None or s.alpha >= 1.0 or forward_total <= s.rotate_above:
        return None
    best, best_j = None, forward_total
    for turn in 2 * np.pi * np.arange(1, s.rotations + 1) / (s.rotations + 1):
        turn = float(np.arctan2(np.sin(turn), np.cos(turn)))  # -pi .. pi: the shorter way round
        c, si = np.cos(turn), np.sin(turn)
        rotated = pts @ np.array([[c, si], [-si, c]])
        free, *_, total = score_arcs(rotated, k, goal_xy, obstacles_xy, cost_at, s, distance_at, marks_xy)
        total = np.where(long_enough(free, goal_xy, s), total, np.inf)
        j = float(total.min()) + s.rotation_cost_per_rad * abs(turn)
        if j < best_j:
            best, best_j = turn, j
    return best


def scan_to_points(ranges: np.ndarray, angles: np.ndarray, max_range_m: float = 8.0) -> np.ndarray:
    """Laser ranges to base-frame obstacle points ``[M, 2]`` (finite ranges within max_range only)."""
    ok = np.isfinite(ranges) & (ranges < max_range_m)
    return np.column_stack([ranges[ok] * np.cos(angles[ok]), ranges[ok] * np.sin(angles[ok])])
