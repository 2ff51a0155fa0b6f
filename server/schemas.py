"""Request and response bodies of the HTTP API (apart from the storage rows they are built from)."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from alignav.models.config import TRAINED_METHODS, VISUAL_ARCHS, TrainConfig
from alignav.models.social import SCAN_BEAMS
from alignav.models.social_bc import COMPLIANT_EPSILON_M
from alignav.models.social_config import BC_TRAINING
from alignav.models.voila_config import VoilaConfig

TRAIN = TrainConfig()

Finite = ConfigDict(extra="forbid", allow_inf_nan=False)


class RecordingOut(BaseModel):
    id: str
    name: str
    format: Literal["ros1", "mcap"]
    size_bytes: int
    sha256: str
    topics: dict[str, dict]
    created_at: float


class DatasetIn(BaseModel):
    model_config = Finite
    recording_ids: list[str] = Field(min_length=1, max_length=100)
    profile: str = Field("husky-sim", max_length=100)


class DatasetOut(BaseModel):
    id: str
    recording_ids: list[str]
    profile: str
    state: Literal["pending", "ready", "failed"]
    counts: dict | None
    job_id: str | None
    created_at: float


class Accepted(BaseModel):
    id: str
    job_id: str


class JobRef(BaseModel):
    job_id: str


class TrainConfigIn(BaseModel):
    """The training settings a client may set; the defaults are the algorithm's (``TrainConfig``)."""
    model_config = Finite
    epochs: int = Field(TRAIN.epochs, ge=1, le=1000)
    batch_size: int = Field(TRAIN.batch_size, ge=4, le=1024)
    lr: float = Field(TRAIN.lr, gt=0, le=1)
    weight_decay: float = Field(TRAIN.weight_decay, ge=0, le=1)
    seed: int = Field(TRAIN.seed, ge=0, le=2**31 - 1)
    w_vi: float = Field(TRAIN.w_vi, ge=0, le=100)
    w_mm: float = Field(TRAIN.w_mm, ge=0, le=100)
    checkpoint_every: int = Field(TRAIN.checkpoint_every, ge=1, le=1000)
    serve_arch: Literal[VISUAL_ARCHS] | None = Field(  # type: ignore[valid-type]  # the tuple, as Literal[...]
        TRAIN.serve_arch, description="the lighter encoder the trained one is distilled into and served as; "
                                      "null serves the trained encoder")
    distill_epochs: int | None = Field(TRAIN.distill_epochs, ge=1, le=1000,
                                       description="distillation epochs; null: half of epochs")
    distill_min_cosine: float = Field(TRAIN.distill_min_cosine, ge=-1, le=1,
                                      description="the distilled encoder serves only if its median cosine to the "
                                                  "trained one on the training views is at least this")


class ModelIn(BaseModel):
    model_config = Finite
    dataset_id: str = Field(max_length=64)
    method: Literal[TRAINED_METHODS] = TRAIN.method  # type: ignore[valid-type]  # the tuple, as Literal[...]
    config: TrainConfigIn = TrainConfigIn()


class ClusterCost(BaseModel):
    id: int
    rank: int
    mean_utility: float
    mean_cost: float
    planner_cost: float | None = Field(None, description="the planner's terrain cost of the cluster: 0 for the "
                                       "best-ranked terrain, 1 for the worst")


class UtilityOut(BaseModel):
    revision: int
    clusters: list[ClusterCost]
    calibration: dict[str, float | list[float]]  # best_cost, worst_cost and rank_costs (mean C per ranked group)


class ModelOut(BaseModel):
    id: str
    version: int
    dataset_id: str
    parent_id: str | None
    method: str
    config: dict
    state: Literal["pending", "ready", "failed"]
    clusters: int | None = Field(description="number of terrain clusters (GET .../clusters lists them)")
    revision: int = Field(description="ranking revision, also the ETag")
    ranking: list[list[int]] | None
    utility: UtilityOut | None
    metrics: dict | None
    job_id: str | None
    lineage: dict
    created_at: float


