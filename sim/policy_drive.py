"""A simulated robot that drives with the server's deployed VOILA policy, as a real one would: each step it
sends its camera frame (or, for the LiDAR policy, its laser scan) to ``POST /v1/act`` and drives the command
that comes back for one control period.

The robot is VOILA's (the training environment's base and camera, sim/voila_env.py), started where the
world's route starts, with the same start jitter as training. The first frame of a drive says ``reset``, so
the server starts the robot's state afresh. Each step is reported to ``on_step`` (the UI draws it; the
command line prints it as a JSON line), and the drive ends at a collision, after ``max_steps``, within
``goal_radius_m`` of the route's end (when the world has a route), or when ``stop`` is set.
"""

from __future__ import annotations

import json
import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import httpx
import numpy as np

from alignav.models.drive import hausdorff_m
from alignav.models.errors import AlignavError

from .demonstrate import route_path
from .voila_env import EnvSettings, VoilaEnv
from .worlds import load_world

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PolicyDriveConfig:
    server: str  # the alignav server, http(s)://HOST:PORT
    token: str  # a robot (or admin) token
    world: str  # built-in name or a world file
    robot: str = "voila-sim"  # its name on the server: its drive state there is its own
    seed: int = 0  # the start pose's jitter
    max_steps: int = 1500  # control periods (10 Hz)
    goal_radius_m: float = 1.0
    timeout_s: float = 30.0  # for one answer


def drive_policy(cfg: PolicyDriveConfig, on_step: Callable[[dict], None] | None = None,
                 stop: threading.Event | None = None) -> dict:
    """Drive until the end; returns the summary: steps, path, whether it collided or reached the route's end,
    the policy that drove, and the Hausdorff distance (m) to the world's route when it has one."""
    spec = load_world(cfg.world)
    route = route_path(spec) if spec.route else None
    headers = {"Authorization": f"Bearer {cfg.token}"}
    path, collided, reached, policy, steps = [], False, False, None, 0
    with httpx.Client(base_url=cfg.server.rstrip("/"), headers=headers, timeout=cfg.timeout_s) as http:
        width, height = _camera_of_deployed(http)
        env = VoilaEnv(spec, [], EnvSettings(max_steps=cfg.max_steps, width=width, height=height), seed=cfg.seed,
                       score=False)
        try:
            obs, info = env.reset(seed=cfg.seed)
            path.append(info["pose"][:2].tolist())
            ask = _Asker(http, cfg.robot)
            for steps in range(1, cfg.max_steps + 1):
                if stop is not None and stop.is_set():
                    break
                command = ask(obs, reset=steps == 1)
                policy = command["policy_id"]
                collided = env.move(command["v"], command["omega"])
                obs = env.observe()
                pose = env.pose.copy()
                path.append([float(pose[0]), float(pose[1])])
                reached = route is not None and bool(np.linalg.norm(pose[:2] - route[-1]) < cfg.goal_radius_m)
                if on_step is not None:
                    on_step({"step": steps, "pose": [round(float(v), 4) for v in pose], "v": command["v"],
                             "omega": command["omega"], "policy_id": policy, "collided": collided, "reached_end": reached})
                if collided or reached:
                    break
        finally:
            env.close()
    out = {"world": spec.name, "robot": cfg.robot, "policy_id": policy, "steps": steps, "collided": collided,
           "reached_end": reached, "path": np.round(np.array(path), 3).tolist()}
    if route is not None:
        out["hausdorff_m"] = hausdorff_m(np.array(path), route)
    return out


def _camera_of_deployed(http: httpx.Client) -> tuple[int, int]:
    """The camera size the deployed policy learned with (the robot renders at it: the server would scale it)."""
    r = http.get("/v1/policy-deployments/active")
    if r.status_code != 200:
        raise AlignavError(f"no policy to drive with: HTTP {r.status_code}: {r.text[:200]}")
    r = http.get(f"/v1/policies/{r.json()['policy_id']}")
    if r.status_code != 200:
        raise AlignavError(f"the deployed policy: HTTP {r.status_code}: {r.text[:200]}")
    width, height = r.json()["config"].get("camera", (320, 240))
    return int(width), int(height)


class _Asker:
    """Asks the server for a command: with the camera frame (JPEG), or with the scan once the server said the
    deployed policy drives from the laser (and back to frames if a redeployment drives from the camera)."""

    def __init__(self, http: httpx.Client, robot: str):
        self.http, self.robot, self.send_scan = http, robot, False

    def _post(self, obs: dict, reset: bool) -> httpx.Response:
        params = {"robot": self.robot, "reset": str(reset).lower()}
        if self.send_scan:
            return self.http.post("/v1/act", params=params, content=json.dumps({"scan": obs["scan"].tolist()}),
                                  headers={"content-type": "application/json"})
        _, jpeg = cv2.imencode(".jpg", cv2.cvtColor(obs["image"], cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 90])
        return self.http.post("/v1/act", params=params, content=jpeg.tobytes(), headers={"content-type": "image/jpeg"})

    def __call__(self, obs: dict, reset: bool) -> dict:
        r = self._post(obs, reset)
        if r.status_code == 400 and ("drives from the laser" in r.text or "drives from the camera" in r.text):
            self.send_scan = "drives from the laser" in r.text
            r = self._post(obs, reset)
        if r.status_code != 200:
            try:
                detail = r.json().get("detail", r.text)
            except ValueError:
                detail = r.text
            raise AlignavError(f"the server refused the frame: HTTP {r.status_code}: {detail}")
        return r.json()
