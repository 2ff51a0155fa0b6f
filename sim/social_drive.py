"""Closed-loop driving among people: the simulated robot goes from start to goal with the classical planner
C (``models.classical``) in the loop while the world's people walk (``sim.people``).

At ``plan_hz`` of sim time the robot takes its laser scan and odometry, plans (global plan, then the
dynamic window's command) and holds the command until the next plan; ``classical_social`` also gets the
people within the laser's range (positions and velocities, as a people tracker would give) for its social
layer. When no safe way is left (a person in the doorway it drives for), it waits ``wait_s`` and then
backs off, as far as the laser says is clear behind, until a plan appears again (move_base's recovery,
which gives way: the person walks through); a base that stalls (a chassis corner against a door post)
backs off at once. The run's measures are chapter 5's: success, collisions (the chassis touching a person), the
minimum distance to a person, the time inside a person's personal space, the delay and extra walking the
robot caused the people (against the same crowd stepped without it) and the time to the goal.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from alignav.models.classical import (
    HUSKY_PLANNING,
    ClassicalSettings,
    classical_step,
    dwa_command,
)
from alignav.models.costmap import to_base
from alignav.models.planner import scan_to_points
from alignav.models.social import PERSONAL_SPACE_M, SCAN_RANGE_M
from alignav.models.social_bc import SocialPlanners
from alignav.models.social_step import ScanHistory, hybrid_step

from .base_control import BaseController
from .navigate import StallRecovery, back_off_distance
from .people import PEOPLE_HZ, Contacts, Crowd, people_in_view
from .robot import HuskyRobot, laser_angles
from .scene import Scene

log = logging.getLogger(__name__)

LEARNED_METHODS = ("bc", "bc_dn", "hybrid", "medirl")
SOCIAL_METHODS = ("classical", "classical_social", *LEARNED_METHODS)


@dataclass(frozen=True)
class GiveWay:
    """What the loop does when the planner finds no safe way (module docstring)."""
    wait_s: float = 1.5  # blocked this long, it backs off
    back_off_speed_mps: float = 0.3
    max_back_off_m: float = 1.5
    min_back_off_s: float = 1.0  # reverses at least this long once it starts (a plan that flickers back is not a way)


@dataclass
class SocialRun:
    path: np.ndarray  # [T, 3] true poses at PEOPLE_HZ
    people: np.ndarray  # [T, N, 2] positions, NaN where absent
    reached: bool
    collisions: int  # separate contacts between the chassis and a person
    min_person_distance_m: float  # the chassis's nearest approach to a person's body
    personal_space_s: float  # time with a person's body within PERSONAL_SPACE_M of the chassis
    person_delay_s: float  # NaN when nobody finished a walk in both crowds
    person_extra_m: float
    time_to_goal_s: float  # NaN if not reached
    plan_ms: list[float] = field(default_factory=list)
    wall_seconds: float = 0.0
    classical_branch: list[bool] = field(default_factory=list)  # per plan: True where C's plan was followed
    vetoed: int = 0  # plans where L was chosen but its path was not safe (``path_is_safe``), so C's was followed

    def measures(self) -> dict:
        return {"reached": self.reached, "collisions": self.collisions, "min_person_distance_m": self.min_person_distance_m,
                "personal_space_s": self.personal_space_s, "person_delay_s": self.person_delay_s,
                "person_extra_m": self.person_extra_m, "time_to_goal_s": self.time_to_goal_s,
                "classical_share": float(np.mean(self.classical_branch)) if self.classical_branch else 1.0,
                "vetoed_share": self.vetoed / len(self.classical_branch) if self.classical_branch else 0.0}


def drive_among_people(scene: Scene, robot: HuskyRobot, crowd: Crowd, goal_xy: tuple[float, float],
                       goal_radius_m: float, method: str = "classical", settings: ClassicalSettings = HUSKY_PLANNING,
                       plan_hz: float = 5.0, timeout_s: float = 60.0, give_way: GiveWay = GiveWay(),
                       settle_s: float = 30.0, on_step: Callable[[dict], None] | None = None,
                       planners: SocialPlanners | None = None) -> SocialRun:
    """Drive to ``goal_xy`` (world, m) with C among the crowd; stops within the goal radius or at the timeout,
    then lets the people walk on for up to ``settle_s`` (no physics) so that their delays are complete.
    A learned method (``planners`` holds its networks) follows its own path, or C's where the hybrid's gate
    says C is compliant or where its own path runs into what the laser sees or close by a tracked person
    (``models.social_step.hybrid_step``), with C's dynamic window on C's costmap, the social layer of the
    people in view and their bodies' clearance (so it keeps off what the laser sees and off the people,
    whichever branch planned)."""
    if method not in SOCIAL_METHODS:
        raise ValueError(f"method must be one of {SOCIAL_METHODS}, got {method!r}")
    if method in LEARNED_METHODS:
        missing = (planners or SocialPlanners()).needed_for(method)
        if missing:
            raise ValueError(f"{method} needs the trained {', '.join(missing)}")
    history = ScanHistory()
    branches: list[bool] = []
    vetoed = 0
    base = BaseController(robot)
    steps_per_plan = int(round(1.0 / (plan_hz * robot.dt)))
    steps_per_people = int(round(1.0 / (PEOPLE_HZ * robot.dt)))
    dt_people = steps_per_people * robot.dt
    goal = np.asarray(goal_xy, dtype=float)
    path, people, plan_ms = [], [], []
    contacts, close_s = Contacts(), 0.0
    wall0, reached, reached_at = time.perf_counter(), False, float("nan")
    blocked_since, backing_until, backing_from = np.inf, -np.inf, np.zeros(2)
    for k in range(int(timeout_s / robot.dt)):
        if k % steps_per_people == 0:
            x, y, yaw = robot.true_pose()
            crowd.step(dt_people, np.array([x, y]))
            gap = contacts.update(robot, crowd)
            close_s += dt_people if gap < PERSONAL_SPACE_M else 0.0
            path.append((x, y, yaw))
            people.append(crowd.positions())
        if k % steps_per_plan == 0:
            pose = tuple(float(v) for v in robot.odom_pose)
            goal_base = to_base(goal[None], pose)[0]
            if np.linalg.norm(goal_base) < goal_radius_m:
                reached, reached_at = True, robot.time_s
                break
            t0 = time.perf_counter()
            points = scan_to_points(robot.scan(), laser_angles(), SCAN_RANGE_M)
            velocity = (max(base.v, 0.0), base.omega)
            if method in LEARNED_METHODS:
                assert planners is not None
                history.add(robot.time_s, points, pose)
                seen = people_in_view(crowd, pose)
                past_points, past_poses = history.before(robot.time_s, pose)
                step = hybrid_step(planners, points, past_points, past_poses, velocity, goal_base, settings, seen,
                                   method)
                plan, used_c = step.plan, step.branch == "classical"
                vetoed += step.vetoed
                # Whichever branch planned, the local controller keeps off the people the robot tracks.
                command, _ = dwa_command(step.cost, plan, velocity, settings)
                branches.append(used_c)
            else:
                seen = people_in_view(crowd, pose) if method == "classical_social" else None
                plan, command, _ = classical_step(points, goal_base, velocity, settings, seen)
            plan_ms.append((time.perf_counter() - t0) * 1000)
            blocked = len(plan) < 2 or not np.any(command)
            blocked_since = min(blocked_since, robot.time_s) if blocked else np.inf
            if robot.time_s < backing_until and (blocked or robot.time_s < backing_until - give_way.max_back_off_m
                                                 / give_way.back_off_speed_mps + give_way.min_back_off_s):
                room = back_off_distance(points, StallRecovery(back_off_m=give_way.max_back_off_m))
                moved = float(np.linalg.norm(np.asarray(pose[:2]) - backing_from))
                command = np.array([-give_way.back_off_speed_mps if moved < room else 0.0, 0.0])
            elif (blocked and robot.time_s - blocked_since >= give_way.wait_s) or base.stalled:
                log.info("%s at (%.2f, %.2f): backing off", "stalled" if base.stalled else
                         f"no safe way for {give_way.wait_s:.1f} s", *pose[:2])
                base.clear_stall()
                backing_from = np.asarray(pose[:2])
                backing_until = robot.time_s + give_way.max_back_off_m / give_way.back_off_speed_mps
                blocked_since = np.inf
            base.set(float(command[0]), float(command[1]))
            if on_step is not None:
                on_step({"pose": pose, "plan": plan, "command": command, "time_s": robot.time_s})
        base.step()
    robot.command(0.0, 0.0)
    # The people walk on so that the delay counts whole walks; the robot is taken as gone on its way (left
    # standing at its goal it would block whoever walks past it).
    for _ in range(int(settle_s * PEOPLE_HZ)):
        if crowd.all_arrived():
            break
        crowd.step(dt_people, None)
    delay, extra = crowd.delays()
    return SocialRun(np.asarray(path), np.asarray(people).reshape(len(people), len(crowd), 2), reached, contacts.count,
                     contacts.nearest_m, close_s, delay, extra, reached_at, plan_ms, time.perf_counter() - wall0, branches,
                     vetoed)