class ClusterOut(BaseModel):
    id: int
    size: int
    samples_url: str
    tags: dict[str, int] | None = Field(None, description="ground-truth terrain tags of the members, where the "
                                        "recordings carried them (simulator runs): for evaluation, not for ranking")
    origin: Literal["trained", "known", "adaptation"] = Field("trained", description="adapted models: a known "
                                                              "cluster of the base model, or one of the adaptation set")
    adaptation: ExtrapolationOut | None = None


class ExtrapolationOut(BaseModel):
    """What PATERN made of one cluster of the adaptation set (its feel, f_pro, against the known terrains)."""

    id: int = Field(description="the cluster's ID in the adapted model")
    size: int
    nearest_known: int = Field(description="the known cluster it feels most like")
    distance: float = Field(description="f_pro distance between the centroids")
    runner_up: int | None = Field(None, description="the nearest known cluster ranked differently from nearest_known")
    runner_up_distance: float | None = None
    ambiguous: bool = Field(False, description="within the threshold, but the runner-up feels about as near "
                            "(distance ratio above the adaptation's ambiguity_ratio): the operator decides")
    inherited: int | None = Field(description="the known cluster whose preference it takes; null: needs the operator")
    needs_operator: bool
    visual_nearest: int = Field(description="the known cluster PATERN- would have taken it for by its look")
    visual_agreement: float = Field(description="fraction of its samples PATERN- already saw as the inherited terrain")
    visually_novel: bool
    felt_utility: float = Field(description="u_pro of its feel: the preference its feel suggests (higher is better)")


class AdaptationIn(BaseModel):
    model_config = Finite
    recording_ids: list[str] = Field(min_length=1, max_length=100, description="recordings made on the new ground")
    threshold: float | None = Field(None, gt=0, le=100, description="feel distance within which a known terrain's "
                                    "preference is inherited (default: the server's ALIGNAV_PATERN_THRESHOLD, 1.0)")
    ambiguity_ratio: float | None = Field(None, gt=0, le=1, description="a feel cluster inherits only if nearer its "
                                          "nearest known terrain than this fraction of the distance to the nearest "
                                          "one ranked differently; else the operator is asked (default: the "
                                          "server's ALIGNAV_PATERN_AMBIGUITY, 0.8; 1 never asks)")


class AdaptationOut(BaseModel):
    id: str = Field(description="the adapted model's ID")
    base_model_id: str | None
    job_id: str | None
    status: Literal["training", "failed", "needs_operator", "fitting_utility", "awaiting_approval", "deployed"]
    revision: int
    threshold: float | None = None
    ambiguity_ratio: float | None = Field(None, description="a cluster nearer its nearest known terrain than this "
                                          "fraction of the distance to a differently ranked one inherits; else ambiguous")
    adaptation_samples: int | None = None
    base_ranking: list[list[int]] | None = None
    needs_operator: list[int] = Field(default_factory=list, description="clusters the operator must rank")
    clusters: list[ExtrapolationOut] = Field(default_factory=list)


class RankingIn(BaseModel):
    model_config = Finite
    ranking: list[list[int]] = Field(min_length=1, max_length=256,
                                     description="cluster IDs, best first; a group of several is a tie")


class JobOut(BaseModel):
    id: str
    kind: str
    target_id: str
    state: Literal["queued", "running", "succeeded", "failed", "cancelled"]
    progress: float
    message: str
    attempts: int
    worker: str | None = Field(description="host:pid of the worker that ran it last")
    created_at: float
    started_at: float | None
    finished_at: float | None


class DeploymentIn(BaseModel):
    model_config = Finite
    model_id: str = Field(max_length=64)


