"""PATERN through the service, as its users drive it: a real ``alignav serve`` (uvicorn, in-process worker);
a STERLING model made through the API from a run on cement, grass and marble rocks, ranked by a scripted
operator (cement > grass > marble rocks) and deployed; then recordings of new ground are posted as an
adaptation. Checked: 202 {id, job_id}; the report's per-cluster nearest known terrain, distance and
inherited preference; pebble pavement (never seen, feels like cement) inherits the cement cluster's place;
a terrain that feels like nothing known is left to the operator, not guessed; nothing is deployed until
the operator approves; the bad requests' errors.
"""

from __future__ import annotations

import textwrap

import pytest

from bench.live import Server, auth
from tests.conftest import run_cli

PREFERENCE = {"cement": 0, "pebble_pavement": 0, "grass": 1, "marble_rocks": 2}

# New ground, explored as the base data was: pebble pavement and sand, half the field each. Sand (loose,
# low friction, drags) feels like none of the three known terrains.
ADAPT_WORLD = textwrap.dedent("""\
    name: adapt_test
    size_m: [16, 10]
    ground: pebble_pavement
    regions:
      - {terrain: sand, rect: [8, 0, 16, 10]}
    start: {center: [4, 5], radius_m: 0.3, yaw_deg: 0}
    """)


def _record(out, world: str, seconds: int, seed: int):
    r = run_cli("sim", "record", "--world", world, "--duration", str(seconds), "--seed", str(seed), "--out", str(out),
                "--quiet")
    assert r.returncode == 0, r.stderr
    return out


def _upload(server: Server, bag_dir) -> str:
    bag = next(bag_dir.glob("*.mcap"))  # the rosbag2 directory's MCAP file
    r = server.client.post(f"/v1/recordings?name={bag_dir.name}", content=bag.read_bytes(),
                           headers=auth("robot") | {"content-type": "application/octet-stream"})
    assert r.status_code in (200, 201), r.text
    return r.json()["id"]


def _majority(tags: dict) -> str:
    return max(tags, key=tags.get)


