"""The metadata DB's schema versions: an older data directory is upgraded on start and still serves; a newer
one is refused in one line; an upgrade that fails or is killed part-way leaves the version before that step.

Every test runs on SQLite; those given ``db`` also run on PostgreSQL: a real server conftest starts (Debian's
postgresql), or the one ALIGNAV_TEST_POSTGRES_URL names (a database there that they may create databases from,
e.g. postgresql+psycopg://postgres@127.0.0.1/postgres); psycopg is in the [test] extra.
"""

from __future__ import annotations

import logging
import os
import signal
import sqlite3
import subprocess
import sys
import threading
import time

import pytest
from sqlalchemy import inspect, make_url, text

from alignav.store.db import make_engine
from alignav.store.errors import SchemaTooNew, SchemaUpgradeFailed
from alignav.store.schema import MIGRATIONS, SCHEMA_VERSION, Migration, schema_version, upgrade
from alignav.store.service import Service

from .conftest import REPO, run_cli

# alignav 0.1's tables exactly as it created them on SQLite (its store/db.py; copied from sqlite_master), which
# carried no schema version: version 1. Never edit: it is what data directories of that release hold.
V1_TABLES = """
CREATE TABLE recordings (
	id VARCHAR(40) NOT NULL, name VARCHAR(255) NOT NULL, format VARCHAR(16) NOT NULL, size_bytes INTEGER NOT NULL,
	sha256 VARCHAR(64) NOT NULL, topics JSON NOT NULL, created_at FLOAT NOT NULL, PRIMARY KEY (id)
);
CREATE TABLE datasets (
	id VARCHAR(40) NOT NULL, recording_ids JSON NOT NULL, profile VARCHAR(255) NOT NULL, state VARCHAR(16) NOT NULL,
	counts JSON, job_id VARCHAR(40), created_at FLOAT NOT NULL, PRIMARY KEY (id)
);
CREATE TABLE jobs (
	id VARCHAR(40) NOT NULL, kind VARCHAR(32) NOT NULL, target_id VARCHAR(40) NOT NULL, params JSON NOT NULL,
	state VARCHAR(16) NOT NULL, progress FLOAT NOT NULL, message TEXT NOT NULL, cancel_requested BOOLEAN NOT NULL,
	attempts INTEGER NOT NULL, run_token VARCHAR(40), worker VARCHAR(255), heartbeat_at FLOAT, created_at FLOAT NOT NULL,
	started_at FLOAT, finished_at FLOAT, PRIMARY KEY (id)
);
CREATE TABLE models (
	id VARCHAR(40) NOT NULL, version INTEGER NOT NULL, dataset_id VARCHAR(40) NOT NULL, parent_id VARCHAR(40),
	method VARCHAR(32) NOT NULL, config JSON NOT NULL, state VARCHAR(16) NOT NULL, clusters JSON, metrics JSON,
	ranking JSON, revision INTEGER NOT NULL, utility_revision INTEGER, utility JSON, job_id VARCHAR(40),
	created_at FLOAT NOT NULL, PRIMARY KEY (id), UNIQUE (version), FOREIGN KEY(dataset_id) REFERENCES datasets (id)
);
CREATE TABLE deployments (
	seq INTEGER NOT NULL, model_id VARCHAR(40) NOT NULL, utility_revision INTEGER NOT NULL, action VARCHAR(16) NOT NULL,
	previous_seq INTEGER, created_at FLOAT NOT NULL, PRIMARY KEY (seq), FOREIGN KEY(model_id) REFERENCES models (id)
)"""
# What such a data directory holds after a pipeline: a recording, its dataset, a ranked and deployed model,
# the jobs that made them, and one job still queued when that release was stopped.
V1_ROWS = """
INSERT INTO recordings VALUES ('rec_1', 'run1', 'mcap', 1234, 'ab12', '{"/odom": {"count": 5}}', 1.0);
INSERT INTO datasets VALUES ('ds_1', '["rec_1"]', 'husky-sim', 'ready', '{"samples": 40}', 'job_1', 2.0);
INSERT INTO models VALUES ('mdl_1', 1, 'ds_1', NULL, 'sterling', '{"epochs": 3}', 'ready', '[{"id": 0}, {"id": 1}]',
	'{"final_loss": 0.5}', '[[1], [0]]', 1, 1, '{"revision": 1}', 'job_2', 3.0);
INSERT INTO deployments (model_id, utility_revision, action, previous_seq, created_at) VALUES ('mdl_1', 1, 'deploy', NULL, 4.0);
INSERT INTO jobs VALUES ('job_1', 'build_dataset', 'ds_1', '{}', 'succeeded', 1.0, 'done', FALSE, 1, 't1', 'w', 2.5,
	2.0, 2.1, 2.9);
INSERT INTO jobs VALUES ('job_3', 'fit_utility', 'mdl_1', '{"revision": 1}', 'queued', 0.0, 'queued', FALSE, 0, NULL,
	NULL, NULL, 5.0, NULL, NULL)"""