class DeploymentOut(BaseModel):
    seq: int
    model_id: str
    utility_revision: int
    action: Literal["deploy", "rollback"]
    previous_seq: int | None
    created_at: float


class Origin(BaseModel):
    x: float
    y: float
    yaw: float


class CostmapOut(BaseModel):
    model_id: str
    model_version: int
    profile: str
    frame: str = "base_link"
    resolution_m: float
    width: int
    height: int
    origin: Origin = Field(description="base-frame pose of the corner of cell (0, 0)")
    encoding: Literal["uint8"] = "uint8"
    cells: str = Field(description="base64 of width x height uint8, row-major, row 0 at minimum y; Nav2 values "
                                   "0 free .. 252 costly, 255 unknown")
    raw: str | None = Field(None, description="base64 float32 cost in [0, 1], NaN unknown (with ?raw=true)")


class ArcOut(BaseModel):
    curvature: float
    length: float
    terrain_cost: float
    goal_cost: float
    clearance_m: float | None = Field(description="nearest obstacle along the arc, m; null with none in sight")
    total: float | None


class Command(BaseModel):
    v: float
    omega: float


class PlanOut(BaseModel):
    model_id: str
    model_version: int
    arcs: list[ArcOut]
    chosen: int
    command: Command
    latency_ms: float
    cells_encoded: int = Field(description="costmap cells whose patches this frame encoded (a stream with poses "
                               "reuses the cells it costed already)")
    cells_in_view: int = Field(description="costmap cells the camera sees")
    costmap: CostmapOut | None = None
    people: list[list[float]] | None = Field(None, description="the tracked people planned around, (x, y, vx, vy) "
                                             "in the base frame, as the stream's control message gave them")


class RobotError(BaseModel):
    status: int
    detail: str


class RobotOut(BaseModel):
    """A robot that streams (or streamed in the last minute) to ``/v1/stream``, as ``GET /v1/robots`` lists it."""
    name: str
    connected: bool
    last_seen: float = Field(description="unix time of its last message (or of its disconnection)")
    connected_at: float = Field(description="unix time its current (or last) connection opened")
    pose: list[float] | None = Field(description="[x, y, yaw] in its odometry frame (m, m, rad), as it last sent it")
    goal: list[float] | None = Field(description="[x, y]: the goal of its last control message, in its odometry frame")
    goal_requested: list[float] | None = Field(None, description="[x, y]: the last goal an operator sent it (odometry)")
    info: dict[str, str | int | float] = Field(description="what it says of itself, e.g. {world, terrain}")
    rate_hz: float = Field(description="costmap updates per second over the last 5 s")
    plan_hz: float = Field(0.0, description="plans per second over the last 5 s")
    model_version: int | None
    latency_ms: float | None = Field(description="server-side time of its newest plan")
    people: int | None = Field(None, description="the tracked people its newest plan went round (None: it sends none)")
    plans: int = 0
    dropped: int = Field(0, description="frames dropped (a newer one arrived while one was planned)")
    error: RobotError | None = Field(description="the last error answered to it since its last plan")


class GoalIn(BaseModel):
    model_config = Finite
    x: float = Field(ge=-1e6, le=1e6, description="odometry frame of the robot, m")
    y: float = Field(ge=-1e6, le=1e6, description="odometry frame of the robot, m")


class GoalOut(BaseModel):
    name: str
    goal: list[float]


# ---------------------------------------------------------------------------------------------- VOILA
VOILA = VoilaConfig()


class DemonstrationOut(BaseModel):
    id: str
    name: str
    format: Literal["video", "ros1", "mcap"]
    size_bytes: int
    sha256: str
    frames: int
    width: int
    height: int
    topic: str | None
    world: str | None = Field(description="the simulated world it was filmed in (None: a user's own video)")
    has_path: bool = Field(description="its true path is known (simulated demonstrations; for evaluation only)")
    strip_url: str
    created_at: float


