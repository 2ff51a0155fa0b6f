"""PATERN through the service, as its users drive it: a real ``alignav serve`` (uvicorn, in-process worker);
a STERLING model made, ranked and deployed through the API (the session's ``deployed_data``, served from a
copy); then a recording of new ground (``patern_pebble``: pebble pavement, cement, grass, marble rocks)
posted as adaptations (one made by the session's ``adapted_data``, one here).

Checked here: 202 {id, job_id}; the report (per feel cluster: nearest known cluster, distance, inherited
preference, or needing the operator) follows the threshold rule, and a request's threshold decides it;
inherited clusters are tied with the cluster they inherit from; an adaptation with open questions cannot
be deployed; nothing is deployed until the operator approves; the operator's placement, approval and the
adapted model's costmaps; the bad requests' errors. How well PATERN extrapolates (pebble pavement to
cement, bush to marble rocks, night to day) is measured on held-out worlds by ``alignav bench patern``.
"""

from __future__ import annotations

import pytest

from alignav.bench.live import auth
from alignav.models.utility import rank_of
from tests.conftest import SMALL_PATERN, serve_copy

pytestmark = pytest.mark.slow  # a real server, a recording and two PATERN trainings


@pytest.fixture(scope="module")
def service(tmp_path_factory, adapted_data):
    """A server on a copy of the session's ``adapted_data``: the pebble recording is uploaded and one adaptation
    at a threshold nothing lies within (``strict`` below) is made already."""
    srv = serve_copy(adapted_data, tmp_path_factory.mktemp("patern") / "data", **SMALL_PATERN)
    srv.adapt_recording = srv.pipeline["adaptation"]["recording_id"]
    yield srv
    srv.stop()


def _adapt(service, threshold: float | None, ambiguity_ratio: float | None = None) -> dict:
    c, base = service.client, service.pipeline["model"]["id"]
    body = {"recording_ids": [service.adapt_recording]} | ({} if threshold is None else {"threshold": threshold})
    body |= {} if ambiguity_ratio is None else {"ambiguity_ratio": ambiguity_ratio}
    r = c.post(f"/v1/models/{base}/adaptations", json=body, headers=auth("operator"))
    assert r.status_code == 202, r.text
    out = r.json()
    assert set(out) == {"id", "job_id"}
    job = service.wait_job(out["job_id"], timeout=600)
    assert job["state"] == "succeeded", job["message"]
    return _adaptation(service, out["id"]) | {"job": job}


def _adaptation(service, model_id: str) -> dict:
    c = service.client
    return {"id": model_id, "report": c.get(f"/v1/models/{model_id}/adaptation", headers=auth("operator")).json(),
            "model": c.get(f"/v1/models/{model_id}", headers=auth("operator")).json(),
            "clusters": c.get(f"/v1/models/{model_id}/clusters", headers=auth("operator")).json()}


@pytest.fixture(scope="module")
def lenient(service):
    """Every feel cluster within reach and none ambiguous (a ratio of 1 never asks): all inherit."""
    return _adapt(service, 100.0, ambiguity_ratio=1.0)


@pytest.fixture(scope="module")
def strict(service):
    """Nothing within reach (threshold 1e-6, requested by ``adapted_data``): the operator is asked about every one."""
    made = service.pipeline["adaptation"]
    assert made["threshold"] == 1e-6 and made["job"]["state"] == "succeeded"
    return _adaptation(service, made["model_id"]) | {"job": made["job"]}


def test_the_report_follows_the_threshold_rule(service, lenient):
    rep, base = lenient["report"], service.pipeline["model"]
    assert rep["base_model_id"] == base["id"] and rep["threshold"] == 100.0 and rep["adaptation_samples"] > 20
    assert rep["ambiguity_ratio"] == 1.0
    known = {c["id"] for c in service.pipeline["clusters"]}
    ranks = rank_of(rep["base_ranking"])
    assert rep["clusters"], rep
    for c in rep["clusters"]:
        assert c["nearest_known"] in known and 0.0 <= c["distance"] <= 2.0  # unit vectors: at most 2 apart
        assert c["inherited"] == c["nearest_known"] and not c["needs_operator"] and not c["ambiguous"]
        if c["runner_up"] is not None:  # the nearest known cluster of another rank, and no nearer
            assert ranks[c["runner_up"]] != ranks[c["nearest_known"]] and c["runner_up_distance"] >= c["distance"]
        assert 0.0 <= c["visual_agreement"] <= 1.0
    assert rep["needs_operator"] == [] and rep["status"] == "awaiting_approval"
    # The adapted model: the base clusters (ids kept) and one per feel cluster, each new one tied with the
    # cluster it inherited from; its utility is fitted; the base model is still the one deployed.
    clusters = {c["id"]: c for c in lenient["clusters"]}
    assert {c["id"] for c in service.pipeline["clusters"]} <= set(clusters)
    assert all(clusters[c["id"]]["origin"] == "adaptation" and clusters[c["id"]]["adaptation"]["distance"] == c["distance"]
               for c in rep["clusters"])
    m = lenient["model"]
    assert m["method"] == "patern" and m["parent_id"] == base["id"] and m["version"] > base["version"]
    for c in rep["clusters"]:
        assert next(g for g in m["ranking"] if c["id"] in g) == next(g for g in m["ranking"] if c["inherited"] in g)
    assert m["utility"]["revision"] == 1
    active = service.client.get("/v1/deployments/active", headers=auth("operator")).json()
    assert active["model_id"] == base["id"]


