"""Deployments: which model version answers costmap and plan requests; switched atomically, with rollback."""

from __future__ import annotations

from fastapi import APIRouter, status

from alignav.store.db import Deployment

from ..deps import OperatorRole, ReaderRole, ServiceDep
from ..schemas import DeploymentIn, DeploymentOut

router = APIRouter(prefix="/v1/deployments", tags=["deployments"])


def deployment_out(d: Deployment) -> DeploymentOut:
    return DeploymentOut(seq=d.seq, model_id=d.model_id, utility_revision=d.utility_revision, action=d.action,
                         previous_seq=d.previous_seq, created_at=d.created_at)


@router.post("", status_code=status.HTTP_201_CREATED, response_model=DeploymentOut,
             responses={404: {"description": "unknown model"}, 409: {"description": "the model has no fitted utility"}})
def deploy(body: DeploymentIn, service: ServiceDep, _: OperatorRole) -> DeploymentOut:
    """Deploy the model with its latest fitted utility."""
    return deployment_out(service.deploy(body.model_id))


@router.get("/active", response_model=DeploymentOut, responses={409: {"description": "nothing deployed"}})
def active(service: ServiceDep, _: ReaderRole) -> DeploymentOut:
    return deployment_out(service.active_deployment())


@router.get("", response_model=list[DeploymentOut])
def history(service: ServiceDep, _: ReaderRole) -> list[DeploymentOut]:
    """Newest first."""
    return [deployment_out(d) for d in service.deployment_history()]


@router.post("/rollback", status_code=status.HTTP_201_CREATED, response_model=DeploymentOut,
             responses={409: {"description": "nothing earlier to return to"}})
def rollback(service: ServiceDep, _: OperatorRole) -> DeploymentOut:
    """Return to the deployment before the active one."""
    return deployment_out(service.rollback())
