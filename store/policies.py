"""VOILA in the service: demonstrations, the policies learned from them, which policy robots drive with,
and driving: a camera frame (or a laser scan) in, a velocity command out.

``service.policies`` (a ``PolicyStore``) is this module's one object; the HTTP routes and the workers call it
as they call the rest of the service layer. Rules it keeps:

- a demonstration is read through once on upload (every frame decoded, ``store.demos``), so a corrupt or
  empty video, or a bag without one image topic, is a 400 and stores nothing; the same bytes twice are one
  demonstration;
- a policy names a demonstration and a built-in world (by name: a request never names a server path), and a
  method (``voila``, ``voila_lidar``); its training job makes an immutable artifact, resumable after a kill;
- a robot drives with the active policy deployment (append-only, rollback like cost models'); each named
  robot has its own driver state (the last 3 views, the last action, the steering and throttle), which
  starts afresh when the deployment changes or the robot asks (``reset``). State lives in this process: a
  robot that moves between replicas starts a new drive there.
"""

from __future__ import annotations

import importlib.util
import json
import logging
import shutil
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
from sqlalchemy import select, update

from alignav.models.drive import SCAN_RANGE_M, PolicyDriver
from alignav.models.errors import ModelError
from alignav.models.voila_config import VOILA_METHODS, VoilaConfig

from . import history
from .db import Demonstration, Job, Policy, PolicyDeployment, new_id
from .demos import IMAGE_SUFFIXES, VIDEO_SUFFIXES, read_demo_frames
from .errors import BadInput, Conflict, InvalidRequest, NotFound
from .images import decode_image

if TYPE_CHECKING:
    from .service import Service

log = logging.getLogger(__name__)

MIN_DEMO_FRAMES = 10  # fewer is no route: the reward retrieves along the demonstration, 3 frames ahead
STRIP_FRAMES = 8
DEMO_FILE = "demo"  # + the upload's video suffix, or .bag / .mcap
PATH_FILE = "path.json"  # a simulated demonstration's true path (evaluation only)


@dataclass(frozen=True)
class ServedPolicy:
    """What the service loads of a policy artifact: the actor, the image encoder (None for the scan policy),
    the camera size it learned with (width, height), the scan length and range it reads."""
    policy_id: str
    version: int
    method: str
    actor: Any  # models.actor.ActorNet
    rae: Any | None  # models.rae.RegularisedAutoencoder
    camera: tuple[int, int]
    scan_beams: int
    scan_range_m: float