class FilmDemonstrationIn(BaseModel):
    """Film a demonstration in the simulator: a person walking a built-in world's route with a phone
    (``walker``), or the robot's own camera driven along it (``robot``)."""
    model_config = Finite
    world: str = Field(max_length=64)
    agent: Literal["walker", "robot"] = "walker"


class VoilaConfigIn(BaseModel):
    """The VOILA training settings a client may set; the defaults are the algorithm's (``VoilaConfig``)."""
    model_config = Finite
    steps: int = Field(VOILA.steps, ge=1, le=1_000_000, description="SAC's environment steps (the thesis: 100 k)")
    random_frames: int = Field(VOILA.random_frames, ge=1, le=100_000, description="random-rollout frames for the autoencoder")
    learning_starts: int = Field(VOILA.learning_starts, ge=1, le=100_000)
    batch_size: int = Field(VOILA.batch_size, ge=4, le=4096)
    checkpoint_every: int = Field(VOILA.checkpoint_every, ge=10, le=1_000_000)
    seed: int = Field(VOILA.seed, ge=0, le=2**31 - 1)
    camera: tuple[int, int] = Field(VOILA.camera, description="the robot camera's width and height, pixels")
    start_along_route: float = Field(VOILA.start_along_route, ge=0, le=1,
                                     description="the share of training episodes started along the world's route")
    rae_epochs: int = Field(VOILA.rae.epochs, ge=1, le=1000, description="the autoencoder's training epochs")

    def to_config(self) -> dict:
        raw = self.model_dump()
        return {k: v for k, v in raw.items() if k != "rae_epochs"} | {"rae": {"epochs": raw["rae_epochs"]}}


class PolicyIn(BaseModel):
    model_config = Finite
    demonstration_id: str = Field(max_length=40)
    world: str = Field(max_length=64, description="a built-in world the policy learns in")
    method: Literal["voila", "voila_lidar"] = "voila"
    config: VoilaConfigIn = VoilaConfigIn()


class PolicyOut(BaseModel):
    id: str
    version: int
    demonstration_id: str
    world: str
    method: str
    config: dict
    state: Literal["pending", "ready", "failed"]
    metrics: dict | None
    job_id: str | None
    lineage: dict
    created_at: float


class EpisodeOut(BaseModel):
    step: int = Field(description="SAC's environment step at the episode's end")
    reward: float
    length: int
    end: str = Field(description="collision | lost | end | time")
    frame: int = Field(description="the demonstration frame it had reached")


class PolicyDeploymentIn(BaseModel):
    model_config = Finite
    policy_id: str = Field(max_length=40)


class PolicyDeploymentOut(BaseModel):
    seq: int
    policy_id: str
    action: Literal["deploy", "rollback"]
    previous_seq: int | None
    created_at: float


class ScanIn(BaseModel):
    """A laser scan for the LiDAR policy: ranges in metres, counter-clockwise from straight behind."""
    model_config = Finite
    scan: list[float] = Field(min_length=1, max_length=4096)


class ActOut(BaseModel):
    policy_id: str
    policy_version: int
    method: str
    robot: str
    v: float = Field(description="forward speed, m/s")
    omega: float = Field(description="turn rate, rad/s (counter-clockwise)")
    steer: float = Field(description="the steering it holds, -1 to 1")
    throttle: float = Field(description="the throttle it holds, a fraction of full speed")
    action: list[float] = Field(description="the policy's action: the changes of steering and throttle")
    step: int = Field(description="frames this robot's drive has had since it started or reset")
    latency_ms: float


# ---------------------------------------------------------------------------------------------- social planners
class SocialDatasetOut(BaseModel):
    id: str
    name: str
    source: Literal["npz", "bag", "scenes"] = Field(description="an alignav social .npz, a ROS bag (or MCAP), an "
                                                                "ETH/UCY scene file")
    sha256: str
    size_bytes: int
    states: int = Field(description="demonstration states read from it")
    demonstrators: int = Field(description="the people (or robot runs) who demonstrated")
    tags: list[str]
    created_at: float


