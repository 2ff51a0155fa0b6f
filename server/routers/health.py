"""Liveness and Prometheus metrics (both open: no token)."""

from __future__ import annotations

from fastapi import APIRouter, Request, Response

from ..deps import ServiceDep

router = APIRouter(tags=["health"])


@router.get("/healthz")
def healthz(service: ServiceDep) -> dict:
    """200 while the API answers and its metadata DB is reachable."""
    service.jobs.counts()
    return {"status": "ok"}


@router.get("/metrics", response_class=Response, responses={200: {"content": {"text/plain": {}}}})
def metrics(request: Request) -> Response:
    """Request latency by route, jobs by state, the deployed model version (Prometheus text format)."""
    return Response(request.app.state.metrics.render(), media_type="text/plain; version=0.0.4")
