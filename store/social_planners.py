"""The hybrid social planner in the service: demonstration datasets, the planners learned from them, which
planner robots plan with, and planning: a laser scan (with the goal, the robot's velocity and pose, the tracked
people) in, the plan, the branch that chose it and a velocity command out.

``service.social`` (a ``SocialPlannerStore``) is this module's one object; the HTTP routes and the workers call
it as they call the rest of the service layer. Rules it keeps (those of ``store.policies``):

- a dataset is read through once on upload (an alignav social ``.npz``, a ROS bag or MCAP file, or an ETH/UCY
  scene ``.txt``): a corrupt, empty or unknown file, or one without a usable state, is a 400 and stores
  nothing; the same bytes twice are one dataset. What is kept is its states as one ``demos.npz``
  (``store.social_demos``' format), which training reads;
- a planner names its datasets and the compliance radius epsilon (m) and the networks' training settings
  (``NetTraining``); its job (workers/social_planners.py) makes an immutable artifact, ``planner.pt``
  (weights only) and ``metrics.json`` (the lineage: dataset ids and sha256s, epsilon, settings; and what
  training measured);
- robots plan with the active deployment (append-only, rollback like cost models'); each named robot keeps
  the scans it sent lately (``ScanHistory``: the learned planner looks back on them). State lives in this
  process: a robot that moves between replicas starts a new history there.
"""

from __future__ import annotations

import logging
import math
import shutil
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from sqlalchemy import select, update

from alignav.models.classical import HUSKY_PLANNING, dwa_command
from alignav.models.errors import AlignavError, ModelError
from alignav.models.social import SCAN_BEAMS, SCAN_RANGE_M, SocialDemos, scan_points
from alignav.models.social_config import BC_TRAINING, NetTraining

from . import history
from .db import Job, SocialDataset, SocialPlanner, SocialPlannerDeployment, new_id
from .errors import BadInput, Conflict, InvalidRequest

if TYPE_CHECKING:
    from .service import Service

log = logging.getLogger(__name__)

DEMOS_FILE = "demos.npz"
PLANNER_FILE, METRICS_FILE = "planner.pt", "metrics.json"
MAX_EPSILON_M = 5.0
MAX_PEOPLE = 64
GOAL_LIMIT_M = 1000.0  # as POST /v1/plan's goal
POSE_LIMIT_M = 1e6
ROBOT_PLANNING = HUSKY_PLANNING  # the robot's planning settings: the simulated Husky's, which the benchmark drives with
_MAGIC = {b"PK\x03\x04": "npz", b"#ROSBAG V2.0": "bag", b"\x89MCAP0\r\n": "bag"}
TRAINING_LIMITS = {"epochs": (1, 1000), "batch_size": (1, 4096), "lr": (1e-8, 1.0), "weight_decay": (0.0, 1.0),
                   "width": (1, 256), "seed": (0, 2**31 - 1)}


@dataclass(frozen=True)
class ServedPlanner:
    planner_id: str
    version: int
    planners: Any  # models.social_bc.SocialPlanners


def training_config(config: dict) -> NetTraining:
    """The networks' training settings from a request's dict (the rest are ``BC_TRAINING``'s); InvalidRequest
    names a key it does not know or a value out of range."""
    if not isinstance(config, dict):
        raise InvalidRequest("config is an object of NetTraining's fields")
    unknown = sorted(set(config) - set(TRAINING_LIMITS))
    if unknown:
        raise InvalidRequest(f"unknown training settings {unknown}; known: {', '.join(TRAINING_LIMITS)}")
    values = BC_TRAINING.to_dict() | config
    for key, (lo, hi) in TRAINING_LIMITS.items():
        v = values[key]
        integer = isinstance(BC_TRAINING.to_dict()[key], int)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or (integer and not float(v).is_integer()):
            raise InvalidRequest(f"config.{key} is {'an integer' if integer else 'a number'}, got {v!r}")
        if not (math.isfinite(v) and lo <= v <= hi):
            raise InvalidRequest(f"config.{key} is within [{lo:g}, {hi:g}], got {v!r}")
        values[key] = int(v) if integer else float(v)
    return NetTraining(**values)


