"""Social navigation's data and measures (dissertation chapter 5), on arrays.

- What a robot in a walking person's place would sense: a 2-D laser scan of the people around
  (``circle_scan``) and of any static geometry given as segments, in that person's frame.
- A demonstration state from a recorded track (``demonstrations_from_tracks``): the scan, the person's
  velocity, the relative goal 8 to 10 m ahead on their own future track; the behaviour: their path from
  here to that goal, their next 8 s of positions and their (v, omega) over it.
- The measures of compliance: d = the Hausdorff distance between a planner's plan and the demonstrated
  path, alpha(epsilon) = the fraction of states with d <= epsilon, and its CDF; and the closed-loop
  measures of a run among people (``run_measures``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SCAN_BEAMS = 360  # the simulated robot's laser: beams from -pi, counter-clockwise
SCAN_RANGE_M = 12.0
PERSON_RADIUS_M = 0.25  # a person's body as the laser sees it
GOAL_AHEAD_M = (8.0, 10.0)  # the relative goal: the first point of one's own future track this far away
FUTURE_S = 8.0  # the behaviour: the next 8 s
PERSONAL_SPACE_M = 0.5
BEV_RES_M, BEV_HALF_M = 0.05, 10.0  # bird's-eye rasters: 0.05 m cells over +-10 m round the robot (SCAND's)
BEV_CELLS = int(round(2 * BEV_HALF_M / BEV_RES_M))
ALPHA_EPSILONS_M = (0.5, 1.0, 2.0, 3.0)
HISTORY_S = (0.5, 1.0, 1.5, 2.0)  # the past scans kept with each state: the last 2 s at 2 Hz (the thesis's BC input)


def beam_angles(beams: int = SCAN_BEAMS) -> np.ndarray:
    return -np.pi + 2 * np.pi * np.arange(beams) / beams


def circle_scan(origin: np.ndarray, heading_rad: float, centres: np.ndarray, radius_m: float | np.ndarray = PERSON_RADIUS_M,
                segments: np.ndarray | None = None, beams: int = SCAN_BEAMS, range_m: float = SCAN_RANGE_M) -> np.ndarray:
    """Ranges (m) ``[beams]`` from ``origin`` (world, m) of a laser facing ``heading_rad``, to the nearest of
    the circles ``centres [M, 2]`` and ``segments [S, 2, 2]``; inf where nothing is within ``range_m``."""
    angles = beam_angles(beams) + heading_rad
    d = np.column_stack([np.cos(angles), np.sin(angles)])  # [B, 2]
    ranges = np.full(beams, np.inf)
    centres = np.asarray(centres, dtype=np.float64).reshape(-1, 2)
    if len(centres):
        oc = centres - origin  # [M, 2]
        along = d @ oc.T  # [B, M]
        r = np.broadcast_to(np.asarray(radius_m, dtype=np.float64), (len(centres),))
        miss2 = (oc * oc).sum(1)[None] - along ** 2
        half = np.sqrt(np.maximum(r[None] ** 2 - miss2, 0.0))
        t = np.where((miss2 <= r[None] ** 2) & (along - half > 0), along - half, np.inf)
        ranges = np.minimum(ranges, t.min(1))
    if segments is not None and len(segments):
        seg = np.asarray(segments, dtype=np.float64).reshape(-1, 2, 2)
        a, e = seg[:, 0] - origin, seg[:, 1] - seg[:, 0]  # ray o + t d meets a + u e
        denom = d[:, 0:1] * e[None, :, 1] - d[:, 1:2] * e[None, :, 0]  # cross(d, e) [B, S]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (a[None, :, 0] * e[None, :, 1] - a[None, :, 1] * e[None, :, 0]) / denom
            u = (a[None, :, 0] * d[:, 1:2] - a[None, :, 1] * d[:, 0:1]) / denom
        t = np.where((np.abs(denom) > 1e-12) & (t > 0) & (u >= 0) & (u <= 1), t, np.inf)
        ranges = np.minimum(ranges, t.min(1))
    return np.where(ranges <= range_m, ranges, np.inf)


def bev_raster(points_xy: np.ndarray) -> np.ndarray:
    """bool ``[BEV_CELLS, BEV_CELLS]`` bird's-eye raster of obstacle points (ego frame, m): row along y (row 0 at
    -BEV_HALF_M), column along x; points outside the square are left out."""
    p = np.asarray(points_xy, dtype=np.float64).reshape(-1, 2)
    rc = np.floor((p[:, ::-1] + BEV_HALF_M) / BEV_RES_M).astype(np.int64)
    ok = np.all((rc >= 0) & (rc < BEV_CELLS), axis=1) & np.all(np.isfinite(p), axis=1)
    out = np.zeros((BEV_CELLS, BEV_CELLS), bool)
    out[rc[ok, 0], rc[ok, 1]] = True
    return out


def pack_bev(raster: np.ndarray) -> np.ndarray:
    """A raster as ``BEV_CELLS**2 / 8`` bytes (stored so; ``unpack_bev`` inverts)."""
    return np.packbits(np.asarray(raster, bool).ravel())


def unpack_bev(bits: np.ndarray) -> np.ndarray:
    """``[..., bytes]`` packed rasters back to bool ``[..., BEV_CELLS, BEV_CELLS]``."""
    bits = np.asarray(bits, np.uint8)
    flat = np.unpackbits(bits, axis=-1)[..., :BEV_CELLS * BEV_CELLS]
    return flat.reshape(*bits.shape[:-1], BEV_CELLS, BEV_CELLS).astype(bool)


def scan_points(scan: np.ndarray) -> np.ndarray:
    """A scan's hits ``[M, 2]`` (ego frame, m), its beams from -pi as ``beam_angles``."""
    from .planner import scan_to_points
    return scan_to_points(np.asarray(scan, dtype=np.float64), beam_angles(len(scan)), np.inf)


