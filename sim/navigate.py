"""Closed-loop driving: the simulated robot goes from a start to a goal with the planner in the loop.

At ``plan_hz`` of sim time the robot takes what a real one has (a camera frame, a laser scan, its
odometry), computes the costmap of the frame in one batch, remembers it in a world-frame grid, plans
over arcs and holds the command until the next plan. The goal is a point in the world, turned into
the base frame through odometry. The base's yaw-rate loop (``sim.base_control``) makes the robot drive
the arcs it planned. It stops within the goal radius or on the timeout.

Stall recovery: when the base reports a stall (told to move, the odometry says it does not: its wheels
spin in a hollow between rocks, or its body is held against the fence), nothing the planner reads changes
and it would command the same arc until the timeout. The loop then marks the ground just ahead of the
bumper as an obstacle for the rest of the run (``stall_marks``; a stalled turn in place marks nothing,
and turns the other way next), backs off as far as the laser says is clear behind (``back_off_distance``;
straight, or for a stalled turn in place turning the same way, so the wheels meet other ground), and
plans again: the arcs through the marks are cut, and the planner takes another way (round, or a turn in
place where it is boxed in). A robot that moves but goes nowhere (``no_progress``: a rock turns its nose
back each time it drives on, and it turns in place again) is recovered the same way, as nav2's progress
checker does.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from alignav.models.costmap import CostmapProjector, CostmapSpec, CostMemory, terrain_cost_grid, to_base, to_world
from alignav.models.planner import (
    PERSON_POINTS_M,
    GiveWay,
    PlannerSettings,
    choose_arc,
    clearance_penalty,
    cost_to_go,
    scan_to_points,
    with_people,
)

from .base_control import BaseController
from .people import PEOPLE_HZ, Contacts, Crowd, people_in_view
from .robot import CHASSIS_SIZE_M, HuskyRobot, laser_angles
from .scene import Scene

log = logging.getLogger(__name__)

PatchCost = Callable[[np.ndarray], np.ndarray]  # uint8 patches [M, 64, 64, 3] -> costs [M] in [0, 1]


@dataclass(frozen=True)
class StallRecovery:
    """What the loop does when the base reports a stall (see the module's docstring)."""
    mark_ahead_m: float = CHASSIS_SIZE_M[0] / 2 + 0.05  # the mark: just past the bumper's middle, in the base frame
    back_off_m: float = 1.0  # how far it reverses before it plans again
    back_off_speed_mps: float = 0.5
    back_off_turn_rad_s: float = 0.5  # a stalled turn in place backs off turning so, the same way
    rear_margin_m: float = 0.15  # the back-off stops this short of a laser point behind the chassis
    side_margin_m: float = 0.02  # the strip it sweeps reversing: the chassis's width and this much either side
    pressed_tolerance_m: float = 0.05  # pressed against something alongside: the strip clears it by this (laser jitter)
    min_back_off_m: float = 0.1  # less room than this behind: no back-off, only the mark and a new plan
    series_radius_m: float = 1.0  # stalls within this of the first of a series are in one place
    clear_after: int = 3  # this many in one place (one of each back-off): the marks are cleared
    progress_radius_m: float = 0.5  # moving, but not this far from where it was ``no_progress_s`` ago, is a stall too
    no_progress_s: float = 4.0  # (a rock that turns the nose back each time it drives on: it never stalls outright)


@dataclass
class NavigationResult:
    path: np.ndarray  # [T, 3] true poses (x, y, yaw) sampled at 20 Hz of sim time
    terrains: list[str]  # terrain under the robot at each path sample (evaluation only)
    reached: bool
    sim_seconds: float
    wall_seconds: float
    plan_ms: list[float] = field(default_factory=list)
    stall_recoveries: int = 0  # times the base stalled and the loop backed off
    # Among people (a crowd given): separate contacts between the chassis and a person, the nearest approach
    # to a person's body (m), and the plans that stood to give way
    collisions: int = 0
    min_person_distance_m: float = float("inf")
    waits: int = 0
    people: np.ndarray | None = None  # [T, N, 2] their positions at each path sample (NaN where absent)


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


def stall_marks(pose: tuple[float, float, float], r: StallRecovery) -> np.ndarray:
    """World-frame obstacle point ``[1, 2]`` in front of a base stalled at ``pose`` (odometry). One point: with
    the robot's radius (0.6 m) round it, the arcs through it are cut across the chassis's width and more."""
    return to_world(np.array([[r.mark_ahead_m, 0.0]]), pose)


def back_off_distance(scan_points: np.ndarray, r: StallRecovery) -> float:
    """How far (m) the base can reverse straight: ``back_off_m``, or less where the laser (base-frame points)
    sees something behind, in the strip the chassis sweeps; 0 if that leaves less than ``min_back_off_m``.
    Pressed against a fence alongside, the strip narrows to clear it: reversing slides along it, as the arcs do
    in ``arc_clearance``."""
    half_length, half_width = CHASSIS_SIZE_M[0] / 2, CHASSIS_SIZE_M[1] / 2
    beside = np.abs(scan_points[np.abs(scan_points[:, 0]) <= half_length, 1])
    strip = min(half_width + r.side_margin_m, float(beside.min(initial=np.inf)) - r.pressed_tolerance_m)
    behind = scan_points[(scan_points[:, 0] < -half_length) & (np.abs(scan_points[:, 1]) < strip)]
    room = r.back_off_m if len(behind) == 0 else min(r.back_off_m, float(-half_length - behind[:, 0].max()) - r.rear_margin_m)
    return room if room >= r.min_back_off_m else 0.0


class _Recovery:
    """The loop's stall recovery (``StallRecovery``): the marks so far, the back-off under way, and the series
    of stalls in one place (each within ``series_radius_m`` of its first). A series of ``clear_after`` forgets
    the marks, as a costmap is cleared: the way that stalled first may go after all (a rock that a wheel
    climbs on the second try)."""

    def __init__(self, r: StallRecovery):
        self.r, self.marks = r, np.zeros((0, 2))
        self.until_step, self.start_xy, self.distance_m = -1, np.zeros(2), 0.0
        self.series_xy, self.series = np.zeros(2), 0
        self.count = 0
        self.anchor_xy, self.anchor_s = np.full(2, np.inf), 0.0  # the progress check's last mark

    def no_progress(self, robot: HuskyRobot) -> bool:
        """True when the robot has not left a ``progress_radius_m`` circle for ``no_progress_s``, as nav2's
        progress checker has it: a limit cycle between a turn in place and an arc a rock deflects."""
        if np.linalg.norm(robot.odom_pose[:2] - self.anchor_xy) > self.r.progress_radius_m:
            self.anchor_xy, self.anchor_s = robot.odom_pose[:2].copy(), robot.time_s
        return robot.time_s - self.anchor_s >= self.r.no_progress_s

    def hold(self, robot: HuskyRobot) -> None:
        """The robot stands on purpose (giving way to a person): that is not a lack of progress."""
        self.anchor_s = robot.time_s

    def backing_off(self, robot: HuskyRobot, base: BaseController, step: int) -> bool:
        """True while the back-off goes on: not yet ``distance_m`` from its start, nor past its time, nor stalled
        itself. At its end the base's stall count starts afresh (held at the rear, it plans again all the same)."""
        if self.until_step < 0:
            return False
        if (step < self.until_step and not base.stalled
                and np.linalg.norm(robot.odom_pose[:2] - self.start_xy) < self.distance_m):
            return True
        self.until_step = -1
        base.clear_stall()
        return False

    def start(self, robot: HuskyRobot, base: BaseController, memory: CostMemory, step: int,
              stuck: bool = False) -> None:
        """Stalled: driving, or stuck (``no_progress``), a mark ahead of the bumper (the planner's obstacles
        and the memory's hits); either way, reverse as far as ``back_off_distance`` allows (none: it plans again
        at once); a stalled turn in place reverses turning the same way (the wheels move on other ground)."""
        pose = tuple(float(v) for v in robot.odom_pose)
        self.count += 1
        self.anchor_xy, self.anchor_s = np.array(pose[:2]), robot.time_s
        if self.series == 0 or np.linalg.norm(np.array(pose[:2]) - self.series_xy) > self.r.series_radius_m:
            self.series_xy, self.series = np.array(pose[:2]), 0
        self.series += 1
        turning = abs(base.v) <= base.gains.moving_command
        turn = float(np.sign(base.omega)) * self.r.back_off_turn_rad_s if turning and not stuck else 0.0
        if self.series >= self.r.clear_after:
            self.marks, self.series = np.zeros((0, 2)), 0
            log.info("stalled %d times in one place: the stall marks are cleared", self.r.clear_after)
        elif stuck or not turning:
            new = stall_marks(pose, self.r)
            memory.mark_hits(to_base(new, pose), pose)
            self.marks = np.vstack([self.marks, new])
        distance = back_off_distance(scan_to_points(robot.scan(), laser_angles()), self.r)
        log.info("%s at (%.2f, %.2f, %.2f) after %.1f s (told v %.2f, omega %.2f): backing off %.2f m, "
                 "turning %.2f rad/s", "no progress" if stuck else "stalled", *pose, robot.time_s, base.v, base.omega,
                 distance, turn)
        base.clear_stall()
        if distance > 0.0:
            base.set(-self.r.back_off_speed_mps, turn)
            self.start_xy, self.distance_m = np.array(pose[:2]), distance
            self.until_step = step + int(2.0 * distance / self.r.back_off_speed_mps / robot.dt)  # twice its time


def _plan(robot: HuskyRobot, goal: np.ndarray, memory: CostMemory,
          projector: CostmapProjector | None, patch_cost: PatchCost | None, spec: CostmapSpec,
          settings: PlannerSettings, marks: np.ndarray, previous: tuple[float | None, float | None],
          crowd: Crowd | None = None, may_wait: bool = True):
    """One plan from what the robot senses now: laser and stall marks as obstacles, the camera's costmap
    remembered in ``memory``, the cost-to-go over it. Among people (``crowd``), the people in the laser's range
    as a tracker gives them: their laser points stay out of the memory (a walker is not a wall), their social
    cost is added to the terrain's, and where they box the robot in it waits (``may_wait``). Returns the plan
    and the odometry pose it was made at."""
    pose = tuple(float(v) for v in robot.odom_pose)
    scan_points = scan_to_points(robot.scan(), laser_angles())
    people = people_in_view(crowd, pose) if crowd is not None else np.zeros((0, 4))
    static = scan_points  # what the memory keeps: a walker's track would stay dear in the cost-to-go otherwise
    if len(people) and len(scan_points):
        static = scan_points[np.min(np.linalg.norm(scan_points[:, None] - people[None, :, :2], axis=-1), axis=1)
                             >= PERSON_POINTS_M]
    memory.mark_hits(static, pose)
    cost_at = distance_at = None
    if projector is not None:
        grid = terrain_cost_grid(projector, robot.render(), patch_cost)
        memory.update(pose, grid, spec)
        cost_at = lambda pts, pose=pose: memory.query(pts, pose)  # noqa: E731
        if settings.cost_to_go_weight > 0:
            ctg = _cost_to_go_field(memory, goal, pose, settings)
            distance_at = lambda pts, pose=pose, ctg=ctg: memory.query(pts, pose, ctg)  # noqa: E731
    if len(people):
        cost_at = with_people(cost_at, people, settings)
    goal_base = to_base(goal[None], pose)[0]
    return choose_arc(goal_base, scan_points, cost_at, settings, distance_at, *previous, to_base(marks, pose),
                      people[:, :2] if crowd is not None and may_wait else None), pose


def navigate(scene: Scene, robot: HuskyRobot, goal_xy: tuple[float, float], goal_radius_m: float,
             patch_cost: PatchCost | None, settings: PlannerSettings = PlannerSettings(), plan_hz: float = 5.0,
             timeout_s: float = 60.0, spec: CostmapSpec = CostmapSpec(),
             on_plan: Callable[[dict], None] | None = None,
             recovery: StallRecovery | None = StallRecovery(), crowd: Crowd | None = None,
             give_way: GiveWay | None = None) -> NavigationResult:
    """Drive to ``goal_xy`` (world, m). patch_cost None: geometric only (alpha is forced to 1).
    recovery None: no stall recovery (the planner's command is held, stalled or not).
    crowd: the world's people, stepped at PEOPLE_HZ as the robot drives (they react to it) and planned
    around (``_plan``); the result counts contacts with them. Boxed in by people, the robot stands for them
    as long as ``give_way`` allows at a time (default ``GiveWay()``, 4 s)."""
    if patch_cost is None:
        settings = PlannerSettings(**{**settings.to_dict(), "alpha": 1.0})
    projector = CostmapProjector(robot.camera, spec) if patch_cost is not None else None
    memory = CostMemory(tuple(robot.odom_pose[:2]))
    base = BaseController(robot)
    stalls = _Recovery(recovery or StallRecovery())
    steps_per_plan = int(round(1.0 / (plan_hz * robot.dt)))
    sample_every = int(round(1.0 / (20.0 * robot.dt)))
    goal = np.asarray(goal_xy, dtype=float)
    path, terrains, plan_ms, people = [], [], [], []
    steps_per_people = int(round(1.0 / (PEOPLE_HZ * robot.dt)))
    contacts, waits = Contacts(), 0
    give_way = give_way or GiveWay()
    previous = (None, None)  # the last plan's curvature if it drove, its turn rate if it turned in place
    next_plan, wall0, reached = 0, time.perf_counter(), False
    for k in range(int(timeout_s / robot.dt)):
        if crowd is not None and k % steps_per_people == 0:
            crowd.step(steps_per_people * robot.dt, np.asarray(robot.true_pose()[:2]))
            contacts.update(robot, crowd)
        backing_off = stalls.backing_off(robot, base, k)
        stuck = not backing_off and recovery is not None and stalls.no_progress(robot)
        if not backing_off and recovery is not None and (base.stalled or stuck):
            # A turn in place that stalled goes the other way next time it is boxed in.
            previous = (None, -base.omega if abs(base.v) <= base.gains.moving_command else None)
            stalls.start(robot, base, memory, k, stuck=stuck and not base.stalled)
            backing_off, next_plan = stalls.backing_off(robot, base, k), k
        if not backing_off and k >= next_plan:
            next_plan = k + steps_per_plan
            if np.linalg.norm(to_base(goal[None], tuple(robot.odom_pose))[0]) < goal_radius_m:
                reached = True
                break
            t0 = time.perf_counter()
            plan, pose = _plan(robot, goal, memory, projector, patch_cost, spec, settings,
                               stalls.marks, previous, crowd, give_way.may_wait(robot.time_s))
            if give_way.planned(plan.v, plan.omega, robot.time_s) and crowd is not None:
                stalls.hold(robot)
                waits += 1
            previous = (float(plan.curvatures[plan.chosen]), None) if plan.v > 0 else (None, plan.omega or None)
            plan_ms.append((time.perf_counter() - t0) * 1000)
            base.set(plan.v, plan.omega)
            if on_plan is not None:
                on_plan({"pose": pose, "plan": plan, "time_s": k * robot.dt})
        base.step()
        if k % sample_every == 0:
            x, y, yaw = robot.true_pose()
            path.append((x, y, yaw))
            terrains.append(scene.terrain_name_at(x, y))
            if crowd is not None:
                people.append(crowd.positions())
    robot.command(0.0, 0.0)
    x, y, _ = robot.true_pose()
    reached = reached and np.hypot(x - goal[0], y - goal[1]) < goal_radius_m + 0.5
    return NavigationResult(np.asarray(path), terrains, bool(reached), len(path) / 20.0,
                            time.perf_counter() - wall0, plan_ms, stalls.count, contacts.count, contacts.nearest_m, waits,
                            np.asarray(people).reshape(len(people), len(crowd), 2) if crowd is not None else None)
