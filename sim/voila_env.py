"""VOILA's reinforcement-learning environment: the robot's camera in a world, rewarded against one demonstration.

A gymnasium ``Env``. The robot is VOILA's small base (a Jackal's footprint, 0.5 x 0.45 m) carrying
``voila_camera``; its throttle and steering are state, and an action *changes* them (the thesis's action
space), by models/drive.py's rules, which the service's driver shares. The throttle never drops below
``min_throttle``: VOILA's tasks only drive forward, and a first run whose throttle could reach 0, stopped
after 8 k of its 15 k steps, had learned to stand 4 m along the route and collect F, about 0.3 a step,
until the time limit.

The base moves kinematically at the control rate, in 5 substeps each checked against the world's
walls and obstacles on a 5 cm occupancy grid: indoors the terrain's feel, which STERLING's physics
exists for, adds nothing, and pybullet's wheel physics would cost 30 ms a step of the 100 k the thesis
trains for. The camera and the laser still come from pybullet (TinyRenderer, ray casts).

Observation: a dict of ``image`` (the camera, RGB uint8), ``scan`` (the laser, metres, its range where
nothing is in range) and ``action`` (the steering and throttle). The wrappers below turn it into the
policy's state (an autoencoder's latent, frame-stacked, or the scan). The reward is ``DemoReward``'s;
an episode ends on a collision, on losing the demonstration (fewer than 10 matches), at its last
frame, or after ``max_steps`` (truncated). ``info`` carries the true pose for evaluation only.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import gymnasium as gym
import numpy as np

from alignav.models.drive import SCAN_RANGE_M, Controls, ControlState, apply_action, latent_state, scan_state, velocity_command
from alignav.models.geometry import pose2d_matrix, wrap_angle
from alignav.models.voila import DemoReward, Features, RewardSettings, RewardStep, detect, make_detector

from .demonstrate import route_path, voila_camera
from .scene import Scene, pybullet
from .worlds import WorldSpec

FOOTPRINT_M = (0.5, 0.45)  # length, width: a Clearpath Jackal's
SCAN_BEAMS = 64
SCAN_HEIGHT_M = 0.25


@dataclass(frozen=True)
class EnvSettings:
    """controls: how actions steer and throttle (models/drive.py); max_steps: episode length before
    truncation; start_jitter_m / start_jitter_deg: how far a start is drawn from the world's start pose;
    start_along_route: the share of episodes that start instead at a random place along the first 90 % of
    the world's route, heading along it (with the same jitter), so that training meets every corner from
    its first episodes instead of only after it has mastered the corridor before it (evaluation starts at
    the world's start: 0); width, height: the camera image; detector: the reward's local features."""

    controls: Controls = field(default_factory=Controls)
    max_steps: int = 800
    start_jitter_m: float = 0.3
    start_jitter_deg: float = 10.0
    start_along_route: float = 0.0
    width: int = 320  # at 160 x 120 ORB finds too few keypoints to match the phone's view (10 or fewer)
    height: int = 240
    detector: str = "orb"


def occupancy(spec: WorldSpec, cell_m: float = 0.05) -> np.ndarray:
    """bool ``[ny, nx]``: cells a wall, an obstacle or the world's border covers (row 0 at y = 0)."""
    nx, ny = int(np.ceil(spec.size_m[0] / cell_m)), int(np.ceil(spec.size_m[1] / cell_m))
    grid = np.zeros((ny, nx), np.uint8)

    def fill(corners: np.ndarray) -> None:
        cv2.fillPoly(grid, [np.round(corners / cell_m - 0.5).astype(np.int32)], 1)

    def rect(cx: float, cy: float, length: float, width: float, yaw: float) -> np.ndarray:
        c, s = np.cos(yaw), np.sin(yaw)
        local = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * [length / 2, width / 2]
        return local @ np.array([[c, s], [-s, c]]) + [cx, cy]

    for w in spec.walls:
        mid = (np.array(w.start) + np.array(w.end)) / 2
        yaw = np.arctan2(w.end[1] - w.start[1], w.end[0] - w.start[0])
        fill(rect(mid[0], mid[1], w.length() + w.thickness_m, w.thickness_m, yaw))
    for o in spec.obstacles:
        if o.elevation_m > 0.4:  # a poster above the base's height is not in its way
            continue
        if o.kind == "box":
            fill(rect(o.center[0], o.center[1], o.size[0], o.size[1], np.radians(o.yaw_deg)))
        else:
            cv2.circle(grid, (int(o.center[0] / cell_m), int(o.center[1] / cell_m)), int(np.ceil(o.radius / cell_m)), 1, -1)
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = 1
    return grid.astype(bool)


def footprint_points(x: float, y: float, yaw: float, step_m: float = 0.05) -> np.ndarray:
    """Points ``[N, 2]`` on the edge of the base's footprint at a pose."""
    length, width = FOOTPRINT_M
    xs = np.arange(-length / 2, length / 2 + 1e-9, step_m)
    ys = np.arange(-width / 2, width / 2 + 1e-9, step_m)
    edge = np.concatenate([np.column_stack([xs, np.full_like(xs, -width / 2)]), np.column_stack([xs, np.full_like(xs, width / 2)]),
                           np.column_stack([np.full_like(ys, -length / 2), ys]), np.column_stack([np.full_like(ys, length / 2), ys])])
    c, s = np.cos(yaw), np.sin(yaw)
    return edge @ np.array([[c, s], [-s, c]]) + [x, y]


class VoilaEnv(gym.Env):
    """The robot in ``spec`` learning to follow ``demo`` (its frames' features: the demonstration, nothing else)."""

    metadata = {"render_modes": []}

    def __init__(self, spec: WorldSpec, demo: list[Features], settings: EnvSettings | None = None,
                 reward: RewardSettings | None = None, seed: int = 0, score: bool = True):
        """``score=False`` drives without the reward (no keypoints: 0 a step, done only on a collision),
        for the random rollouts the autoencoder learns from."""
        super().__init__()
        self.score = score
        self.spec, self.settings = spec, settings or EnvSettings()
        s = self.settings
        self.scene = Scene(spec, seed=seed, renderer="tiny")
        self.camera = voila_camera(s.width, s.height)
        self.detector = make_detector(s.detector)
        self.reward_fn = DemoReward(demo, reward or RewardSettings())
        self.grid, self.cell_m = occupancy(spec), 0.05
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.observation_space = gym.spaces.Dict({
            "image": gym.spaces.Box(0, 255, (s.height, s.width, 3), np.uint8),
            "scan": gym.spaces.Box(0.0, SCAN_RANGE_M, (SCAN_BEAMS,), np.float32),
            "action": gym.spaces.Box(np.array([-1.0, 0.0], np.float32), np.array([1.0, 1.0], np.float32))})
        self._rng = np.random.default_rng(seed)
        self._route = route_path(spec) if spec.route and self.settings.start_along_route > 0 else None
        self.pose = np.zeros(3)
        self.control = ControlState.start(self.settings.controls)
        self.steps = 0

    # -- the robot ------------------------------------------------------------------------------
    def collides(self, x: float, y: float, yaw: float) -> bool:
        pts = footprint_points(x, y, yaw)
        i = np.floor(pts[:, 0] / self.cell_m).astype(int)
        j = np.floor(pts[:, 1] / self.cell_m).astype(int)
        outside = (i < 0) | (j < 0) | (i >= self.grid.shape[1]) | (j >= self.grid.shape[0])
        return bool(outside.any() or self.grid[np.clip(j, 0, self.grid.shape[0] - 1), np.clip(i, 0, self.grid.shape[1] - 1)].any())

    def move(self, v: float, omega: float) -> bool:
        """Drive at (v m/s, omega rad/s) for one control period, in 5 substeps each checked for a collision;
        stops before the substep that would collide and returns whether one did."""
        dt = 1.0 / self.settings.controls.control_hz / 5
        for _ in range(5):
            x, y, yaw = self.pose
            nxt = np.array([x + v * np.cos(yaw) * dt, y + v * np.sin(yaw) * dt, float(wrap_angle(yaw + omega * dt))])
            if self.collides(*nxt):
                return True
            self.pose = nxt
        return False

    def scan(self) -> np.ndarray:
        x, y, yaw = self.pose
        angles = yaw + np.linspace(-np.pi, np.pi, SCAN_BEAMS, endpoint=False)
        starts = np.column_stack([np.full(SCAN_BEAMS, x), np.full(SCAN_BEAMS, y), np.full(SCAN_BEAMS, SCAN_HEIGHT_M)])
        ends = starts + np.column_stack([np.cos(angles), np.sin(angles), np.zeros(SCAN_BEAMS)]) * SCAN_RANGE_M
        hits = pybullet.rayTestBatch(starts.tolist(), ends.tolist(), physicsClientId=self.scene.client)
        return np.array([h[2] * SCAN_RANGE_M if h[0] >= 0 else SCAN_RANGE_M for h in hits], np.float32)

    def observe(self) -> dict:
        """What the robot senses now (camera, scan, steering and throttle), without scoring it."""
        return self._observe(score=False)[0]

    def _observe(self, score: bool | None = None) -> tuple[dict, Features | None]:
        image = self.scene.render(self.camera, pose2d_matrix(*self.pose))
        obs = {"image": image, "scan": self.scan(), "action": self.control.as_array()}
        return obs, detect(self.detector, image) if (self.score if score is None else score) else None

    # -- gymnasium ------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        s = self.settings
        cx, cy, heading = self._start_place()
        for _ in range(100):  # a start pose near that place, clear of everything
            r, a = s.start_jitter_m * np.sqrt(self._rng.random()), self._rng.uniform(0, 2 * np.pi)
            x, y = cx + r * np.cos(a), cy + r * np.sin(a)
            yaw = heading + np.radians(self._rng.uniform(-s.start_jitter_deg, s.start_jitter_deg))
            if not self.collides(x, y, yaw):
                break
        else:
            raise RuntimeError(f"no collision-free start within {s.start_jitter_m} m of ({cx:.1f}, {cy:.1f})")
        self.pose = np.array([x, y, yaw])
        self.control, self.steps = ControlState.start(s.controls), 0
        obs, features = self._observe()
        frame = self.reward_fn.reset(features) if features is not None else 0
        return obs, {"pose": self.pose.copy(), "frame": frame}

    def _start_place(self) -> tuple[float, float, float]:
        """The world's start (x, y, heading), or for ``start_along_route`` of episodes a place along its route."""
        start = self.spec.start
        if self._route is None or self._rng.random() >= self.settings.start_along_route:
            return start.center[0], start.center[1], float(np.radians(start.yaw_deg))
        i = int(self._rng.integers(0, int(0.9 * (len(self._route) - 1))))
        ahead = self._route[min(i + 10, len(self._route) - 1)] - self._route[i]
        return float(self._route[i][0]), float(self._route[i][1]), float(np.arctan2(ahead[1], ahead[0]))

    def step(self, action):
        s = self.settings
        self.control, steer_change = apply_action(self.control, action, s.controls)
        collided = self.move(*velocity_command(self.control, s.controls))
        self.steps += 1
        obs, features = self._observe()
        r = self.reward_fn.step(features, steer_change, collided) if features is not None else \
            RewardStep(-10.0 if collided else 0.0, collided, 0, 0, 0.0, 0.0, "collision" if collided else "")
        truncated = not r.done and self.steps >= s.max_steps
        info = {"pose": self.pose.copy(), "frame": r.frame, "matches": r.matches, "reason": r.reason or
                ("time" if truncated else ""), "collided": collided}
        return obs, float(r.reward), bool(r.done), bool(truncated), info

    def close(self) -> None:
        self.scene.close()


class TaskMix(gym.Env):
    """Several (world, demonstration) environments as one: each episode runs in one of them, drawn at random
    (the road experiment trains on two tracks). Observations, actions and rewards are each one's own."""

    metadata = {"render_modes": []}

    def __init__(self, envs: list[VoilaEnv], seed: int = 0):
        super().__init__()
        if not envs:
            raise ValueError("no environments to mix")
        self.envs, self.current = envs, envs[0]
        self.action_space, self.observation_space = envs[0].action_space, envs[0].observation_space
        self._rng = np.random.default_rng(seed)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self.current = self.envs[int(self._rng.integers(len(self.envs)))]
        obs, info = self.current.reset(seed=None if seed is None else seed, options=options)
        return obs, info | {"world": self.current.spec.name}

    def step(self, action):
        obs, reward, done, truncated, info = self.current.step(action)
        return obs, reward, done, truncated, info | {"world": self.current.spec.name}

    def close(self) -> None:
        for env in self.envs:
            env.close()


class LatentState(gym.Wrapper):
    """The policy's state from an image encoder: the latents of the last ``stack`` views, the last action and
    the throttle and steering state (actions change them, so the state must say where they are)."""

    def __init__(self, env: gym.Env, encode, latent_dim: int, stack: int = 3):
        super().__init__(env)
        self.encode, self.stack = encode, stack
        self._latents: list[np.ndarray] = []
        self._last_action = np.zeros(2, np.float32)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (latent_dim * stack + 4,), np.float32)

    def _state(self, obs: dict) -> np.ndarray:
        return latent_state(self._latents, self._last_action, ControlState(*(float(v) for v in obs["action"])))

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        z = np.asarray(self.encode(obs["image"]), np.float32)
        self._latents = [z] * self.stack
        self._last_action = np.zeros(2, np.float32)
        return self._state(obs), info

    def step(self, action):
        obs, reward, done, truncated, info = self.env.step(action)
        self._latents = self._latents[1:] + [np.asarray(self.encode(obs["image"]), np.float32)]
        self._last_action = np.clip(np.asarray(action, np.float32), -1, 1)
        return self._state(obs), reward, done, truncated, info


class ScanState(gym.Wrapper):
    """The LiDAR variant's state: the laser scan (scaled to [0, 1]), the last action and the throttle and steering."""

    def __init__(self, env: gym.Env):
        super().__init__(env)
        self._last_action = np.zeros(2, np.float32)
        self.observation_space = gym.spaces.Box(-1.0, 1.0, (SCAN_BEAMS + 4,), np.float32)

    def _state(self, obs: dict) -> np.ndarray:
        return scan_state(obs["scan"], SCAN_RANGE_M, self._last_action, ControlState(*(float(v) for v in obs["action"])))

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._last_action = np.zeros(2, np.float32)
        return self._state(obs), info

    def step(self, action):
        obs, reward, done, truncated, info = self.env.step(action)
        self._last_action = np.clip(np.asarray(action, np.float32), -1, 1)
        return self._state(obs), reward, done, truncated, info