def to_frame(points_world: np.ndarray, origin: np.ndarray, heading_rad: float) -> np.ndarray:
    """World points ``[..., 2]`` in the frame at ``origin`` facing ``heading_rad`` (x ahead, y left)."""
    c, s = np.cos(heading_rad), np.sin(heading_rad)
    rel = np.asarray(points_world, dtype=np.float64) - origin
    return np.stack([rel[..., 0] * c + rel[..., 1] * s, -rel[..., 0] * s + rel[..., 1] * c], axis=-1)


def unicycle_commands(xy: np.ndarray, dt_s: float) -> np.ndarray:
    """(v, omega) ``[T-1, 2]`` (m/s, rad/s) that a differential-drive robot would need to follow positions
    ``[T, 2]`` sampled ``dt_s`` apart (heading = direction of travel; a standstill keeps the last heading)."""
    step = np.diff(xy, axis=0)
    v = np.linalg.norm(step, axis=1) / dt_s
    heading = np.arctan2(step[:, 1], step[:, 0])
    for i in range(1, len(heading)):
        if v[i] < 0.05:
            heading[i] = heading[i - 1]
    omega = np.concatenate([[0.0], np.angle(np.exp(1j * np.diff(heading))) / dt_s])
    return np.column_stack([v, omega])


@dataclass
class SocialDemos:
    """Demonstration states, one row each (ego frame: x ahead, y left, metres). Paths to the goal differ in
    length, so they are kept flat with offsets: state i's is ``path[path_start[i]:path_start[i + 1]]``."""

    scene: np.ndarray  # [N] str
    person: np.ndarray  # [N] int
    t_s: np.ndarray  # [N]
    scan: np.ndarray  # [N, beams] m, inf = nothing
    velocity: np.ndarray  # [N, 2] (v, omega) now
    goal: np.ndarray  # [N, 2] the relative goal
    future: np.ndarray  # [N, F, 2] the next FUTURE_S of positions (NaN past the track's end)
    commands: np.ndarray  # [N, F, 2] (v, omega) over it (NaN past the end)
    path: np.ndarray  # [P, 2] flat paths from now to the goal
    path_start: np.ndarray  # [N + 1]
    people: np.ndarray  # [Q, 4] flat: the others' positions and velocities (x, y, vx, vy) in the ego frame
    people_start: np.ndarray  # [N + 1]
    bev: np.ndarray  # [N, BEV_CELLS**2 / 8] packed bird's-eye rasters (``unpack_bev``): the laser's hits, or a cloud's
    history: np.ndarray  # [N, H, beams] the scans HISTORY_S before now (the earliest one before a track began)
    history_pose: np.ndarray  # [N, H, 3] where each was taken: (x, y, heading) in this state's ego frame

    def __len__(self) -> int:
        return len(self.person)

    def path_of(self, i: int) -> np.ndarray:
        return self.path[self.path_start[i]:self.path_start[i + 1]]

    def people_of(self, i: int) -> np.ndarray:
        return self.people[self.people_start[i]:self.people_start[i + 1]]

    def select(self, rows: np.ndarray) -> SocialDemos:
        rows = np.asarray(rows, dtype=np.int64)
        paths = [self.path_of(i) for i in rows]
        people = [self.people_of(i) for i in rows]
        return SocialDemos(self.scene[rows], self.person[rows], self.t_s[rows], self.scan[rows], self.velocity[rows],
                           self.goal[rows], self.future[rows], self.commands[rows],
                           np.concatenate(paths) if paths else np.zeros((0, 2)), _offsets(paths),
                           np.concatenate(people) if people else np.zeros((0, 4)), _offsets(people), self.bev[rows],
                           self.history[rows], self.history_pose[rows])

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}

    @classmethod
    def from_arrays(cls, arrays) -> SocialDemos:
        return cls(**{k: np.asarray(arrays[k]) for k in cls.__dataclass_fields__})