class SocialPlannerStore:
    def __init__(self, service: Service, keep_robots: int = 256):
        self.service = service
        self.sessions, self.artifacts = service.sessions, service.artifacts
        self._lock = threading.Lock()
        self._served: tuple[int, ServedPlanner] | None = None  # (deployment seq, its loaded planner)
        self._active = history.ActiveDeployment(self.active)
        self._histories: OrderedDict[str, tuple[Any, threading.Lock]] = OrderedDict()  # robot -> ScanHistory, lock
        self._keep_robots = keep_robots

    # ------------------------------------------------------------------ datasets
    def add_dataset(self, upload: Path, name: str, sha256: str, filename: str = "") -> tuple[SocialDataset, bool]:
        """Read an uploaded dataset through (an alignav social ``.npz``, a ROS bag or MCAP file, an ETH/UCY scene
        ``.txt``) and store its states; returns (row, created): the same bytes again are the stored row.
        ``upload`` is consumed."""
        from alignav.store.social_demos import save_demos
        label = name or filename or "the dataset"
        try:
            with self.sessions() as s:
                existing = s.scalars(select(SocialDataset).where(SocialDataset.sha256 == sha256)).first()
                if existing is not None:
                    return existing, False
            size = upload.stat().st_size
            if size == 0:
                raise BadInput(f"{label}: empty; upload an alignav social .npz, a ROS bag or an ETH/UCY scene .txt")
            with open(upload, "rb") as f:
                head = f.read(16)
            source = next((fmt for magic, fmt in _MAGIC.items() if head.startswith(magic)), "scenes")
            dataset_id = new_id("sds")
            with self.artifacts.writing("social_datasets", dataset_id) as tmp:
                try:
                    demos, tags = _read_dataset(upload, source, dataset_id, tmp)
                except AlignavError as err:
                    raise BadInput(_named(str(err), label, upload, tmp)) from None
                if len(demos) == 0:
                    raise BadInput(f"{label}: no demonstration state in it (a walker needs a goal ahead): nothing "
                                   "to learn from")
                save_demos(tmp / DEMOS_FILE, demos, tags, source)
            row = SocialDataset(id=dataset_id, name=label[:255], source=source, sha256=sha256, size_bytes=size,
                                states=len(demos), demonstrators=_demonstrators(demos), tags=sorted(set(tags)))
            with self.sessions.begin() as s:
                s.add(row)
            return row, True
        finally:
            upload.unlink(missing_ok=True)

    def list_datasets(self) -> list[SocialDataset]:
        with self.sessions() as s:
            return list(s.scalars(select(SocialDataset).order_by(SocialDataset.created_at)))

    def get_dataset(self, dataset_id: str) -> SocialDataset:
        with self.sessions() as s:
            return self.service._get(s, SocialDataset, dataset_id, "social dataset")

    def dataset_file(self, dataset_id: str) -> Path:
        self.get_dataset(dataset_id)
        return self.artifacts.path("social_datasets", dataset_id) / DEMOS_FILE

    # ------------------------------------------------------------------ planners
    def create_planner(self, dataset_ids: list[str], epsilon_m: float, config: dict) -> tuple[SocialPlanner, Job]:
        if not dataset_ids:
            raise InvalidRequest("name at least one social dataset (dataset_ids)")
        if isinstance(epsilon_m, bool) or not isinstance(epsilon_m, (int, float)) or not (
                math.isfinite(epsilon_m) and 0.0 < epsilon_m <= MAX_EPSILON_M):
            raise InvalidRequest(f"epsilon_m is within (0, {MAX_EPSILON_M:g}] m, got {epsilon_m!r}")
        cfg = training_config(config).to_dict()
        ids = list(dict.fromkeys(dataset_ids))
        def insert(s, version: int) -> tuple[SocialPlanner, Job]:
            for d in ids:
                self.service._get(s, SocialDataset, d, "social dataset")
            planner = SocialPlanner(id=new_id("spl"), version=version, dataset_ids=ids, epsilon_m=float(epsilon_m),
                                    config=cfg, state="pending")
            s.add(planner)
            job = self.service.jobs.create(s, "train_social_planner", planner.id)
            planner.job_id = job.id
            return planner, job
        return self.service.new_version(SocialPlanner, insert)

    def get_planner(self, planner_id: str) -> SocialPlanner:
        with self.sessions() as s:
            return self.service._get(s, SocialPlanner, planner_id, "social planner")

    def list_planners(self) -> list[SocialPlanner]:
        with self.sessions() as s:
            return list(s.scalars(select(SocialPlanner).order_by(SocialPlanner.version)))

    def planner_dir(self, planner_id: str) -> Path:
        return self.artifacts.path("social_planners", planner_id)

    def planner_trained(self, planner_id: str, metrics: dict) -> None:
        with self.sessions.begin() as s:
            s.execute(update(SocialPlanner).where(SocialPlanner.id == planner_id).values(state="ready", metrics=metrics))

    def planner_failed(self, planner_id: str, error: str) -> None:
        """Training could not learn from the data: the planner is failed, with why (its job fails too)."""
        with self.sessions.begin() as s:
            s.execute(update(SocialPlanner).where(SocialPlanner.id == planner_id, SocialPlanner.state == "pending")
                      .values(state="failed", metrics={"error": error[:2000]}))

    def lineage(self, planner: SocialPlanner) -> dict:
        """What the planner was learned from: its datasets (id, name, source, sha256), epsilon and settings."""
        with self.sessions() as s:
            rows = {d.id: d for d in s.scalars(select(SocialDataset).where(SocialDataset.id.in_(planner.dataset_ids)))}
        return {"datasets": [{"id": d, "name": rows[d].name, "source": rows[d].source, "sha256": rows[d].sha256}
                             for d in planner.dataset_ids if d in rows],
                "epsilon_m": planner.epsilon_m, "config": planner.config}

    # ------------------------------------------------------------------ deployments
    def deploy(self, planner_id: str) -> SocialPlannerDeployment:
        self._active.forget()  # this process's robots see the switch at once
        with self.sessions.begin() as s:
            planner = self.service._get(s, SocialPlanner, planner_id, "social planner")
            if planner.state != "ready":
                raise Conflict(f"social planner {planner_id} is {planner.state}: only a trained planner is deployed")
            return history.append_deploy(s, SocialPlannerDeployment, planner_id=planner_id)

    def rollback(self) -> SocialPlannerDeployment:
        self._active.forget()
        with self.sessions.begin() as s:
            return history.append_rollback(s, SocialPlannerDeployment, ("planner_id",))

    def active(self) -> SocialPlannerDeployment:
        with self.sessions() as s:
            row = history.newest(s, SocialPlannerDeployment)
        if row is None:
            raise Conflict("no social planner is deployed yet: POST /v1/social-planner-deployments {planner_id} first "
                           "(train one with POST /v1/social-planners)")
        return row

    def deployment_history(self, limit: int = 50) -> list[SocialPlannerDeployment]:
        with self.sessions() as s:
            return history.history(s, SocialPlannerDeployment, limit)

    # ------------------------------------------------------------------ planning
    def _deployed(self) -> tuple[SocialPlannerDeployment, ServedPlanner]:
        """The active deployment (polled: ``history.ActiveDeployment``) and its planner."""
        dep = self._active.get()
        with self._lock:
            if self._served is None or self._served[0] != dep.seq:
                planner = self.get_planner(dep.planner_id)
                self._served = (dep.seq, ServedPlanner(planner.id, planner.version,
                                                       load_planners(self.planner_dir(planner.id))))
                log.info("robots plan among people with social planner %s (deployment %d)", dep.planner_id, dep.seq)
            return dep, self._served[1]

    def _history(self, robot: str, t_s: float) -> tuple[Any, threading.Lock]:
        from alignav.models.social_step import ScanHistory
        with self._lock:
            entry = self._histories.get(robot)
            if entry is None or (entry[0].frames and t_s < entry[0].frames[-1][0]):  # time went back: a new run
                entry = (ScanHistory(), threading.Lock())
                self._histories[robot] = entry
            self._histories.move_to_end(robot)
            while len(self._histories) > self._keep_robots:
                self._histories.popitem(last=False)
            return entry

    def plan_for(self, robot: str, scan: list, goal: list, velocity: list, pose: list, people: list | None = None,
                 t_s: float | None = None) -> dict:
        """The deployed hybrid's plan for ``robot`` now: ``scan`` SCAN_BEAMS ranges (m, counter-clockwise from
        straight behind; inf or null where a beam has no return), ``goal`` (x, y) in the base frame, ``velocity``
        (v, omega), ``pose`` (x, y, yaw; odometry), ``people`` ``[[x, y, vx, vy], ...]`` (base frame), ``t_s``
        the scan's time (s; the server's clock when left out)."""
        t0 = time.perf_counter()
        ranges = parse_scan(scan)
        goal_base = parse_numbers(goal, 2, "goal", "(x, y), base frame, m", GOAL_LIMIT_M)
        vel = parse_numbers(velocity, 2, "velocity", "(v m/s, omega rad/s)", 100.0)
        pose_t = tuple(float(v) for v in parse_numbers(pose, 3, "pose", "(x, y, yaw), odometry frame", POSE_LIMIT_M))
        seen = _people(people)
        if t_s is None:
            t_s = time.time()
        elif isinstance(t_s, bool) or not isinstance(t_s, (int, float)) or not math.isfinite(t_s):
            raise InvalidRequest(f"t_s is the scan's time in seconds, finite; got {t_s!r}")
        dep, served = self._deployed()
        from alignav.models.social_step import hybrid_step
        points = scan_points(ranges)
        scans, lock = self._history(robot, float(t_s))
        with lock:
            scans.add(float(t_s), points, pose_t)
            past_points, past_poses = scans.before(float(t_s), pose_t)
        velocity_t = (float(vel[0]), float(vel[1]))
        step = hybrid_step(served.planners, points, past_points, past_poses, velocity_t, goal_base, ROBOT_PLANNING,
                           seen)
        # Whichever branch planned, the local controller keeps off the people the robot tracks (step.cost has
        # their social layer), as in the simulator.
        command, _ = dwa_command(step.cost, step.plan, velocity_t, ROBOT_PLANNING)
        return {"planner_id": served.planner_id, "planner_version": served.version, "robot": robot,
                "branch": step.branch, "p_compliant": float(step.p_compliant),
                "threshold": float(served.planners.gate_threshold), "vetoed": bool(step.vetoed),
                "plan": _points(step.plan), "classical_plan": _points(step.classical_plan),
                "command": {"v": float(command[0]), "omega": float(command[1])},
                "people": seen.tolist(), "latency_ms": (time.perf_counter() - t0) * 1000}


