"""The service layer: what the HTTP routes and the job workers both call.

It owns the metadata rows and the artifact paths, and the rules between them: a ranking must name the
model's clusters and the revision it was based on; a deployment points at a model with a fitted
utility and is switched by appending one row. Two parts have their own modules: the job ledger
(``service.jobs``, store/jobs.py: create, claim, heartbeat, reap, cancel, finish) and what cost queries keep
loaded (``service.costs``, store/costcache.py). Jobs are enqueued through ``service.jobs.enqueue`` (the
queue lives in ``workers/``). Opening a service brings its metadata DB to this release's schema
(store/schema.py).
"""

from __future__ import annotations

import base64
import json
import logging
import os
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from sqlalchemy import func, select, update
from sqlalchemy.exc import IntegrityError

from alignav.models.config import TRAINED_METHODS, PaternConfig, TrainConfig
from alignav.models.costmap import CostmapProjector, CostmapSpec, StreamCellCosts, terrain_cost_grid
from alignav.models.costmodel import TerrainCostModel, costmap_message, plan_frame
from alignav.models.errors import AlignavError, BagError, ProfileError
from alignav.models.planner import GiveWay, PlannerSettings
from alignav.models.profile import RobotProfile
from alignav.models.serving import SpeedTable
from alignav.models.utility import RankingError, validate_ranking

from . import history
from .artifacts import ArtifactStore
from .bags import topic_summary
from .costcache import CostCache
from .db import Dataset, Deployment, Job, Model, Recording, make_engine, make_sessions, new_id
from .errors import BadInput, Conflict, InvalidRequest, NotFound, PreconditionFailed, PreconditionRequired
from .images import decode_image
from .jobs import JobLedger
from .machine import describe_machine, machine_fingerprint
from .policies import PolicyStore
from .profiles import builtin_profiles, load_profile
from .schema import upgrade
from .social_planners import SocialPlannerStore

log = logging.getLogger(__name__)

ROS1_MAGIC = b"#ROSBAG V2.0\n"
MCAP_MAGIC = b"\x89MCAP0\r\n"
RECORDING_FILES = {"ros1": "recording.bag", "mcap": "recording.mcap"}


@dataclass(frozen=True)
class Limits:
    max_upload_bytes: int = 2 << 30  # a recording
    max_frame_bytes: int = 8 << 20  # a camera frame for costmap, plan, stream: never more than 8 MiB
    max_attempts: int = 2  # a job whose worker died is re-queued until it has been tried this often
    stale_after_s: float = 15.0  # a running job without a heartbeat for this long has lost its worker


def short(text: str, limit: int = 64) -> str:
    """User input as it may be quoted in an error: at most ``limit`` characters."""
    return text if len(text) <= limit else text[:limit] + "..."


def etag(revision: int) -> str:
    return f'"r{revision}"'


def sniff_bag_format(head: bytes) -> str:
    if head.startswith(ROS1_MAGIC):
        return "ros1"
    if head.startswith(MCAP_MAGIC):
        return "mcap"
    raise BadInput("not a ROS 1 bag (#ROSBAG V2.0) nor an MCAP file (a ROS 2 bag directory: upload the .mcap file in it)")


def decode_frame(data: bytes, profile: RobotProfile) -> np.ndarray:
    """An RGB image from JPEG or PNG bytes of the size the profile's camera has: the size is read from the
    header and checked before decoding (``store.images``); UnsupportedMedia or BadInput otherwise."""
    if not data:
        raise BadInput("the body is empty: send the frame as JPEG or PNG bytes")
    return decode_image(data, (profile.image_width, profile.image_height),
                        what=f"the frame (profile {profile.name!r}'s camera is {profile.image_width}x{profile.image_height})")


@dataclass(frozen=True, kw_only=True)  # by name only: five numbers in a row are easy to misplace
class AdaptationPolicy:
    """PATERN in the service: how near a known terrain must feel to inherit its preference, and whether an
    adaptation that needs nobody's answer is deployed without the operator's approval."""

    # The defaults are the model's own (models.patern.PaternConfig), so the two cannot drift apart.
    threshold: float = PaternConfig.threshold  # f_pro centroid distance (the thesis: the triplet margin)
    auto_deploy: bool = False
    visual_steps: int = PaternConfig.visual_steps  # triplet steps of f_vis, for PATERN- and again for PATERN+
    proprio_steps: int = PaternConfig.proprio_steps  # triplet steps of f_pro (PATERN- only: PATERN+ keeps it)
    ambiguity_ratio: float = PaternConfig.ambiguity_ratio  # 1 never asks