class PolicyStore:
    def __init__(self, service: Service, keep_robots: int = 256):
        self.service = service
        self.sessions, self.artifacts = service.sessions, service.artifacts
        self._lock = threading.Lock()
        self._served: tuple[int, ServedPolicy] | None = None  # (policy deployment seq, its loaded policy)
        self._active = history.ActiveDeployment(self.active)
        self._drivers: OrderedDict[str, tuple[int, PolicyDriver, threading.Lock]] = OrderedDict()
        self._keep_robots = keep_robots

    # ------------------------------------------------------------------ demonstrations
    def add_demonstration(self, upload: Path, name: str, sha256: str, filename: str = "", topic: str | None = None,
                          world: str | None = None, true_path: Path | None = None,
                          demo_id: str | None = None) -> tuple[Demonstration, bool]:
        """Validate an uploaded demonstration (a video, or a bag with an image topic) and store it with a strip
        of its frames; returns (row, created): the same bytes uploaded again are the stored row. ``upload`` is
        consumed. ``world``, ``true_path`` and ``demo_id``: one the simulator filmed for a job that named its ID
        beforehand (always stored; the path is for evaluation, training never reads it)."""
        try:
            with self.sessions() as s:
                existing = s.scalars(select(Demonstration).where(Demonstration.sha256 == sha256)).first()
                if existing is not None and demo_id is None:
                    return existing, False
            with open(upload, "rb") as f:
                head = f.read(16)
            fmt = "ros1" if head.startswith(b"#ROSBAG V2.0") else "mcap" if head.startswith(b"\x89MCAP0\r\n") else "video"
            suffix = {"ros1": ".bag", "mcap": ".mcap"}.get(fmt) or _video_suffix(filename)
            demo_id = demo_id or new_id("demo")
            with self.artifacts.writing("demonstrations", demo_id) as tmp:
                target = tmp / f"{DEMO_FILE}{suffix}"
                shutil.move(upload, target)
                try:
                    frames = read_demo_frames(target, topic)
                except BadInput as err:
                    raise BadInput(str(err).replace(str(target), name or "the demonstration")) from None
                if len(frames) < MIN_DEMO_FRAMES:
                    raise BadInput(f"{name or 'the demonstration'}: {len(frames)} frames; a route needs at least "
                                   f"{MIN_DEMO_FRAMES}")
                cv2.imwrite(str(tmp / "strip.png"), cv2.cvtColor(frame_strip(frames), cv2.COLOR_RGB2BGR))
                if true_path is not None:
                    shutil.copy(true_path, tmp / PATH_FILE)
                size = target.stat().st_size
            h, w = frames[0].shape[:2]
            row = Demonstration(id=demo_id, name=(name or filename or "demonstration")[:255], format=fmt,
                                size_bytes=size, sha256=sha256, frames=len(frames), width=w, height=h,
                                topic=topic, world=world, has_path=true_path is not None)
            with self.sessions.begin() as s:
                s.add(row)
            return row, True
        finally:
            upload.unlink(missing_ok=True)

    def list_demonstrations(self) -> list[Demonstration]:
        with self.sessions() as s:
            return list(s.scalars(select(Demonstration).order_by(Demonstration.created_at)))

    def get_demonstration(self, demo_id: str) -> Demonstration:
        with self.sessions() as s:
            return self.service._get(s, Demonstration, demo_id, "demonstration")

    def demonstration_file(self, demo_id: str) -> Path:
        self.get_demonstration(demo_id)
        folder = self.artifacts.path("demonstrations", demo_id)
        return next(p for p in folder.iterdir() if p.name.startswith(DEMO_FILE + "."))

    def demonstration_strip(self, demo_id: str) -> Path:
        self.get_demonstration(demo_id)
        return self.artifacts.path("demonstrations", demo_id) / "strip.png"

    def demonstration_path(self, demo_id: str) -> list[list[float]]:
        """A simulated demonstration's true path, [[t_s, x_m, y_m, yaw_rad], ...]; NotFound when it has none."""
        demo = self.get_demonstration(demo_id)
        if not demo.has_path:
            raise NotFound(f"demonstration {demo_id} has no known path (only simulated ones do)")
        return json.loads((self.artifacts.path("demonstrations", demo_id) / PATH_FILE).read_text())["path"]

    def record_demonstration(self, world: str, agent: str) -> tuple[str, Job]:
        """Queue the simulator to walk (``walker``: a person with a phone) or drive (``robot``) a built-in
        world's route and store the video as a demonstration; returns the demonstration's ID (there once the
        job succeeded) and the job."""
        _check_world(world)
        if agent not in ("walker", "robot"):
            raise InvalidRequest(f"agent is 'walker' or 'robot', got {agent!r}")
        demo_id = new_id("demo")
        with self.sessions.begin() as s:
            job = self.service.jobs.create(s, "record_demonstration", demo_id, {"world": world, "agent": agent})
        self.service.jobs.submit(job.id)
        return demo_id, job

    # ------------------------------------------------------------------ policies
    def create_policy(self, demonstration_id: str, world: str, method: str, config: dict) -> tuple[Policy, Job]:
        if method not in VOILA_METHODS:
            raise InvalidRequest(f"unknown method {method!r}; known: {', '.join(VOILA_METHODS)}")
        _check_world(world)
        try:
            cfg = VoilaConfig.from_dict({**config, "method": method}).to_dict()
        except (TypeError, ValueError) as err:
            raise InvalidRequest(f"bad VOILA config: {err}") from None
        def insert(s, version: int) -> tuple[Policy, Job]:
            self.service._get(s, Demonstration, demonstration_id, "demonstration")
            policy = Policy(id=new_id("pol"), version=version, demonstration_id=demonstration_id, world=world,
                            method=method, config=cfg, state="pending")
            s.add(policy)
            job = self.service.jobs.create(s, "train_policy", policy.id)
            policy.job_id = job.id
            return policy, job
        return self.service.new_version(Policy, insert)

    def get_policy(self, policy_id: str) -> Policy:
        with self.sessions() as s:
            return self.service._get(s, Policy, policy_id, "policy")

    def list_policies(self) -> list[Policy]:
        with self.sessions() as s:
            return list(s.scalars(select(Policy).order_by(Policy.version)))

    def policy_dir(self, policy_id: str) -> Path:
        return self.artifacts.path("policies", policy_id)

    def policy_work(self, policy_id: str) -> Path:
        """Where the policy's training job works (kept across attempts: checkpoints resume)."""
        return self.artifacts.work_dir("policies", policy_id)

    def policy_trained(self, policy_id: str, metrics: dict) -> None:
        with self.sessions.begin() as s:
            s.execute(update(Policy).where(Policy.id == policy_id).values(state="ready", metrics=metrics))

    def episodes(self, policy_id: str) -> list[dict]:
        """The training's episodes so far (step, reward, length, how it ended): from the finished artifact, or
        while it trains from the run's live log."""
        policy = self.get_policy(policy_id)
        done = self.policy_dir(policy_id) / "metrics.json"
        if policy.state == "ready" and done.exists():
            return json.loads(done.read_text())["episodes"]
        live = self.policy_work(policy_id) / "policy.partial" / "episodes-live.json"
        try:
            return json.loads(live.read_text())
        except (OSError, ValueError):
            return []

    def reward_png(self, policy_id: str) -> Path:
        if self.get_policy(policy_id).state != "ready":
            raise Conflict(f"policy {policy_id} is not trained yet: GET /v1/policies/{policy_id}/episodes meanwhile")
        return self.policy_dir(policy_id) / "reward.png"

    # ------------------------------------------------------------------ deployments
    def deploy(self, policy_id: str) -> PolicyDeployment:
        self._active.forget()  # this process's robots see the switch at once
        with self.sessions.begin() as s:
            policy = self.service._get(s, Policy, policy_id, "policy")
            if policy.state != "ready":
                raise Conflict(f"policy {policy_id} is {policy.state}: only a trained policy is deployed")
            return history.append_deploy(s, PolicyDeployment, policy_id=policy_id)

    def rollback(self) -> PolicyDeployment:
        self._active.forget()
        with self.sessions.begin() as s:
            return history.append_rollback(s, PolicyDeployment, ("policy_id",))

    def active(self) -> PolicyDeployment:
        with self.sessions() as s:
            row = history.newest(s, PolicyDeployment)
        if row is None:
            raise Conflict("no policy is deployed yet: POST /v1/policy-deployments {policy_id} first")
        return row

    def deployment_history(self, limit: int = 50) -> list[PolicyDeployment]:
        with self.sessions() as s:
            return history.history(s, PolicyDeployment, limit)

    # ------------------------------------------------------------------ driving
    def _deployed(self) -> tuple[PolicyDeployment, ServedPolicy]:
        """The active deployment (polled as the cost queries' is: ``history.ActiveDeployment``) and its policy."""
        dep = self._active.get()
        with self._lock:
            if self._served is None or self._served[0] != dep.seq:
                self._served = (dep.seq, load_served_policy(self.policy_dir(dep.policy_id), self.get_policy(dep.policy_id)))
                log.info("robots drive with policy %s (deployment %d)", dep.policy_id, dep.seq)
            return dep, self._served[1]

    def _driver(self, robot: str, dep: PolicyDeployment, served: ServedPolicy, reset: bool) -> tuple[PolicyDriver, threading.Lock]:
        with self._lock:
            entry = self._drivers.get(robot)
            if entry is None or entry[0] != dep.seq:
                driver = PolicyDriver(served.actor.act, "latent" if served.rae is not None else "scan",
                                      scan_range_m=served.scan_range_m)
                entry = (dep.seq, driver, threading.Lock())
                self._drivers[robot] = entry
            elif reset:
                entry[1].reset()
            self._drivers.move_to_end(robot)
            while len(self._drivers) > self._keep_robots:
                self._drivers.popitem(last=False)
            return entry[1], entry[2]

    def act_for(self, robot: str, frame: bytes | None = None, scan: list[float] | None = None, reset: bool = False) -> dict:
        """The deployed policy's command for ``robot``'s newest camera frame (JPEG/PNG; image policies) or laser
        scan (metres, ``scan_beams`` ranges counter-clockwise from behind; the LiDAR policy)."""
        t0 = time.perf_counter()
        dep, served = self._deployed()
        if served.rae is not None:
            if not frame:
                raise BadInput(f"policy {served.policy_id} drives from the camera: send a JPEG or PNG frame")
            image = decode_image(frame, what="the frame")
            h, w = image.shape[:2]
            cw, ch = served.camera
            if abs(w * ch - h * cw) > max(w, h):  # another aspect: another field of view, which the policy never saw
                raise BadInput(f"the frame is {w}x{h}; policy {served.policy_id} learned from a {cw}x{ch} camera "
                               "(send that aspect ratio, same field of view)")
            if (w, h) != (cw, ch):
                image = cv2.resize(image, (cw, ch), interpolation=cv2.INTER_AREA)
            from alignav.models.rae import encode_images
            observation = encode_images(served.rae, image[None])[0]
        else:
            if scan is None:
                raise BadInput(f"policy {served.policy_id} drives from the laser: send {{\"scan\": [...]}} with "
                               f"{served.scan_beams} ranges")
            observation = np.asarray(scan, dtype=np.float32)
            if observation.shape != (served.scan_beams,):
                raise InvalidRequest(f"the scan has {observation.size} ranges; policy {served.policy_id} reads "
                                     f"{served.scan_beams}")
        driver, lock = self._driver(robot, dep, served, reset)
        with lock:
            command = driver.step(observation)
        return {"policy_id": served.policy_id, "policy_version": served.version, "method": served.method, "robot": robot,
                **command, "latency_ms": (time.perf_counter() - t0) * 1000}


