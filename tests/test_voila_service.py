"""VOILA through the service, over real HTTP against a real ``alignav serve`` with its worker: a demonstration
filmed by the simulator and one uploaded, bad media refused, a policy trained by a job (tiny configs: the
contract, not what it learns; ``bench voila`` measures that), deployed and rolled back, and robots driving
with it over ``POST /v1/act``, the act stream and ``alignav sim drive-policy``."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from websockets.sync.client import connect

from alignav.bench.live import TOKENS, Server, auth

from .conftest import run_cli, shared_data

pytestmark = pytest.mark.slow  # a server, a worker, the simulator and two trainings

TINY = {"steps": 60, "random_frames": 40, "learning_starts": 20, "batch_size": 32, "checkpoint_every": 20,
        "camera": [160, 120], "rae_epochs": 1}
WORLD = "grass_bush"  # the shortest built-in route (14.7 m): a walker films it in about 110 frames


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    srv = Server(tmp_path_factory.mktemp("voila") / "data", workers=1, ALIGNAV_MAX_UPLOAD_MB=3)
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def filmed(server):
    """A walker's demonstration of WORLD's route, filmed by the worker through the API."""
    r = server.client.post("/v1/demonstrations/film", json={"world": WORLD, "agent": "walker"}, headers=auth("operator"))
    assert r.status_code == 202, r.text
    job = server.wait_job(r.json()["job_id"], timeout=300)
    assert job["state"] == "succeeded", job["message"]
    r = server.client.get(f"/v1/demonstrations/{r.json()['id']}", headers=auth("robot"))
    assert r.status_code == 200, r.text
    return r.json()


def _jpeg(width: int, height: int, seed: int = 0) -> bytes:
    img = np.random.default_rng(seed).integers(0, 255, (height, width, 3), dtype=np.uint8)
    return cv2.imencode(".jpg", img)[1].tobytes()


def _train(server, demo_id: str, method: str) -> dict:
    r = server.client.post("/v1/policies", json={"demonstration_id": demo_id, "world": WORLD, "method": method,
                                                 "config": TINY}, headers=auth("operator"))
    assert r.status_code == 202, r.text
    job = server.wait_job(r.json()["job_id"], timeout=300)
    assert job["state"] == "succeeded", job["message"]
    return server.client.get(f"/v1/policies/{r.json()['id']}", headers=auth("robot")).json()


def test_a_filmed_demonstration_has_its_frames_strip_and_true_path_and_its_bytes_are_stored_once(server, filmed):
    assert filmed["world"] == WORLD and filmed["has_path"] and filmed["format"] == "video"
    assert 80 <= filmed["frames"] <= 150 and (filmed["width"], filmed["height"]) == (320, 240)
    strip = server.client.get(filmed["strip_url"], headers=auth("robot"))
    img = cv2.imdecode(np.frombuffer(strip.content, np.uint8), cv2.IMREAD_COLOR)
    assert strip.headers["content-type"] == "image/png" and img.shape == (120, 8 * 160, 3)
    path = server.client.get(f"/v1/demonstrations/{filmed['id']}/path", headers=auth("robot")).json()
    xy = np.array(path)[:, 1:3]
    assert len(path) == filmed["frames"] and 13 < np.linalg.norm(np.diff(xy, axis=0), axis=1).sum() < 17
    # The same bytes uploaded again are the same demonstration (200), not a second one.
    video = next((server.data_dir / "artifacts" / "demonstrations" / filmed["id"]).glob("demo.*")).read_bytes()
    r = server.client.post("/v1/demonstrations?filename=walk.mp4", content=video,
                           headers=auth("operator") | {"content-type": "application/octet-stream"})
    assert r.status_code == 200 and r.json()["id"] == filmed["id"], r.text
    assert [d["id"] for d in server.client.get("/v1/demonstrations", headers=auth("robot")).json()] == [filmed["id"]]


def test_bad_demonstrations_are_refused_in_one_line_and_store_nothing(server, filmed):
    video = next((server.data_dir / "artifacts" / "demonstrations" / filmed["id"]).glob("demo.*")).read_bytes()
    upload = auth("operator") | {"content-type": "application/octet-stream"}
    cases = {
        "random bytes": (np.random.default_rng(1).bytes(5000), "walk.mp4", 400, "walk.mp4"),
        "a truncated video": (video[:len(video) // 3], "cut.mp4", 400, "cut.mp4"),
        "an empty body": (b"", "empty.mp4", 400, "empty.mp4"),
        "one photo": (_jpeg(64, 48), "me.jpg", 400, "one image is no demonstration"),
        "over the upload limit": (b"\0" * ((3 << 20) + 1), "big.mp4", 413, "over the limit"),
    }
    for what, (body, name, status, says) in cases.items():
        r = server.client.post(f"/v1/demonstrations?filename={name}", content=body, headers=upload)
        assert r.status_code == status and says in r.json()["detail"], (what, r.status_code, r.text)
        assert "\n" not in r.json()["detail"] and str(server.data_dir) not in r.json()["detail"], what
    # Real ROS 1 bags as multipart files: one without an image topic, one with a single camera frame.
    for bag, says in (("husky_outdoor_imu_odom.bag", "the bag has none"), ("camera_compressed_single.bag", "1 frames")):
        path = shared_data("bags", bag)
        r = server.client.post("/v1/demonstrations", files={"file": (bag, path.read_bytes())}, headers=auth("operator"))
        assert r.status_code == 400 and says in r.json()["detail"] and bag in r.json()["detail"], r.text
    assert len(server.client.get("/v1/demonstrations", headers=auth("robot")).json()) == 1
    assert not list((server.data_dir / "artifacts" / "work").glob("tmp-demonstrations-*"))
    r = server.client.post("/v1/demonstrations/film", json={"world": "atlantis"}, headers=auth("operator"))
    assert r.status_code == 422 and "unknown world 'atlantis'" in r.json()["detail"]
    r = server.client.post("/v1/demonstrations", content=video, headers=auth("robot") | {"content-type": "video/mp4"})
    assert r.status_code == 403  # robots drive; operators teach


def test_policies_refuse_unknown_demonstrations_worlds_methods_and_settings(server, filmed):
    post = lambda body: server.client.post("/v1/policies", json=body, headers=auth("operator"))  # noqa: E731
    r = post({"demonstration_id": "demo_nope", "world": WORLD})
    assert r.status_code == 404 and "no demonstration 'demo_nope'" in r.json()["detail"]
    r = post({"demonstration_id": filmed["id"], "world": "../../etc"})
    assert r.status_code == 422 and "unknown world" in r.json()["detail"]
    assert post({"demonstration_id": filmed["id"], "world": WORLD, "method": "gail"}).status_code == 422
    assert post({"demonstration_id": filmed["id"], "world": WORLD, "config": {"steps": 0}}).status_code == 422
    assert post({"demonstration_id": filmed["id"], "world": WORLD, "config": {"gamma": 0.5}}).status_code == 422
    r = server.client.post("/v1/act?robot=r1", content=_jpeg(160, 120), headers=auth("robot") | {"content-type": "image/jpeg"})
    assert r.status_code == 409 and "no policy is deployed" in r.json()["detail"]


def test_a_policy_trained_by_a_job_is_deployed_drives_robots_and_rolls_back(server, filmed):
    robot = auth("robot") | {"content-type": "image/jpeg"}
    image = _train(server, filmed["id"], "voila")
    assert image["state"] == "ready" and image["metrics"]["env_steps"] == 60
    assert image["lineage"] == {"demonstration_id": filmed["id"], "world": WORLD, "method": "voila"}
    episodes = server.client.get(f"/v1/policies/{image['id']}/episodes", headers=auth("robot")).json()
    assert episodes and all(e["step"] <= 60 and e["end"] in ("collision", "lost", "end", "time") for e in episodes)
    png = server.client.get(f"/v1/policies/{image['id']}/reward.png", headers=auth("robot"))
    assert png.status_code == 200 and png.content[:4] == b"\x89PNG"

    r = server.client.post("/v1/policy-deployments", json={"policy_id": image["id"]}, headers=auth("operator"))
    assert r.status_code == 201 and r.json()["action"] == "deploy", r.text
    answers = [server.client.post("/v1/act?robot=r1", content=_jpeg(160, 120, k), headers=robot).json() for k in range(3)]
    assert [a["step"] for a in answers] == [1, 2, 3] and {a["policy_id"] for a in answers} == {image["id"]}
    for a in answers:
        assert 0.25 * 0.8 - 1e-6 <= a["v"] <= 0.8 + 1e-6 and abs(a["omega"]) <= 1.2 + 1e-6 and len(a["action"]) == 2
    # Another robot's drive is its own; reset starts one afresh; a 4:3 frame of another size is scaled.
    assert server.client.post("/v1/act?robot=r2", content=_jpeg(320, 240), headers=robot).json()["step"] == 1
    assert server.client.post("/v1/act?robot=r1&reset=true", content=_jpeg(160, 120), headers=robot).json()["step"] == 1
    for body, status, says in ((_jpeg(200, 100), 400, "learned from a 160x120 camera"),
                               (b"not a jpeg", 415, "JPEG or PNG"), (b"", 400, "send a JPEG or PNG frame")):
        r = server.client.post("/v1/act?robot=r1", content=body, headers=robot)
        assert r.status_code == status and says in r.json()["detail"], r.text
    r = server.client.post("/v1/act?robot=r1", content=json.dumps({"scan": [1.0] * 64}),
                           headers=auth("robot") | {"content-type": "application/json"})
    assert r.status_code == 400 and "drives from the camera" in r.json()["detail"]
    assert server.client.post("/v1/act?robot=bad/name", content=_jpeg(160, 120), headers=robot).status_code == 422

    # The stream: a frame in, a command out; a bad text message is answered and changes nothing.
    ws_url = server.url.replace("http", "ws") + f"/v1/act/stream?robot=r3&token={TOKENS['robot']}"
    with connect(ws_url) as ws:
        ws.send("[1, 2]")
        assert json.loads(ws.recv(timeout=30))["status"] == 422
        ws.send(_jpeg(160, 120))
        first = json.loads(ws.recv(timeout=30))
        ws.send(_jpeg(160, 120, 1))
        second = json.loads(ws.recv(timeout=30))
    assert first["type"] == second["type"] == "command" and (first["step"], second["step"]) == (1, 2)

    # A simulated robot driving by HTTP, as a real one would.
    r = run_cli("sim", "drive-policy", "--server", server.url, "--token", TOKENS["robot"], "--world", WORLD,
                "--steps", "15", "--json-lines", timeout=300)
    assert r.returncode == 0, r.stderr
    lines = [json.loads(line) for line in r.stdout.splitlines()]
    summary = lines[-1]["summary"]
    assert summary["policy_id"] == image["id"] and summary["steps"] == len(lines) - 1 <= 15
    assert len(summary["path"]) == summary["steps"] + 1 and summary["hausdorff_m"] > 0
    assert [s["step"] for s in lines[:-1]] == list(range(1, summary["steps"] + 1))

    # The LiDAR policy: a scan in; deployed over the image policy, then rolled back to it.
    lidar = _train(server, filmed["id"], "voila_lidar")
    server.client.post("/v1/policy-deployments", json={"policy_id": lidar["id"]}, headers=auth("operator"))
    scan = auth("robot") | {"content-type": "application/json"}
    a = server.client.post("/v1/act?robot=r1", content=json.dumps({"scan": [2.0] * 64}), headers=scan).json()
    assert a["policy_id"] == lidar["id"] and a["step"] == 1  # a new deployment: every drive starts afresh
    for body, status in ((json.dumps({"scan": [2.0] * 10}), 422), (json.dumps({"scan": ["x"]}), 400),
                         ('{"scan": [NaN]}', 400)):
        assert server.client.post("/v1/act?robot=r1", content=body, headers=scan).status_code == status, body
    assert server.client.post("/v1/act?robot=r1", content=_jpeg(160, 120), headers=robot).status_code == 400
    r = server.client.post("/v1/policy-deployments/rollback", headers=auth("operator"))
    assert r.status_code == 201 and r.json()["policy_id"] == image["id"] and r.json()["action"] == "rollback"
    assert server.client.post("/v1/act?robot=r1", content=_jpeg(160, 120), headers=robot).json()["policy_id"] == image["id"]
    history = server.client.get("/v1/policy-deployments", headers=auth("robot")).json()
    assert [h["action"] for h in history] == ["rollback", "deploy", "deploy"]
    r = server.client.post("/v1/policy-deployments", json={"policy_id": "pol_nope"}, headers=auth("operator"))
    assert r.status_code == 404