class Service:
    def __init__(self, data_dir: str | Path, db_url: str | None = None, limits: Limits = Limits(),
                 enqueue: Callable[[str], None] | None = None, adaptation: AdaptationPolicy = AdaptationPolicy(),
                 encoder_serving: str = "auto"):
        self.data_dir = Path(data_dir)
        self.data_dir.mkdir(parents=True, exist_ok=True)
        self.engine = make_engine(db_url or f"sqlite:///{self.data_dir / 'alignav.db'}")
        self.schema_version = upgrade(self.engine)  # created, or an older data directory's DB brought up to date
        self.sessions = make_sessions(self.engine)
        self.artifacts = ArtifactStore(self.data_dir / "artifacts")
        self.limits = limits
        self.adaptation = adaptation
        self.jobs = JobLedger(self.sessions, limits, enqueue, on_failed=self._discard_work)
        self.artifacts.sweep_work(self.jobs.live_targets())  # what a crash left behind
        self.encoder_serving = encoder_serving  # "auto" or a serving path (models/serving.py)
        self.serving_speeds = self._read_speeds()  # serving paths timed once per architecture on this machine
        self.costs = CostCache(self._load_cost_model)
        self._active = history.ActiveDeployment(self.active_deployment)
        self._profiles: dict[str, RobotProfile] = {}
        self.policies = PolicyStore(self)  # VOILA: demonstrations, policies, driving (store/policies.py)
        self.social = SocialPlannerStore(self)  # social datasets, planners, planning (store/social_planners.py)

    # ------------------------------------------------------------------ helpers
    def public_message(self, message: str) -> str:
        """A job's message as every reader may see it: paths inside the data directory relative to it
        (``artifacts/recordings/ID/...`` names the resource by its ID), never the server's own layout."""
        for root in {str(self.data_dir.resolve()), str(self.data_dir.absolute()), str(self.data_dir)}:
            if root not in (".", ""):
                message = message.replace(root + "/", "").replace(root, "the data directory")
        return message

    @property
    def _speeds_path(self) -> Path:
        return self.data_dir / "serving-speeds.json"

    def _read_speeds(self) -> SpeedTable:
        """The serving timings measured on this machine earlier (none if another machine or runtime wrote them)."""
        try:
            saved = json.loads(self._speeds_path.read_text())
            if saved.get("machine") == machine_fingerprint():
                return SpeedTable.from_json(saved["entries"])
            log.info("%s was measured on another machine or runtime: serving paths are measured again",
                     self._speeds_path.name)
        except FileNotFoundError:
            pass
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as err:
            log.warning("%s is unreadable (%s): serving paths are measured again", self._speeds_path, err)
        return SpeedTable()

    def _write_speeds(self) -> None:
        tmp = self._speeds_path.with_name(f"{self._speeds_path.name}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps({"machine": machine_fingerprint(), "described": describe_machine(),
                                   "entries": self.serving_speeds.to_json()}, indent=1))
        os.replace(tmp, self._speeds_path)

    def _discard_work(self, job: Job) -> None:
        gone = self.artifacts.remove_work(job.target_id)
        if gone:
            log.info("job %s failed: its partial output %s removed", job.id, ", ".join(gone))

    def _get(self, s, cls, key: str, what: str):
        row = s.get(cls, key)
        if row is None:
            raise NotFound(f"no {what} {short(key)!r}")
        return row

    def profile(self, name: str) -> RobotProfile:
        """A built-in profile by name (never a path: a request must not read server files); parsed once."""
        cached = self._profiles.get(name)
        if cached is not None:
            return cached
        if name not in builtin_profiles():
            raise InvalidRequest(f"unknown profile {name!r}; known: {', '.join(builtin_profiles())}")
        try:
            profile = load_profile(name)
        except ProfileError as err:
            raise InvalidRequest(str(err)) from None
        self._profiles[name] = profile
        return profile

    # ------------------------------------------------------------------ recordings
    def add_recording(self, upload: Path, name: str, sha256: str) -> tuple[Recording, bool]:
        """Validate an uploaded bag file and store it; returns (row, created). Same bytes -> the same row.
        ``upload`` is consumed: moved into the store or deleted."""
        try:
            with self.sessions() as s:
                existing = s.scalars(select(Recording).where(Recording.sha256 == sha256)).first()
                if existing is not None:
                    return existing, False
            with open(upload, "rb") as f:
                fmt = sniff_bag_format(f.read(16))
            rec_id = new_id("rec")
            with self.artifacts.writing("recordings", rec_id) as tmp:
                target = tmp / RECORDING_FILES[fmt]
                shutil.move(upload, target)
                try:
                    topics = topic_summary(target)
                except BagError as err:
                    raise BadInput(str(err).replace(str(target), name)) from None
                if not topics or not any(t["count"] for t in topics.values()):
                    raise BadInput(f"{name}: the recording holds no messages")
                size = target.stat().st_size
            row = Recording(id=rec_id, name=name[:255], format=fmt, size_bytes=size, sha256=sha256, topics=topics)
            with self.sessions.begin() as s:
                s.add(row)
            return row, True
        finally:
            upload.unlink(missing_ok=True)

    def recording_path_of(self, rec_id: str, fmt: str) -> Path:
        return self.artifacts.path("recordings", rec_id) / RECORDING_FILES[fmt]

    def list_recordings(self) -> list[Recording]:
        with self.sessions() as s:
            return list(s.scalars(select(Recording).order_by(Recording.created_at)))

    def get_recording(self, rec_id: str) -> Recording:
        with self.sessions() as s:
            return self._get(s, Recording, rec_id, "recording")

    # ------------------------------------------------------------------ datasets
    def create_dataset(self, recording_ids: list[str], profile: str) -> tuple[Dataset, Job]:
        self.profile(profile)
        if not recording_ids:
            raise InvalidRequest("recording_ids is empty")
        with self.sessions.begin() as s:
            for r in recording_ids:
                self._get(s, Recording, r, "recording")
            ds = Dataset(id=new_id("ds"), recording_ids=list(recording_ids), profile=profile, state="pending")
            s.add(ds)
            job = self.jobs.create(s, "build_dataset", ds.id)
            ds.job_id = job.id
        self.jobs.submit(job.id)
        return ds, job

    def get_dataset(self, ds_id: str) -> Dataset:
        with self.sessions() as s:
            return self._get(s, Dataset, ds_id, "dataset")

    def list_datasets(self) -> list[Dataset]:
        with self.sessions() as s:
            return list(s.scalars(select(Dataset).order_by(Dataset.created_at)))

    def recording_paths(self, ds: Dataset) -> list[Path]:
        with self.sessions() as s:
            return [self.recording_path_of(r.id, r.format)
                    for r in (self._get(s, Recording, i, "recording") for i in ds.recording_ids)]

    def dataset_built(self, ds_id: str, counts: dict) -> None:
        with self.sessions.begin() as s:
            s.execute(update(Dataset).where(Dataset.id == ds_id).values(state="ready", counts=counts))

    # ------------------------------------------------------------------ models
    def create_model(self, dataset_id: str, method: str, config: dict, parent_id: str | None = None) -> tuple[Model, Job]:
        if method not in TRAINED_METHODS:
            raise InvalidRequest(f"unknown method {method!r}; known: {', '.join(TRAINED_METHODS)}")
        try:
            cfg = TrainConfig.from_dict({**config, "method": method}).to_dict()
        except (TypeError, ValueError, AlignavError) as err:
            raise InvalidRequest(f"bad training config: {err}") from None
        def insert(s, version: int) -> tuple[Model, Job]:
            ds = self._get(s, Dataset, dataset_id, "dataset")
            if ds.state != "ready":
                raise Conflict(f"dataset {dataset_id} is {ds.state}, not ready: wait for job {ds.job_id}")
            model = Model(id=new_id("mdl"), version=version, dataset_id=dataset_id, parent_id=parent_id,
                          method=method, config=cfg, state="pending", revision=0)
            s.add(model)
            job = self.jobs.create(s, "train_model", model.id)
            model.job_id = job.id
            return model, job

        return self.new_version(Model, insert)

    def create_adaptation(self, base_model_id: str, recording_ids: list[str],
                          threshold: float | None = None, ambiguity_ratio: float | None = None) -> tuple[Model, Job]:
        """PATERN: a new model version adapted from a ranked base model with recordings of the new ground; one
        job builds their dataset, trains PATERN- on the base model's data and ranked clusters, extrapolates
        and retrains (PATERN+). The new model is not deployed (unless the policy says so)."""
        if not recording_ids:
            raise InvalidRequest("recording_ids is empty: name the recordings made on the new terrain")
        threshold = self.adaptation.threshold if threshold is None else float(threshold)
        if not (np.isfinite(threshold) and threshold > 0):
            raise InvalidRequest(f"threshold must be a positive number, got {threshold}")
        ratio = self.adaptation.ambiguity_ratio if ambiguity_ratio is None else float(ambiguity_ratio)
        if not (np.isfinite(ratio) and 0 < ratio <= 1):
            raise InvalidRequest(f"ambiguity_ratio must be in (0, 1], got {ratio}")

        def insert(s, version: int) -> tuple[Model, Job]:
            base = self._get(s, Model, base_model_id, "model")
            if base.state != "ready" or base.clusters is None:
                raise Conflict(f"model {base_model_id} is {base.state}: adapt a trained, clustered model")
            if base.method == "patern":
                raise Conflict(f"model {base_model_id} is itself an adaptation: adapt its base model "
                               f"{base.parent_id} with all the adaptation recordings together")
            if base.ranking is None:
                raise Conflict(f"model {base_model_id} has no ranking: PATERN extrapolates the operator's "
                               "preferences, so rank its clusters first")
            for r in recording_ids:
                self._get(s, Recording, r, "recording")
            base_ds = self._get(s, Dataset, base.dataset_id, "dataset")
            ds = Dataset(id=new_id("ds"), recording_ids=list(recording_ids), profile=base_ds.profile,
                         state="pending")
            s.add(ds)
            model = Model(id=new_id("mdl"), version=version, dataset_id=ds.id, parent_id=base.id,
                          method="patern", state="pending", revision=0,
                          config={"base_model_id": base.id, "base_dataset_id": base.dataset_id,
                                  "base_revision": base.revision, "threshold": threshold, "ambiguity_ratio": ratio,
                                  "visual_steps": self.adaptation.visual_steps,
                                  "proprio_steps": self.adaptation.proprio_steps})
            s.add(model)
            job = self.jobs.create(s, "adapt_model", model.id, {"dataset_id": ds.id})
            model.job_id = ds.job_id = job.id
            return model, job

        return self.new_version(Model, insert)

    def model_adapted(self, model_id: str, clusters: list[dict], metrics: dict, ranking: list[list[int]] | None) -> None:
        """Record a finished adaptation: its clusters, report and (where nobody must be asked) its ranking."""
        with self.sessions.begin() as s:
            values: dict[str, object] = {"state": "ready", "clusters": clusters, "metrics": metrics}
            if ranking is not None:
                values |= {"ranking": ranking, "revision": 1}
            s.execute(update(Model).where(Model.id == model_id).values(**values))

    def adaptation_report(self, model_id: str) -> dict:
        """The adaptation's report and where it stands: training, needs_operator, awaiting_approval or deployed."""
        with self.sessions() as s:
            model = self._get(s, Model, model_id, "model")
            if model.method != "patern":
                raise NotFound(f"model {model_id} is not an adaptation (method {model.method})")
            deployed = s.scalars(select(Deployment).where(Deployment.model_id == model_id).limit(1)).first()
        report = dict((model.metrics or {}).get("adaptation", {}))
        if model.state != "ready":
            status = model.state if model.state == "failed" else "training"
        elif deployed is not None:
            status = "deployed"
        elif model.ranking is None:
            status = "needs_operator"
        else:
            status = "awaiting_approval" if model.utility_revision is not None else "fitting_utility"
        return {"id": model.id, "base_model_id": model.parent_id, "job_id": model.job_id, "status": status,
                "revision": model.revision, **report}

    def new_version(self, table, insert: Callable) -> tuple:
        """``insert(session, version)`` adds a row of ``table`` (models, policies, social planners) with the next
        version and its job, in one transaction, and returns both; versions are unique, so two concurrent
        creations retry; then the job is queued."""
        for attempt in range(3):
            try:
                with self.sessions.begin() as s:
                    row, job = insert(s, (s.scalar(select(func.max(table.version))) or 0) + 1)
                break
            except IntegrityError:
                if attempt == 2:
                    raise
        self.jobs.submit(job.id)
        return row, job

    def get_model(self, model_id: str) -> Model:
        with self.sessions() as s:
            return self._get(s, Model, model_id, "model")

    def list_models(self) -> list[Model]:
        with self.sessions() as s:
            return list(s.scalars(select(Model).order_by(Model.version)))

    def model_dir(self, model_id: str) -> Path:
        return self.artifacts.path("models", model_id)

    def utility_dir(self, model_id: str, revision: int) -> Path:
        return self.artifacts.path("utilities", f"{model_id}/r{revision}")

    def model_trained(self, model_id: str, clusters: list[dict], metrics: dict) -> None:
        with self.sessions.begin() as s:
            s.execute(update(Model).where(Model.id == model_id).values(state="ready", clusters=clusters, metrics=metrics))

    def cluster_png(self, model_id: str, cluster_id: int) -> Path:
        model = self.get_model(model_id)
        for c in model.clusters or []:
            if c["id"] == cluster_id:
                return self.model_dir(model_id) / "clusters" / c["samples_png"]
        raise NotFound(f"model {model_id} has no cluster {cluster_id}")

    def put_ranking(self, model_id: str, ranking, if_match: str | None) -> tuple[Model, Job]:
        """Store a ranking based on revision ``if_match``; the job's ``params["revision"]`` is the one written
        (the model re-read after commit may already be at a later one)."""
        if if_match is None or if_match.strip() == "*":
            # "*" (any revision) would skip the lost-update check: a ranking is always based on one the operator saw.
            raise PreconditionRequired("send If-Match with the model's ETag (its ranking revision); * is not taken")
        with self.sessions.begin() as s:
            model = self._get(s, Model, model_id, "model")
            if model.state != "ready":
                raise Conflict(f"model {model_id} is {model.state}: it has no clusters to rank yet")
            if if_match.strip() != etag(model.revision):
                raise PreconditionFailed(f"stale revision {if_match.strip()[:40]}: the ranking is at {etag(model.revision)} "
                                         "(someone else ranked meanwhile); reload it and rank again")
            try:
                groups = validate_ranking(ranking, [c["id"] for c in model.clusters])
            except RankingError as err:
                raise InvalidRequest(str(err)) from None
            revision = model.revision + 1
            # Conditional on the revision read above, so a concurrent writer cannot slip in between.
            done = s.execute(update(Model).where(Model.id == model_id, Model.revision == model.revision)
                             .values(ranking=groups, revision=revision))
            if done.rowcount != 1:
                raise PreconditionFailed("the ranking changed while this one was stored; reload and rank again")
            job = self.jobs.create(s, "fit_utility", model_id, {"revision": revision, "ranking": groups})
        self.jobs.submit(job.id)
        return self.get_model(model_id), job

    def utility_fitted(self, model_id: str, revision: int, report: dict) -> None:
        with self.sessions.begin() as s:
            model = self._get(s, Model, model_id, "model")
            if model.utility_revision is None or revision > model.utility_revision:
                model.utility_revision = revision
                model.utility = {"revision": revision, "clusters": report["clusters"],
                                 "calibration": report["calibration"]}

    # ------------------------------------------------------------------ deployments
    def deploy(self, model_id: str) -> Deployment:
        try:  # this process's cost queries see the switch at once
            return self._deploy(model_id)
        finally:
            self._active.forget()

    def _deploy(self, model_id: str) -> Deployment:
        with self.sessions.begin() as s:
            model = self._get(s, Model, model_id, "model")
            if model.utility_revision is None:
                raise Conflict(f"model {model_id} has no fitted utility yet: rank its clusters first")
            return history.append_deploy(s, Deployment, model_id=model_id, utility_revision=model.utility_revision)

    def active_deployment(self) -> Deployment:
        with self.sessions() as s:
            row = history.newest(s, Deployment)
        if row is None:
            raise Conflict("nothing is deployed yet: POST /v1/deployments {model_id} first")
        return row

    def rollback(self) -> Deployment:
        try:  # this process's cost queries see the switch at once
            return self._rollback()
        finally:
            self._active.forget()

    def _rollback(self) -> Deployment:
        with self.sessions.begin() as s:
            return history.append_rollback(s, Deployment, ("model_id", "utility_revision"))

    def deployment_history(self, limit: int = 50) -> list[Deployment]:
        with self.sessions() as s:
            return history.history(s, Deployment, limit)

    def _load_cost_model(self, model_id: str, revision: int) -> TerrainCostModel:
        from .registry import load_cost_model  # torch model loading only where costs are asked for
        measured = len(self.serving_speeds.timings)
        cost_model = load_cost_model(self.model_dir(model_id), self.utility_dir(model_id, revision),
                                     self.encoder_serving, self.serving_speeds)
        if len(self.serving_speeds.timings) != measured:
            self._write_speeds()
        log.info("model %s (utility revision %d) serves its encoder as %s: %s", model_id, revision,
                 cost_model.report.chosen, cost_model.report.reason)
        return cost_model

    def deployed_cost_model(self) -> tuple[Deployment, Model, TerrainCostModel]:
        """The active deployment's cost model (the active row polled: ``history.ActiveDeployment``)."""
        dep = self._active.get()
        model, cost_model = self.costs.deployed(dep, self.get_model)
        return dep, model, cost_model

    def model_cost_model(self, model_id: str) -> tuple[Model, TerrainCostModel]:
        """Any model's cost model under its newest fitted utility, deployed or not (the operator's preview)."""
        model = self.get_model(model_id)
        if model.utility_revision is None:
            raise Conflict(f"model {model_id} has no fitted utility yet: rank its clusters first")
        return model, self.costs.cost_model(model_id, model.utility_revision)

    def projector(self, profile_name: str) -> tuple[RobotProfile, CostmapProjector]:
        profile = self.profile(profile_name)
        return profile, self.costs.projector(profile)

    # ------------------------------------------------------------------ cost queries
    def costmap_for(self, frame: bytes, profile_name: str, raw: bool = False, model_id: str | None = None) -> dict:
        """The costmap of one JPEG/PNG frame (DESIGN.md contract, cells base64 uint8) under the deployed model,
        or under ``model_id``'s newest utility."""
        profile, projector = self.projector(profile_name)
        image = decode_frame(frame, profile)  # a bad frame is refused before any model is loaded
        if model_id is None:
            _, model, cost_model = self.deployed_cost_model()
        else:
            model, cost_model = self.model_cost_model(model_id)
        grid = terrain_cost_grid(projector, image, cost_model.patch_cost)
        return self._costmap_json(grid, projector.spec, model, profile_name, raw)

    def plan_for(self, frame: bytes, profile_name: str, goal_xy: tuple[float, float],
                 obstacles_xy: np.ndarray | None = None, with_costmap: bool = False,
                 stream: StreamCellCosts | None = None, pose: tuple[float, float, float] | None = None,
                 people: np.ndarray | None = None, give_way: GiveWay | None = None) -> dict:
        """One planning step on a frame: the arcs with their cost terms, the chosen one, the command (v, omega).
        stream and pose: a robot's stream remembers the cells it costed and encodes only new ones (None, or
        no pose: every cell in view is encoded). people: the robot's tracked people ``(x, y, vx, vy)``, base
        frame: planned around with their social cost, and given way to for as long as the stream's
        ``give_way`` allows at a time (echoed in the answer)."""
        t0 = time.perf_counter()
        profile, projector = self.projector(profile_name)
        image = decode_frame(frame, profile)  # a bad frame is refused before any model is loaded
        dep, model, cost_model = self.deployed_cost_model()
        obstacles = np.zeros((0, 2)) if obstacles_xy is None else obstacles_xy
        plan, grid, encoded = plan_frame(image, np.asarray(goal_xy, float), obstacles, cost_model, projector,
                                         PlannerSettings(), stream, pose, owner=(model.id, dep.utility_revision, profile_name),
                                         people=people, may_wait=give_way is None or give_way.may_wait(time.monotonic()))
        if give_way is not None:
            give_way.planned(plan.v, plan.omega, time.monotonic())
        out = {"model_id": model.id, "model_version": model.version, **plan.as_json(), "cells_encoded": encoded,
               "cells_in_view": len(projector.visible_index)}
        if people is not None:
            out["people"] = np.round(people, 3).tolist()
        if with_costmap:
            out["costmap"] = self._costmap_json(grid, projector.spec, model, profile_name, False)
        out["latency_ms"] = (time.perf_counter() - t0) * 1000
        return out

    @staticmethod
    def _costmap_json(grid: np.ndarray, spec: CostmapSpec, model: Model, profile_name: str, raw: bool) -> dict:
        msg = costmap_message(grid, spec)
        msg["cells"] = base64.b64encode(msg["cells"].tobytes()).decode()
        msg["raw"] = base64.b64encode(grid.astype(np.float32).tobytes()).decode() if raw else None
        return {"model_id": model.id, "model_version": model.version, "profile": profile_name, "encoding": "uint8", **msg}