def load_served_policy(artifact: str | Path, policy: Policy) -> ServedPolicy:
    """A VOILA policy artifact as the service drives with it (``store.policies.ServedPolicy``): the actor from
    ``actor.pt`` and, for the image state, the autoencoder from ``rae.pt``, both weights-only; never the
    stable-baselines3 zip (it unpickles Python objects)."""
    from alignav.models.actor import ActorNet
    from alignav.models.rae import RegularisedAutoencoder

    from .registry import load_checkpoint
    artifact = Path(artifact)
    if not (artifact / "actor.pt").exists():
        raise ModelError(f"{artifact.name}: not a servable policy (no actor.pt)")
    config = json.loads((artifact / "config.json").read_text())
    actor = ActorNet.from_checkpoint(load_checkpoint(artifact / "actor.pt"))
    rae = None
    if config["method"] == "voila":
        rae = RegularisedAutoencoder(config["rae"]["latent_dim"])
        rae.load_state_dict(load_checkpoint(artifact / "rae.pt"))
        rae.eval()
    scan_beams = actor.state_dim - 4 if rae is None else 0  # the scan state: ranges, last action, steer, throttle
    camera = config.get("camera", (320, 240))
    return ServedPolicy(policy.id, policy.version, config["method"], actor, rae, (int(camera[0]), int(camera[1])),
                        scan_beams, SCAN_RANGE_M)


