"""Server settings, from ``ALIGNAV_*`` environment variables (or the CLI), validated at start-up.

    ALIGNAV_DATA_DIR        where the metadata DB, the queue (SQLite) and the artifacts live
    ALIGNAV_DB_URL          SQLAlchemy URL of the metadata DB (default: SQLite in the data directory)
    ALIGNAV_QUEUE_URL       job queue: empty (SQLite in the data directory) or redis://HOST:PORT/DB
    ALIGNAV_TOKENS          comma-separated role:token pairs, roles robot, operator, admin
    ALIGNAV_MAX_UPLOAD_MB   largest recording upload
    ALIGNAV_WORKERS         in-process job consumers of ``alignav serve`` (0: only ``alignav worker``s)
    ALIGNAV_INFERENCE_LANES threads answering costmap/plan/stream queries (default: one per core)
    ALIGNAV_MAX_WAITING_QUERIES     cost queries (costmap, plan) that may wait for an inference thread; past
                                    it a query is refused at once with 503 and Retry-After (default 16)
    ALIGNAV_ENCODER_SERVING how the visual encoder runs: auto (default: each way this machine offers is
                            measured when a model loads, the fastest that keeps the representation serves)
                            or one of float32, int8-x86, int8-fbgemm, int8-onednn, int8-qnnpack,
                            onnxruntime-float32
    ALIGNAV_PATERN_THRESHOLD        PATERN: farthest feel distance (f_pro) at which a novel terrain inherits
                                    the nearest known terrain's preference (default 1.0, the thesis's margin)
    ALIGNAV_PATERN_AMBIGUITY        PATERN: a novel terrain inherits only if it feels nearer its nearest known
                                    terrain than this fraction of the distance to the nearest one ranked
                                    differently; else the operator is asked (default 0.8; 1 never asks)
    ALIGNAV_PATERN_VISUAL_STEPS     PATERN: triplet training steps of the visual encoder (default 600)
    ALIGNAV_PATERN_PROPRIO_STEPS    PATERN: triplet training steps of the proprioceptive encoder (default 600)
    ALIGNAV_AUTO_DEPLOY_ADAPTATIONS deploy an adaptation that needs no operator answer at once (default: no,
                                    the operator approves it in the UI's Review tab)
"""

from __future__ import annotations

from pathlib import Path

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from alignav.models.config import SERVING_PATHS, PaternConfig

ROLES = ("robot", "operator", "admin")
PATERN = PaternConfig()  # the algorithm's defaults, written once there


def parse_tokens(text: str) -> dict[str, str]:
    """``"robot:abc,admin:xyz"`` -> {token: role}; raises ValueError naming the bad pair."""
    tokens: dict[str, str] = {}
    for pair in filter(None, (p.strip() for p in text.split(","))):
        role, sep, token = pair.partition(":")
        role, token = role.strip(), token.strip()
        if not sep or role not in ROLES or len(token) < 8:
            raise ValueError(f"ALIGNAV_TOKENS entry {pair.split(':')[0]!r}...: use role:token with a role of "
                             f"{', '.join(ROLES)} and a token of at least 8 characters")
        if token in tokens:
            raise ValueError("ALIGNAV_TOKENS names one token twice")
        tokens[token] = role
    return tokens


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="ALIGNAV_", extra="ignore")

    data_dir: Path = Path("runs/server")
    db_url: str = ""
    queue_url: str = ""
    tokens: str = ""
    max_upload_mb: float = Field(2048.0, gt=0, le=1 << 20)
    max_json_kb: float = Field(1024.0, gt=0, le=1 << 20)  # a JSON request body (IDs, a ranking): 413 past it
    body_timeout_s: float = Field(30.0, gt=0, le=3600)  # a request body that stalls this long is answered 408
    header_timeout_s: float = Field(30.0, gt=0, le=3600)  # a connection whose request headers take longer is closed
    workers: int = Field(1, ge=0, le=16)
    stale_job_s: float = Field(15.0, ge=2, le=3600)
    max_job_attempts: int = Field(2, ge=1, le=10)
    inference_lanes: int = Field(0, ge=0, le=64)  # threads answering cost queries; 0: one per core
    max_waiting_queries: int = Field(16, ge=1, le=4096)  # past this many waiting, a cost query is refused (503)
    patern_threshold: float = Field(PATERN.threshold, gt=0, le=100)  # how near a known terrain a novel one must feel
    patern_ambiguity: float = Field(PATERN.ambiguity_ratio, gt=0, le=1)  # distance ratio (nearest / differently ranked runner-up)
    patern_visual_steps: int = Field(PATERN.visual_steps, ge=1, le=100_000)  # triplet steps of f_vis (PATERN- and PATERN+)
    patern_proprio_steps: int = Field(PATERN.proprio_steps, ge=1, le=100_000)  # triplet steps of f_pro
    auto_deploy_adaptations: bool = False  # deploy an adaptation that needs no operator answer without approval
    encoder_serving: str = "auto"  # or one serving path (models/serving.py)

    @field_validator("encoder_serving")
    @classmethod
    def _serving_path(cls, v: str) -> str:
        if v not in ("auto", *SERVING_PATHS):
            raise ValueError(f"encoder_serving: use auto or one of {', '.join(SERVING_PATHS)}")
        return v

    @field_validator("tokens")
    @classmethod
    def _tokens_parse(cls, v: str) -> str:
        parse_tokens(v)
        return v

    @field_validator("queue_url")
    @classmethod
    def _queue_scheme(cls, v: str) -> str:
        if v and not v.startswith(("sqlite:///", "redis://", "rediss://", "unix://")):
            raise ValueError("queue_url: use sqlite:///PATH or redis://HOST:PORT/DB, or leave it empty")
        return v

    @property
    def token_roles(self) -> dict[str, str]:
        return parse_tokens(self.tokens)

    @property
    def max_upload_bytes(self) -> int:
        return int(self.max_upload_mb * (1 << 20))
