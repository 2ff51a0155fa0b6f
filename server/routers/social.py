"""The hybrid social planner: demonstration datasets uploaded (alignav social ``.npz``, ROS bags, ETH/UCY scene
files), planners learned from them by a job, deployed and rolled back like cost models, and planning among
people: a laser scan in, the plan, the branch that chose it (classical or learned) and a command out."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Request, Response, status
from starlette.concurrency import run_in_threadpool

from alignav.store.db import SocialDataset, SocialPlanner, SocialPlannerDeployment
from alignav.store.service import Service

from ..deps import UPLOAD_CONTENT, OperatorRole, ReaderRole, RobotRole, ServiceDep, answer_stored, received_upload, run_inference
from ..schemas import (
    Accepted,
    SocialDatasetOut,
    SocialPlanIn,
    SocialPlannerDeploymentIn,
    SocialPlannerDeploymentOut,
    SocialPlannerIn,
    SocialPlannerOut,
    SocialPlanOut,
)

router = APIRouter(tags=["social planners"])


def social_dataset_out(d: SocialDataset) -> SocialDatasetOut:
    return SocialDatasetOut(id=d.id, name=d.name, source=d.source, sha256=d.sha256, size_bytes=d.size_bytes,
                            states=d.states, demonstrators=d.demonstrators, tags=d.tags, created_at=d.created_at)


def social_planner_out(service: Service, p: SocialPlanner) -> SocialPlannerOut:
    return SocialPlannerOut(id=p.id, version=p.version, dataset_ids=p.dataset_ids, epsilon_m=p.epsilon_m,
                            config=p.config, state=p.state, metrics=p.metrics, job_id=p.job_id,
                            lineage=service.social.lineage(p), created_at=p.created_at)


def social_deployment_out(d: SocialPlannerDeployment) -> SocialPlannerDeploymentOut:
    return SocialPlannerDeploymentOut(seq=d.seq, planner_id=d.planner_id, action=d.action, previous_seq=d.previous_seq,
                                      created_at=d.created_at)


@router.post("/v1/social-datasets", status_code=status.HTTP_201_CREATED, response_model=SocialDatasetOut,
             openapi_extra={"requestBody": {"required": True, "content": UPLOAD_CONTENT}},
             responses={200: {"description": "the same bytes were uploaded before: the stored dataset",
                              "model": SocialDatasetOut},
                        400: {"description": "empty, unreadable, of an unknown kind, or without a usable state"},
                        413: {"description": "over the upload limit"}})
async def upload_social_dataset(request: Request, response: Response, service: ServiceDep, _: OperatorRole,
                                name: Annotated[str | None, Query(max_length=255)] = None) -> SocialDatasetOut:
    """Upload demonstrations of moving among people, raw or as a multipart file: an alignav social ``.npz``
    (``alignav social demos`` / ``alignav social import``), a ROS bag or MCAP file (SCAND, or a teleoperated
    simulator run), or an ETH/UCY scene ``.txt``. It is read through once; its states are what planners learn."""
    async with received_upload(request, service, ".social") as (tmp, sent_name, digest):
        row, created = await run_in_threadpool(service.social.add_dataset, tmp, name or sent_name, digest, sent_name)
    answer_stored(response, created, f"/v1/social-datasets/{row.id}")
    return social_dataset_out(row)


@router.get("/v1/social-datasets", response_model=list[SocialDatasetOut])
def list_social_datasets(service: ServiceDep, _: ReaderRole) -> list[SocialDatasetOut]:
    return [social_dataset_out(d) for d in service.social.list_datasets()]


@router.get("/v1/social-datasets/{dataset_id}", response_model=SocialDatasetOut,
            responses={404: {"description": "unknown ID"}})
def get_social_dataset(dataset_id: str, service: ServiceDep, _: ReaderRole) -> SocialDatasetOut:
    return social_dataset_out(service.social.get_dataset(dataset_id))


@router.post("/v1/social-planners", status_code=status.HTTP_202_ACCEPTED, response_model=Accepted,
             responses={404: {"description": "unknown dataset"}, 422: {"description": "bad epsilon or settings"}})
def create_social_planner(body: SocialPlannerIn, service: ServiceDep, _: OperatorRole) -> Accepted:
    """Queue the hybrid's training on the datasets: C labels each state compliant within ``epsilon_m``, bc_dn
    learns where it is not, the gate learns the labels and its threshold is chosen on held-out demonstrators."""
    planner, job = service.social.create_planner(body.dataset_ids, body.epsilon_m, body.config.model_dump())
    return Accepted(id=planner.id, job_id=job.id)


@router.get("/v1/social-planners", response_model=list[SocialPlannerOut])
def list_social_planners(service: ServiceDep, _: ReaderRole) -> list[SocialPlannerOut]:
    return [social_planner_out(service, p) for p in service.social.list_planners()]


@router.get("/v1/social-planners/{planner_id}", response_model=SocialPlannerOut,
            responses={404: {"description": "unknown ID"}})
def get_social_planner(planner_id: str, service: ServiceDep, _: ReaderRole) -> SocialPlannerOut:
    return social_planner_out(service, service.social.get_planner(planner_id))


@router.post("/v1/social-planner-deployments", status_code=status.HTTP_201_CREATED,
             response_model=SocialPlannerDeploymentOut,
             responses={404: {"description": "unknown planner"}, 409: {"description": "the planner is not trained"}})
def deploy_social_planner(body: SocialPlannerDeploymentIn, service: ServiceDep, _: OperatorRole
                          ) -> SocialPlannerDeploymentOut:
    """Robots plan among people with this planner from their next scan on."""
    return social_deployment_out(service.social.deploy(body.planner_id))


@router.get("/v1/social-planner-deployments/active", response_model=SocialPlannerDeploymentOut,
            responses={409: {"description": "no social planner deployed"}})
def active_social_planner(service: ServiceDep, _: ReaderRole) -> SocialPlannerDeploymentOut:
    return social_deployment_out(service.social.active())


@router.get("/v1/social-planner-deployments", response_model=list[SocialPlannerDeploymentOut])
def social_planner_history(service: ServiceDep, _: ReaderRole) -> list[SocialPlannerDeploymentOut]:
    """Newest first."""
    return [social_deployment_out(d) for d in service.social.deployment_history()]


@router.post("/v1/social-planner-deployments/rollback", status_code=status.HTTP_201_CREATED,
             response_model=SocialPlannerDeploymentOut, responses={409: {"description": "nothing earlier to return to"}})
def rollback_social_planner(service: ServiceDep, _: OperatorRole) -> SocialPlannerDeploymentOut:
    return social_deployment_out(service.social.rollback())


@router.post("/v1/social-plan", response_model=SocialPlanOut,
             responses={409: {"description": "no social planner deployed; or superseded by a newer scan of the robot"},
                        422: {"description": "a scan of the wrong length, a NaN range, a non-finite number, too many "
                                             "people"},
                        503: {"description": "too many queries waiting: try again after Retry-After"}})
async def social_plan(body: SocialPlanIn, request: Request, service: ServiceDep, _: RobotRole) -> SocialPlanOut:
    """The deployed hybrid's plan for the robot's scan now: C's plan on the scan, the gate's probability that C
    is compliant here, L's path where the gate says not (vetoed when unsafe), and the command of the local
    controller on C's costmap with the tracked people's social layer."""
    return await run_inference(request.app, service.social.plan_for, body.robot, body.scan, body.goal, body.velocity,
                               body.pose, body.people, body.t_s, robot=f"social:{body.robot}")
