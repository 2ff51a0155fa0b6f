"""The T-junction of the dissertation's chapter 6 in the simulator: demonstrations of both ways through it
(yield, pass) and closed-loop runs of a path policy (``models.path_policies``).

The world is ``social_t_junction``: the robot drives east to a goal 10 m ahead; one person walks north across
its way at CROSSING. ``expert_command`` is a scripted demonstrator of each mode: ``pass`` drives on at
EXPERT_SPEED_MPS and is past before the person arrives; ``yield`` stops YIELD_GAP_M short of the person's
line while the person is near it and goes on once they are past. A run's mode is read from what happened:
``pass`` where the robot crossed the person's line before the person crossed the robot's, ``yield`` where
after, ``none`` where it never crossed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from alignav.models.costmap import to_base
from alignav.models.path_policies import PATH_DT_S, PATH_STEPS, PathPolicy, sample_paths

from .base_control import BaseController
from .people import PEOPLE_HZ, Contacts, Crowd
from .robot import HuskyRobot
from .scene import Scene
from .worlds import load_world

WORLD = "social_t_junction"
CROSSING = np.array([6.0, 6.0])
EXPERT_SPEED_MPS = 1.0
YIELD_GAP_M = 1.6  # the yielding demonstrator's chassis centre stops this far short of the person's line
OBS_SIZE = 8
PLAN_HZ = 4.0  # a policy replans at this rate; it follows its path's point LOOKAHEAD_S ahead
LOOKAHEAD_S = 1.0
MODES = ("yield", "pass", "none")


def observation(pose: np.ndarray, velocity: tuple[float, float], goal_xy: np.ndarray, person_xy: np.ndarray,
                person_v: np.ndarray) -> np.ndarray:
    """float32 ``[OBS_SIZE]``: the person's position and velocity, the goal (ego frame, m, m/s) and (v, omega)."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    rel_v = np.array([c * person_v[0] + s * person_v[1], -s * person_v[0] + c * person_v[1]])
    return np.concatenate([to_base(person_xy[None], pose)[0], rel_v, to_base(goal_xy[None], pose)[0],
                           velocity]).astype(np.float32)


def expert_command(mode: str, pose: np.ndarray, goal_xy: np.ndarray, person_xy: np.ndarray) -> tuple[float, float]:
    """(v, omega) of the scripted demonstrator of ``mode`` (``yield`` or ``pass``)."""
    goal = to_base(goal_xy[None], pose)[0]
    omega = float(np.clip(1.5 * np.arctan2(goal[1], goal[0]), -1.0, 1.0))
    if mode == "yield":
        before_line = pose[0] < CROSSING[0] - YIELD_GAP_M + 0.05
        person_coming = person_xy[1] < CROSSING[1] + 1.2  # not yet past the robot's way
        if before_line and person_coming and pose[0] > CROSSING[0] - YIELD_GAP_M - 0.6:
            return 0.0, 0.0
        if before_line and person_coming:  # slow down into the stop
            return float(np.clip(1.2 * (CROSSING[0] - YIELD_GAP_M - pose[0]), 0.2, EXPERT_SPEED_MPS)), omega
    return EXPERT_SPEED_MPS, omega


def future_path(poses: np.ndarray, i: int, every: int) -> np.ndarray:
    """The positions ``[PATH_STEPS, 2]`` at ``every`` samples apart after sample i, in the frame at sample i
    (the last one held where the run ends)."""
    idx = np.minimum(i + every * np.arange(1, PATH_STEPS + 1), len(poses) - 1)
    return to_base(poses[idx, :2], poses[i])


@dataclass
class JunctionRun:
    mode: str  # yield, pass or none
    collisions: int
    reached: bool
    min_person_distance_m: float
    robot: np.ndarray  # [T, 3] true poses at PEOPLE_HZ
    person: np.ndarray  # [T, 2]
    observations: np.ndarray  # [T, OBS_SIZE]


def run_mode(robot_xy: np.ndarray, person_xy: np.ndarray) -> str:
    """Which way the run went through the junction (module docstring)."""
    crossed_r = np.flatnonzero(robot_xy[:, 0] >= CROSSING[0])
    crossed_p = np.flatnonzero(person_xy[:, 1] >= CROSSING[1])
    if len(crossed_r) == 0:
        return "none"
    if len(crossed_p) == 0:
        return "pass"
    return "pass" if crossed_r[0] < crossed_p[0] else "yield"


