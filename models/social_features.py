"""What the learned social planners see and predict (dissertation chapter 5), on arrays.

Input of a state (the thesis's BC input, on this repository's demonstrations):
- ``scan_rasters``: the scan now and those of the last 2 s at 2 Hz (``models.social.HISTORY_S``), each
  one's hits drawn where they were in *this* state's frame (so a walking person leaves a trail), as
  ``1 + len(HISTORY_S)`` channels of ``RASTER_CELLS`` square cells over +-RASTER_HALF_M;
- ``state_vector``: the velocity (v, omega), the relative goal and the classical plan C's global path
  resampled to PLAN_POINTS (the prior the thesis gives its network from move_base).
Output (``path_target`` and the commands): the path walked to the goal as PATH_POINTS points at equal
arc length (the thesis's 200), and the next COMMAND_STEPS (v, omega) (2 s at the demonstrations' 0.4 s).
Paths are predicted as offsets (m) from the straight line to the goal (``straight_line``), so that the
network learns how people bend their way, not where the goal is; in metres they weigh in the loss about
as much as the commands in m/s and rad/s (scaled down like the inputs, a 1 m bend was too small a signal
to be learnt beside the commands in a few hundred steps). Commands likewise are predicted as the change
from the velocity now (``command_target``): a constant 1 m/s to learn first held the shared layers on it
(Adam's step sizes stay set by the early, large gradients) and the path was never learnt.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .costmap import to_world
from .social import HISTORY_S, SocialDemos, scan_points

RASTER_CELLS, RASTER_HALF_M = 64, 10.0  # 0.3125 m cells, about a person's width
PATH_POINTS = 200
PLAN_POINTS = 20
COMMAND_STEPS = 5
INPUT_SCALE_M = 10.0  # positions in the state vector, divided by this
CHANNELS = 1 + len(HISTORY_S)
VECTOR_SIZE = 4 + 2 * PLAN_POINTS


def resample_path(path: np.ndarray, points: int) -> np.ndarray:
    """``points`` positions at equal arc length along a polyline ``[M, 2]`` (its ends kept); a path of one
    point (or none: the origin) is that point repeated."""
    path = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    if len(path) == 0:
        path = np.zeros((1, 2))
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    if s[-1] < 1e-9:
        return np.repeat(path[:1], points, axis=0)
    at = np.linspace(0.0, s[-1], points)
    return np.column_stack([np.interp(at, s, path[:, 0]), np.interp(at, s, path[:, 1])])


def straight_line(goal: np.ndarray, points: int = PATH_POINTS) -> np.ndarray:
    """``[points, 2]`` evenly from the robot (the origin) to ``goal``."""
    return np.linspace(0.0, 1.0, points)[:, None] * np.asarray(goal, dtype=np.float64)[None]


def raster_cells(points_xy: np.ndarray) -> np.ndarray:
    """The raster cells ``[M, 2]`` (row along y, column along x; maybe off the raster) of ego-frame points (m)."""
    p = np.asarray(points_xy, dtype=np.float64).reshape(-1, 2)
    return np.floor((p[:, ::-1] + RASTER_HALF_M) * (RASTER_CELLS / (2 * RASTER_HALF_M))).astype(np.int64)


def raster_of_points(points_xy: np.ndarray) -> np.ndarray:
    """uint8 ``[RASTER_CELLS, RASTER_CELLS]``: 1 where a point (ego frame, m) falls."""
    rc = raster_cells(points_xy)
    ok = np.all((rc >= 0) & (rc < RASTER_CELLS), axis=1)
    out = np.zeros((RASTER_CELLS, RASTER_CELLS), np.uint8)
    out[rc[ok, 0], rc[ok, 1]] = 1
    return out


def scan_rasters(scan: np.ndarray, history: np.ndarray, history_pose: np.ndarray) -> np.ndarray:
    """uint8 ``[CHANNELS, RASTER_CELLS, RASTER_CELLS]``: the scan now, then each past scan where it was taken."""
    return point_rasters(scan_points(scan), [scan_points(h) for h in history], history_pose)


def point_rasters(points_now: np.ndarray, history_points: list[np.ndarray], history_pose: np.ndarray) -> np.ndarray:
    """``scan_rasters`` of hits already in points (``[M, 2]`` each, the past ones in their own frames)."""
    if len(history_points) != CHANNELS - 1 or len(history_pose) != CHANNELS - 1:
        raise ValueError(f"{CHANNELS - 1} past scans and poses are wanted (HISTORY_S), got {len(history_points)} "
                         f"and {len(history_pose)}")
    frames = [raster_of_points(points_now)]
    frames += [raster_of_points(to_world(np.asarray(h).reshape(-1, 2), tuple(pose))) for h, pose in
               zip(history_points, history_pose)]
    return np.stack(frames)


def state_vector(velocity: np.ndarray, goal: np.ndarray, classical_plan: np.ndarray) -> np.ndarray:
    """float32 ``[VECTOR_SIZE]``: (v, omega), the goal / INPUT_SCALE_M and C's plan (PLAN_POINTS, offsets from
    the straight line to the goal) / INPUT_SCALE_M. An empty plan (C found none) is the straight line."""
    goal = np.asarray(goal, dtype=np.float64)
    plan = np.asarray(classical_plan, dtype=np.float64).reshape(-1, 2)
    plan = resample_path(plan, PLAN_POINTS) if len(plan) >= 2 else straight_line(goal, PLAN_POINTS)
    offsets = plan - straight_line(goal, PLAN_POINTS)
    return np.concatenate([np.asarray(velocity, dtype=np.float64), goal / INPUT_SCALE_M,
                           offsets.ravel() / INPUT_SCALE_M]).astype(np.float32)


def path_target(path: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """float32 ``[PATH_POINTS, 2]``: the demonstrated path as offsets (m) from the straight line to the goal."""
    return (resample_path(path, PATH_POINTS) - straight_line(goal)).astype(np.float32)


def path_from_output(offsets: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """A predicted path ``[PATH_POINTS, 2]`` (m, ego frame) from the network's offsets (``path_target``'s units)."""
    return np.asarray(offsets, dtype=np.float64).reshape(PATH_POINTS, 2) + straight_line(goal)


def command_target(commands: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """float32 ``[COMMAND_STEPS, 2]``: the next (v, omega) less the velocity now (NaN past a track's end kept)."""
    return (np.asarray(commands, dtype=np.float64)[:COMMAND_STEPS] - np.asarray(velocity, dtype=np.float64)[None]
            ).astype(np.float32)


def commands_from_output(changes: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """Predicted (v, omega) ``[COMMAND_STEPS, 2]`` from the network's changes (``command_target``'s units)."""
    return np.asarray(changes, dtype=np.float64).reshape(COMMAND_STEPS, 2) + np.asarray(velocity, dtype=np.float64)[None]


@dataclass
class StateSet:
    """Network inputs and targets of demonstration states, and C's outputs there."""
    rasters: np.ndarray  # uint8 [N, CHANNELS, CELLS, CELLS]
    vectors: np.ndarray  # float32 [N, VECTOR_SIZE]
    paths: np.ndarray  # float32 [N, PATH_POINTS, 2]
    commands: np.ndarray  # [N, COMMAND_STEPS, 2]
    classical_d: np.ndarray  # [N]
    goals: np.ndarray  # [N, 2] the relative goal (m)

    def __len__(self) -> int:
        return len(self.vectors)

    def select(self, rows: np.ndarray) -> StateSet:
        return StateSet(self.rasters[rows], self.vectors[rows], self.paths[rows], self.commands[rows],
                        self.classical_d[rows], self.goals[rows])


def state_set(demos: SocialDemos, classical_plan: np.ndarray, classical_d: np.ndarray,
              rows: np.ndarray | None = None) -> StateSet:
    """``StateSet`` of ``demos`` (its ``rows``, default all) from C's plans there (``[N, PLAN_POINTS, 2]``, NaN
    where it found none) and their distances to the demonstrations."""
    rows = np.arange(len(demos)) if rows is None else np.asarray(rows, dtype=np.int64)
    rasters = np.zeros((len(rows), CHANNELS, RASTER_CELLS, RASTER_CELLS), np.uint8)
    vectors, paths, commands = [], [], []
    for k, i in enumerate(rows):
        rasters[k] = scan_rasters(demos.scan[i], demos.history[i], demos.history_pose[i])
        vectors.append(state_vector(demos.velocity[i], demos.goal[i], classical_plan[i]
                                    if np.isfinite(classical_plan[i]).all() else np.zeros((0, 2))))
        paths.append(path_target(demos.path_of(i), demos.goal[i]))
        commands.append(command_target(demos.commands[i], demos.velocity[i]))
    return StateSet(rasters, np.array(vectors, np.float32).reshape(len(rows), -1),
                    np.array(paths, np.float32).reshape(len(rows), -1, 2),
                    np.array(commands, np.float32).reshape(len(rows), COMMAND_STEPS, 2), np.asarray(classical_d)[rows],
                    demos.goal[rows].astype(np.float64))
