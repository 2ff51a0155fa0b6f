"""The service over real HTTP: ``alignav serve`` under uvicorn on a free port, driven like a robot and an operator.

A real server took a simulated bag through the whole pipeline once per session (upload, build its dataset,
train and cluster a small STERLING model, rank, deploy: ``deployed_data``); this module's server serves a
copy of that data directory. The tests check those answers, plan on it, break it with bad input, and check
that nothing stored changed.
"""

from __future__ import annotations

import base64
import json
import math
import shutil
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
import httpx
import numpy as np
import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from alignav.bench.live import Server, auth
from tests.conftest import serve_copy

JPEG = {"content-type": "image/jpeg"}


@pytest.fixture(scope="module")
def server(tmp_path_factory, deployed_data):
    srv = serve_copy(deployed_data, tmp_path_factory.mktemp("svc") / "data", ALIGNAV_MAX_UPLOAD_MB=20,
                     ALIGNAV_STALE_JOB_S=5)
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def drive() -> tuple[list[bytes], list[tuple[float, float, float]]]:
    """Real 640x480 simulator JPEGs of a 10 Hz drive through trail_narrow, and the odometry pose of each."""
    from alignav.bench.planning import sample_drive
    jpegs, _, poses = sample_drive(6)
    return jpegs, poses


@pytest.fixture(scope="module")
def frames(drive) -> list[bytes]:
    return drive[0]


@pytest.fixture(scope="module")
def pipeline(server) -> dict:
    """The API's answers while ``short_bag`` became the deployed model this server serves (``deployed_data``)."""
    return server.pipeline


def test_whole_flow_from_a_simulated_bag_to_a_plan(server, pipeline, frames):
    c, p = server.client, pipeline
    assert p["recording"]["format"] == "mcap" and "/camera/image/compressed" in p["recording"]["topics"]
    assert p["recording"]["name"] == "short.mcap"  # the recorder's one file, uploaded as it is
    for key in ("dataset_job", "model_job", "utility_job"):
        assert p[key]["state"] == "succeeded" and p[key]["progress"] == 1.0, p[key]
    assert p["dataset"]["state"] == "ready" and p["dataset"]["counts"]["samples"] > 50
    model = p["model"]
    assert model["state"] == "ready" and model["version"] >= 1 and model["lineage"]["dataset_id"] == p["dataset"]["id"]
    assert len(p["clusters"]) >= 2 and all(cl["size"] > 0 for cl in p["clusters"])
    png = c.get(p["clusters"][0]["samples_url"], headers=auth("operator"))
    assert png.status_code == 200 and png.content[:8] == b"\x89PNG\r\n\x1a\n"
    # The fitted utility follows the ranking: the best-ranked cluster costs least, the worst most.
    costs = {cl["id"]: cl["mean_cost"] for cl in model["utility"]["clusters"]}
    order = [g[0] for g in p["ranking"]]
    assert costs[order[0]] < costs[order[-1]]
    # The planner's calibration: one mean cost per ranked group, best first, ends as best and worst.
    cal = model["utility"]["calibration"]
    assert len(cal["rank_costs"]) == len(p["ranking"]) and cal["rank_costs"][0] == cal["best_cost"]
    assert cal["rank_costs"][-1] == cal["worst_cost"] and cal["best_cost"] < cal["worst_cost"]
    assert c.get("/v1/deployments/active", headers=auth("robot")).json()["model_id"] == model["id"]

    r = c.post("/v1/plan?goal_x=5&goal_y=1&costmap=true", content=frames[2], headers=auth("robot") | JPEG)
    assert r.status_code == 200, r.text
    plan = r.json()
    assert len(plan["arcs"]) == 31 and 0 <= plan["chosen"] < 31 and plan["model_id"] == model["id"]
    assert math.isfinite(plan["command"]["v"]) and 0 < plan["command"]["v"] <= 0.9
    assert plan["arcs"][plan["chosen"]]["total"] == min(a["total"] for a in plan["arcs"] if a["total"] is not None)

    r = c.post("/v1/costmap?raw=true", content=frames[2], headers=auth("robot") | JPEG)
    assert r.status_code == 200, r.text
    cm = r.json()
    cells = np.frombuffer(base64.b64decode(cm["cells"]), np.uint8).reshape(cm["height"], cm["width"])
    raw = np.frombuffer(base64.b64decode(cm["raw"]), np.float32).reshape(cells.shape)
    assert (cm["resolution_m"], cm["origin"], cm["frame"]) == (0.5, {"x": 0.0, "y": -3.0, "yaw": 0.0}, "base_link")
    seen = cells != 255
    assert 40 < seen.sum() < cells.size and (cells[seen] <= 252).all()
    assert np.isnan(raw[~seen]).all() and np.allclose(cells[seen], np.round(raw[seen] * 252), atol=1)