def _video_suffix(filename: str) -> str:
    suffix = Path(filename).suffix.lower()
    if suffix in IMAGE_SUFFIXES:
        raise BadInput(f"{filename}: one image is no demonstration; upload a video or a bag")
    return suffix if suffix in VIDEO_SUFFIXES else ".mp4"


def builtin_world_names() -> list[str]:
    """The simulator's built-in worlds (``sim/worlds/*.yaml``, sim.worlds.BUILTIN_DIR), found without importing
    the simulator: an API replica never loads it (the worker does, to train)."""
    spec = importlib.util.find_spec("alignav.sim")
    folders = list(spec.submodule_search_locations or []) if spec is not None else []
    return sorted(p.stem for folder in folders for p in (Path(folder) / "worlds").glob("*.yaml"))


def _check_world(world: str) -> None:
    names = builtin_world_names()
    if world not in names:
        raise InvalidRequest(f"unknown world {world!r}; built in: {', '.join(names)}")


def frame_strip(frames: list[np.ndarray], count: int = STRIP_FRAMES, width: int = 160) -> np.ndarray:
    """``count`` frames evenly spaced through the demonstration, side by side, each ``width`` pixels wide."""
    picks = np.linspace(0, len(frames) - 1, min(count, len(frames))).round().astype(int)
    h, w = frames[0].shape[:2]
    height = max(1, round(h * width / w))
    return np.concatenate([cv2.resize(frames[i], (width, height), interpolation=cv2.INTER_AREA) for i in picks], axis=1)
