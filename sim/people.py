"""People in the simulated world: bodies the laser and the camera see, moved by the social force or replayed.

A ``Crowd`` holds a world's people (its ``people:`` and its ``replay:``) as upright capsules of varied
colours in the pybullet scene, and moves them at ``PEOPLE_HZ``:

- a person of the world file walks from start to goal (the social-force model of
  ``models.social_force``: goals, each other, walls and obstacles, groups, the robot);
- a person of a replayed ETH/UCY scene follows their recorded track until the robot comes within the
  replay's ``switch_m``; from then on the social force moves them to the track's end, at their recorded
  speed. So the crowd is real until the robot changes it.

Beside the crowd the robot meets, a second one is stepped without the robot (the same people, starts and
goals): each person's arrival time and path length in both tell the delay and the detour the robot
caused them.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pybullet

from alignav.models.costmap import to_base
from alignav.models.errors import WorldSpecError
from alignav.models.social import SCAN_RANGE_M
from alignav.models.social_force import CrowdState, SocialForceParams, box_segments, social_force_step
from alignav.store.pedestrians import OBSERVATION_DT_S, read_scene

from .robot import HuskyRobot
from .scene import Scene
from .worlds import Replay, WorldSpec

PEOPLE_HZ = 20.0
BODY_HEIGHT_M = 1.7
PARKED_Z_M = -20.0  # where an absent person's body waits (below the ground, out of every sensor's reach)
DEFAULT_PEDESTRIANS = Path(__file__).resolve().parent.parent.parent / "shared" / "data" / "pedestrians"
PALETTE = np.array([[0.80, 0.20, 0.20], [0.20, 0.40, 0.80], [0.20, 0.60, 0.30], [0.85, 0.65, 0.15], [0.55, 0.25, 0.65],
                    [0.15, 0.15, 0.15], [0.90, 0.90, 0.90], [0.95, 0.45, 0.60], [0.35, 0.55, 0.60], [0.50, 0.35, 0.20]])


def pedestrian_data_dir() -> Path:
    """The folder replayed scenes are read from: ``ALIGNAV_PEDESTRIANS``, else ``../shared/data/pedestrians``
    beside the source checkout, else beside the working directory."""
    if os.environ.get("ALIGNAV_PEDESTRIANS"):
        return Path(os.environ["ALIGNAV_PEDESTRIANS"])
    beside_cwd = Path.cwd().parent / "shared" / "data" / "pedestrians"
    return DEFAULT_PEDESTRIANS if DEFAULT_PEDESTRIANS.is_dir() or not beside_cwd.is_dir() else beside_cwd


def replay_tracks(replay: Replay) -> list[tuple[np.ndarray, np.ndarray]]:
    """The replayed scene's tracks in the world: ``(t [T] s of world time, xy [T, 2] m)``, turned and moved as
    the world file says; tracks wholly before ``t0_s`` are left out."""
    path = Path(replay.scene[5:]) if replay.scene.startswith("file:") else pedestrian_data_dir() / f"{replay.scene}.txt"
    if not path.is_file():
        raise WorldSpecError(f"replay: no scene file {str(path)!r} (a scene name is looked up in ALIGNAV_PEDESTRIANS, "
                             f"default ../shared/data/pedestrians; or give file:PATH)")
    scene = read_scene(path)
    a = np.radians(replay.rotate_deg)
    rot = np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]])
    out = []
    for track in scene.tracks:
        t = track.t_s - replay.t0_s
        if t[-1] > 0:
            out.append((t, track.xy @ rot + np.asarray(replay.origin)))
    return out


def static_segments(spec: WorldSpec) -> np.ndarray:
    """Walls, box and cylinder footprints and the fence as segments ``[M, 2, 2]``: what people walk round."""
    segs = [np.array([w.start, w.end]) for w in spec.walls]
    for o in spec.obstacles:
        size = o.size[:2] if o.kind == "box" else (2 * o.radius, 2 * o.radius)
        segs.extend(box_segments(o.center, size, np.radians(o.yaw_deg)))
    if spec.fence:
        sx, sy = spec.size_m
        corners = np.array([[0, 0], [sx, 0], [sx, sy], [0, sy]], dtype=float)
        segs.extend(np.stack([corners, np.roll(corners, -1, axis=0)], axis=1))
    return np.array(segs, dtype=np.float64).reshape(-1, 2, 2)


class Crowd:
    """The world's people in ``scene``; ``step(dt, robot_xy)`` moves them, ``positions()`` says where they are.

    Replayed tracks are resampled once onto one 0.4 s grid (``[F, R, 2]``, NaN where a person is not in the
    scene), so a step interpolates every replayed person at once; the social force runs on the people
    present only, and a body is moved in pybullet only when its person moved or came or went."""

    def __init__(self, scene: Scene, rng: np.random.Generator, params: SocialForceParams = SocialForceParams(),
                 robot_radius_m: float = 0.6):
        spec = scene.spec
        self.scene, self.params, self.robot_radius_m = scene, params, robot_radius_m
        self.segments = static_segments(spec)
        starts, goals, speeds, radii, groups, begin, loop = [], [], [], [], [], [], []
        for p in spec.people:
            jitter = rng.uniform(-p.jitter_m, p.jitter_m, (2, 2))
            starts.append(np.asarray(p.start) + jitter[0])
            goals.append(np.asarray(p.goal) + jitter[1])
            speeds.append(p.speed_mps)
            radii.append(p.radius_m)
            groups.append(p.group)
            begin.append(p.start_s)
            loop.append(p.loop)
        self.n_walkers = len(starts)
        tracks = replay_tracks(spec.replay) if spec.replay is not None else []
        self.switch_m = spec.replay.switch_m if spec.replay is not None else 0.0
        for t, xy in tracks:
            starts.append(xy[0])
            goals.append(xy[-1])
            speeds.append(float(np.clip(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum() / max(float(t[-1] - t[0]), 1e-6),
                                        0.3, 2.5)))
            radii.append(0.25)
            groups.append(-1)
            begin.append(float(t[0]))
            loop.append(False)
        self.grid_t, self.grid_xy = _resample(tracks)
        n = len(starts)
        self.start_xy, self.end_xy = np.array(starts).reshape(n, 2), np.array(goals).reshape(n, 2)
        self.begin_s, self.loop = np.array(begin, dtype=np.float64), np.array(loop, bool)
        self.end_s = np.array([np.inf] * self.n_walkers + [float(t[-1]) for t, _ in tracks])
        self.replayed = np.arange(n) >= self.n_walkers
        self.switched = np.zeros(n, bool)
        self.present = np.zeros(n, bool)
        self.appeared = np.zeros(n, bool)  # someone due who would appear inside the robot waits until it has passed
        self.gone = np.zeros(n, bool)  # replayed people whose track ended, or who walked out after switching
        state = CrowdState(self.start_xy.copy(), np.zeros((n, 2)), self.end_xy.copy(), np.array(speeds), np.array(radii),
                           np.array(groups))
        self.state = state
        self.alone = CrowdState(state.position.copy(), state.velocity.copy(), state.goal.copy(), state.speed_mps,
                                state.radius_m, state.group)
        self.arrived_s, self.arrived_alone_s = np.full(n, np.nan), np.full(n, np.nan)
        self.walked_m, self.walked_alone_m = np.zeros(n), np.zeros(n)
        self.time_s = 0.0
        self.bodies = [self._body(r, PALETTE[rng.integers(len(PALETTE))]) for r in radii]
        self._shown = np.zeros(n, bool)  # bodies above the ground now

    def __len__(self) -> int:
        return len(self.bodies)

    def _body(self, radius: float, rgb: np.ndarray) -> int:
        c = self.scene.client
        length = BODY_HEIGHT_M - 2 * radius
        col = pybullet.createCollisionShape(pybullet.GEOM_CAPSULE, radius=radius, height=length, physicsClientId=c)
        vis = pybullet.createVisualShape(pybullet.GEOM_CAPSULE, radius=radius, length=length,
                                         rgbaColor=[*rgb, 1.0], physicsClientId=c)
        return pybullet.createMultiBody(0, col, vis, [0, 0, PARKED_Z_M], physicsClientId=c)

    def _place(self, moved: np.ndarray) -> None:
        for i in np.flatnonzero(moved | (self.present != self._shown)):
            x, y = self.state.position[i]
            z = BODY_HEIGHT_M / 2 if self.present[i] else PARKED_Z_M
            pybullet.resetBasePositionAndOrientation(self.bodies[i], [x, y, z], [0, 0, 0, 1],
                                                     physicsClientId=self.scene.client)
        self._shown = self.present.copy()

    def positions(self) -> np.ndarray:
        """``[N, 2]`` world positions (m), NaN for anyone not in the world now."""
        return np.where(self.present[:, None], self.state.position, np.nan)

    def velocities(self) -> np.ndarray:
        return np.where(self.present[:, None], self.state.velocity, np.nan)

    def step(self, dt_s: float, robot_xy: np.ndarray | None) -> None:
        """Advance ``dt_s``: people whose time has come appear, replayed ones follow their tracks (or, near the
        robot, switch to the social force for good), the rest move by the social force."""
        self.time_s = t = self.time_s + dt_s
        ended = self.replayed & (t > self.end_s)
        # A replayed person's walk without the robot is their recording: it ends where and when their track does.
        self.arrived_alone_s[ended & np.isnan(self.arrived_alone_s)] = self.end_s[ended & np.isnan(self.arrived_alone_s)]
        finished = ended & ~self.switched & np.isnan(self.arrived_s)
        self.arrived_s[finished] = self.end_s[finished]
        self.gone |= ended & ~self.switched
        pos, vel = _interpolate(self.grid_t, self.grid_xy, t) if len(self.grid_t) else (np.zeros((0, 2)), np.zeros((0, 2)))
        due = (self.begin_s <= t) & ~self.gone & ~self.appeared
        if due.any():
            where = self.state.position.copy()
            where[self.n_walkers:] = np.where(np.isfinite(pos), pos, where[self.n_walkers:])
            clear = np.ones(len(due), bool) if robot_xy is None else (
                np.linalg.norm(where - np.asarray(robot_xy), axis=1) > self.robot_radius_m + self.state.radius_m + 0.2)
            self.appeared |= due & clear
        self.present = self.appeared & ~self.gone
        replaying = self.replayed & ~self.switched & self.present
        if robot_xy is not None and self.switch_m > 0:
            near = np.linalg.norm(self.state.position - np.asarray(robot_xy), axis=1) < self.switch_m
            self.switched |= replaying & near
            replaying &= ~self.switched
        if len(self.grid_t):
            live = self.replayed & self.present
            rows = np.flatnonzero(live)
            ok = np.isfinite(pos[rows - self.n_walkers, 0])
            rows = rows[ok]
            new = pos[rows - self.n_walkers]
            self.walked_alone_m[rows] += np.linalg.norm(new - self.alone.position[rows], axis=1) * self._shown[rows]
            self.alone.position[rows], self.alone.velocity[rows] = new, vel[rows - self.n_walkers]
            mine = rows[replaying[rows]]
            new = pos[mine - self.n_walkers]
            self.walked_m[mine] += np.linalg.norm(new - self.state.position[mine], axis=1) * self._shown[mine]
            self.state.position[mine], self.state.velocity[mine] = new, vel[mine - self.n_walkers]
        moving = self.present & ~replaying
        self.state, arrived = self._advance(self.state, dt_s, robot_xy, moving, self.walked_m, self.arrived_s)
        self.gone |= arrived & self.replayed  # a replayed person moved aside walks out where their track left
        self.alone, _ = self._advance(self.alone, dt_s, None, self.present & ~self.replayed, self.walked_alone_m,
                                      self.arrived_alone_s)
        self._place(moving | replaying)

    def _advance(self, s: CrowdState, dt_s: float, robot_xy, moving: np.ndarray, walked: np.ndarray,
                 arrived_at: np.ndarray) -> tuple[CrowdState, np.ndarray]:
        """The social force on the people present; ``walked`` and ``arrived_at`` updated in place. Returns the
        new state and who is at their goal."""
        here = np.flatnonzero(self.present)
        position, velocity, goal = s.position.copy(), s.velocity.copy(), s.goal.copy()
        at_goal = np.zeros(len(position), bool)
        if len(here):
            sub = CrowdState(s.position[here], s.velocity[here], s.goal[here], s.speed_mps[here], s.radius_m[here],
                             s.group[here])
            out = social_force_step(sub, dt_s, self.params, self.segments, robot_xy, self.robot_radius_m, moving[here])
            position[here], velocity[here] = out.position, out.velocity
            walked[here] += np.linalg.norm(out.position - sub.position, axis=1)
            at_goal[here] = moving[here] & (np.linalg.norm(out.position - sub.goal, axis=1) <= self.params.arrive_m + 0.05)
            arrived_at[at_goal & np.isnan(arrived_at)] = self.time_s
            turn = at_goal & self.loop  # back the other way
            at_end = np.linalg.norm(goal - self.end_xy, axis=1) < 1e-6
            goal[turn] = np.where(at_end[turn, None], self.start_xy[turn], self.end_xy[turn])
        return CrowdState(position, velocity, goal, s.speed_mps, s.radius_m, s.group), at_goal

    def all_arrived(self) -> bool:
        """Whether every world-file person has reached their goal in both crowds, and every replayed person who
        switched has walked out."""
        w = slice(0, self.n_walkers)
        return bool(np.all(np.isfinite(self.arrived_s[w]) & np.isfinite(self.arrived_alone_s[w]))
                    and np.all(self.gone[self.n_walkers:] | ~self.switched[self.n_walkers:]))

    def delays(self) -> tuple[float, float]:
        """Mean delay (s) and mean extra walking (m) the robot caused, over people who arrived in both crowds
        (NaN, NaN if nobody did): the world file's people, and the replayed people it came near (the rest
        walked exactly their recording)."""
        both = np.isfinite(self.arrived_s) & np.isfinite(self.arrived_alone_s) & (~self.replayed | self.switched)
        if not both.any():
            return float("nan"), float("nan")
        return (float(np.mean(self.arrived_s[both] - self.arrived_alone_s[both])),
                float(np.mean(self.walked_m[both] - self.walked_alone_m[both])))


def _resample(tracks: list[tuple[np.ndarray, np.ndarray]], dt_s: float = OBSERVATION_DT_S) -> tuple[np.ndarray, np.ndarray]:
    """Tracks on one time grid: times ``[F]`` and positions ``[F, R, 2]`` (NaN outside each track)."""
    if not tracks:
        return np.zeros(0), np.zeros((0, 0, 2))
    t0 = min(float(t[0]) for t, _ in tracks)
    t1 = max(float(t[-1]) for t, _ in tracks)
    grid = t0 + np.arange(int(np.ceil((t1 - t0) / dt_s + 1e-9)) + 1) * dt_s
    xy = np.full((len(grid), len(tracks), 2), np.nan)
    for r, (t, p) in enumerate(tracks):
        inside = (grid >= t[0] - 1e-9) & (grid <= t[-1] + 1e-9)
        xy[inside, r, 0] = np.interp(grid[inside], t, p[:, 0])
        xy[inside, r, 1] = np.interp(grid[inside], t, p[:, 1])
    return grid, xy


def _interpolate(grid: np.ndarray, xy: np.ndarray, t_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Every track's position ``[R, 2]`` at ``t_s`` (NaN where absent) and velocity (m/s, from the grid step)."""
    dt = grid[1] - grid[0] if len(grid) > 1 else OBSERVATION_DT_S
    f = float(np.clip((t_s - grid[0]) / dt, 0, len(grid) - 1))
    i = min(int(f), len(grid) - 2) if len(grid) > 1 else 0
    w = f - i
    a, b = xy[i], xy[min(i + 1, len(grid) - 1)]
    b = np.where(np.isfinite(b), b, a)  # a track's last sample: stand there
    a = np.where(np.isfinite(a), a, b)  # its first: appear there
    return a + w * (b - a), (b - a) / dt