def test_a_frame_that_is_not_an_image_of_the_camera_gets_400_413_415_or_422(server, pipeline, frames):
    c = server.client
    image = np.zeros((480, 640, 3), np.uint8)
    bad = [
        *[(cv2.imencode(ext, image)[1].tobytes(), 415) for ext in (".bmp", ".tiff", ".webp")],  # JPEG and PNG only
        (b"\xff\xd8\xff\xe0 definitely not a jpeg", 400),
        (frames[0][: len(frames[0]) // 3], 400),  # truncated JPEG: decodes to nothing usable
        (cv2.imencode(".png", np.zeros((100, 120, 3), np.uint8))[1].tobytes(), 400),  # wrong size for the profile
        (b"\0" * (8 * 1024 * 1024 + 1), 413),
    ]
    for body, status in bad:
        for path in ("/v1/costmap", "/v1/plan?goal_x=3&goal_y=0"):
            r = c.post(path, content=body, headers=auth("robot") | JPEG)
            assert r.status_code == status, (path, status, r.text)
            assert r.json()["detail"]
    for query in ("goal_x=nan&goal_y=0", "goal_x=1&goal_y=inf", "goal_x=-Infinity&goal_y=0", "goal_y=0"):
        r = c.post(f"/v1/plan?{query}", content=frames[0], headers=auth("robot") | JPEG)
        assert r.status_code == 422, (query, r.text)
    r = c.post("/v1/costmap?profile=../../etc/passwd", content=frames[0], headers=auth("robot") | JPEG)
    assert r.status_code == 422 and "unknown profile" in r.json()["detail"]


def test_bad_recordings_get_400_or_413_and_store_nothing(server, pipeline, short_bag):
    c = server.client
    before = c.get("/v1/recordings", headers=auth("robot")).json()
    listing = _artifact_files(server)
    data = short_bag.read_bytes()  # the recorder's .mcap file, uploaded as it is
    octet = auth("robot") | {"content-type": "application/octet-stream"}
    r = c.post("/v1/recordings", content=np.random.default_rng(0).bytes(50_000), headers=octet)
    assert r.status_code == 400 and "ROS 1 bag" in r.json()["detail"]
    r = c.post("/v1/recordings?name=cut.mcap", content=data[: len(data) // 2], headers=octet)
    assert r.status_code == 400 and "cut.mcap: the MCAP file is truncated" in r.json()["detail"], r.text
    r = c.post("/v1/recordings", content=b"#ROSBAG V2.0\n" + b"\x01" * 5000, headers=octet)
    assert r.status_code == 400
    r = c.post("/v1/recordings", content=b"\0" * (20 * 1024 * 1024 + 1), headers=octet)
    assert r.status_code == 413
    assert c.get("/v1/recordings", headers=auth("robot")).json() == before
    assert _artifact_files(server) == listing
    assert not [p for p in (server.data_dir / "artifacts" / "work").iterdir() if p.name.startswith(("upload", "tmp"))]
    # The same bag as a multipart upload is recognised as the stored one (same bytes, same recording).
    r = c.post("/v1/recordings", files={"file": ("again.mcap", data, "application/octet-stream")}, headers=auth("robot"))
    assert r.status_code == 200 and r.json()["id"] == pipeline["recording"]["id"], r.text


def _artifact_files(server) -> dict:
    from alignav.store.artifacts import ArtifactStore
    return ArtifactStore(server.data_dir / "artifacts").listing()


def test_unknown_ids_get_404(server, pipeline):
    c, h = server.client, auth("admin")
    for path in ("/v1/recordings/rec_nope", "/v1/datasets/ds_nope", "/v1/models/mdl_nope", "/v1/jobs/job_nope",
                 "/v1/models/mdl_nope/clusters", f"/v1/models/{pipeline['model']['id']}/clusters/999/samples.png"):
        r = c.get(path, headers=h)
        assert r.status_code == 404 and ("nope" in r.text or "999" in r.text), (path, r.text)
    assert c.post("/v1/datasets", json={"recording_ids": ["rec_nope"]}, headers=h).status_code == 404
    assert c.post("/v1/models", json={"dataset_id": "ds_nope"}, headers=h).status_code == 404
    assert c.post("/v1/deployments", json={"model_id": "mdl_nope"}, headers=h).status_code == 404
    assert c.post("/v1/jobs/job_nope/cancel", headers=h).status_code == 404
    r = c.put("/v1/models/mdl_nope/ranking", json={"ranking": [[0]]}, headers=h | {"If-Match": '"r0"'})
    assert r.status_code == 404


def test_non_finite_numbers_and_unknown_fields_in_json_get_422(server, pipeline):
    c, h = server.client, auth("admin") | {"content-type": "application/json"}
    ds = pipeline["dataset"]["id"]
    n_models = len(c.get("/v1/models", headers=h).json())
    for rest in ('"config": {"lr": NaN}', '"config": {"lr": Infinity}', '"config": {"epochs": 0}', '"method": "magic"',
                 '"config": {"warp": 9}'):
        body = f'{{"dataset_id": "{ds}", {rest}}}'
        r = c.post("/v1/models", content=body, headers=h)
        assert r.status_code == 422, (body, r.text)
    assert len(c.get("/v1/models", headers=h).json()) == n_models


def test_rankings_must_name_every_cluster_once_and_the_current_revision(server, pipeline, frames):
    c, model_id = server.client, pipeline["model"]["id"]
    url, h = f"/v1/models/{model_id}/ranking", auth("operator")
    etag = c.get(f"/v1/models/{model_id}", headers=h).headers["etag"]
    ids = [cl["id"] for cl in pipeline["clusters"]]
    for ranking, word in (([[i] for i in ids] + [[99]], "unknown"), ([[i] for i in ids[1:]], "missing"),
                          ([[i] for i in ids] + [[ids[0]]], "repeated")):
        r = c.put(url, json={"ranking": ranking}, headers=h | {"If-Match": etag})
        assert r.status_code == 422 and word in r.json()["detail"], r.text
    assert c.put(url, json={"ranking": [[i] for i in ids]}, headers=h).status_code == 428
    r = c.put(url, json={"ranking": [[i] for i in ids]}, headers=h | {"If-Match": pipeline["etag_before"]})
    assert r.status_code == 412 and "someone else" in r.json()["detail"]
    assert c.get(f"/v1/models/{model_id}", headers=h).headers["etag"] == etag  # nothing changed

    # A second operator's ranking (the reverse), deployed, then rolled back: costs follow each switch.
    first = _costmap(c, frames[3])
    r = c.put(url, json={"ranking": [[i] for i in reversed(ids)]}, headers=h | {"If-Match": etag})
    assert r.status_code == 202 and r.headers["etag"] != etag
    assert server.wait_job(r.json()["job_id"])["state"] == "succeeded"
    dep = c.post("/v1/deployments", json={"model_id": model_id}, headers=h).json()
    assert dep["utility_revision"] == 2 and dep["previous_seq"] == pipeline["deployment"]["seq"]
    second = _costmap(c, frames[3])
    assert not np.array_equal(first, second)
    costs = {cl["id"]: cl["mean_cost"] for cl in c.get(f"/v1/models/{model_id}", headers=h).json()["utility"]["clusters"]}
    assert costs[ids[-1]] < costs[ids[0]]  # the reversed order is the one deployed now
    back = c.post("/v1/deployments/rollback", headers=h)
    assert back.status_code == 201 and back.json()["utility_revision"] == 1
    assert c.get("/v1/deployments/active", headers=h).json()["utility_revision"] == 1
    assert np.array_equal(_costmap(c, frames[3]), first)
    history = c.get("/v1/deployments", headers=h).json()
    assert [d["action"] for d in history[:3]] == ["rollback", "deploy", "deploy"]


def test_two_operators_ranking_at_once_from_the_same_revision_cannot_both_win(server, pipeline):
    model_id = pipeline["model"]["id"]
    etag = server.client.get(f"/v1/models/{model_id}", headers=auth("operator")).headers["etag"]
    ids = [cl["id"] for cl in pipeline["clusters"]]
    rankings = [[[i] for i in ids], [ids]]  # one orders them, the other ties them all

    def put(ranking):
        with httpx.Client(base_url=server.url, timeout=60) as c:
            return c.put(f"/v1/models/{model_id}/ranking", json={"ranking": ranking},
                         headers=auth("operator") | {"If-Match": etag})
    with ThreadPoolExecutor(2) as pool:
        answers = list(pool.map(put, rankings))
    assert sorted(r.status_code for r in answers) == [202, 412], [r.text for r in answers]
    winner = rankings[[r.status_code for r in answers].index(202)]
    model = server.client.get(f"/v1/models/{model_id}", headers=auth("operator")).json()
    assert model["ranking"] == winner
    assert server.wait_job(answers[[r.status_code for r in answers].index(202)].json()["job_id"])["state"] == "succeeded"


def _costmap(c, frame: bytes) -> np.ndarray:
    r = c.post("/v1/costmap", content=frame, headers=auth("robot") | JPEG)
    assert r.status_code == 200, r.text
    return np.frombuffer(base64.b64decode(r.json()["cells"]), np.uint8)


def test_the_websocket_plans_the_newest_frame_and_counts_the_dropped(server, pipeline, frames):
    url = server.url.replace("http", "ws") + f"/v1/stream?token={auth('robot')['Authorization'][7:]}"
    with connect(url, max_size=None) as ws:
        ws.send(frames[0])
        assert json.loads(ws.recv(30))["status"] == 422  # a frame before any goal
        ws.send(json.dumps({"goal_x": 5.0, "goal_y": 0.5, "stamp": 1.0}))
        ws.send(frames[0])
        first = json.loads(ws.recv(30))
        assert first["type"] == "plan" and first["dropped"] == 0 and first["stamp"] == 1.0 and len(first["arcs"]) == 31
        ws.send(b"not a jpeg")
        err = json.loads(ws.recv(30))
        assert err["type"] == "error" and err["status"] == 415
        ws.send(json.dumps({"goal_x": float("nan"), "goal_y": 0}))
        assert json.loads(ws.recv(30))["status"] == 422
        ws.send(json.dumps({"goal_x": 4.0, "goal_y": -1.0, "stamp": 2.0}))
        burst = 12
        for i in range(burst):
            ws.send(frames[i % len(frames)])
        answered = dropped = 0
        while answered + dropped < burst:
            msg = json.loads(ws.recv(30))
            assert msg["type"] == "plan", msg
            answered, dropped = answered + 1, dropped + msg["dropped"]
        assert answered + dropped == burst and dropped > 0 and answered >= 1
    bad = server.url.replace("http", "ws") + f"/v1/stream?token={auth('operator')['Authorization'][7:]}"
    assert _handshake_refused(bad) == 403  # an operator token may not stream


def test_a_stream_with_poses_encodes_only_the_ground_it_has_not_costed(server, pipeline, drive):
    frames, poses = drive
    url = server.url.replace("http", "ws") + f"/v1/stream?robot=posed&token={auth('robot')['Authorization'][7:]}"
    with connect(url, max_size=None) as ws:
        def plan(i: int, pose) -> dict:
            ws.send(json.dumps({"goal_x": 5.0, "goal_y": 0.5, "stamp": float(i), **({"pose": pose} if pose else {})}))
            ws.send(frames[i])
            msg = json.loads(ws.recv(30))
            assert msg["type"] == "plan", msg
            return msg
        first = plan(0, list(poses[0]))
        assert first["cells_encoded"] == first["cells_in_view"] > 40  # nothing costed yet
        later = [plan(i, list(poses[i]))["cells_encoded"] for i in range(1, len(frames))]
        assert sum(later) < len(later) * first["cells_in_view"] / 4, later  # 10 cm a frame: most ground is known
        assert plan(1, None)["cells_encoded"] == first["cells_in_view"]  # no pose, nothing to reuse by
    # Over HTTP, a frame with no pose has nothing to reuse: every cell is encoded. With the robot's name and
    # its pose, the frames after its first reuse what it costed, as on a stream.
    c = server.client
    r = c.post("/v1/plan?goal_x=5&goal_y=0", content=frames[1], headers=auth("robot") | JPEG)
    assert r.json()["cells_encoded"] == r.json()["cells_in_view"] == first["cells_in_view"]
    encoded = []
    for i in range(len(frames)):
        x, y, yaw = poses[i]
        r = c.post(f"/v1/plan?goal_x=5&goal_y=0&robot=posting&x={x}&y={y}&yaw={yaw}", content=frames[i],
                   headers=auth("robot") | JPEG)
        assert r.status_code == 200, r.text
        encoded.append(r.json()["cells_encoded"])
    assert encoded[0] == first["cells_in_view"] and encoded[1:] == later, (encoded, later)  # as the stream did
    for query in ("x=1&y=2&yaw=0", "robot=posting&x=1&y=2", "robot=posting&x=1&y=2&yaw=nan"):
        r = c.post(f"/v1/plan?goal_x=5&goal_y=0&{query}", content=frames[0], headers=auth("robot") | JPEG)
        assert r.status_code == 422, (query, r.text)


def test_a_robots_newer_frame_takes_the_place_of_its_waiting_one(server, pipeline, frames):
    """A robot that posts frames faster than they are planned gets the newest planned; the older ones still
    waiting are answered 409 at once, not after the queue."""
    c = server.client
    before = c.get("/metrics").text

    clients = [httpx.Client(base_url=server.url, timeout=60) for _ in range(12)]
    for client in clients:
        client.get("/healthz")  # connected before the burst, so that the frames arrive together
    go = threading.Barrier(len(clients))

    def post(i: int) -> httpx.Response:
        go.wait(10)
        return clients[i].post("/v1/plan?goal_x=5&goal_y=0&robot=hasty", content=frames[i % len(frames)],
                               headers=auth("robot") | JPEG)
    with ThreadPoolExecutor(len(clients)) as pool:
        answers = list(pool.map(post, range(len(clients))))
    for client in clients:
        client.close()
    codes = [r.status_code for r in answers]
    assert set(codes) <= {200, 409} and codes.count(200) >= 1 and codes.count(409) >= 1, codes
    superseded = [r.json() for r in answers if r.status_code == 409]
    assert all(e["error"] == "Superseded" and "hasty" in e["detail"] for e in superseded)
    after = c.get("/metrics").text
    from alignav.bench.serving import metric
    label = 'reason="superseded"'
    assert f"alignav_inference_dropped_total{{{label}}} " in after
    dropped = metric(after, "alignav_inference_dropped_total", label)
    assert dropped - metric(before, "alignav_inference_dropped_total", label) == codes.count(409)
    assert c.post("/v1/plan?goal_x=5&goal_y=0&robot=bad%20name", content=frames[0],
                  headers=auth("robot") | JPEG).status_code == 422


def _handshake_refused(url: str) -> int:
    """The HTTP status with which the server refused the WebSocket handshake (fails if it was accepted)."""
    with pytest.raises(InvalidStatus) as refused:
        with connect(url, open_timeout=20):
            pass
    return refused.value.response.status_code


def test_a_running_training_job_can_be_cancelled_and_leaves_nothing(server, pipeline):
    c, h = server.client, auth("admin")
    listing = _artifact_files(server)
    r = c.post("/v1/models", json={"dataset_id": pipeline["dataset"]["id"], "config": {"epochs": 500}}, headers=h)
    model_id, job_id = r.json()["id"], r.json()["job_id"]
    deadline = time.monotonic() + 60
    while c.get(f"/v1/jobs/{job_id}", headers=h).json()["progress"] <= 0:
        assert time.monotonic() < deadline
        time.sleep(0.3)
    for role in ("robot", "operator"):  # only a role that may start a training may cancel one
        r = c.post(f"/v1/jobs/{job_id}/cancel", headers=auth(role))
        assert r.status_code == 403 and "train_model" in r.json()["detail"], r.text
    assert c.get(f"/v1/jobs/{job_id}", headers=h).json()["state"] == "running"
    assert c.post(f"/v1/jobs/{job_id}/cancel", headers=h).status_code == 200
    job = server.wait_job(job_id, timeout=60)
    assert job["state"] == "cancelled"
    assert c.get(f"/v1/models/{model_id}", headers=h).json()["state"] == "failed"
    assert c.post(f"/v1/jobs/{job_id}/cancel", headers=h).status_code == 409
    assert _artifact_files(server) == listing
    assert not (server.data_dir / "artifacts" / "work" / f"models-{model_id}").exists()


def test_metrics_report_latency_jobs_and_the_deployed_version(server, pipeline, frames):
    server.client.post("/v1/plan?goal_x=5&goal_y=0", content=frames[1], headers=auth("robot") | JPEG)
    text = server.client.get("/metrics").text
    assert 'alignav_request_seconds_bucket{le="0.05",method="POST",route="/v1/plan",status="200"}' in text
    succeeded = next(line for line in text.splitlines() if line.startswith('alignav_jobs{state="succeeded"}'))
    assert float(succeeded.split()[-1]) >= 3
    version = next(line for line in text.splitlines() if line.startswith("alignav_deployed_model_version"))
    assert float(version.split()[-1]) == pipeline["model"]["version"]
    # The serving path the model's encoder runs on, chosen at load from timings this machine measured (and
    # kept in the data directory: this server, a copy of the one that measured them, did not measure again).
    from alignav.models.config import SERVING_PATHS
    serving = next(line for line in text.splitlines() if line.startswith("alignav_encoder_serving{"))
    assert f'model="{pipeline["model"]["id"]}"' in serving and serving.split('path="')[1].split('"')[0] in SERVING_PATHS
    assert 'path="float32"' in next(line for line in text.splitlines() if line.startswith("alignav_encoder_path_milliseconds{"))
    saved = json.loads((server.data_dir / "serving-speeds.json").read_text())
    assert saved["entries"] and saved["described"]["cpu_model"]
    assert "alignav_inference_waiting 0.0" in text and "alignav_inference_running" in text


@pytest.mark.slow  # hundreds of generated requests
def test_schemathesis_finds_no_server_error(server, pipeline, tmp_path):
    """>= 500 generated requests, authenticated, against a copy of the trained server (no workers, so the
    training jobs schemathesis creates stay queued instead of taking the CPU)."""
    data = tmp_path / "data"
    shutil.copytree(server.data_dir, data, ignore=shutil.ignore_patterns("*-shm", "*-wal"))
    srv = Server(data, workers=0)
    try:
        report = tmp_path / "schemathesis.json"
        exe = Path(sys.executable).with_name("schemathesis")
        r = subprocess.run([str(exe), "run", f"{srv.url}/openapi.json", "-H", f"Authorization: {auth('admin')['Authorization']}",
                            "--checks", "not_a_server_error", "-n", "15", "--generation-deterministic",
                            "--report", "json", "--report-json-path", str(report)],
                           cwd=tmp_path, capture_output=True, text=True, timeout=600)
        cases = json.loads(report.read_text())["test_cases"]
        assert cases["generated"] >= 500, r.stdout[-3000:]
        assert cases["with_failures"] == 0 and cases["errored"] == 0 and r.returncode == 0, r.stdout[-5000:]
    finally:
        srv.stop()


def test_before_any_deployment_cost_queries_get_409_and_tokens_are_checked(tmp_path, frames):
    srv = Server(tmp_path / "fresh", workers=0)
    try:
        c = srv.client
        for path in ("/v1/costmap", "/v1/plan?goal_x=1&goal_y=0"):
            r = c.post(path, content=frames[0], headers=auth("robot") | JPEG)
            assert r.status_code == 409 and "deployed" in r.json()["detail"]
        assert c.get("/v1/deployments/active", headers=auth("robot")).status_code == 409
        assert c.post("/v1/deployments/rollback", headers=auth("operator")).status_code == 409
        assert c.get("/healthz").status_code == 200
        assert c.get("/v1/recordings").status_code == 401
        assert c.get("/v1/recordings", headers={"Authorization": "Bearer wrong-token-123"}).status_code == 401
        assert c.get("/v1/recordings", headers={"Authorization": "Basic abc"}).status_code == 401
        octet = {"content-type": "application/octet-stream"}
        assert c.post("/v1/recordings", content=b"x", headers=auth("operator") | octet).status_code == 403
        assert c.post("/v1/deployments", json={"model_id": "m"}, headers=auth("robot")).status_code == 403
        assert c.put("/v1/models/m/ranking", json={"ranking": [[0]]}, headers=auth("robot")).status_code == 403
        assert c.post("/v1/models", json={"dataset_id": "d"}, headers=auth("operator")).status_code == 403
        assert c.post("/v1/plan?goal_x=1&goal_y=0", content=frames[0], headers=auth("operator") | JPEG).status_code == 403
        assert _handshake_refused(srv.url.replace("http", "ws") + "/v1/stream") == 403  # no token
    finally:
        srv.stop()
    assert "127.0.0.1" in srv.output()


@pytest.mark.parametrize("env, word", [({"ALIGNAV_TOKENS": "boss:secret-token-1"}, "ALIGNAV_TOKENS"),
                                       ({"ALIGNAV_TOKENS": "robot:short"}, "at least 8"),
                                       ({"ALIGNAV_QUEUE_URL": "amqp://x"}, "queue_url"),
                                       ({"ALIGNAV_MAX_UPLOAD_MB": "-1"}, "max_upload_mb"),
                                       ({"ALIGNAV_PATERN_AMBIGUITY": "1.5"}, "patern_ambiguity"),
                                       ({"ALIGNAV_ENCODER_SERVING": "int4-magic", "ALIGNAV_MAX_WAITING_QUERIES": "0"},
                                        "encoder_serving: use auto or one of float32")])
def test_bad_settings_stop_the_server_at_start_up_with_one_line(tmp_path, env, word):
    import os
    r = subprocess.run([sys.executable, "-m", "alignav", "serve", "--port", "9", "--data-dir", str(tmp_path)],
                       cwd=Path(__file__).resolve().parents[1], env=os.environ | env, capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 2 and r.stderr.startswith("error: invalid settings") and word in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and ("max_waiting_queries" in r.stderr) == ("ALIGNAV_MAX_WAITING_QUERIES" in env)