def drive_junction(trial: int, driver, timeout_s: float = 25.0) -> JunctionRun:
    """One run of ``social_t_junction`` (seeded by ``trial``): ``driver(pose, velocity, obs) -> (v, omega)`` is
    asked every 1 / PLAN_HZ s of sim time."""
    spec = load_world(WORLD)
    rng = np.random.default_rng(trial)
    goal = np.asarray(spec.goal.center, dtype=float)
    robot_path, person_path, observations = [], [], []
    contacts, reached = Contacts(), False
    with Scene(spec, seed=trial, renderer="tiny", photos=False) as scene:
        start = np.asarray(spec.start.center) + rng.uniform(-spec.start.radius_m, spec.start.radius_m, 2)
        robot = HuskyRobot(scene, tuple(start), np.radians(spec.start.yaw_deg), rng)
        crowd = Crowd(scene, rng)
        base = BaseController(robot)
        every_people = int(round(1.0 / (PEOPLE_HZ * robot.dt)))
        every_plan = int(round(1.0 / (PLAN_HZ * robot.dt)))
        for k in range(int(timeout_s / robot.dt)):
            if k % every_people == 0:
                pose = np.array(robot.true_pose())
                crowd.step(every_people * robot.dt, pose[:2])
                contacts.update(robot, crowd)
                robot_path.append(pose)
                person_path.append(crowd.positions()[0])
            if k % every_plan == 0:
                pose = np.array(robot.true_pose())
                if np.linalg.norm(pose[:2] - goal) < spec.goal.radius_m:
                    reached = True
                    break
                p, v = crowd.positions()[0], crowd.velocities()[0]
                if not np.isfinite(p).all():  # not yet walking, or arrived: far away
                    p, v = np.array([CROSSING[0], -20.0]), np.zeros(2)
                obs = observation(pose, (base.v, base.omega), goal, p, v)
                observations.append(obs)
                base.set(*driver(pose, (base.v, base.omega), obs))
            base.step()
    person = np.array(person_path)
    person = np.where(np.isfinite(person), person, np.array([CROSSING[0], -20.0]))
    robot_xy = np.array(robot_path)
    return JunctionRun(run_mode(robot_xy[:, :2], person), contacts.count, reached, contacts.nearest_m, robot_xy, person,
                       np.array(observations))


def demonstrations(trials: int, seed: int = 0, on_run: Callable[[str], None] | None = None
                   ) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Scripted demonstrations in pairs, one of each mode from the same start (the same seed: robot and person
    start alike, so the two ways part from one state, as at a real junction): observations ``[N, OBS_SIZE]``,
    the paths that followed ``[N, PATH_STEPS, 2]`` and each run's mode (as it came out); ``on_run(mode)``
    after each run. (Each run from a start of its own let a network tell the ways apart by the start alone:
    the diffusion policy's denoiser learned to ignore its noise and drew one path per state.)"""
    obs, paths, modes = [], [], []
    rng = np.random.default_rng(seed)
    goal = np.asarray(load_world(WORLD).goal.center, dtype=float)
    start_seed = 0
    for t in range(trials):
        mode = "yield" if t % 2 == 0 else "pass"
        if t % 2 == 0:
            start_seed = int(rng.integers(1 << 30))
        run = drive_junction(start_seed, lambda pose, vel, o, mode=mode: expert_command(
            mode, pose, goal, _person_from_obs(o, pose)))
        every = int(round(PATH_DT_S * PEOPLE_HZ))
        per_plan = int(round(PEOPLE_HZ / PLAN_HZ))
        for j, o in enumerate(run.observations):
            i = j * per_plan
            if i < len(run.robot):
                obs.append(o)
                paths.append(future_path(run.robot, i, every))
        modes.append(run.mode)
        if on_run is not None:
            on_run(run.mode)
    return np.array(obs), np.array(paths), modes


def _person_from_obs(obs: np.ndarray, pose: np.ndarray) -> np.ndarray:
    c, s = np.cos(pose[2]), np.sin(pose[2])
    return pose[:2] + np.array([c * obs[0] - s * obs[1], s * obs[0] + c * obs[1]])


def policy_driver(policy: PathPolicy, draw_seed: int):
    """A driver that follows ``policy``'s path: its point LOOKAHEAD_S ahead, at the speed that reaches it then;
    each replan reuses one draw (the same noise), so the run keeps to one mode."""
    ahead = int(round(LOOKAHEAD_S / PATH_DT_S)) - 1

    def drive(pose, velocity, obs):
        path = sample_paths(policy, obs[None], torch.Generator().manual_seed(draw_seed))[0]
        target = path[ahead]
        dist = float(np.linalg.norm(target))
        if dist < 0.05:
            return 0.0, 0.0
        bearing = float(np.arctan2(target[1], target[0]))
        return float(np.clip(dist / LOOKAHEAD_S, 0.0, EXPERT_SPEED_MPS)), float(np.clip(2.0 * bearing, -1.0, 1.0))
    return drive
