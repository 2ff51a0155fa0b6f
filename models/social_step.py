"""One planning cycle of a learned social planner on a live robot (dissertation chapter 5): what the simulator's
loop and the service's ``/v1/social-plan`` both run, apart from how the planners were trained
(``models.social_training``).

- ``ScanHistory``: a robot's recent scans and poses, for the rasters of HISTORY_S before now.
- ``person_clearance``: the cells a robot must not enter near tracked people: round where each is and where it
  walks to within a second, each disc shrunk to leave the robot's own cell outside it.
- ``hybrid_step``: C's plan on the scan, the gate's probability, L's path where it says so, vetted by
  ``path_is_safe``; where C's branch is followed among tracked people, C plans with their social layer; the
  costmap the local controller follows keeps the clearance whichever branch planned.

Arrays in, arrays out: nothing here reads files or knows of HTTP.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .classical import ClassicalSettings, global_plan, grid_shape, inflated_costs, obstacle_grid, social_costs
from .costmap import to_base
from .social import HISTORY_S
from .social_bc import SocialPlanners, choose_plan, path_is_safe
from .social_features import point_rasters, state_vector

# How near a tracked person the robot following a learned planner may come (centre to centre): the Husky's
# circumscribed radius (0.6 m) and a body (0.25 m) and 5 cm. C's 0.5 m planning radius lets a chassis corner
# brush someone standing still beside its way (a replayed walker at 0.73 m).
PERSON_CLEARANCE_M = 0.9
# Where a person will be, as well as where they are (s ahead, constant velocity): a disc round the present
# position alone let the local controller, heading for L's look-ahead point, cut into a walker's way.
PERSON_CLEARANCE_AHEAD_S = (0.0, 0.5, 1.0)


class ScanHistory:
    """The scans a learned planner looks back on: each plan's hits (base frame) and odometry pose, and the
    ones HISTORY_S before now (the earliest kept where the run is younger)."""

    def __init__(self, keep_s: float = max(HISTORY_S) + 0.5):
        self.keep_s = keep_s
        self.frames: list[tuple[float, np.ndarray, tuple[float, float, float]]] = []

    def add(self, t_s: float, points: np.ndarray, pose: tuple[float, float, float]) -> None:
        self.frames.append((t_s, points, pose))
        while self.frames and self.frames[0][0] < t_s - self.keep_s:
            self.frames.pop(0)

    def before(self, t_s: float, pose: tuple[float, float, float]) -> tuple[list[np.ndarray], np.ndarray]:
        times = np.array([f[0] for f in self.frames])
        points, poses = [], []
        for back in HISTORY_S:
            _, pts, past = self.frames[int(np.argmin(np.abs(times - max(t_s - back, times[0]))))]
            points.append(pts)
            poses.append([*to_base(np.array([past[:2]]), pose)[0], past[2] - pose[2]])
        return points, np.array(poses)


def person_clearance(people_base: np.ndarray, s: ClassicalSettings, radius_m: float = PERSON_CLEARANCE_M,
                     ahead_s: tuple[float, ...] = PERSON_CLEARANCE_AHEAD_S) -> np.ndarray:
    """bool ``[n, n]``: the grid's cells within ``radius_m`` of where a person (x, y, vx, vy, base frame) is or
    walks to at each of ``ahead_s`` (s). A disc never covers the robot's own cell (its radius is cut to the
    robot's distance less a cell): a robot planning from inside a lethal disc would find no way out of it."""
    n = grid_shape(s)
    axis = (np.arange(n) + 0.5) * s.resolution_m - s.half_size_m
    gx, gy = np.meshgrid(axis, axis)  # [row = y, col = x]
    out = np.zeros((n, n), bool)
    people = np.asarray(people_base, dtype=np.float64).reshape(-1, 4)
    for t in ahead_s:
        for x, y in people[:, :2] + people[:, 2:] * t:
            r = min(radius_m, float(np.hypot(x, y)) - s.resolution_m)
            if r > 0:
                out |= (gx - x) ** 2 + (gy - y) ** 2 < r ** 2
    return out


@dataclass(frozen=True)
class HybridStep:
    """One planning cycle's answer: the path followed (``[K, 2]`` base frame, m), which branch planned it
    (``classical`` or ``learned``), the gate's probability that C is compliant, C's own plan, and whether L's
    path was vetoed as unsafe (then C's is followed)."""
    plan: np.ndarray
    branch: str
    p_compliant: float
    classical_plan: np.ndarray
    vetoed: bool
    cost: np.ndarray  # C's costmap (inflated laser hits, and the tracked people's social layer) the local controller runs on


def hybrid_step(planners: SocialPlanners, points_base: np.ndarray, history_points: list[np.ndarray],
                history_pose: np.ndarray, velocity: tuple[float, float], goal_base: np.ndarray,
                settings: ClassicalSettings, people_base: np.ndarray | None = None,
                method: str = "hybrid", person_clearance_m: float = PERSON_CLEARANCE_M) -> HybridStep:
    """The hybrid's plan for one robot now: ``points_base`` the laser's hits (m, base frame), ``history_points``
    / ``history_pose`` those of HISTORY_S before (``models.social_features.point_rasters``), the robot's (v,
    omega), the goal (base frame) and the tracked people (x, y, vx, vy; for the safety veto). The costmap the
    robot then follows has the people's social layer and, lethal, ``person_clearance`` with
    ``person_clearance_m``. ``method``: another learned planner (``bc``, ``bc_dn``, ``medirl``) in L's place with
    the same backbone and veto."""
    missing = planners.needed_for(method)
    if missing:
        raise ValueError(f"{method} needs the trained {', '.join(missing)}")
    cost = inflated_costs(obstacle_grid(points_base, settings), settings)
    c_plan = global_plan(cost, np.asarray(goal_base, dtype=np.float64), settings)
    rasters = point_rasters(points_base, history_points, history_pose)
    plan, used_c, p = choose_plan(method, planners, rasters, state_vector(np.asarray(velocity), goal_base, c_plan),
                                  goal_base, c_plan)
    people = np.zeros((0, 4)) if people_base is None else np.asarray(people_base, dtype=np.float64).reshape(-1, 4)
    vetoed = not used_c and len(c_plan) >= 2 and not path_is_safe(plan, cost, people, settings)
    if len(people):  # C among tracked people is the backbone with their social layer (C's plan without it is the
        cost = np.maximum(cost, social_costs(people, settings))  # gate's input: what the gate learnt to judge)
        cost[person_clearance(people, settings, person_clearance_m)] = np.inf
    if vetoed or used_c:
        followed = global_plan(cost, np.asarray(goal_base, dtype=np.float64), settings) if len(people) else c_plan
        plan, used_c = (followed if len(followed) >= 2 else c_plan), True
    return HybridStep(plan, "classical" if used_c else "learned", p, c_plan, vetoed, cost)