@pytest.fixture(params=["sqlite", pytest.param("postgresql", marks=pytest.mark.slow)])  # slow: a server starts
def db(request, tmp_path):
    """(data directory, DB URL) of an empty metadata DB on either backend (PostgreSQL: conftest's real server)."""
    data = tmp_path / "data"
    data.mkdir()
    if request.param == "sqlite":
        return data, f"sqlite:///{data / 'alignav.db'}"
    return data, request.getfixturevalue("postgres_db")


def make_v1(url: str, rows: bool = True) -> None:
    """A metadata DB as alignav 0.1 left it (on PostgreSQL, SQLAlchemy made its autoincrement key a SERIAL)."""
    engine = make_engine(url)
    tables = V1_TABLES if url.startswith("sqlite") else V1_TABLES.replace("seq INTEGER NOT NULL", "seq SERIAL NOT NULL")
    with engine.begin() as c:
        for sql in (tables + (";" + V1_ROWS if rows else "")).split(";"):
            c.execute(text(sql))
    engine.dispose()


def shape(url: str) -> dict:
    """Every table's columns (name, type, nullable), indexes and unique constraints."""
    engine = make_engine(url)
    i = inspect(engine)
    out = {t: ([(c["name"], str(c["type"]), c["nullable"]) for c in i.get_columns(t)],
               sorted((ix["name"], tuple(ix["column_names"]), bool(ix["unique"])) for ix in i.get_indexes(t)),
               sorted(tuple(u["column_names"]) for u in i.get_unique_constraints(t)))
           for t in sorted(i.get_table_names())}
    engine.dispose()
    return out


def columns(url: str, table: str) -> list[str]:
    engine = make_engine(url)
    names = [c["name"] for c in inspect(engine).get_columns(table)]
    engine.dispose()
    return names


def version_of(url: str) -> int | None:
    engine = make_engine(url)
    v = schema_version(engine)
    engine.dispose()
    return v


def broken_step(conn) -> None:
    """A step that changes two tables and then fails (a disk full, a bug in the step)."""
    conn.execute(text("CREATE TABLE half_done (x INTEGER)"))
    conn.execute(text("ALTER TABLE jobs ADD COLUMN priority INTEGER"))
    raise OSError("disk full\nwhile writing")