def load_planners(artifact: str | Path):
    """A social planner artifact's networks (``planner.pt``, weights only) as ``SocialPlanners``."""
    from alignav.models.social_training import planners_from_checkpoint

    from .registry import load_checkpoint
    path = Path(artifact) / PLANNER_FILE
    if not path.exists():
        raise ModelError(f"{Path(artifact).name}: not a servable social planner (no {PLANNER_FILE})")
    try:
        return planners_from_checkpoint(load_checkpoint(path))
    except ValueError as err:
        raise ModelError(f"{Path(artifact).name}: {err}") from None


def _read_dataset(upload: Path, source: str, dataset_id: str, tmp: Path) -> tuple[SocialDemos, list[str]]:
    """The states and tags of an upload of ``source``; AlignavError (DatasetError, BagError) when unreadable."""
    from alignav.models.errors import DatasetError
    from alignav.store.social_demos import from_bag, from_pedestrian_scenes, load_demos
    if source == "npz":
        demos, meta = load_demos(upload)
        return demos, list(meta.get("tags") or [])
    if source == "bag":
        demos, info = from_bag(upload, scene=dataset_id)
        return demos, list(info.get("tags") or [])
    folder = tmp / "scene"
    folder.mkdir()
    scene = folder / f"{dataset_id}.txt"  # the scene's name is the dataset's: demonstrators of two stay apart
    shutil.copy(upload, scene)
    try:
        scene.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise DatasetError(f"{upload}: not an alignav social .npz, a ROS bag (ROS 1 or MCAP) or an ETH/UCY scene "
                           ".txt ('frame pedestrian_id x y' lines)") from None
    try:
        demos = from_pedestrian_scenes(folder)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return demos, []