def test_the_adapted_encoder_is_calibrated_on_the_ground_it_will_serve(service, lenient):
    """Its int8 activation ranges come from the new recordings, not the base model's data (calibrated mostly
    on daytime patches, a night adaptation loses most of its contrast: models.encoders.calibration_sample)."""
    import numpy as np

    from alignav.store.datasets import open_dataset
    from alignav.workers.clustering import representative_views
    artifacts = service.data_dir / "artifacts"
    calibration = np.load(artifacts / "models" / lenient["id"] / "calibration_views.npy")
    base_dataset = service.pipeline["model"]["dataset_id"]
    views = {d.name: {v.tobytes() for v in representative_views(open_dataset(d))}
             for d in (artifacts / "datasets").iterdir() if (d / "manifest.json").exists()}
    assert len(calibration) >= 20 and base_dataset in views and len(views) >= 2
    new = set().union(*(v for name, v in views.items() if name != base_dataset))
    assert all(c.tobytes() in new for c in calibration)
    assert not any(c.tobytes() in views[base_dataset] for c in calibration)


def test_a_terrain_with_nothing_known_near_is_left_to_the_operator(service, lenient, strict):
    rep = strict["report"]
    assert rep["status"] == "needs_operator" and rep["clusters"]
    for c in rep["clusters"]:
        assert c["needs_operator"] and c["inherited"] is None and c["distance"] > rep["threshold"]
    assert sorted(rep["needs_operator"]) == sorted(c["id"] for c in rep["clusters"])
    assert strict["model"]["ranking"] is None and strict["model"]["utility"] is None
    r = service.client.post("/v1/deployments", json={"model_id": strict["id"]}, headers=auth("operator"))
    assert r.status_code == 409  # not deployable while the operator has not placed them


def test_the_operator_places_approves_and_the_adapted_model_serves(service, strict):
    c, rep = service.client, strict["report"]
    groups = [list(g) for g in rep["base_ranking"]] + [[cl["id"] for cl in rep["clusters"]]]  # below every known one
    etag = c.get(f"/v1/models/{strict['id']}", headers=auth("operator")).headers["etag"]
    r = c.put(f"/v1/models/{strict['id']}/ranking", json={"ranking": groups}, headers=auth("operator") | {"If-Match": etag})
    assert r.status_code == 202, r.text
    assert service.wait_job(r.json()["job_id"])["state"] == "succeeded"
    assert c.get(f"/v1/models/{strict['id']}/adaptation", headers=auth("operator")).json()["status"] == "awaiting_approval"
    assert c.get("/v1/deployments/active", headers=auth("operator")).json()["model_id"] == service.pipeline["model"]["id"]
    assert c.post("/v1/deployments", json={"model_id": strict["id"]}, headers=auth("operator")).status_code == 201
    assert c.get(f"/v1/models/{strict['id']}/adaptation", headers=auth("operator")).json()["status"] == "deployed"
    from alignav.bench.planning import sample_frames
    r = c.post("/v1/costmap?profile=husky-sim", content=sample_frames(1)[0][0],
               headers=auth("robot") | {"content-type": "image/jpeg"})
    assert r.status_code == 200 and r.json()["model_id"] == strict["id"], r.text


def test_bad_adaptation_requests_get_clear_errors(service, lenient):
    c, base = service.client, service.pipeline["model"]["id"]
    ok = {"recording_ids": [service.adapt_recording]}
    models_before = len(c.get("/v1/models", headers=auth("operator")).json())
    r = c.post(f"/v1/models/{base}/adaptations", json={"recording_ids": ["rec_nope"]}, headers=auth("operator"))
    assert r.status_code == 404 and "rec_nope" in r.json()["detail"]
    for bad in ({"recording_ids": []}, ok | {"threshold": -1}, ok | {"threshold": 0}, ok | {"extra": 1},
                ok | {"ambiguity_ratio": 0}, ok | {"ambiguity_ratio": 1.5}):
        assert c.post(f"/v1/models/{base}/adaptations", json=bad, headers=auth("operator")).status_code == 422, bad
    r = c.post(f"/v1/models/{lenient['id']}/adaptations", json=ok, headers=auth("operator"))
    assert r.status_code == 409 and "itself an adaptation" in r.json()["detail"]
    assert c.post("/v1/models/mdl_nope/adaptations", json=ok, headers=auth("operator")).status_code == 404
    assert c.post(f"/v1/models/{base}/adaptations", json=ok, headers=auth("robot")).status_code == 403
    r = c.get(f"/v1/models/{base}/adaptation", headers=auth("operator"))
    assert r.status_code == 404 and "not an adaptation" in r.json()["detail"]
    # Nothing was made by the refused requests.
    assert len(c.get("/v1/models", headers=auth("operator")).json()) == models_before
