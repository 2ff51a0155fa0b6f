"""The multi-machine set-up: metadata on a real PostgreSQL server (conftest's ``postgres_url``), jobs on a real
redis-server queue, the API with no consumers (``--workers 0``) and every job run by an ``alignav worker``
process that shares the artifact store, as a second machine would. The whole flow on it, two operators
ranking at once, a worker killed mid-training. Last, a server's own consumer meets a job it cannot run, and
/metrics counts the error.
"""

from __future__ import annotations

import re
import signal
import time
from concurrent.futures import ThreadPoolExecutor

import pytest
from sqlalchemy import text
from sqlalchemy.engine import make_url

from alignav.bench.live import Redis, Server, Worker, auth
from alignav.store.artifacts import ArtifactStore
from alignav.store.db import make_engine
from alignav.store.service import Service
from alignav.workers.queue import JobQueue

JPEG = {"content-type": "image/jpeg"}


@pytest.fixture(scope="module")
def db_url(postgres_url):
    name = "alignav_cluster_test"
    admin = make_engine(postgres_url).execution_options(isolation_level="AUTOCOMMIT")
    with admin.connect() as c:
        c.execute(text(f"DROP DATABASE IF EXISTS {name} WITH (FORCE)"))
        c.execute(text(f"CREATE DATABASE {name}"))
    yield make_url(postgres_url).set(database=name).render_as_string(hide_password=False)
    with admin.connect() as c:
        c.execute(text(f"DROP DATABASE {name} WITH (FORCE)"))
    admin.dispose()


@pytest.fixture(scope="module")
def cluster(tmp_path_factory, db_url):
    root = tmp_path_factory.mktemp("queue")
    redis = Redis(root)
    # Heartbeats come every 3 s: 8 s without one is a dead worker, with room for a live one starved of CPU
    # (at 4 s, on a machine loaded by other test runs, the resumed run once ended failed, most likely reaped).
    env = {"ALIGNAV_QUEUE_URL": redis.url, "ALIGNAV_STALE_JOB_S": 8, "ALIGNAV_DB_URL": db_url}
    server = Server(root / "data", workers=0, **env)
    workers = []

    def start_worker() -> Worker:
        w = Worker(root / "data", root / f"worker-{len(workers)}.log", **env)
        workers.append(w)
        return w
    yield server, start_worker
    for w in workers:
        w.kill()
    server.stop()
    redis.stop()


@pytest.fixture(scope="module")
def built(cluster, short_bag) -> dict:
    """A dataset built by a worker process that starts only after the job was queued."""
    server, start_worker = cluster
    c = server.client
    data = short_bag.read_bytes()
    rec = c.post("/v1/recordings", content=data, headers=auth("robot") | {"content-type": "application/octet-stream"})
    assert rec.status_code == 201, rec.text
    r = c.post("/v1/datasets", json={"recording_ids": [rec.json()["id"]]}, headers=auth("admin"))
    time.sleep(1.0)
    queued = c.get(f"/v1/jobs/{r.json()['job_id']}", headers=auth("admin")).json()
    worker = start_worker()
    return {"queued": queued, "worker": worker, "dataset_id": r.json()["id"],
            "job": server.wait_job(r.json()["job_id"], timeout=120)}


@pytest.mark.slow  # redis, a worker process and a dataset build
def test_a_worker_in_another_process_runs_jobs_from_redis(built):
    assert built["queued"]["state"] == "queued"  # nothing in the API process consumes
    assert built["job"]["state"] == "succeeded", built["job"]
    assert built["job"]["worker"].endswith(f":{built['worker'].proc.pid}")  # run by the other process


@pytest.fixture(scope="module")
def deployed(cluster, built) -> dict:
    """A 2-epoch model of ``built``'s dataset, trained, clustered, ranked and deployed, all by the worker."""
    server, _ = cluster
    c, h = server.client, auth("admin")
    r = c.post("/v1/models", json={"dataset_id": built["dataset_id"], "config": {"epochs": 2}}, headers=h)
    model_job = server.wait_job(r.json()["job_id"])
    model_id = r.json()["id"]
    etag = c.get(f"/v1/models/{model_id}", headers=h).headers["etag"]
    ids = [cl["id"] for cl in c.get(f"/v1/models/{model_id}/clusters", headers=h).json()]
    r = c.put(f"/v1/models/{model_id}/ranking", json={"ranking": [ids]}, headers=h | {"If-Match": etag})
    utility_job = server.wait_job(r.json()["job_id"])
    deployment = c.post("/v1/deployments", json={"model_id": model_id}, headers=h).json()
    return {"model_id": model_id, "jobs": [built["job"], model_job, utility_job], "deployment": deployment}


