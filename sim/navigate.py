"""Closed-loop driving: the simulated robot goes from a start to a goal with the planner in the loop.

At ``plan_hz`` of sim time the robot takes what a real one has (a camera frame, a laser scan, its
odometry), computes the costmap of the frame in one batch, remembers it in a world-frame grid, plans
over arcs and holds the command until the next plan. The goal is a point in the world, turned into
the base frame through odometry. The base's yaw-rate loop (``sim.base_control``) makes the robot drive
the arcs it planned. It stops within the goal radius or on the timeout.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from alignav.models.costmap import CostmapProjector, CostmapSpec, CostMemory, terrain_cost_grid, to_base
from alignav.models.planner import PlannerSettings, choose_arc, clearance_penalty, cost_to_go, scan_to_points

from .base_control import BaseController
from .robot import HuskyRobot, laser_angles
from .scene import Scene

PatchCost = Callable[[np.ndarray], np.ndarray]  # uint8 patches [M, 64, 64, 3] -> costs [M] in [0, 1]


@dataclass
class NavigationResult:
    path: np.ndarray  # [T, 3] true poses (x, y, yaw) sampled at 20 Hz of sim time
    terrains: list[str]  # terrain under the robot at each path sample (evaluation only)
    reached: bool
    sim_seconds: float
    wall_seconds: float
    plan_ms: list[float] = field(default_factory=list)


def _cost_to_go_field(memory: CostMemory, goal: np.ndarray, pose: tuple, settings: PlannerSettings,
                      margin_cells: int = 12) -> np.ndarray:
    """Cost-to-go over the part of the memory that matters (what was seen, the robot and the goal, plus a
    margin); elsewhere infinite. Keeps Dijkstra to a few thousand cells instead of the whole 80 m grid."""
    rows, cols = np.nonzero(np.isfinite(memory.grid))
    gr, gc = memory.cell_of(goal)
    rr, rc = memory.cell_of(pose[:2])
    r0 = max(0, min(rows.min(initial=gr), gr, rr) - margin_cells)
    r1 = min(memory.grid.shape[0], max(rows.max(initial=gr), gr, rr) + margin_cells + 1)
    c0 = max(0, min(cols.min(initial=gc), gc, rc) - margin_cells)
    c1 = min(memory.grid.shape[1], max(cols.max(initial=gc), gc, rc) + margin_cells + 1)
    field = np.full(memory.grid.shape, np.inf)
    penalty = clearance_penalty(memory.hits[r0:r1, c0:c1], memory.res, settings)
    field[r0:r1, c0:c1] = cost_to_go(memory.grid[r0:r1, c0:c1], (gr - r0, gc - c0), memory.res,
                                     settings.unknown_cost, settings.cost_to_go_weight, penalty)
    return field


def navigate(scene: Scene, robot: HuskyRobot, goal_xy: tuple[float, float], goal_radius_m: float,
             patch_cost: PatchCost | None, settings: PlannerSettings = PlannerSettings(), plan_hz: float = 5.0,
             timeout_s: float = 60.0, spec: CostmapSpec = CostmapSpec(),
             on_plan: Callable[[dict], None] | None = None) -> NavigationResult:
    """Drive to ``goal_xy`` (world, m). patch_cost None: geometric only (alpha is forced to 1)."""
    if patch_cost is None:
        settings = PlannerSettings(**{**settings.to_dict(), "alpha": 1.0})
    projector = CostmapProjector(robot.camera, spec) if patch_cost is not None else None
    memory = CostMemory(tuple(robot.odom_pose[:2]))
    base = BaseController(robot)
    angles = laser_angles()
    steps_per_plan = int(round(1.0 / (plan_hz * robot.dt)))
    sample_every = int(round(1.0 / (20.0 * robot.dt)))
    goal = np.asarray(goal_xy, dtype=float)
    path, terrains, plan_ms = [], [], []
    previous_curvature = None
    wall0 = time.perf_counter()
    reached = False
    max_steps = int(timeout_s / robot.dt)
    for k in range(max_steps):
        if k % steps_per_plan == 0:
            pose = tuple(float(v) for v in robot.odom_pose)
            goal_base = to_base(goal[None], pose)[0]
            if np.linalg.norm(goal_base) < goal_radius_m:
                reached = True
                break
            t0 = time.perf_counter()
            scan_points = scan_to_points(robot.scan(), angles)
            memory.mark_hits(scan_points, pose)
            cost_at = distance_at = None
            if projector is not None:
                grid = terrain_cost_grid(projector, robot.render(), patch_cost)
                memory.update(pose, grid, spec)
                cost_at = lambda pts, pose=pose: memory.query(pts, pose)  # noqa: E731
                if settings.cost_to_go_weight > 0:
                    ctg = _cost_to_go_field(memory, goal, pose, settings)
                    distance_at = lambda pts, pose=pose, ctg=ctg: memory.query(pts, pose, ctg)  # noqa: E731
            plan = choose_arc(goal_base, scan_points, cost_at, settings, distance_at, previous_curvature)
            previous_curvature = float(plan.curvatures[plan.chosen]) if plan.v > 0 else None
            plan_ms.append((time.perf_counter() - t0) * 1000)
            base.set(plan.v, plan.omega)
            if on_plan is not None:
                on_plan({"pose": pose, "plan": plan, "time_s": k * robot.dt})
        base.step()
        if k % sample_every == 0:
            x, y, yaw = robot.true_pose()
            path.append((x, y, yaw))
            terrains.append(scene.terrain_name_at(x, y))
    robot.command(0.0, 0.0)
    x, y, _ = robot.true_pose()
    reached = reached and np.hypot(x - goal[0], y - goal[1]) < goal_radius_m + 0.5
    return NavigationResult(np.asarray(path), terrains, bool(reached), len(path) / 20.0,
                            time.perf_counter() - wall0, plan_ms)