def _named(message: str, label: str, *paths: Path) -> str:
    """A reader's message with the server's paths replaced by the upload's name."""
    for p in paths:
        message = message.replace(str(p), label)
    return message


def _demonstrators(demos: SocialDemos) -> int:
    return len({(s, p) for s, p in zip(np.asarray(demos.scene).tolist(), np.asarray(demos.person).tolist())})


def parse_scan(scan) -> np.ndarray:
    """SCAN_BEAMS ranges, inf where no return (null, or beyond SCAN_RANGE_M); InvalidRequest for NaN or < 0."""
    if not isinstance(scan, (list, tuple)) or len(scan) != SCAN_BEAMS:
        n = len(scan) if isinstance(scan, (list, tuple)) else type(scan).__name__
        raise InvalidRequest(f"scan is {SCAN_BEAMS} ranges (m, counter-clockwise from straight behind), got {n}")
    try:
        ranges = np.array([np.inf if r is None else r for r in scan], dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidRequest("scan's ranges are numbers (m; inf or null for no return)") from None
    if np.isnan(ranges).any():
        raise InvalidRequest(f"scan has NaN at beam {int(np.flatnonzero(np.isnan(ranges))[0])}: send inf or null "
                             "for a beam without a return")
    if (ranges < 0).any():
        raise InvalidRequest(f"scan has a negative range at beam {int(np.flatnonzero(ranges < 0)[0])}")
    ranges[ranges > SCAN_RANGE_M] = np.inf  # beyond the laser's range: no return
    return ranges


def parse_numbers(value, n: int, what: str, means: str, limit: float) -> np.ndarray:
    """``n`` finite numbers within +-``limit``; InvalidRequest naming ``what`` otherwise."""
    if not isinstance(value, (list, tuple)) or len(value) != n or any(
            isinstance(v, bool) or not isinstance(v, (int, float)) for v in value):
        raise InvalidRequest(f"{what} is {n} numbers {means}, got {str(value)[:80]}")
    out = np.asarray(value, dtype=np.float64)
    if not np.isfinite(out).all() or np.abs(out).max() > limit:
        raise InvalidRequest(f"{what}'s numbers are finite and within {limit:g}, got {str(value)[:80]}")
    return out


def _people(people) -> np.ndarray:
    if people is None:
        return np.zeros((0, 4))
    if not isinstance(people, (list, tuple)) or len(people) > MAX_PEOPLE:
        raise InvalidRequest(f"people is a list of at most {MAX_PEOPLE} [x, y, vx, vy] (base frame, m and m/s)")
    rows = [parse_numbers(p, 4, "each of people", "[x, y, vx, vy] (base frame, m and m/s)", 1e3) for p in people]
    return np.array(rows, dtype=np.float64).reshape(-1, 4)


def _points(path: np.ndarray) -> list[list[float]]:
    p = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    return p[np.isfinite(p).all(axis=1)].tolist()

