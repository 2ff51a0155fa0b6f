"""The metadata DB's schema version, and the ordered steps that upgrade an older database on start.

A database records its version in the one-row ``schema_info`` table. Opening one (``upgrade``, which the
service calls on start):

- empty: the tables of this release are created (store/db.py) and stamped with ``SCHEMA_VERSION``;
- tables without ``schema_info``: made by alignav 0.1, which carried no version: that is version 1;
- an older version: each step after it is applied in order, each in its own transaction together with
  its version bump, so an upgrade that fails or is killed part-way leaves the database at the version
  before the failed step, never half-migrated (SQLite and PostgreSQL run DDL inside transactions);
- a newer version than this release knows: refused (``SchemaTooNew``), nothing is touched.

Several processes may start together on one database: on SQLite each step takes the write lock first
(``BEGIN IMMEDIATE``) and re-reads the version, so one process upgrades and the others find it done; on
other databases the version row is read ``FOR UPDATE``. Steps are written as plain SQL of their time,
not through the classes of store/db.py, which only ever describe the newest schema.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass

from sqlalchemy import Connection, Engine, insert, inspect, select, text, update

from alignav import __version__

from .db import Base, SchemaInfo, now
from .errors import SchemaTooNew, SchemaUpgradeFailed

log = logging.getLogger(__name__)

FIRST_VERSION = 1  # the tables of alignav 0.1 (store/db.py as it was then), which carried no version
V1_TABLES = ("recordings", "datasets", "models", "jobs", "deployments")


@dataclass(frozen=True)
class Migration:
    version: int  # the version this step brings a database to, from version - 1
    what: str
    apply: Callable[[Connection], None]


def _v2_indexes(conn: Connection) -> None:
    conn.execute(text("CREATE INDEX ix_recordings_sha256 ON recordings (sha256)"))
    conn.execute(text("CREATE INDEX ix_jobs_state ON jobs (state)"))


def _v3_voila_tables(conn: Connection) -> None:
    """VOILA's tables as version 3 made them, written out here (not store/db.py's classes, which move on)."""
    from sqlalchemy import JSON, Boolean, Column, Float, ForeignKey, Integer, MetaData, String, Table
    meta = MetaData()
    Table("models", meta, Column("id", String(40), primary_key=True))  # only for the foreign keys to resolve
    Table("demonstrations", meta,
          Column("id", String(40), primary_key=True), Column("name", String(255), nullable=False),
          Column("format", String(16), nullable=False), Column("size_bytes", Integer, nullable=False),
          Column("sha256", String(64), nullable=False, index=True), Column("frames", Integer, nullable=False),
          Column("width", Integer, nullable=False), Column("height", Integer, nullable=False),
          Column("topic", String(255), nullable=True), Column("world", String(64), nullable=True),
          Column("has_path", Boolean, nullable=False), Column("created_at", Float, nullable=False))
    Table("policies", meta,
          Column("id", String(40), primary_key=True), Column("version", Integer, nullable=False, unique=True),
          Column("demonstration_id", String(40), ForeignKey("demonstrations.id"), nullable=False),
          Column("world", String(64), nullable=False), Column("method", String(32), nullable=False),
          Column("config", JSON, nullable=False), Column("state", String(16), nullable=False),
          Column("metrics", JSON, nullable=True), Column("job_id", String(40), nullable=True),
          Column("created_at", Float, nullable=False))
    Table("policy_deployments", meta,
          Column("seq", Integer, primary_key=True, autoincrement=True),
          Column("policy_id", String(40), ForeignKey("policies.id"), nullable=False),
          Column("action", String(16), nullable=False), Column("previous_seq", Integer, nullable=True),
          Column("created_at", Float, nullable=False))
    for name in ("demonstrations", "policies", "policy_deployments"):
        meta.tables[name].create(conn)


def _v4_social_planner_tables(conn: Connection) -> None:
    """The social planners' tables as version 4 made them, written out here (not store/db.py's classes)."""
    from sqlalchemy import JSON, Column, Float, ForeignKey, Integer, MetaData, String, Table
    meta = MetaData()
    Table("social_datasets", meta,
          Column("id", String(40), primary_key=True), Column("name", String(255), nullable=False),
          Column("source", String(16), nullable=False), Column("sha256", String(64), nullable=False, index=True),
          Column("size_bytes", Integer, nullable=False), Column("states", Integer, nullable=False),
          Column("demonstrators", Integer, nullable=False), Column("tags", JSON, nullable=False),
          Column("created_at", Float, nullable=False))
    Table("social_planners", meta,
          Column("id", String(40), primary_key=True), Column("version", Integer, nullable=False, unique=True),
          Column("dataset_ids", JSON, nullable=False), Column("epsilon_m", Float, nullable=False),
          Column("config", JSON, nullable=False), Column("state", String(16), nullable=False),
          Column("metrics", JSON, nullable=True), Column("job_id", String(40), nullable=True),
          Column("created_at", Float, nullable=False))
    Table("social_planner_deployments", meta,
          Column("seq", Integer, primary_key=True, autoincrement=True),
          Column("planner_id", String(40), ForeignKey("social_planners.id"), nullable=False),
          Column("action", String(16), nullable=False), Column("previous_seq", Integer, nullable=True),
          Column("created_at", Float, nullable=False))
    for name in ("social_datasets", "social_planners", "social_planner_deployments"):
        meta.tables[name].create(conn)


MIGRATIONS: tuple[Migration, ...] = (
    Migration(2, "schema_info; indexes on recordings.sha256 (uploads) and jobs.state (job counts, the reaper)",
              _v2_indexes),
    Migration(3, "VOILA: demonstrations, policies, policy_deployments", _v3_voila_tables),
    Migration(4, "social planners: social_datasets, social_planners, social_planner_deployments",
              _v4_social_planner_tables),
)
SCHEMA_VERSION = MIGRATIONS[-1].version


def where(engine: Engine) -> str:
    """The database's URL for messages, without its password."""
    return engine.url.render_as_string(hide_password=True)