@pytest.fixture(scope="module")
def service(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("patern")
    # The authors' code's threshold (0.5 rad between unit centroids, about 0.5 apart): sand, halfway between
    # grass and cement by feel, is then near neither.
    srv = Server(tmp / "data", workers=1, ALIGNAV_PATERN_VISUAL_STEPS=150, ALIGNAV_PATERN_THRESHOLD=0.5)
    c = srv.client
    base_bag = _record(tmp / "base.mcap", "patern_collection", 60, 5)
    r = c.post("/v1/datasets", json={"recording_ids": [_upload(srv, base_bag)]}, headers=auth("admin")).json()
    assert srv.wait_job(r["job_id"])["state"] == "succeeded"
    r = c.post("/v1/models", json={"dataset_id": r["id"], "config": {"epochs": 4}}, headers=auth("admin")).json()
    assert srv.wait_job(r["job_id"])["state"] == "succeeded"
    base_id = r["id"]
    clusters = c.get(f"/v1/models/{base_id}/clusters", headers=auth("operator")).json()
    # The scripted operator: each cluster placed by its majority tag (cement > grass > marble rocks).
    rank = {cl["id"]: PREFERENCE[_majority(cl["tags"])] for cl in clusters}
    ranking = [[cid for cid in rank if rank[cid] == r] for r in sorted(set(rank.values()))]
    etag = c.get(f"/v1/models/{base_id}", headers=auth("operator")).headers["etag"]
    r = c.put(f"/v1/models/{base_id}/ranking", json={"ranking": ranking},
              headers=auth("operator") | {"If-Match": etag}).json()
    assert srv.wait_job(r["job_id"])["state"] == "succeeded"
    assert c.post("/v1/deployments", json={"model_id": base_id}, headers=auth("operator")).status_code == 201
    world = tmp / "adapt_test.yaml"
    world.write_text(ADAPT_WORLD)
    adapt_bag = _record(tmp / "adapt.mcap", str(world), 60, 6)
    srv.base = {"id": base_id, "clusters": {cl["id"]: cl for cl in clusters}, "ranking": ranking}
    srv.adapt_recording = _upload(srv, adapt_bag)
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def adaptation(service):
    c = service.client
    r = c.post(f"/v1/models/{service.base['id']}/adaptations", json={"recording_ids": [service.adapt_recording]},
               headers=auth("operator"))
    assert r.status_code == 202, r.text
    body = r.json()
    assert set(body) == {"id", "job_id"}
    job = service.wait_job(body["job_id"], timeout=600)
    assert job["state"] == "succeeded", job["message"]
    report = c.get(f"/v1/models/{body['id']}/adaptation", headers=auth("operator")).json()
    clusters = {cl["id"]: cl for cl in c.get(f"/v1/models/{body['id']}/clusters", headers=auth("operator")).json()}
    return {"id": body["id"], "job": job, "report": report, "clusters": clusters}


def _described(adaptation) -> list:
    return [c | {"tags": adaptation["clusters"][c["id"]].get("tags")} for c in adaptation["report"]["clusters"]]


def _known_tag(service, known_id: int) -> str:
    return _majority(service.base["clusters"][known_id]["tags"])


def test_the_report_extrapolates_pebble_pavement_to_cement(service, adaptation):
    rep = adaptation["report"]
    assert rep["base_model_id"] == service.base["id"] and rep["threshold"] == 0.5
    pebble = [c for c in rep["clusters"] if _majority(adaptation["clusters"][c["id"]]["tags"]) == "pebble_pavement"]
    assert pebble, f"no pebble-pavement cluster in {_described(adaptation)}"
    for c in pebble:
        assert not c["needs_operator"] and c["distance"] <= rep["threshold"]
        assert _known_tag(service, c["inherited"]) == "cement", _described(adaptation)
        # Its place in the adapted model's ranking is the cement cluster's group.
        ranking = service.client.get(f"/v1/models/{adaptation['id']}", headers=auth("operator")).json()["ranking"]
        if ranking is not None:
            assert next(g for g in ranking if c["id"] in g) == next(g for g in ranking if c["inherited"] in g)


def test_a_terrain_that_feels_like_nothing_known_is_left_to_the_operator(service, adaptation):
    rep = adaptation["report"]
    sand = [c for c in rep["clusters"] if _majority(adaptation["clusters"][c["id"]]["tags"]) == "sand"]
    assert sand, f"no sand cluster in {_described(adaptation)}"
    for c in sand:
        assert c["needs_operator"] and c["inherited"] is None and c["distance"] > rep["threshold"], _described(adaptation)
        assert c["id"] in rep["needs_operator"]
    assert rep["status"] == "needs_operator"
    model = service.client.get(f"/v1/models/{adaptation['id']}", headers=auth("operator")).json()
    assert model["ranking"] is None and model["method"] == "patern" and model["parent_id"] == service.base["id"]
    # Not deployable until the operator has placed it.
    r = service.client.post("/v1/deployments", json={"model_id": adaptation["id"]}, headers=auth("operator"))
    assert r.status_code == 409


def test_nothing_is_deployed_until_the_operator_approves(service, adaptation):
    c = service.client
    assert c.get("/v1/deployments/active", headers=auth("operator")).json()["model_id"] == service.base["id"]
    # The operator places the new terrains (inherited ones where PATERN put them, sand below everything) ...
    rep = adaptation["report"]
    groups = [list(g) for g in rep["base_ranking"]] + [[]]
    for cl in rep["clusters"]:
        place = len(groups) - 1 if cl["inherited"] is None else next(i for i, g in enumerate(rep["base_ranking"])
                                                                      if cl["inherited"] in g)
        groups[place].append(cl["id"])
    etag = c.get(f"/v1/models/{adaptation['id']}", headers=auth("operator")).headers["etag"]
    r = c.put(f"/v1/models/{adaptation['id']}/ranking", json={"ranking": [g for g in groups if g]},
              headers=auth("operator") | {"If-Match": etag})
    assert r.status_code == 202, r.text
    assert service.wait_job(r.json()["job_id"])["state"] == "succeeded"
    after = c.get(f"/v1/models/{adaptation['id']}/adaptation", headers=auth("operator")).json()
    assert after["status"] == "awaiting_approval"
    assert c.get("/v1/deployments/active", headers=auth("operator")).json()["model_id"] == service.base["id"]
    # ... and approves: the adapted model serves costmaps.
    assert c.post("/v1/deployments", json={"model_id": adaptation["id"]}, headers=auth("operator")).status_code == 201
    assert c.get(f"/v1/models/{adaptation['id']}/adaptation", headers=auth("operator")).json()["status"] == "deployed"
    from bench.planning import sample_frames
    frame = sample_frames(1)[0][0]
    r = c.post("/v1/costmap?profile=husky-sim", content=frame, headers=auth("robot") | {"content-type": "image/jpeg"})
    assert r.status_code == 200 and r.json()["model_id"] == adaptation["id"], r.text


def test_bad_adaptation_requests_get_clear_errors(service, adaptation):
    c, base = service.client, service.base["id"]
    ok = {"recording_ids": [service.adapt_recording]}
    r = c.post(f"/v1/models/{base}/adaptations", json={"recording_ids": ["rec_nope"]}, headers=auth("operator"))
    assert r.status_code == 404 and "rec_nope" in r.json()["detail"]
    r = c.post(f"/v1/models/{base}/adaptations", json={"recording_ids": []}, headers=auth("operator"))
    assert r.status_code == 422
    r = c.post(f"/v1/models/{base}/adaptations", json=ok | {"threshold": -1}, headers=auth("operator"))
    assert r.status_code == 422
    r = c.post(f"/v1/models/{adaptation['id']}/adaptations", json=ok, headers=auth("operator"))
    assert r.status_code == 409 and "itself an adaptation" in r.json()["detail"]
    r = c.post("/v1/models/mdl_nope/adaptations", json=ok, headers=auth("operator"))
    assert r.status_code == 404
    r = c.post(f"/v1/models/{base}/adaptations", json=ok, headers=auth("robot"))
    assert r.status_code == 403
    r = c.get(f"/v1/models/{base}/adaptation", headers=auth("operator"))
    assert r.status_code == 404 and "not an adaptation" in r.json()["detail"]
