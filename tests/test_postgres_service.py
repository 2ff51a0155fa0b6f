"""The service on PostgreSQL, the metadata DB of a multi-machine set-up: a real server (conftest's
``postgres_url``), a real ``alignav serve`` with ``ALIGNAV_DB_URL`` pointing at it, and the three things a
shared database must get right: the whole flow, two operators ranking at once, and a server killed
mid-training that resumes on restart."""

from __future__ import annotations

import signal
import time
from concurrent.futures import ThreadPoolExecutor

import pytest
from sqlalchemy import text
from sqlalchemy.engine import make_url

from alignav.bench.live import Server, auth, run_pipeline
from alignav.store.db import make_engine

pytestmark = pytest.mark.slow  # a PostgreSQL server, a pipeline and a training killed and resumed

JPEG = {"content-type": "image/jpeg"}


@pytest.fixture(scope="module")
def db_url(postgres_url):
    name = "alignav_service_test"
    admin = make_engine(postgres_url).execution_options(isolation_level="AUTOCOMMIT")
    with admin.connect() as c:
        c.execute(text(f"DROP DATABASE IF EXISTS {name} WITH (FORCE)"))
        c.execute(text(f"CREATE DATABASE {name}"))
    yield make_url(postgres_url).set(database=name).render_as_string(hide_password=False)
    with admin.connect() as c:
        c.execute(text(f"DROP DATABASE {name} WITH (FORCE)"))
    admin.dispose()


@pytest.fixture(scope="module")
def served(db_url, short_bag, tmp_path_factory):
    """A server on PostgreSQL that took ``short_bag`` through the whole API (``run_pipeline``, 2 epochs)."""
    data = tmp_path_factory.mktemp("pg") / "data"
    env = {"ALIGNAV_DB_URL": db_url, "ALIGNAV_STALE_JOB_S": 3}
    srv = Server(data, workers=1, **env)
    try:
        srv.pipeline = run_pipeline(srv, short_bag, epochs=2)
        yield srv, env
    finally:
        srv.stop()


def test_the_whole_flow_runs_on_postgresql(served, db_url):
    srv, _ = served
    p = srv.pipeline
    for key in ("dataset_job", "model_job", "utility_job"):
        assert p[key]["state"] == "succeeded", p[key]
    active = srv.client.get("/v1/deployments/active", headers=auth("robot")).json()
    assert active["model_id"] == p["model"]["id"]
    from alignav.bench.planning import sample_frames
    r = srv.client.post("/v1/plan?goal_x=4&goal_y=0", content=sample_frames(1)[0][0], headers=auth("robot") | JPEG)
    assert r.status_code == 200 and r.json()["model_id"] == p["model"]["id"]
    # It is PostgreSQL that holds the rows, not a SQLite file in the data directory.
    engine = make_engine(db_url)
    with engine.connect() as c:
        assert c.execute(text("SELECT count(*) FROM models")).scalar() >= 1
    engine.dispose()
    assert not (srv.data_dir / "alignav.db").exists()


def test_two_operators_ranking_at_once_on_postgresql_store_one_ranking(served):
    srv, _ = served
    c, h = srv.client, auth("operator")
    model_id = srv.pipeline["model"]["id"]
    for _ in range(5):
        current = c.get(f"/v1/models/{model_id}", headers=h)
        ranking, etag = current.json()["ranking"], current.headers["etag"]
        with ThreadPoolExecutor(2) as pool:
            answers = list(pool.map(lambda order, etag=etag: c.put(f"/v1/models/{model_id}/ranking",
                                                                   json={"ranking": order}, headers=h | {"If-Match": etag}),
                                    [ranking, ranking[::-1]]))
        assert sorted(a.status_code for a in answers) == [202, 412]
        stored = next(a for a in answers if a.status_code == 202)
        revision = int(etag.strip('"')[1:]) + 1
        assert stored.headers["etag"] == f'"r{revision}"'
        after = c.get(f"/v1/models/{model_id}", headers=h).json()
        assert after["revision"] == revision
        assert after["ranking"] == (ranking if answers[0].status_code == 202 else ranking[::-1])


def test_a_server_killed_mid_training_on_postgresql_resumes_the_job_after_a_restart(served):
    srv, env = served
    c, h = srv.client, auth("admin")
    active = c.get("/v1/deployments/active", headers=h).json()
    r = c.post("/v1/models", json={"dataset_id": srv.pipeline["dataset"]["id"], "config": {"epochs": 4, "checkpoint_every": 1}},
               headers=h)
    job_id = r.json()["job_id"]
    deadline = time.monotonic() + 120
    while c.get(f"/v1/jobs/{job_id}", headers=h).json()["progress"] < 0.9 * 1 / 4:  # past its first checkpoint, 3 epochs to go
        assert time.monotonic() < deadline
        time.sleep(0.3)
    srv.kill(signal.SIGKILL)
    again = Server(srv.data_dir, workers=1, **env)
    try:
        job = again.wait_job(job_id, timeout=300)
        assert job["state"] == "succeeded" and job["attempts"] == 2, job
        assert again.client.get("/v1/deployments/active", headers=h).json() == active
    finally:
        again.stop()
