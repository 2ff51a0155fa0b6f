"""Datasets: built by a job from recordings and a robot profile."""

from __future__ import annotations

from fastapi import APIRouter, status

from alignav.store.db import Dataset

from ..deps import AdminRole, ReaderRole, ServiceDep
from ..schemas import Accepted, DatasetIn, DatasetOut

router = APIRouter(prefix="/v1/datasets", tags=["datasets"])


def dataset_out(d: Dataset) -> DatasetOut:
    return DatasetOut(id=d.id, recording_ids=d.recording_ids, profile=d.profile, state=d.state, counts=d.counts,
                      job_id=d.job_id, created_at=d.created_at)


@router.post("", status_code=status.HTTP_202_ACCEPTED, response_model=Accepted,
             responses={404: {"description": "unknown recording"}, 422: {"description": "unknown profile"}})
def create_dataset(body: DatasetIn, service: ServiceDep, _: AdminRole) -> Accepted:
    """Queue the build of a dataset (multi-view patches + IPT spectra) from the recordings."""
    ds, job = service.create_dataset(body.recording_ids, body.profile)
    return Accepted(id=ds.id, job_id=job.id)


@router.get("", response_model=list[DatasetOut])
def list_datasets(service: ServiceDep, _: ReaderRole) -> list[DatasetOut]:
    return [dataset_out(d) for d in service.list_datasets()]


@router.get("/{dataset_id}", response_model=DatasetOut, responses={404: {"description": "unknown ID"}})
def get_dataset(dataset_id: str, service: ServiceDep, _: ReaderRole) -> DatasetOut:
    return dataset_out(service.get_dataset(dataset_id))