class SocialTrainingIn(BaseModel):
    """The networks' training settings a client may set; the defaults are the hybrid's (``BC_TRAINING``)."""
    model_config = Finite
    epochs: int = Field(BC_TRAINING.epochs, ge=1, le=1000)
    batch_size: int = Field(BC_TRAINING.batch_size, ge=1, le=4096)
    lr: float = Field(BC_TRAINING.lr, gt=0, le=1)
    weight_decay: float = Field(BC_TRAINING.weight_decay, ge=0, le=1)
    width: int = Field(BC_TRAINING.width, ge=1, le=256, description="the networks' channels / hidden units")
    seed: int = Field(BC_TRAINING.seed, ge=0, le=2**31 - 1)


class SocialPlannerIn(BaseModel):
    model_config = Finite
    dataset_ids: list[str] = Field(min_length=1, max_length=100)
    epsilon_m: float = Field(COMPLIANT_EPSILON_M, gt=0, le=5,
                             description="C's plan within this Hausdorff distance of a demonstration is compliant")
    config: SocialTrainingIn = SocialTrainingIn()


class SocialPlannerOut(BaseModel):
    id: str
    version: int
    dataset_ids: list[str]
    epsilon_m: float
    config: dict
    state: Literal["pending", "ready", "failed"]
    metrics: dict | None = Field(description="what training measured (states, D^N share, losses, the gate's "
                                             "threshold, held-out alpha); {error} when it failed")
    job_id: str | None
    lineage: dict = Field(description="the datasets (id, name, source, sha256), epsilon_m and the settings")
    created_at: float


class SocialPlannerDeploymentIn(BaseModel):
    model_config = Finite
    planner_id: str = Field(max_length=40)


class SocialPlannerDeploymentOut(BaseModel):
    seq: int
    planner_id: str
    action: Literal["deploy", "rollback"]
    previous_seq: int | None
    created_at: float


class SocialPlanIn(BaseModel):
    """One planning cycle among people; the numbers are checked by the service (a NaN range is a 422)."""
    model_config = ConfigDict(extra="forbid")
    robot: str = Field(pattern=r"^[A-Za-z0-9_.-]{1,64}$", description="the robot planning: its scan history is its own")
    scan: list[float | None] = Field(max_length=4096, description=(
        f"{SCAN_BEAMS} ranges, m, counter-clockwise from straight behind; null (or Infinity) where no return"))
    goal: list[float] = Field(max_length=8, description="(x, y) in the robot's base frame, m")
    velocity: list[float] = Field([0.0, 0.0], max_length=8, description="(v m/s, omega rad/s)")
    pose: list[float] = Field(max_length=8, description="(x, y, yaw): odometry, for the scan history")
    people: list[list[float]] | None = Field(None, max_length=1000, description=(
        "tracked people [[x, y, vx, vy], ...], base frame (at most 64)"))
    t_s: float | None = Field(None, description="the scan's time, s (the server's clock when left out)")


class SocialCommand(BaseModel):
    v: float = Field(description="forward speed, m/s")
    omega: float = Field(description="turn rate, rad/s")


class SocialPlanOut(BaseModel):
    planner_id: str
    planner_version: int
    robot: str
    branch: Literal["classical", "learned"] = Field(description="which branch's path is followed")
    p_compliant: float = Field(description="the gate's probability that C's plan is compliant here")
    threshold: float = Field(description="the gate's threshold: C plans where p_compliant is at least this")
    vetoed: bool = Field(description="L was chosen but its path was unsafe, so C's is followed")
    plan: list[list[float]] = Field(description="the path followed, base frame, m")
    classical_plan: list[list[float]] = Field(description="C's plan, base frame, m")
    command: SocialCommand
    people: list[list[float]]
    latency_ms: float