def test_a_data_directory_of_the_previous_release_is_upgraded_and_still_serves(db, caplog):
    data, url = db
    make_v1(url)
    assert version_of(url) == 1
    with caplog.at_level(logging.INFO, logger="alignav.store.schema"):
        service = Service(data, url)
    assert service.schema_version == SCHEMA_VERSION == version_of(url)
    assert [r.message for r in caplog.records if "upgraded to schema version" in r.message] == \
        [f"metadata DB {make_engine(url).url.render_as_string(hide_password=True)}: upgraded to schema version {m.version} "
         f"({m.what})" for m in MIGRATIONS]

    # Everything the old release stored reads back through the service as it was.
    (rec,) = service.list_recordings()
    assert (rec.id, rec.name, rec.sha256, rec.topics) == ("rec_1", "run1", "ab12", {"/odom": {"count": 5}})
    assert service.get_dataset("ds_1").counts == {"samples": 40}
    model = service.get_model("mdl_1")
    assert (model.ranking, model.revision, model.utility_revision, model.clusters) == ([[1], [0]], 1, 1, [{"id": 0}, {"id": 1}])
    assert service.active_deployment().model_id == "mdl_1"
    assert service.jobs.counts() == {"queued": 1, "running": 0, "succeeded": 1, "failed": 0, "cancelled": 0}
    assert service.jobs.get("job_1").cancel_requested is False

    # And it goes on working: the job left queued is run, the model deployed again and rolled back.
    job = service.jobs.claim("job_3", "w2")
    assert job is not None and service.jobs.finish(job, "succeeded", "fitted")
    assert service.deploy("mdl_1").previous_seq == 1
    assert service.rollback().model_id == "mdl_1"
    assert [d.seq for d in service.deployment_history()] == [3, 2, 1]
    ix = {i["name"] for t in ("recordings", "jobs") for i in inspect(service.engine).get_indexes(t)}
    assert {"ix_recordings_sha256", "ix_jobs_state"} <= ix
    service.engine.dispose()

    # Opened again, nothing is upgraded twice.
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="alignav.store.schema"):
        again = Service(data, url)
    assert again.schema_version == SCHEMA_VERSION and not caplog.records
    assert len(again.deployment_history()) == 3
    again.engine.dispose()


def test_a_new_and_an_upgraded_database_have_the_same_tables(db, tmp_path):
    """store/db.py (what a new DB gets) and 0.1's tables plus the steps (what an old one gets) agree."""
    data, url = db
    make_v1(url, rows=False)
    Service(data, url).engine.dispose()
    upgraded = shape(url)
    fresh_dir = tmp_path / "fresh"
    if url.startswith("sqlite"):
        Service(fresh_dir).engine.dispose()
        fresh = shape(f"sqlite:///{fresh_dir / 'alignav.db'}")
    else:  # a second empty PostgreSQL database beside the first
        name = make_url(url).database + "_fresh"
        admin = make_engine(url).execution_options(isolation_level="AUTOCOMMIT")
        with admin.connect() as c:
            c.execute(text(f"CREATE DATABASE {name}"))
        fresh_url = make_url(url).set(database=name).render_as_string(hide_password=False)
        Service(fresh_dir, fresh_url).engine.dispose()
        fresh = shape(fresh_url)
        with admin.connect() as c:
            c.execute(text(f"DROP DATABASE {name} WITH (FORCE)"))
        admin.dispose()
    assert fresh == upgraded
    assert "schema_info" in fresh and "policy_deployments" in fresh and "social_planner_deployments" in fresh
    assert len(fresh) == 12


def test_this_releases_data_directory_upgrades_under_the_next_and_is_then_refused_here(tmp_path):
    """What the next release will do to a data directory made by this one: its step applies on top of ours and
    the data stays; this release then refuses the newer DB in one line and leaves it as it is."""
    data = tmp_path / "data"
    service = Service(data)
    with service.sessions.begin() as s:
        job = service.jobs.create(s, "build_dataset", "ds_x")
    service.engine.dispose()

    def add_priority(conn) -> None:
        conn.execute(text("ALTER TABLE jobs ADD COLUMN priority INTEGER NOT NULL DEFAULT 0"))
    nxt = Migration(SCHEMA_VERSION + 1, "jobs.priority", add_priority)
    engine = make_engine(f"sqlite:///{data / 'alignav.db'}")
    assert upgrade(engine, (*MIGRATIONS, nxt)) == SCHEMA_VERSION + 1
    with engine.connect() as c:
        assert c.execute(text("SELECT id, state, priority FROM jobs")).all() == [(job.id, "queued", 0)]
    engine.dispose()

    with pytest.raises(SchemaTooNew) as err:
        Service(data)
    message = str(err.value)
    assert "\n" not in message and f"schema version {SCHEMA_VERSION + 1}" in message
    assert f"knows versions up to {SCHEMA_VERSION}" in message and "run a newer alignav" in message
    assert version_of(f"sqlite:///{data / 'alignav.db'}") == SCHEMA_VERSION + 1


