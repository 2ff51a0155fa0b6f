"""The metadata database: SQLAlchemy tables for recordings, datasets, models, jobs and deployments, and for
VOILA's demonstrations, policies and policy deployments, and for the social planners' datasets, planners and
their deployments.

SQLite in WAL mode by default (readers never wait for the one writer; several processes share the
file), any SQLAlchemy URL otherwise (``postgresql+psycopg://...``). Rows only describe artifacts; the
bytes live in the artifact store. Times are UNIX seconds.

These classes are the newest schema; ``schema_info`` holds the version a database is at, and
store/schema.py creates a new database at it or upgrades an older one step by step. A change to a table
here needs a migration step there (tests/test_store_schema.py checks that both give the same tables).
"""

from __future__ import annotations

import time
import uuid

from sqlalchemy import JSON, Boolean, Float, ForeignKey, Integer, String, Text, create_engine, event
from sqlalchemy.engine import Engine
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, sessionmaker


def new_id(prefix: str) -> str:
    return f"{prefix}_{uuid.uuid4().hex[:12]}"


def now() -> float:
    return time.time()


class Base(DeclarativeBase):
    pass


class Recording(Base):
    __tablename__ = "recordings"
    id: Mapped[str] = mapped_column(String(40), primary_key=True)
    name: Mapped[str] = mapped_column(String(255))
    format: Mapped[str] = mapped_column(String(16))  # ros1 | mcap | sqlite3
    size_bytes: Mapped[int] = mapped_column(Integer)
    sha256: Mapped[str] = mapped_column(String(64), index=True)  # an upload looks its bytes up (schema 2)
    topics: Mapped[dict] = mapped_column(JSON)
    created_at: Mapped[float] = mapped_column(Float, default=now)


class Dataset(Base):
    __tablename__ = "datasets"
    id: Mapped[str] = mapped_column(String(40), primary_key=True)
    recording_ids: Mapped[list] = mapped_column(JSON)
    profile: Mapped[str] = mapped_column(String(255))
    state: Mapped[str] = mapped_column(String(16), default="pending")  # pending | ready | failed
    counts: Mapped[dict | None] = mapped_column(JSON, nullable=True)
    job_id: Mapped[str | None] = mapped_column(String(40), nullable=True)
    created_at: Mapped[float] = mapped_column(Float, default=now)


class Model(Base):
    """A trained, clustered terrain encoder; its ranking revision counts the operator rankings it got."""
    __tablename__ = "models"
    id: Mapped[str] = mapped_column(String(40), primary_key=True)
    version: Mapped[int] = mapped_column(Integer, unique=True)
    dataset_id: Mapped[str] = mapped_column(ForeignKey("datasets.id"))
    parent_id: Mapped[str | None] = mapped_column(String(40), nullable=True)
    method: Mapped[str] = mapped_column(String(32))
    config: Mapped[dict] = mapped_column(JSON)
    state: Mapped[str] = mapped_column(String(16), default="pending")  # pending | ready | failed
    clusters: Mapped[list | None] = mapped_column(JSON, nullable=True)
    metrics: Mapped[dict | None] = mapped_column(JSON, nullable=True)
    ranking: Mapped[list | None] = mapped_column(JSON, nullable=True)
    revision: Mapped[int] = mapped_column(Integer, default=0)  # bumped by every accepted ranking
    utility_revision: Mapped[int | None] = mapped_column(Integer, nullable=True)  # revision of the fitted utility
    utility: Mapped[dict | None] = mapped_column(JSON, nullable=True)  # per-cluster costs of that fit
    job_id: Mapped[str | None] = mapped_column(String(40), nullable=True)
    created_at: Mapped[float] = mapped_column(Float, default=now)


class Job(Base):
    __tablename__ = "jobs"
    id: Mapped[str] = mapped_column(String(40), primary_key=True)
    kind: Mapped[str] = mapped_column(String(32))  # build_dataset | train_model | fit_utility | adapt_model | ... (workers/jobs.py)
    target_id: Mapped[str] = mapped_column(String(40))
    params: Mapped[dict] = mapped_column(JSON, default=dict)
    # queued|running|succeeded|failed|cancelled; indexed (schema 2): counted per scrape, scanned by the reaper
    state: Mapped[str] = mapped_column(String(16), default="queued", index=True)
    progress: Mapped[float] = mapped_column(Float, default=0.0)
    message: Mapped[str] = mapped_column(Text, default="queued")
    cancel_requested: Mapped[bool] = mapped_column(Boolean, default=False)
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    run_token: Mapped[str | None] = mapped_column(String(40), nullable=True)  # which worker run owns it
    worker: Mapped[str | None] = mapped_column(String(255), nullable=True)
    heartbeat_at: Mapped[float | None] = mapped_column(Float, nullable=True)
    created_at: Mapped[float] = mapped_column(Float, default=now)
    started_at: Mapped[float | None] = mapped_column(Float, nullable=True)
    finished_at: Mapped[float | None] = mapped_column(Float, nullable=True)


class Deployment(Base):
    """Append-only history; the active deployment is the newest row. Rollback appends a row too."""
    __tablename__ = "deployments"
    seq: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    model_id: Mapped[str] = mapped_column(ForeignKey("models.id"))
    utility_revision: Mapped[int] = mapped_column(Integer)
    action: Mapped[str] = mapped_column(String(16))  # deploy | rollback
    previous_seq: Mapped[int | None] = mapped_column(Integer, nullable=True)  # what a rollback returns to
    created_at: Mapped[float] = mapped_column(Float, default=now)