@pytest.mark.slow  # PostgreSQL, redis, a worker process, a training
def test_the_whole_flow_runs_on_postgresql_with_the_jobs_on_another_process(cluster, built, deployed, db_url):
    server, _ = cluster
    assert [j["state"] for j in deployed["jobs"]] == ["succeeded"] * 3, deployed["jobs"]
    assert all(j["worker"].endswith(f":{built['worker'].proc.pid}") for j in deployed["jobs"])
    active = server.client.get("/v1/deployments/active", headers=auth("robot")).json()
    assert active["model_id"] == deployed["model_id"]
    from alignav.bench.planning import sample_frames
    r = server.client.post("/v1/plan?goal_x=4&goal_y=0", content=sample_frames(1)[0][0], headers=auth("robot") | JPEG)
    assert r.status_code == 200 and r.json()["model_id"] == deployed["model_id"]
    # It is PostgreSQL that holds the rows, not a SQLite file in the data directory.
    engine = make_engine(db_url)
    with engine.connect() as conn:
        assert conn.execute(text("SELECT count(*) FROM models")).scalar() >= 1
    engine.dispose()
    assert not (server.data_dir / "alignav.db").exists()


@pytest.mark.slow  # a training and a killed worker: about 30 s
def test_a_worker_killed_mid_training_leaves_the_job_requeued_and_nothing_changed(cluster, built, deployed):
    server, start_worker = cluster
    c, h = server.client, auth("admin")
    ds = built["dataset_id"]
    deployed_now = c.get("/v1/deployments/active", headers=h).json()
    assert deployed_now == deployed["deployment"]  # the deployment that must survive the kill

    store = ArtifactStore(server.data_dir / "artifacts")
    before = store.listing()
    # No served student: what is killed and resumed here is the training (distillation's resume is test_training's).
    r = c.post("/v1/models", json={"dataset_id": ds, "config": {"epochs": 5, "checkpoint_every": 1, "serve_arch": None}},
               headers=h)
    job_id, long_model = r.json()["job_id"], r.json()["id"]
    deadline = time.monotonic() + 120
    while c.get(f"/v1/jobs/{job_id}", headers=h).json()["progress"] < 0.9 * 1 / 5:  # past a checkpoint, 4 epochs to go
        assert time.monotonic() < deadline, "training never got going"
        time.sleep(0.3)
    built["worker"].kill(signal.SIGKILL)
    killed_at = time.monotonic()
    while (job := c.get(f"/v1/jobs/{job_id}", headers=h).json())["state"] == "running":
        assert time.monotonic() - killed_at < 60, f"job still running 60 s after its worker was killed: {job}"
        time.sleep(0.5)
    assert job["state"] in ("queued", "failed") and "lost" in job["message"], job
    assert c.get("/v1/deployments/active", headers=h).json() == deployed_now
    assert store.listing() == before  # no half-written model, no changed artifact
    assert c.get(f"/v1/models/{long_model}", headers=h).json()["state"] == "pending"

    # A new worker picks the re-queued job up and finishes it from the last checkpoint.
    start_worker()
    job = server.wait_job(job_id, timeout=300)
    assert job["state"] == "succeeded" and job["attempts"] == 2, (job["state"], job["attempts"], job["message"])
    assert c.get(f"/v1/models/{long_model}", headers=h).json()["state"] == "ready"
    assert c.get("/v1/deployments/active", headers=h).json() == deployed_now


@pytest.mark.slow  # PostgreSQL, redis, a worker process
def test_two_operators_ranking_at_once_on_postgresql_store_one_ranking(cluster, deployed):
    """After the kill: the utility fits these rankings queue are left to the worker (not waited for)."""
    server, _ = cluster
    c, h = server.client, auth("operator")
    model_id = deployed["model_id"]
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


def background_errors(server: Server) -> dict[str, float]:
    text = server.client.get("/metrics").text
    assert re.search(r"^# TYPE alignav_background_errors(_total)? counter$", text, re.M), text
    return {m[0]: float(m[1]) for m in re.findall(r'^alignav_background_errors_total\{where="([^"]*)"\} (\S+)$', text, re.M)}


@pytest.mark.slow  # a server and a worker process
def test_a_job_the_worker_cannot_run_fails_and_is_counted_in_metrics(tmp_path):
    """A job of a kind this worker has no function for (as one queued by a newer API would be) reaches the
    server's in-process consumer through the embedded queue: the job fails saying so, and the error is logged
    with its traceback and counted in /metrics as alignav_background_errors_total{where="unknown job kind"}."""
    server = Server(tmp_path / "data", workers=1)
    try:
        assert background_errors(server).get("unknown job kind", 0) == 0
        # Another process queues it, on the same data directory and queue (the SQLite queue beside the DB).
        service = Service(server.data_dir)
        with service.sessions.begin() as s:
            job = service.jobs.create(s, "map_the_moon", "mdl_none")
        JobQueue(service).enqueue(job.id)
        done = server.wait_job(job.id, timeout=60)
        assert done["state"] == "failed" and "unknown job kind 'map_the_moon'" in done["message"], done
        assert background_errors(server)["unknown job kind"] == 1
        assert "background error in unknown job kind" in server.output() and "Traceback" in server.output()
        service.engine.dispose()
    finally:
        server.stop()