@pytest.mark.slow  # two processes started
def test_serve_and_worker_refuse_a_newer_data_directory_in_one_line(tmp_path):
    data = tmp_path / "data"
    Service(data).engine.dispose()
    con = sqlite3.connect(data / "alignav.db")
    con.execute("UPDATE schema_info SET version = ?, release = '9.0.0'", (SCHEMA_VERSION + 7,))
    con.commit()
    con.close()
    for args in (["serve", "--port", "0"], ["worker"]):
        r = run_cli(*args, "--data-dir", str(data), timeout=120)
        assert r.returncode == 2, (args, r.stderr)
        errors = [line for line in r.stderr.splitlines() if line.startswith("error:")]
        assert len(errors) == 1 and "Traceback" not in r.stderr, r.stderr
        assert f"schema version {SCHEMA_VERSION + 7} (written by alignav 9.0.0)" in errors[0], errors[0]


def test_an_upgrade_that_fails_part_way_leaves_the_version_before_the_failed_step(db):
    data, url = db
    make_v1(url)
    engine = make_engine(url)
    # The first real step applies and commits; the next one fails after changing two tables.
    with pytest.raises(SchemaUpgradeFailed) as err:
        upgrade(engine, (*MIGRATIONS, Migration(SCHEMA_VERSION + 1, "jobs.priority", broken_step)))
    engine.dispose()
    message = str(err.value)
    assert "\n" not in message and f"to schema version {SCHEMA_VERSION + 1} (jobs.priority) failed: OSError: disk full" in message
    assert f"it is still at version {SCHEMA_VERSION}" in message
    assert version_of(url) == SCHEMA_VERSION
    assert "half_done" not in shape(url) and "priority" not in columns(url, "jobs")  # nothing of the failed step

    # The same with the very first step: the DB stays at version 1 without that step's index.
    data2, url2 = data.parent / "data2", url
    if url.startswith("sqlite"):
        data2.mkdir()
        url2 = f"sqlite:///{data2 / 'alignav.db'}"
        make_v1(url2)

        def index_then_fail(conn) -> None:
            conn.execute(text("CREATE INDEX ix_jobs_state ON jobs (state)"))
            raise RuntimeError("killed")
        engine = make_engine(url2)
        with pytest.raises(SchemaUpgradeFailed, match="still at version 1"):
            upgrade(engine, (Migration(2, "indexes", index_then_fail),))
        assert version_of(url2) == 1 and not inspect(engine).get_indexes("jobs")
        engine.dispose()

    # This release's own steps then bring it up, the rows all there.
    service = Service(data, url)
    assert service.schema_version == SCHEMA_VERSION and service.get_model("mdl_1").version == 1
    service.engine.dispose()


KILLED_MID_STEP = """
import sys, time
from pathlib import Path
from sqlalchemy import text
from alignav.store.db import make_engine
from alignav.store.schema import MIGRATIONS, Migration, upgrade

def slow(conn):
    conn.execute(text("CREATE TABLE half_done (x INTEGER)"))
    conn.execute(text("INSERT INTO half_done VALUES (1)"))
    conn.execute(text("CREATE INDEX ix_jobs_state ON jobs (state)"))
    Path(sys.argv[2]).touch()
    time.sleep(120)

upgrade(make_engine(sys.argv[1]), (Migration(2, "slow", slow),))
"""


