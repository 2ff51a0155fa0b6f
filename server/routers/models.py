"""Models: train (then cluster) on a dataset, look at the clusters, rank them (If-Match on the revision)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Header, Response, status
from fastapi.responses import FileResponse

from alignav.models.utility import cluster_planner_cost
from alignav.store.db import Model
from alignav.store.errors import Conflict
from alignav.store.service import etag

from ..deps import AdminRole, OperatorRole, ReaderRole, ServiceDep
from ..schemas import (
    Accepted,
    AdaptationIn,
    AdaptationOut,
    ClusterOut,
    ExtrapolationOut,
    JobRef,
    ModelIn,
    ModelOut,
    RankingIn,
)

router = APIRouter(prefix="/v1/models", tags=["models"])


def utility_out(utility: dict | None) -> dict | None:
    """The stored utility report with each cluster's planner cost (computed here, so utilities fitted before
    it was reported have it too)."""
    if utility is None:
        return None
    clusters = [c | {"planner_cost": cluster_planner_cost(c["mean_cost"], utility["calibration"])}
                for c in utility["clusters"]]
    return utility | {"clusters": clusters}


def model_out(m: Model) -> ModelOut:
    return ModelOut(id=m.id, version=m.version, dataset_id=m.dataset_id, parent_id=m.parent_id, method=m.method,
                    config=m.config, state=m.state, clusters=len(m.clusters) if m.clusters is not None else None,
                    revision=m.revision, ranking=m.ranking, utility=utility_out(m.utility), metrics=m.metrics,
                    job_id=m.job_id, lineage={"dataset_id": m.dataset_id, "parent_id": m.parent_id,
                                              "utility_revision": m.utility_revision},
                    created_at=m.created_at)


@router.post("", status_code=status.HTTP_202_ACCEPTED, response_model=Accepted,
             responses={404: {"description": "unknown dataset"}, 409: {"description": "dataset not built yet"}})
def create_model(body: ModelIn, service: ServiceDep, _: AdminRole) -> Accepted:
    """Queue training of the terrain encoder on the dataset, then clustering of its representations."""
    model, job = service.create_model(body.dataset_id, body.method, body.config.model_dump())
    return Accepted(id=model.id, job_id=job.id)


@router.get("", response_model=list[ModelOut])
def list_models(service: ServiceDep, _: ReaderRole) -> list[ModelOut]:
    return [model_out(m) for m in service.list_models()]


@router.get("/{model_id}", response_model=ModelOut, responses={404: {"description": "unknown ID"}})
def get_model(model_id: str, response: Response, service: ServiceDep, _: ReaderRole) -> ModelOut:
    """The model; its ranking revision is the ETag, to send back as If-Match with a new ranking."""
    m = service.get_model(model_id)
    response.headers["ETag"] = etag(m.revision)
    return model_out(m)


@router.get("/{model_id}/clusters", response_model=list[ClusterOut],
            responses={404: {"description": "unknown ID"}, 409: {"description": "not trained yet"}})
def list_clusters(model_id: str, service: ServiceDep, _: ReaderRole) -> list[ClusterOut]:
    m = service.get_model(model_id)
    if m.clusters is None:
        raise Conflict(f"model {model_id} is {m.state}: no clusters yet")
    return [ClusterOut(id=c["id"], size=c["size"], samples_url=f"/v1/models/{model_id}/clusters/{c['id']}/samples.png",
                       tags=c.get("tags"), origin=c.get("origin", "trained"),
                       adaptation=ExtrapolationOut(id=c["id"], size=c["size"], **c["adaptation"]) if "adaptation" in c else None)
            for c in m.clusters]


@router.post("/{model_id}/adaptations", status_code=status.HTTP_202_ACCEPTED, response_model=Accepted,
             responses={404: {"description": "unknown model or recording"},
                        409: {"description": "the model is not trained, not ranked, or itself an adaptation"}})
def create_adaptation(model_id: str, body: AdaptationIn, service: ServiceDep, _: OperatorRole) -> Accepted:
    """PATERN: adapt this ranked model to new ground from recordings made on it. The result is a new model
    version (``id``) whose report (``GET /v1/models/{id}/adaptation``) says, per feel cluster of the
    recordings, the nearest known terrain, the distance and the inherited preference, or that the operator
    must rank it. It is not deployed until the operator approves (``POST /v1/deployments``)."""
    model, job = service.create_adaptation(model_id, body.recording_ids, body.threshold, body.ambiguity_ratio)
    return Accepted(id=model.id, job_id=job.id)


@router.get("/{model_id}/adaptation", response_model=AdaptationOut,
            responses={404: {"description": "unknown ID, or not an adapted model"}})
def get_adaptation(model_id: str, service: ServiceDep, _: ReaderRole) -> AdaptationOut:
    """An adapted model's extrapolation report and status."""
    return AdaptationOut(**service.adaptation_report(model_id))


@router.get("/{model_id}/clusters/{cluster_id}/samples.png", response_class=FileResponse,
            responses={200: {"content": {"image/png": {}}}, 404: {"description": "unknown model or cluster"}})
def cluster_samples(model_id: str, cluster_id: int, service: ServiceDep, _: ReaderRole) -> FileResponse:
    """A grid of the cluster's sample patches."""
    return FileResponse(service.cluster_png(model_id, cluster_id), media_type="image/png")


@router.put("/{model_id}/ranking", status_code=status.HTTP_202_ACCEPTED, response_model=JobRef,
            responses={404: {"description": "unknown ID"}, 409: {"description": "no clusters yet"},
                       412: {"description": "stale If-Match"}, 422: {"description": "unknown, missing or repeated clusters"},
                       428: {"description": "If-Match missing, or * (a ranking names the revision it is based on)"}})
def put_ranking(model_id: str, body: RankingIn, response: Response, service: ServiceDep, _: OperatorRole,
                if_match: Annotated[str | None, Header(max_length=100)] = None) -> JobRef:
    """Store the operator's ranking (best first, a group is a tie) and queue the utility fit."""
    _, job = service.put_ranking(model_id, body.ranking, if_match)
    response.headers["ETag"] = etag(job.params["revision"])  # the revision this request wrote
    return JobRef(job_id=job.id)
