"""Jobs across processes: the API on a real redis-server queue, workers in other processes, one killed mid-training.

The API runs no consumers here (``--workers 0``); every job is run by an ``alignav worker`` process that
shares the data directory (metadata DB and artifact store) and the Redis queue, as a second machine would.
Last, a server's own consumer meets a job it cannot run, and /metrics counts the error.
"""

from __future__ import annotations

import re
import signal
import time

import pytest

from alignav.bench.live import Redis, Server, Worker, auth
from alignav.store.artifacts import ArtifactStore
from alignav.store.service import Service
from alignav.workers.queue import JobQueue


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    root = tmp_path_factory.mktemp("queue")
    redis = Redis(root)
    # Heartbeats come every 3 s: 8 s without one is a dead worker, with room for a live one starved of CPU
    # (at 4 s, on a machine loaded by other test runs, the resumed run once ended failed, most likely reaped).
    env = {"ALIGNAV_QUEUE_URL": redis.url, "ALIGNAV_STALE_JOB_S": 8}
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


@pytest.mark.slow  # two trainings and a killed worker: about 35 s
def test_a_worker_killed_mid_training_leaves_the_job_requeued_and_nothing_changed(cluster, built):
    server, start_worker = cluster
    c, h = server.client, auth("admin")
    ds = built["dataset_id"]
    # A deployed model first, so there is a deployment that must survive the kill.
    r = c.post("/v1/models", json={"dataset_id": ds, "config": {"epochs": 2}}, headers=h)
    assert server.wait_job(r.json()["job_id"])["state"] == "succeeded"
    model_id = r.json()["id"]
    etag = c.get(f"/v1/models/{model_id}", headers=h).headers["etag"]
    ids = [cl["id"] for cl in c.get(f"/v1/models/{model_id}/clusters", headers=h).json()]
    r = c.put(f"/v1/models/{model_id}/ranking", json={"ranking": [ids]}, headers=h | {"If-Match": etag})
    assert server.wait_job(r.json()["job_id"])["state"] == "succeeded"
    deployed = c.post("/v1/deployments", json={"model_id": model_id}, headers=h).json()

    store = ArtifactStore(server.data_dir / "artifacts")
    before = store.listing()
    r = c.post("/v1/models", json={"dataset_id": ds, "config": {"epochs": 5, "checkpoint_every": 1}}, headers=h)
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
    assert c.get("/v1/deployments/active", headers=h).json() == deployed
    assert store.listing() == before  # no half-written model, no changed artifact
    assert c.get(f"/v1/models/{long_model}", headers=h).json()["state"] == "pending"

    # A new worker picks the re-queued job up and finishes it from the last checkpoint.
    start_worker()
    job = server.wait_job(job_id, timeout=300)
    assert job["state"] == "succeeded" and job["attempts"] == 2, (job["state"], job["attempts"], job["message"])
    assert c.get(f"/v1/models/{long_model}", headers=h).json()["state"] == "ready"
    assert c.get("/v1/deployments/active", headers=h).json() == deployed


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
