"""The hybrid social planner through the service, over real HTTP against a real ``alignav serve`` with its worker:
datasets of each kind uploaded (an ETH/UCY scene cut to 600 lines, the ``.npz`` of it, a SCAND-style bag),
bad ones refused with nothing stored, planners trained by a job (a tiny config: the contract, not what it
learns; ``bench social`` measures that), deployed and rolled back, and robots planning with them over
``POST /v1/social-plan``."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from alignav.bench.live import Server, auth
from alignav.models.social import SCAN_BEAMS, beam_angles
from alignav.store.social_demos import load_demos

from .conftest import shared_data
from .test_social_demos import _write_drive

TINY = {"epochs": 2, "width": 8, "batch_size": 32}
SCENE = ("pedestrians", "crowds_zara01.txt")  # under ../shared/data
OPERATOR = auth("operator")


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    srv = Server(tmp_path_factory.mktemp("social") / "data", workers=1, ALIGNAV_MAX_UPLOAD_MB=3)
    yield srv
    srv.stop()


def zara_cut() -> bytes:
    """The first 600 observations of a real UCY scene (14 walkers, 31 states)."""
    return ("\n".join(shared_data(*SCENE).read_text().splitlines()[:600]) + "\n").encode()


@pytest.fixture(scope="module")
def scene_bytes() -> bytes:
    return zara_cut()


def _crossing() -> bytes:
    """Four people crossing a plaza in straight lines: C is within 1 m of each of them everywhere."""
    rows = []
    for f in range(0, 400, 10):
        rows += [f"{f}\t1.0\t{1.0 + 0.05 * f}\t5.0", f"{f}\t2.0\t8.0\t{0.5 + 0.03 * f}",
                 f"{f}\t4.0\t{20.0 - 0.05 * f}\t5.5", f"{f}\t5.0\t9.0\t{12.0 - 0.03 * f}"]
    return ("\n".join(rows) + "\n").encode()


def _upload(server, body: bytes, name: str, multipart: bool = False):
    if multipart:
        return server.client.post("/v1/social-datasets", files={"file": (name, body)}, headers=OPERATOR)
    return server.client.post(f"/v1/social-datasets?name={name}", content=body,
                              headers=OPERATOR | {"content-type": "application/octet-stream"})


@pytest.fixture(scope="module")
def scene_dataset(server, scene_bytes) -> dict:
    r = _upload(server, scene_bytes, "zara-cut.txt")
    assert r.status_code == 201, r.text
    return r.json()


def _scan(free: float = float("inf")) -> list:
    """A scan with a wall 3 m to the left and a person 4 m ahead, nothing elsewhere (``free``)."""
    a = beam_angles(SCAN_BEAMS)
    ranges = np.full(SCAN_BEAMS, free)
    left = np.abs(a - np.pi / 2) < 0.6
    ranges[left] = 3.0 / np.cos(a[left] - np.pi / 2)
    ahead = np.abs(a) < 0.06
    ranges[ahead] = 4.0
    return [None if np.isinf(r) else float(r) for r in ranges]


def _plan(server, robot: str = "r1", t_s: float = 0.0, **over):
    body = {"robot": robot, "scan": _scan(), "goal": [8.0, 0.5], "velocity": [0.5, 0.0], "pose": [t_s * 0.5, 0.0, 0.0],
            "people": [[4.2, 0.0, -0.8, 0.0]], "t_s": t_s} | over
    return server.client.post("/v1/social-plan", content=json.dumps(body),
                              headers=auth("robot") | {"content-type": "application/json"})


def _train(server, dataset_ids: list[str], epsilon_m: float = 0.5, **config) -> tuple[str, dict]:
    r = server.client.post("/v1/social-planners", json={"dataset_ids": dataset_ids, "epsilon_m": epsilon_m,
                                                        "config": TINY | config}, headers=OPERATOR)
    assert r.status_code == 202, r.text
    job = server.wait_job(r.json()["job_id"], timeout=300)
    return r.json()["id"], job


def test_nothing_deployed_is_a_409_that_says_what_to_do_and_rollback_has_nothing_to_return_to(server):
    r = _plan(server)
    assert r.status_code == 409 and "no social planner is deployed" in r.json()["detail"]
    assert "POST /v1/social-planner-deployments" in r.json()["detail"]
    r = server.client.post("/v1/social-planner-deployments/rollback", headers=OPERATOR)
    assert r.status_code == 409 and "no earlier deployment" in r.json()["detail"]
    assert server.client.get("/v1/social-planner-deployments/active", headers=auth("robot")).status_code == 409


def test_datasets_of_each_kind_are_read_through_once_and_the_same_bytes_stored_once(server, scene_dataset, scene_bytes,
                                                                                    tmp_path):
    assert scene_dataset["source"] == "scenes" and scene_dataset["name"] == "zara-cut.txt"
    assert scene_dataset["states"] == 31 and scene_dataset["demonstrators"] == 14
    stored = server.data_dir / "artifacts" / "social_datasets" / scene_dataset["id"] / "demos.npz"
    demos, meta = load_demos(stored)
    assert len(demos) == 31 and meta["source"] == "scenes"
    # The same bytes again (as a multipart file this time) are the stored dataset.
    again = _upload(server, scene_bytes, "other-name.txt", multipart=True)
    assert again.status_code == 200 and again.json()["id"] == scene_dataset["id"], again.text
    # The stored .npz uploaded is a dataset of its own (other bytes), of the same states.
    npz = _upload(server, stored.read_bytes(), "zara.npz", multipart=True)
    assert npz.status_code == 201 and npz.json()["source"] == "npz" and npz.json()["states"] == 31, npz.text
    # A SCAND-style Jackal bag: a straight 15 m drive past a person.
    bag = tmp_path / "jackal.bag"
    _write_drive(bag, "jackal")
    r = _upload(server, bag.read_bytes(), "jackal.bag")
    assert r.status_code == 201 and r.json()["source"] == "bag" and r.json()["states"] == 10, r.text
    assert r.json()["demonstrators"] == 1
    listed = server.client.get("/v1/social-datasets", headers=auth("robot")).json()
    assert [d["id"] for d in listed] == [scene_dataset["id"], npz.json()["id"], r.json()["id"]]
    one = server.client.get(f"/v1/social-datasets/{r.json()['id']}", headers=auth("robot")).json()
    assert one == r.json()
    assert server.client.get("/v1/social-datasets/sds_nope", headers=auth("robot")).status_code == 404


def test_bad_datasets_are_refused_in_one_line_and_store_nothing(server, scene_dataset, tmp_path):
    before = server.client.get("/v1/social-datasets", headers=auth("robot")).json()
    kept = sorted(p.name for p in (server.data_dir / "artifacts" / "social_datasets").iterdir())
    short = tmp_path / "short.bag"
    _write_drive(short, "jackal", length_m=6.0)
    cut = tmp_path / "cut.bag"
    _write_drive(cut, "spot")
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    cases = {
        "an empty body": (b"", "empty.txt", "empty"),
        "random bytes": (np.random.default_rng(1).bytes(5000), "noise.bin", "not an alignav social .npz, a ROS bag"),
        "text that is no scene": (b"hello world\n", "hello.txt", "expected 'frame pedestrian_id x y'"),
        "a scene without a walker to learn from": (b"0 1 1.0 1.0\n10 1 1.1 1.0\n", "two.txt", "no demonstration state"),
        "a cut bag": (cut.read_bytes()[: cut.stat().st_size // 2], "cut.bag", "cut.bag"),
        "a bag without a state 10 m from its end": (short.read_bytes(), "short.bag", "no state has a pose more than 10 m"),
        "an npz of something else": ((tmp_path / "other.npz").read_bytes(), "other.npz", "not an alignav social"),
        "a corrupt npz": (b"PK\x03\x04" + b"\0" * 200, "bad.npz", "not a readable .npz"),
    }
    for what, (body, name, says) in cases.items():
        r = _upload(server, body, name)
        assert r.status_code == 400 and says in r.json()["detail"], (what, r.status_code, r.text)
        detail = r.json()["detail"]
        assert name in detail and "\n" not in detail and str(server.data_dir) not in detail, (what, detail)
    r = _upload(server, b"\0" * ((3 << 20) + 1), "big.txt")
    assert r.status_code == 413
    assert server.client.get("/v1/social-datasets", headers=auth("robot")).json() == before
    assert sorted(p.name for p in (server.data_dir / "artifacts" / "social_datasets").iterdir()) == kept
    assert not [p for p in (server.data_dir / "artifacts" / "work").iterdir() if "social" in p.name]
    r = server.client.post("/v1/social-datasets", content=_crossing(), headers=auth("robot"))
    assert r.status_code == 403  # robots plan; operators teach


def test_planners_refuse_unknown_datasets_and_bad_settings_and_create_nothing(server, scene_dataset):
    post = lambda body: server.client.post("/v1/social-planners", json=body, headers=OPERATOR)  # noqa: E731
    r = post({"dataset_ids": [scene_dataset["id"], "sds_nope"]})
    assert r.status_code == 404 and "no social dataset 'sds_nope'" in r.json()["detail"]
    for body in ({"dataset_ids": []}, {"dataset_ids": [scene_dataset["id"]], "epsilon_m": 0},
                 {"dataset_ids": [scene_dataset["id"]], "epsilon_m": 5.5},
                 {"dataset_ids": [scene_dataset["id"]], "config": {"epochs": 0}},
                 {"dataset_ids": [scene_dataset["id"]], "config": {"gamma": 0.5}}):
        assert post(body).status_code == 422, body
    assert server.client.get("/v1/social-planners", headers=auth("robot")).json() == []
    assert server.client.get("/v1/social-planners/spl_nope", headers=auth("robot")).status_code == 404
    r = server.client.post("/v1/social-planner-deployments", json={"planner_id": "spl_nope"}, headers=OPERATOR)
    assert r.status_code == 404


def test_a_dataset_it_cannot_learn_from_fails_the_planner_with_why_and_it_is_not_deployed(server):
    r = _upload(server, _crossing(), "crossing.txt")
    assert r.status_code == 201, r.text
    planner_id, job = _train(server, [r.json()["id"]], epsilon_m=1.0)
    assert job["state"] == "failed" and "no non-compliant state for L to learn" in job["message"], job
    planner = server.client.get(f"/v1/social-planners/{planner_id}", headers=auth("robot")).json()
    assert planner["state"] == "failed" and "no non-compliant state" in planner["metrics"]["error"]
    assert not (server.data_dir / "artifacts" / "social_planners" / planner_id).exists()
    r = server.client.post("/v1/social-planner-deployments", json={"planner_id": planner_id}, headers=OPERATOR)
    assert r.status_code == 409 and "is failed" in r.json()["detail"]


def test_a_planner_trained_by_a_job_is_deployed_plans_with_a_branch_and_rolls_back(server, scene_dataset):
    first, job = _train(server, [scene_dataset["id"]])
    assert job["state"] == "succeeded", job["message"]
    planner = server.client.get(f"/v1/social-planners/{first}", headers=auth("robot")).json()
    assert planner["state"] == "ready" and planner["epsilon_m"] == 0.5 and planner["config"]["width"] == 8
    assert planner["metrics"]["states"] == 31 and 0.0 <= planner["metrics"]["threshold"] <= 1.0
    assert planner["lineage"]["datasets"] == [{"id": scene_dataset["id"], "name": "zara-cut.txt", "source": "scenes",
                                               "sha256": scene_dataset["sha256"]}]
    artifact = server.data_dir / "artifacts" / "social_planners" / first
    checkpoint = torch.load(artifact / "planner.pt", weights_only=True)
    assert checkpoint["width"] == 8 and checkpoint["threshold"] == planner["metrics"]["threshold"]
    metrics = json.loads((artifact / "metrics.json").read_text())
    assert metrics["lineage"]["datasets"][0]["sha256"] == scene_dataset["sha256"] and metrics["lineage"]["epsilon_m"] == 0.5
    r = server.client.post("/v1/social-planner-deployments", json={"planner_id": first}, headers=OPERATOR)
    assert r.status_code == 201 and r.json()["action"] == "deploy", r.text

    for k in range(4):  # a robot's scans 0.5 s apart: its history grows
        r = _plan(server, "r1", t_s=0.5 * k)
        assert r.status_code == 200, r.text
        answer = r.json()
        assert answer["planner_id"] == first and answer["planner_version"] == planner["version"] and answer["robot"] == "r1"
        assert answer["branch"] in ("classical", "learned") and 0.0 <= answer["p_compliant"] <= 1.0
        assert answer["threshold"] == planner["metrics"]["threshold"]
        assert (answer["branch"] == "classical") == (answer["p_compliant"] >= answer["threshold"] or answer["vetoed"])
        plan = np.array(answer["plan"])
        assert plan.ndim == 2 and plan.shape[1] == 2 and len(plan) >= 2 and np.isfinite(plan).all()
        assert np.linalg.norm(plan[-1] - [8.0, 0.5]) < np.linalg.norm([8.0, 0.5])  # it heads for the goal
        assert len(answer["classical_plan"]) >= 2 and np.isfinite(list(answer["command"].values())).all()
        assert answer["people"] == [[4.2, 0.0, -0.8, 0.0]] and answer["latency_ms"] > 0

    second, job = _train(server, [scene_dataset["id"]], seed=1)
    assert job["state"] == "succeeded", job["message"]
    server.client.post("/v1/social-planner-deployments", json={"planner_id": second}, headers=OPERATOR)
    assert _plan(server, "r2").json()["planner_id"] == second
    r = server.client.post("/v1/social-planner-deployments/rollback", headers=OPERATOR)
    assert r.status_code == 201 and r.json()["planner_id"] == first and r.json()["action"] == "rollback"
    assert server.client.get("/v1/social-planner-deployments/active", headers=auth("robot")).json()["planner_id"] == first
    assert _plan(server, "r2", t_s=1.0).json()["planner_id"] == first
    history = server.client.get("/v1/social-planner-deployments", headers=auth("robot")).json()
    assert [(d["action"], d["planner_id"]) for d in history] == [("rollback", first), ("deploy", second), ("deploy", first)]
    assert [p["version"] for p in server.client.get("/v1/social-planners", headers=auth("robot")).json()] == [1, 2, 3]


def test_bad_plan_requests_are_refused_and_name_what_is_wrong(server):
    """(Runs after a planner is deployed: the checks are the request's, not the deployment's.)"""
    scan = _scan()
    nan_scan = json.dumps({"robot": "r1", "scan": scan, "goal": [8.0, 0.5], "pose": [0, 0, 0]}).replace("null", "NaN", 1)
    r = server.client.post("/v1/social-plan", content=nan_scan, headers=auth("robot") | {"content-type": "application/json"})
    assert r.status_code == 422 and "NaN at beam" in r.json()["detail"], r.text
    cases = {
        "a short scan": ({"scan": scan[:-1]}, f"scan is {SCAN_BEAMS} ranges"),
        "a negative range": ({"scan": [-1.0] + scan[1:]}, "negative range at beam 0"),
        "an infinite goal": ({"goal": [float("inf"), 0.0]}, "goal's numbers are finite"),
        "a goal of three numbers": ({"goal": [1.0, 2.0, 3.0]}, "goal is 2 numbers"),
        "a NaN velocity": ({"velocity": [float("nan"), 0.0]}, "velocity's numbers are finite"),
        "a pose of two numbers": ({"pose": [0.0, 0.0]}, "pose is 3 numbers"),
        "65 people": ({"people": [[5.0, 5.0, 0.0, 0.0]] * 65}, "at most 64"),
        "a person of three numbers": ({"people": [[5.0, 5.0, 0.0]]}, "each of people is 4 numbers"),
        "a person with NaN": ({"people": [[5.0, float("nan"), 0.0, 0.0]]}, "each of people's numbers are finite"),
    }
    for what, (over, says) in cases.items():
        r = _plan(server, **over)
        assert r.status_code == 422 and says in r.json()["detail"], (what, r.status_code, r.text)
    assert _plan(server, robot="no/slash").status_code == 422
    body = {"robot": "r1", "scan": scan, "goal": [1.0, 0.0]}  # no pose
    assert server.client.post("/v1/social-plan", json=body, headers=auth("robot")).status_code == 422
    assert server.client.post("/v1/social-plan", json=body | {"pose": [0, 0, 0]}, headers=OPERATOR).status_code == 403


def test_a_stream_message_asking_for_the_social_planner_is_checked_before_anything_is_used(server):
    """The terrain stream's control message may carry ``social`` (the scan and velocity): a bad one is refused
    at once, as a bad control message is, and the robot's stream goes on."""
    from websockets.sync.client import connect

    from alignav.bench.live import TOKENS
    good = {"goal_x": 8.0, "goal_y": 0.5, "stamp": 1.0, "pose": [0.0, 0.0, 0.0]}
    with connect(f"ws://127.0.0.1:{server.port}/v1/stream?robot=s1&token={TOKENS['robot']}") as ws:
        for social, says in (({"scan": _scan()[:10], "velocity": [0.5, 0.0]}, f"scan is {SCAN_BEAMS} ranges"),
                             ({"scan": [-1.0] + _scan()[1:]}, "negative range"),
                             ({"scan": _scan(), "velocity": [0.5]}, "social.velocity is 2 numbers"),
                             ({"scan": _scan(), "cmd": 1}, "social is {scan")):
            ws.send(json.dumps(good | {"social": social}))
            msg = json.loads(ws.recv(timeout=10))
            assert msg["type"] == "error" and msg["status"] == 422 and says in msg["detail"], msg
        ws.send(json.dumps({k: v for k, v in good.items() if k != "pose"} | {"social": {"scan": _scan()}}))
        msg = json.loads(ws.recv(timeout=10))
        assert msg["status"] == 422 and "needs the message's pose" in msg["detail"], msg