def schema_version(engine: Engine) -> int | None:
    """The version a database is at: None when it is empty, 1 for tables without a version."""
    with engine.connect() as conn:
        return _version(conn)


def upgrade(engine: Engine, migrations: Sequence[Migration] = MIGRATIONS) -> int:
    """Bring the database to the newest version ``migrations`` know (creating it if empty); returns that version."""
    current = migrations[-1].version if migrations else FIRST_VERSION
    if [m.version for m in migrations] != list(range(FIRST_VERSION + 1, current + 1)):
        raise ValueError(f"migration steps must go up one version at a time from {FIRST_VERSION + 1}: "
                         f"{[m.version for m in migrations]}")
    with engine.connect() as conn:  # the common case, a DB at this version, takes no write lock
        seen = _version(conn)
    if seen is not None and seen >= current:
        _refuse_newer(engine, seen, current)
        return current
    with _transaction(engine) as conn:
        version = _version(conn, lock=True)
        if version is None:  # a new database: this release's tables, at this release's version
            Base.metadata.create_all(conn)
            conn.execute(insert(SchemaInfo).values(id=1, version=current, release=__version__, updated_at=now()))
            log.info("metadata DB %s: created at schema version %d", where(engine), current)
            return current
        if not inspect(conn).has_table(SchemaInfo.__tablename__):  # alignav 0.1's tables: stamp them version 1
            Base.metadata.tables[SchemaInfo.__tablename__].create(conn)
            conn.execute(insert(SchemaInfo).values(id=1, version=FIRST_VERSION, release="0.1", updated_at=now()))
    _refuse_newer(engine, version, current)
    for step in migrations:
        if step.version <= version:
            continue
        with _transaction(engine) as conn:
            version = _version(conn, lock=True) or FIRST_VERSION
            if version >= step.version:
                continue  # another process applied it meanwhile
            try:
                step.apply(conn)
                conn.execute(update(SchemaInfo).where(SchemaInfo.id == 1)
                             .values(version=step.version, release=__version__, updated_at=now()))
            except Exception as err:
                first_line = (str(err).strip().splitlines() or [""])[0]
                raise SchemaUpgradeFailed(
                    f"upgrading the metadata DB {where(engine)} to schema version {step.version} ({step.what}) failed: "
                    f"{err.__class__.__name__}: {first_line}; it is still at version {step.version - 1}") from err
        log.info("metadata DB %s: upgraded to schema version %d (%s)", where(engine), step.version, step.what)
        version = step.version
    return version


def _refuse_newer(engine: Engine, version: int, current: int) -> None:
    if version > current:
        raise SchemaTooNew(f"the metadata DB {where(engine)} is at schema version {version} (written by alignav "
                           f"{schema_release(engine)}); this alignav {__version__} knows versions up to {current}: "
                           "run a newer alignav on it")


def schema_release(engine: Engine) -> str:
    """The alignav release that last created or upgraded the database ("" without a version row)."""
    with engine.connect() as conn:
        if not inspect(conn).has_table(SchemaInfo.__tablename__):
            return ""
        return conn.scalar(select(SchemaInfo.release).where(SchemaInfo.id == 1)) or ""


def _version(conn: Connection, lock: bool = False) -> int | None:
    tables = set(inspect(conn).get_table_names())
    if SchemaInfo.__tablename__ not in tables:
        return FIRST_VERSION if tables & set(V1_TABLES) else None
    q = select(SchemaInfo.version).where(SchemaInfo.id == 1)
    version = conn.scalar(q.with_for_update() if lock else q)
    if version is None:  # created and stamped in one transaction, so never seen without its row
        raise SchemaUpgradeFailed(f"the metadata DB has a {SchemaInfo.__tablename__} table without its row")
    return int(version)


@contextmanager
def _transaction(engine: Engine) -> Iterator[Connection]:
    with engine.begin() as conn:
        if conn.dialect.name == "sqlite":
            # pysqlite begins a transaction only before INSERT/UPDATE/DELETE, so DDL would commit on its own:
            # begin it here, and take the write lock at once, so a second process starting now waits for this step.
            conn.exec_driver_sql("BEGIN IMMEDIATE")
        yield conn