class Demonstration(Base):
    """A person's (or a robot's) video of a route, or a bag with a camera topic: VOILA learns from its frames."""
    __tablename__ = "demonstrations"
    id: Mapped[str] = mapped_column(String(40), primary_key=True)
    name: Mapped[str] = mapped_column(String(255))
    format: Mapped[str] = mapped_column(String(16))  # video | ros1 | mcap
    size_bytes: Mapped[int] = mapped_column(Integer)
    sha256: Mapped[str] = mapped_column(String(64), index=True)
    frames: Mapped[int] = mapped_column(Integer)
    width: Mapped[int] = mapped_column(Integer)
    height: Mapped[int] = mapped_column(Integer)
    topic: Mapped[str | None] = mapped_column(String(255), nullable=True)  # a bag's image topic
    world: Mapped[str | None] = mapped_column(String(64), nullable=True)  # recorded in this simulated world
    has_path: Mapped[bool] = mapped_column(Boolean, default=False)  # its true path is known (simulated: evaluation only)
    created_at: Mapped[float] = mapped_column(Float, default=now)


class Policy(Base):
    """A driving policy learned from a demonstration in a world (VOILA)."""
    __tablename__ = "policies"
    id: Mapped[str] = mapped_column(String(40), primary_key=True)
    version: Mapped[int] = mapped_column(Integer, unique=True)
    demonstration_id: Mapped[str] = mapped_column(ForeignKey("demonstrations.id"))
    world: Mapped[str] = mapped_column(String(64))
    method: Mapped[str] = mapped_column(String(32))
    config: Mapped[dict] = mapped_column(JSON)
    state: Mapped[str] = mapped_column(String(16), default="pending")  # pending | ready | failed
    metrics: Mapped[dict | None] = mapped_column(JSON, nullable=True)
    job_id: Mapped[str | None] = mapped_column(String(40), nullable=True)
    created_at: Mapped[float] = mapped_column(Float, default=now)


class PolicyDeployment(Base):
    """Which policy robots drive with: append-only like ``deployments``."""
    __tablename__ = "policy_deployments"
    seq: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    policy_id: Mapped[str] = mapped_column(ForeignKey("policies.id"))
    action: Mapped[str] = mapped_column(String(16))  # deploy | rollback
    previous_seq: Mapped[int | None] = mapped_column(Integer, nullable=True)
    created_at: Mapped[float] = mapped_column(Float, default=now)


class SocialDataset(Base):
    """Demonstrations of walking among people (an alignav social ``.npz``, a ROS bag, an ETH/UCY scene file):
    what the social planners learn from."""
    __tablename__ = "social_datasets"
    id: Mapped[str] = mapped_column(String(40), primary_key=True)
    name: Mapped[str] = mapped_column(String(255))
    source: Mapped[str] = mapped_column(String(16))  # npz | bag | scenes
    sha256: Mapped[str] = mapped_column(String(64), index=True)
    size_bytes: Mapped[int] = mapped_column(Integer)
    states: Mapped[int] = mapped_column(Integer)
    demonstrators: Mapped[int] = mapped_column(Integer)
    tags: Mapped[list] = mapped_column(JSON)
    created_at: Mapped[float] = mapped_column(Float, default=now)


class SocialPlanner(Base):
    """A hybrid social planner (bc_dn, the gate and its threshold) learned from social datasets."""
    __tablename__ = "social_planners"
    id: Mapped[str] = mapped_column(String(40), primary_key=True)
    version: Mapped[int] = mapped_column(Integer, unique=True)
    dataset_ids: Mapped[list] = mapped_column(JSON)
    epsilon_m: Mapped[float] = mapped_column(Float)
    config: Mapped[dict] = mapped_column(JSON)
    state: Mapped[str] = mapped_column(String(16), default="pending")  # pending | ready | failed
    metrics: Mapped[dict | None] = mapped_column(JSON, nullable=True)
    job_id: Mapped[str | None] = mapped_column(String(40), nullable=True)
    created_at: Mapped[float] = mapped_column(Float, default=now)


class SocialPlannerDeployment(Base):
    """Which social planner robots plan with: append-only like ``deployments``."""
    __tablename__ = "social_planner_deployments"
    seq: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    planner_id: Mapped[str] = mapped_column(ForeignKey("social_planners.id"))
    action: Mapped[str] = mapped_column(String(16))  # deploy | rollback
    previous_seq: Mapped[int | None] = mapped_column(Integer, nullable=True)
    created_at: Mapped[float] = mapped_column(Float, default=now)


class SchemaInfo(Base):
    """One row: the schema version of this database, and the release that last created or upgraded it."""
    __tablename__ = "schema_info"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)  # always 1
    version: Mapped[int] = mapped_column(Integer)
    release: Mapped[str] = mapped_column(String(64))
    updated_at: Mapped[float] = mapped_column(Float, default=now)


def _sqlite_pragmas(dbapi_conn, _record) -> None:
    cur = dbapi_conn.cursor()
    cur.execute("PRAGMA journal_mode=WAL")
    cur.execute("PRAGMA synchronous=NORMAL")
    cur.execute("PRAGMA busy_timeout=15000")
    cur.execute("PRAGMA foreign_keys=ON")
    cur.close()


def make_engine(url: str) -> Engine:
    """An engine on the metadata DB; ``store.schema.upgrade`` makes its tables (the service does on start)."""
    if url.startswith("sqlite"):
        engine = create_engine(url, connect_args={"check_same_thread": False, "timeout": 15})
        event.listen(engine, "connect", _sqlite_pragmas)
    else:
        engine = create_engine(url, pool_pre_ping=True)
    return engine


def make_sessions(engine: Engine) -> sessionmaker:
    return sessionmaker(engine, expire_on_commit=False)
