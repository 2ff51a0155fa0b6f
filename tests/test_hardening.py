"""The service under hostile input, crashes and slow clients, over real HTTP, WebSockets and raw sockets
against a real ``alignav serve`` on a copy of the session's deployed data directory."""

from __future__ import annotations

import json
import signal
import socket
import struct
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
import httpx
import numpy as np
import pytest
from websockets.sync.client import connect

from alignav.bench.live import TOKENS, Server, auth
from alignav.store.images import read_header
from tests.conftest import serve_copy, shared_data

JPEG = {"content-type": "image/jpeg"}
DEADLINE_S = 2.0  # the body and header deadlines of this module's server (30 s by default)


@pytest.fixture(scope="module")
def server(tmp_path_factory, deployed_data):
    srv = serve_copy(deployed_data, tmp_path_factory.mktemp("hard") / "data", ALIGNAV_BODY_TIMEOUT_S=DEADLINE_S,
                     ALIGNAV_HEADER_TIMEOUT_S=DEADLINE_S)
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def frame() -> bytes:
    from alignav.bench.planning import sample_frames
    return sample_frames(1)[0][0]


def _jpeg_claiming(width: int, height: int) -> bytes:
    """A small real JPEG whose frame header (SOF0) is rewritten to claim ``width`` x ``height``."""
    data = bytearray(cv2.imencode(".jpg", np.zeros((16, 16, 3), np.uint8))[1].tobytes())
    sof = data.index(b"\xff\xc0")
    data[sof + 5:sof + 9] = struct.pack(">HH", height, width)
    return bytes(data)


def _png_claiming(width: int, height: int) -> bytes:
    data = bytearray(cv2.imencode(".png", np.zeros((16, 16, 3), np.uint8))[1].tobytes())
    data[16:24] = struct.pack(">II", width, height)
    return bytes(data)