def test_an_upgrade_killed_part_way_leaves_the_old_version(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    url = f"sqlite:///{data / 'alignav.db'}"
    make_v1(url)
    marker = tmp_path / "mid-step"
    proc = subprocess.Popen([sys.executable, "-c", KILLED_MID_STEP, url, str(marker)], cwd=REPO)
    deadline = time.monotonic() + 60
    while not marker.exists():
        assert proc.poll() is None and time.monotonic() < deadline, "the upgrade never reached its step"
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert version_of(url) == 1
    assert "half_done" not in shape(url) and not shape(url)["jobs"][1]
    service = Service(data)
    assert service.schema_version == SCHEMA_VERSION and len(service.list_recordings()) == 1
    service.engine.dispose()


def test_processes_starting_together_upgrade_once(tmp_path, caplog):
    """An API and its workers started at once on an old data directory: one applies each step, all open it."""
    data = tmp_path / "data"
    data.mkdir()
    make_v1(f"sqlite:///{data / 'alignav.db'}")
    opened: list[int] = []
    failures: list[BaseException] = []
    start = threading.Barrier(4)

    def open_service() -> None:
        try:
            start.wait()
            s = Service(data)
            opened.append(s.schema_version)
            s.engine.dispose()
        except BaseException as err:  # reported by the assertion below
            failures.append(err)
    with caplog.at_level(logging.INFO, logger="alignav.store.schema"):
        threads = [threading.Thread(target=open_service) for _ in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(60)
    assert not failures and opened == [SCHEMA_VERSION] * 4, failures
    assert len([r for r in caplog.records if "upgraded to schema version 2" in r.message]) == 1


def test_a_version_3_data_directory_gets_the_social_planner_tables_and_keeps_its_voila_rows(db):
    """A data directory of the release before the social planners (schema 3, with a VOILA policy deployed) is
    upgraded by step 4 alone; its rows stay, and the new tables take a dataset, a planner and a deployment."""
    data, url = db
    make_v1(url)
    engine = make_engine(url)
    assert upgrade(engine, MIGRATIONS[:2]) == 3
    with engine.begin() as c:
        c.execute(text("INSERT INTO demonstrations VALUES ('demo_1', 'walk', 'video', 10, 'cd34', 20, 320, 240, NULL, "
                       "NULL, FALSE, 6.0)"))
        c.execute(text("INSERT INTO policies VALUES ('pol_1', 1, 'demo_1', 'grass_bush', 'voila', '{}', 'ready', NULL, "
                       "NULL, 7.0)"))
        c.execute(text("INSERT INTO policy_deployments (policy_id, action, previous_seq, created_at) "
                       "VALUES ('pol_1', 'deploy', NULL, 8.0)"))
    engine.dispose()
    assert version_of(url) == 3 and "social_planners" not in shape(url)
    service = Service(data, url)
    assert service.schema_version == SCHEMA_VERSION == version_of(url) == 4
    assert service.policies.active().policy_id == "pol_1" and service.policies.get_policy("pol_1").world == "grass_bush"
    assert service.get_model("mdl_1").version == 1
    from alignav.store.db import SocialDataset, SocialPlanner
    with service.sessions.begin() as s:
        s.add(SocialDataset(id="sds_1", name="zara", source="scenes", sha256="ef56", size_bytes=99, states=31,
                            demonstrators=14, tags=[]))
        s.add(SocialPlanner(id="spl_1", version=1, dataset_ids=["sds_1"], epsilon_m=0.5, config={}, state="ready"))
    assert service.social.deploy("spl_1").planner_id == "spl_1"
    assert [d.planner_id for d in service.social.deployment_history()] == ["spl_1"]
    ix = {i["name"] for i in inspect(service.engine).get_indexes("social_datasets")}
    assert ix == {"ix_social_datasets_sha256"}
    service.engine.dispose()


def test_the_migration_steps_go_up_one_version_at_a_time():
    assert [m.version for m in MIGRATIONS] == list(range(2, SCHEMA_VERSION + 1))
    with pytest.raises(ValueError, match="one version at a time"):
        upgrade(make_engine("sqlite://"), (Migration(3, "skips 2", lambda conn: None),))


def test_an_empty_database_is_created_at_this_releases_version(db):
    data, url = db
    assert version_of(url) is None
    service = Service(data, url)
    assert service.schema_version == SCHEMA_VERSION == version_of(url)
    assert service.jobs.counts()["queued"] == 0
    service.engine.dispose()