def nearest_person_m(robot: HuskyRobot, crowd: Crowd, reach_m: float = 5.0) -> float:
    """Distance (m) between the chassis and the nearest person's body (pybullet's closest points), inf if none
    is within ``reach_m``; negative when they overlap."""
    best = np.inf
    for i in np.flatnonzero(crowd.present):
        pts = pybullet.getClosestPoints(robot.body, crowd.bodies[i], reach_m, physicsClientId=robot.client)
        if pts:
            best = min(best, min(p[8] for p in pts))
    return float(best)


def people_in_view(crowd: Crowd, pose: tuple[float, float, float], range_m: float = SCAN_RANGE_M) -> np.ndarray:
    """Present people within the laser's range as ``[M, 4]`` (x, y, vx, vy) in the base frame (odometry pose)."""
    pos, vel = crowd.positions(), crowd.velocities()
    ok = np.isfinite(pos[:, 0])
    pos, vel = pos[ok], vel[ok]
    near = np.linalg.norm(pos - np.asarray(pose[:2]), axis=1) < range_m
    if not near.any():
        return np.zeros((0, 4))
    c, s = np.cos(pose[2]), np.sin(pose[2])
    rel_v = vel[near] @ np.array([[c, -s], [s, c]])
    return np.column_stack([to_base(pos[near], pose), rel_v])


class Contacts:
    """A run's contacts with people, updated at each people step: separate contacts (a touch that lasts counts
    once) and the nearest approach of the chassis to a body (m)."""

    def __init__(self) -> None:
        self.count, self.nearest_m, self._touching = 0, float("inf"), False

    def update(self, robot: HuskyRobot, crowd: Crowd) -> float:
        """The gap now (``nearest_person_m``), counted."""
        gap = nearest_person_m(robot, crowd)
        self.nearest_m = min(self.nearest_m, gap)
        self.count += int(gap <= 0.0 and not self._touching)
        self._touching = gap <= 0.0
        return gap