def _offsets(pieces: list[np.ndarray]) -> np.ndarray:
    return np.concatenate([[0], np.cumsum([len(p) for p in pieces])]).astype(np.int64)


def demonstrations_from_tracks(scene: str, tracks: list[tuple[int, np.ndarray, np.ndarray]], dt_s: float,
                               stride: int = 1, segments: np.ndarray | None = None) -> SocialDemos:
    """Every state of every track ``(person, t [T], xy [T, 2])`` (sampled ``dt_s`` apart) that has a previous
    observation (for its velocity) and reaches a point GOAL_AHEAD_M away later on: each walking person is a
    demonstrator, the others (interpolated to the same instant) are the people around. ``stride``: take
    every stride-th state of a track."""
    horizon = int(round(FUTURE_S / dt_s))
    rows: dict[str, list] = {k: [] for k in ("person", "t", "scan", "vel", "goal", "future", "cmd", "hist", "hist_pose")}
    paths, people = [], []
    for k, (person, t, xy) in enumerate(tracks):
        cmds = unicycle_commands(xy, dt_s) if len(xy) > 1 else np.zeros((0, 2))
        for i in range(1, len(xy) - 1, stride):
            dist = np.linalg.norm(xy[i + 1:] - xy[i], axis=1)
            far = np.flatnonzero(dist >= GOAL_AHEAD_M[0])
            if len(far) == 0 or dist[far[0]] > GOAL_AHEAD_M[1]:
                continue
            g = i + 1 + far[0]
            step = xy[i + 1] - xy[i]
            heading = float(np.arctan2(step[1], step[0])) if np.linalg.norm(step) > 0.02 else \
                float(np.arctan2(*(xy[g] - xy[i])[::-1]))
            others = _others_at(tracks, k, float(t[i]), dt_s)
            rows["person"].append(person)
            rows["t"].append(float(t[i]))
            rows["scan"].append(circle_scan(xy[i], heading, others[:, :2], segments=segments))
            rows["vel"].append(cmds[i - 1])
            rows["goal"].append(to_frame(xy[g], xy[i], heading))
            fut = np.full((horizon, 2), np.nan)
            ahead = xy[i + 1:i + 1 + horizon]
            fut[:len(ahead)] = to_frame(ahead, xy[i], heading)
            rows["future"].append(fut)
            cmd = np.full((horizon, 2), np.nan)
            c = cmds[i:i + horizon]
            cmd[:len(c)] = c
            rows["cmd"].append(cmd)
            paths.append(to_frame(xy[i:g + 1], xy[i], heading))
            scans, poses = [], []
            for back in HISTORY_S:
                when = max(float(t[i]) - back, float(t[0]))
                p_xy, p_heading = _pose_on_track(t, xy, when, heading)
                scans.append(circle_scan(p_xy, p_heading, _others_at(tracks, k, when, dt_s)[:, :2], segments=segments))
                poses.append([*to_frame(p_xy, xy[i], heading), p_heading - heading])
            rows["hist"].append(scans)
            rows["hist_pose"].append(poses)
            rel = np.column_stack([to_frame(others[:, :2], xy[i], heading),
                                   to_frame(others[:, 2:] + xy[i], xy[i], heading)]) if len(others) else np.zeros((0, 4))
            people.append(rel)
    n = len(rows["person"])
    if n == 0:  # no walker reaches a goal ahead: no state, in the arrays' shapes
        return _empty_demos(scene, SCAN_BEAMS, horizon)
    return SocialDemos(np.array([scene] * n), np.array(rows["person"], dtype=np.int64), np.array(rows["t"]),
                       np.array(rows["scan"]).reshape(n, -1), np.array(rows["vel"]).reshape(n, 2),
                       np.array(rows["goal"]).reshape(n, 2), np.array(rows["future"]).reshape(n, horizon, 2),
                       np.array(rows["cmd"]).reshape(n, horizon, 2),
                       np.concatenate(paths) if paths else np.zeros((0, 2)), _offsets(paths),
                       np.concatenate(people) if people else np.zeros((0, 4)), _offsets(people),
                       np.array([pack_bev(bev_raster(scan_points(sc))) for sc in rows["scan"]],
                                np.uint8).reshape(n, BEV_CELLS * BEV_CELLS // 8),
                       np.array(rows["hist"], np.float32).reshape(n, len(HISTORY_S), -1),
                       np.array(rows["hist_pose"]).reshape(n, len(HISTORY_S), 3))


def _pose_on_track(t: np.ndarray, xy: np.ndarray, when: float, fallback_heading: float) -> tuple[np.ndarray, float]:
    """Position (interpolated) and heading (direction of travel; ``fallback_heading`` when standing) at ``when``."""
    at = np.array([np.interp(when, t, xy[:, 0]), np.interp(when, t, xy[:, 1])])
    j = int(np.clip(np.searchsorted(t, when, side="right") - 1, 0, len(t) - 2))
    step = xy[j + 1] - xy[j]
    return at, float(np.arctan2(step[1], step[0])) if np.linalg.norm(step) > 0.02 else fallback_heading


CLOUD_Z_RANGE_M = (-0.3, 1.5)  # of a cloud, the points between these heights about the sensor are obstacles


def obstacle_points(points_xyz: np.ndarray, z_range_m: tuple[float, float] = CLOUD_Z_RANGE_M) -> np.ndarray:
    """A 3-D cloud's finite points ``[M, 3]`` whose height lies in ``z_range_m`` (the ground and what is
    overhead left out)."""
    p = np.asarray(points_xyz, dtype=np.float64).reshape(-1, 3)
    return p[np.all(np.isfinite(p), axis=1) & (p[:, 2] >= z_range_m[0]) & (p[:, 2] <= z_range_m[1])]


def scan_from_points(points_xyz: np.ndarray, z_range_m: tuple[float, float] = CLOUD_Z_RANGE_M, beams: int = SCAN_BEAMS,
                     range_m: float = SCAN_RANGE_M) -> np.ndarray:
    """A 3-D cloud (sensor frame, m) flattened to a 2-D scan: per beam the nearest of its ``obstacle_points``;
    inf where none is within ``range_m``."""
    p = obstacle_points(points_xyz, z_range_m)
    r = np.hypot(p[:, 0], p[:, 1])
    keep = (r > 0.05) & (r <= range_m)
    p, r = p[keep], r[keep]
    out = np.full(beams, np.inf)
    beam = np.round((np.arctan2(p[:, 1], p[:, 0]) + np.pi) / (2 * np.pi) * beams).astype(np.int64) % beams
    np.minimum.at(out, beam, r)
    return out


def demonstrations_from_odometry(scene: str, t_s: np.ndarray, pose: np.ndarray, twist: np.ndarray, scan_t_s: np.ndarray,
                                 scans: np.ndarray, every_s: float = 0.5, goal_beyond_m: float = 10.0,
                                 dt_s: float = 0.4, bevs: np.ndarray | None = None) -> SocialDemos:
    """States of a driven robot (SCAND, or a teleoperated run): every ``every_s`` a scan ``[beams]`` (the nearest
    one in time), the odometry pose ``[T, 3]`` and twist ``[T, 2]`` (v, omega) interpolated at its time; the goal
    is the first later pose more than ``goal_beyond_m`` away, the path the poses up to it, the future the next
    FUTURE_S of poses and commands sampled ``dt_s`` apart. States with no such goal (the run's last metres) are
    left out. No people are tracked in such a run: ``people`` is empty. ``bevs`` (packed rasters, one per scan;
    a point cloud's) replace the rasters of the scans' hits."""
    horizon = int(round(FUTURE_S / dt_s))
    t_s, pose, twist = np.asarray(t_s, float), np.asarray(pose, float), np.asarray(twist, float)
    yaw = np.unwrap(pose[:, 2])
    rows: dict[str, list] = {k: [] for k in ("t", "scan", "vel", "goal", "future", "cmd", "bev", "hist", "hist_pose")}
    paths = []
    if len(t_s) < 2 or len(scan_t_s) == 0:
        return _empty_demos(scene, scans.shape[1] if scans.ndim == 2 else SCAN_BEAMS, horizon)

    def at(times):
        times = np.asarray(times, float)
        xy = np.column_stack([np.interp(times, t_s, pose[:, 0]), np.interp(times, t_s, pose[:, 1])])
        return xy, np.interp(times, t_s, yaw), np.column_stack([np.interp(times, t_s, twist[:, 0]),
                                                               np.interp(times, t_s, twist[:, 1])])
    for now in np.arange(max(t_s[0], scan_t_s[0]), t_s[-1], every_s):
        xy, heading, vel = at([now])
        later = np.flatnonzero(t_s > now)
        far = later[np.linalg.norm(pose[later, :2] - xy[0], axis=1) > goal_beyond_m]
        if len(far) == 0:
            continue
        g = int(far[0])
        k = int(np.argmin(np.abs(scan_t_s - now)))
        ahead = now + dt_s * np.arange(1, horizon + 1)
        fxy, _, fcmd = at(ahead)
        past_end = ahead > t_s[-1]
        fut = to_frame(fxy, xy[0], heading[0])
        fut[past_end], fcmd[past_end] = np.nan, np.nan
        rows["t"].append(now)
        rows["scan"].append(scans[k])
        rows["bev"].append(bevs[k] if bevs is not None else pack_bev(bev_raster(scan_points(scans[k]))))
        rows["vel"].append(vel[0])
        rows["goal"].append(to_frame(pose[g, :2], xy[0], heading[0]))
        rows["future"].append(fut)
        rows["cmd"].append(fcmd)
        inside = later[later <= g]
        paths.append(to_frame(np.vstack([xy, pose[inside, :2]]), xy[0], heading[0]))
        past = np.maximum(now - np.asarray(HISTORY_S), max(t_s[0], scan_t_s[0]))
        pxy, pheading, _ = at(past)
        rows["hist"].append([scans[int(np.argmin(np.abs(scan_t_s - w)))] for w in past])
        rows["hist_pose"].append(np.column_stack([to_frame(pxy, xy[0], heading[0]), pheading - heading[0]]))
    n = len(rows["t"])
    if n == 0:
        return _empty_demos(scene, scans.shape[1], horizon)
    return SocialDemos(np.array([scene] * n), np.zeros(n, np.int64), np.array(rows["t"]), np.array(rows["scan"]),
                       np.array(rows["vel"]), np.array(rows["goal"]), np.array(rows["future"]), np.array(rows["cmd"]),
                       np.concatenate(paths), _offsets(paths), np.zeros((0, 4)), np.zeros(n + 1, np.int64),
                       np.array(rows["bev"], np.uint8), np.array(rows["hist"], np.float32), np.array(rows["hist_pose"]))


def _empty_demos(scene: str, beams: int, horizon: int) -> SocialDemos:
    return SocialDemos(np.array([], dtype=str), np.zeros(0, np.int64), np.zeros(0), np.zeros((0, beams)), np.zeros((0, 2)),
                       np.zeros((0, 2)), np.zeros((0, horizon, 2)), np.zeros((0, horizon, 2)), np.zeros((0, 2)),
                       np.zeros(1, np.int64), np.zeros((0, 4)), np.zeros(1, np.int64),
                       np.zeros((0, BEV_CELLS * BEV_CELLS // 8), np.uint8), np.zeros((0, len(HISTORY_S), beams), np.float32),
                       np.zeros((0, len(HISTORY_S), 3)))


def concatenate_demos(parts: list[SocialDemos]) -> SocialDemos:
    """One set of demonstrations from several (their flat paths and people re-offset)."""
    parts = [p for p in parts if len(p)]
    if not parts:
        return _empty_demos("", SCAN_BEAMS, int(round(FUTURE_S / 0.4)))
    paths = [p.path_of(i) for p in parts for i in range(len(p))]
    people = [p.people_of(i) for p in parts for i in range(len(p))]
    cat = lambda name: np.concatenate([getattr(p, name) for p in parts])  # noqa: E731
    return SocialDemos(cat("scene"), cat("person"), cat("t_s"), cat("scan"), cat("velocity"), cat("goal"), cat("future"),
                       cat("commands"), np.concatenate(paths), _offsets(paths),
                       np.concatenate(people) if people else np.zeros((0, 4)), _offsets(people), cat("bev"),
                       cat("history"), cat("history_pose"))


def _others_at(tracks, me: int, t_s: float, dt_s: float) -> np.ndarray:
    """The other people present at ``t_s``: ``[M, 4]`` world (x, y, vx, vy)."""
    out = []
    for k, (_, t, xy) in enumerate(tracks):
        if k == me or len(t) < 2 or not (t[0] <= t_s <= t[-1]):
            continue
        j = min(int(np.searchsorted(t, t_s, side="right")) - 1, len(t) - 2)
        w = (t_s - t[j]) / (t[j + 1] - t[j])
        out.append([*(xy[j] + w * (xy[j + 1] - xy[j])), *((xy[j + 1] - xy[j]) / (t[j + 1] - t[j]))])
    return np.array(out).reshape(-1, 4)


def densify(path: np.ndarray, step_m: float = 0.1) -> np.ndarray:
    """Points every ``step_m`` along a polyline (so a Hausdorff distance sees its segments, not its vertices)."""
    path = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    if len(path) < 2:
        return path
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    at = np.append(np.arange(0.0, s[-1], step_m), s[-1])
    return np.column_stack([np.interp(at, s, path[:, 0]), np.interp(at, s, path[:, 1])])


def alpha(distances_m: np.ndarray, epsilons_m=ALPHA_EPSILONS_M) -> dict[str, float]:
    """alpha(epsilon): the fraction of states whose distance to the demonstration is at most epsilon."""
    d = np.asarray(distances_m, dtype=np.float64)
    return {f"{e:.1f}": float(np.mean(d <= e)) if len(d) else float("nan") for e in epsilons_m}


def alpha_curve(distances_m: np.ndarray, max_m: float = 5.0, points: int = 101) -> tuple[np.ndarray, np.ndarray]:
    """alpha over epsilon in [0, max_m]: the CDF of the distances (the thesis's compliance curves)."""
    eps = np.linspace(0.0, max_m, points)
    d = np.sort(np.asarray(distances_m, dtype=np.float64))
    return eps, np.searchsorted(d, eps, side="right") / max(len(d), 1)


def run_measures(robot_xy: np.ndarray, people_xy: np.ndarray, dt_s: float, robot_radius_m: float,
                 person_radius_m: float = PERSON_RADIUS_M) -> dict[str, float]:
    """Of one closed-loop run (robot ``[T, 2]``, people ``[T, P, 2]``, NaN where a person is absent): the
    minimum centre-to-body distance to a person (m) and the time (s) anyone was inside a person's personal
    space (PERSONAL_SPACE_M from their body to the robot's body)."""
    if people_xy.size == 0:
        return {"min_person_distance_m": float("inf"), "personal_space_s": 0.0}
    gap = np.linalg.norm(people_xy - robot_xy[:, None, :], axis=2) - robot_radius_m - person_radius_m
    gap = np.where(np.isfinite(gap), gap, np.inf)
    return {"min_person_distance_m": float(gap.min()), "personal_space_s": float((gap.min(1) < PERSONAL_SPACE_M).sum() * dt_s)}