def _peak_rss_mib(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    raise AssertionError("no VmHWM")


def test_the_header_is_read_without_decoding():
    assert read_header(_jpeg_claiming(30000, 30000)).width == 30000
    assert read_header(_png_claiming(20000, 20000)).height == 20000
    real = cv2.imencode(".jpg", np.zeros((480, 640, 3), np.uint8))[1].tobytes()
    assert (read_header(real).width, read_header(real).height) == (640, 480)


def test_decompression_bombs_are_refused_from_the_header(server, frame):
    c = server.client
    before = _peak_rss_mib(server.proc.pid)
    bombs = {"jpeg": _jpeg_claiming(30000, 30000), "png": _png_claiming(20000, 20000)}
    claims = {"jpeg": "30000x30000", "png": "20000x20000"}
    for kind, bomb in bombs.items():
        assert len(bomb) < 2000, kind
        for path in ("/v1/plan?goal_x=3&goal_y=0", "/v1/costmap", f"/v1/models/{server.pipeline['model']['id']}/costmap"):
            t0 = time.monotonic()
            r = c.post(path, content=bomb, headers=auth("operator" if "models" in path else "robot") | JPEG)
            assert r.status_code == 400 and claims[kind] in r.text, (path, r.text)
            assert time.monotonic() - t0 < 1.0, path
    with ThreadPoolExecutor(4) as pool:  # four at once, and the service still plans
        codes = list(pool.map(lambda b: c.post("/v1/plan?goal_x=3&goal_y=0", content=b, headers=auth("robot") | JPEG)
                              .status_code, [bombs["jpeg"], bombs["png"]] * 2))
    assert codes == [400] * 4
    assert c.post("/v1/plan?goal_x=3&goal_y=0", content=frame, headers=auth("robot") | JPEG).status_code == 200
    # The stream decodes with the same check.
    url = server.url.replace("http", "ws") + f"/v1/stream?token={TOKENS['robot']}"
    with connect(url, max_size=None) as ws:
        ws.send(json.dumps({"goal_x": 3.0, "goal_y": 0.0, "stamp": 1.0}))
        ws.send(bombs["jpeg"])
        err = json.loads(ws.recv(30))
        assert err["type"] == "error" and err["status"] == 400 and "30000x30000" in err["detail"]
    assert _peak_rss_mib(server.proc.pid) - before < 300


def test_the_stream_refuses_the_goals_http_refuses_and_speaks_strict_json(server, frame):
    url = server.url.replace("http", "ws") + f"/v1/stream?token={TOKENS['robot']}"

    def strict(text: str):
        return json.loads(text, parse_constant=lambda name: pytest.fail(f"non-standard JSON constant {name}"))
    with connect(url, max_size=None) as ws:
        ws.send(json.dumps({"goal_x": 1e308, "goal_y": -1e308, "stamp": 1.0}))
        err = strict(ws.recv(30))
        assert err["status"] == 422 and "1000 m" in err["detail"]
        ws.send(json.dumps({"goal_x": 5.0, "goal_y": 0.0, "stamp": 2.0}))
        ws.send(frame)
        plan = strict(ws.recv(30))
        assert plan["type"] == "plan" and plan["stamp"] == 2.0
        assert any(a["clearance_m"] is None for a in plan["arcs"])  # no obstacle in sight: null, not Infinity
    r = server.client.post("/v1/plan?goal_x=1e308&goal_y=0", content=frame, headers=auth("robot") | JPEG)
    assert r.status_code == 422


def test_made_up_methods_add_no_metrics_series(server):
    def lines() -> int:
        return len(server.client.get("/metrics").text.splitlines())
    with httpx.Client(base_url=server.url) as raw:
        raw.request("XM0000RANDOM", "/healthz")  # the first one adds the series of method "other"
        lines()  # and the first scrape those of GET /metrics
        before = lines()
        for i in range(30):
            raw.request(f"XM{i:04d}RANDOM", "/healthz")
    assert lines() == before


def test_json_bodies_are_capped_and_errors_do_not_echo_them(server):
    c = server.client
    r = c.post("/v1/datasets", json={"recording_ids": ["A" * 10_000_000]}, headers=auth("admin"))
    assert r.status_code == 413 and len(r.content) < 500, r.text[:300]
    r = c.post("/v1/datasets", json={"recording_ids": ["B" * 100_000]}, headers=auth("admin"))
    assert r.status_code == 404 and len(r.content) < 1000, r.text[:300]
    r = c.get("/v1/models/" + "C" * 5000, headers=auth("admin"))
    assert r.status_code == 404 and len(r.content) < 1000


def test_a_ranking_answers_the_revision_it_wrote_and_refuses_a_wildcard(server):
    c, h = server.client, auth("operator")
    model_id = server.pipeline["model"]["id"]
    current = c.get(f"/v1/models/{model_id}", headers=h)
    ranking = current.json()["ranking"]
    r = c.put(f"/v1/models/{model_id}/ranking", json={"ranking": ranking}, headers=h | {"If-Match": "*"})
    assert r.status_code == 428
    # Two operators at once from the same revision: one is stored, the other is refused, and the ETag the
    # stored one answers is the revision it wrote.
    etag = current.headers["etag"]
    with ThreadPoolExecutor(2) as pool:
        answers = list(pool.map(lambda _: c.put(f"/v1/models/{model_id}/ranking", json={"ranking": ranking},
                                                headers=h | {"If-Match": etag}), range(2)))
    codes = sorted(a.status_code for a in answers)
    assert codes == [202, 412], codes
    stored = next(a for a in answers if a.status_code == 202)
    assert stored.headers["etag"] == f'"r{int(etag.strip(chr(34))[1:]) + 1}"'


@pytest.mark.slow  # a dataset build that fails
def test_a_failed_jobs_message_names_resources_not_server_paths(server):
    c = server.client
    bag = shared_data("bags", "husky_outdoor_imu_odom.bag").read_bytes()  # a real bag with no camera
    r = c.post("/v1/recordings?name=no-camera.bag", content=bag,
               headers=auth("robot") | {"content-type": "application/octet-stream"})
    assert r.status_code in (200, 201), r.text
    recording_id = r.json()["id"]
    r = c.post("/v1/datasets", json={"recording_ids": [recording_id]}, headers=auth("admin"))
    assert r.status_code == 202, r.text
    job = server.wait_job(r.json()["job_id"], timeout=120)
    assert job["state"] == "failed"
    seen = c.get(f"/v1/jobs/{job['id']}", headers=auth("robot")).json()["message"]
    assert str(server.data_dir.parent) not in seen and str(server.data_dir.resolve().parent) not in seen, seen
    assert recording_id in seen, seen  # the recording is named by its ID


def _raw(port: int) -> socket.socket:
    s = socket.create_connection(("127.0.0.1", port), timeout=30)
    return s


def _read_all(s: socket.socket, timeout_s: float) -> bytes:
    s.settimeout(timeout_s)
    out = b""
    try:
        while chunk := s.recv(65536):
            out += chunk
    except TimeoutError:
        pass
    return out


def test_stalled_requests_are_dropped_and_the_service_keeps_answering(server):
    h = f"Authorization: Bearer {TOKENS['admin']}\r\n".encode()
    # A body that stops arriving: 408, then the connection closes.
    body = _raw(server.port)
    body.sendall(b"POST /v1/datasets HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n" + h +
                 b"Content-Length: 1000\r\n\r\n{\"recordin")
    frame_body = _raw(server.port)
    frame_body.sendall(b"POST /v1/plan?goal_x=1&goal_y=0 HTTP/1.1\r\nHost: x\r\nContent-Type: image/jpeg\r\n" +
                       f"Authorization: Bearer {TOKENS['robot']}\r\n".encode() + b"Content-Length: 100000\r\n\r\n\xff\xd8")
    # Headers that never finish, on 200 connections.
    stalled = []
    for _ in range(200):
        s = _raw(server.port)
        s.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\nX-Slow: ")
        stalled.append(s)
    assert server.client.get("/healthz").status_code == 200  # answered meanwhile
    t0 = time.monotonic()
    assert _read_all(body, 4 * DEADLINE_S).startswith(b"HTTP/1.1 408")
    assert _read_all(frame_body, 4 * DEADLINE_S).startswith(b"HTTP/1.1 408")
    assert time.monotonic() - t0 < 4 * DEADLINE_S
    closed = 0
    for s in stalled:
        try:
            s.settimeout(2 * DEADLINE_S)
            closed += s.recv(1) == b""  # the server closed it
        except ConnectionResetError:
            closed += 1
        except TimeoutError:
            pass
        s.close()
    assert closed == len(stalled)
    body.close()
    frame_body.close()
    assert server.client.get("/healthz").status_code == 200


def test_a_client_that_goes_away_mid_upload_is_a_499_not_a_server_error(server):
    s = _raw(server.port)
    s.sendall(b"POST /v1/recordings HTTP/1.1\r\nHost: x\r\nContent-Type: application/octet-stream\r\n" +
              f"Authorization: Bearer {TOKENS['robot']}\r\n".encode() + b"Content-Length: 10000000\r\n\r\n" +
              b"\0" * 200_000)
    time.sleep(0.5)
    s.close()
    deadline = time.monotonic() + 10
    while 'status="499"' not in (m := server.client.get("/metrics").text) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert 'alignav_request_seconds_count{method="POST",route="/v1/recordings",status="499"}' in m
    assert "Traceback" not in server.output() and "Exception in ASGI application" not in server.output()
    assert not [p for p in (server.data_dir / "artifacts" / "work").iterdir() if p.name.startswith("upload-")]


def _upload_until_killed(srv: Server, size: int, sent: int) -> None:
    s = _raw(srv.port)
    s.sendall(b"POST /v1/recordings HTTP/1.1\r\nHost: x\r\nContent-Type: application/octet-stream\r\n" +
              f"Authorization: Bearer {TOKENS['robot']}\r\n".encode() + f"Content-Length: {size}\r\n\r\n".encode())
    chunk = b"#ROSBAG V2.0\n" + b"\0" * (1 << 20)
    done = 0
    while done < sent:
        s.sendall(chunk)
        done += len(chunk)
    work = srv.data_dir / "artifacts" / "work"
    deadline = time.monotonic() + 10
    while not any(p.name.startswith("upload-") and p.stat().st_size > sent // 2 for p in work.iterdir()):
        assert time.monotonic() < deadline, "the upload never reached the disk"
        time.sleep(0.1)
    srv.kill(signal.SIGKILL)
    s.close()


@pytest.mark.slow  # a training, two servers and a SIGKILL
def test_after_sigkill_mid_upload_and_mid_training_a_restart_leaves_no_leftovers(tmp_path, deployed_data):
    data = tmp_path / "data"
    env = {"ALIGNAV_STALE_JOB_S": 2, "ALIGNAV_MAX_JOB_ATTEMPTS": 1}
    srv = serve_copy(deployed_data, data, **env)
    try:
        active = srv.client.get("/v1/deployments/active", headers=auth("admin")).json()
        models_before = srv.client.get("/v1/models", headers=auth("admin")).json()
        r = srv.client.post("/v1/models", json={"dataset_id": srv.pipeline["dataset"]["id"],
                                                "config": {"epochs": 500, "checkpoint_every": 1}}, headers=auth("admin"))
        model_id, job_id = r.json()["id"], r.json()["job_id"]
        work = data / "artifacts" / "work"
        deadline = time.monotonic() + 120
        while not list(work.glob(f"models-{model_id}/**/checkpoint.pt")):
            assert time.monotonic() < deadline, "no checkpoint"
            time.sleep(0.3)
        recordings = srv.client.get("/v1/recordings", headers=auth("admin")).json()
        _upload_until_killed(srv, 40 << 20, 16 << 20)  # SIGKILL with 16 of 40 MB received
        left = sorted(p.name for p in work.iterdir())
        assert any(n.startswith("upload-") for n in left) and f"models-{model_id}" in left, left
    finally:
        srv.stop()
    srv = Server(data, workers=0, **env)  # the API alone: the reaper fails the training (1 attempt), no worker retries
    try:
        job = srv.wait_job(job_id, timeout=60)
        assert job["state"] == "failed" and "lost" in job["message"]
        assert list(work.iterdir()) == []  # nothing that no live job owns
        models = {m["id"]: m for m in srv.client.get("/v1/models", headers=auth("admin")).json()}
        assert models[model_id]["state"] == "failed"
        assert {m["id"] for m in models_before} <= set(models) and len(models) == len(models_before) + 1
        assert srv.client.get("/v1/deployments/active", headers=auth("admin")).json() == active
        assert srv.client.get("/v1/recordings", headers=auth("admin")).json() == recordings
    finally:
        srv.stop()
