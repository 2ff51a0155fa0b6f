"""The FastAPI application: settings -> service -> queue -> routers. ``create_app`` builds one; ``alignav
serve`` runs it under uvicorn with in-process job consumers and the stale-job reaper."""

from __future__ import annotations

import threading
from contextlib import asynccontextmanager

from fastapi import FastAPI
from fastapi.exceptions import RequestValidationError

from alignav import __version__
from alignav.models.errors import AlignavError
from alignav.store.service import AdaptationPolicy, Limits, Service
from alignav.workers.queue import JobQueue, start_reaper

from .errors import alignav_error_handler, validation_error_handler
from .guard import RequestGuard
from .inference import InferencePool
from .metrics import LatencyMiddleware, Metrics
from .robots import RobotCells, RobotRegistry
from .routers import (
    costs,
    datasets,
    demonstrations,
    deployments,
    frames,
    health,
    jobs,
    models,
    policies,
    recordings,
    robots,
    social,
)
from .settings import Settings

API_DESCRIPTION = """Preference-aligned navigation as a service (STERLING, chapter 4 of Karnan's dissertation).

Robots upload recordings and ask for costmaps and plans; operators rank terrain clusters and deploy;
engineers train. Authenticate with `Authorization: Bearer TOKEN` (roles robot, operator, admin)."""


def make_service(settings: Settings) -> Service:
    """The service layer on the settings' data directory, metadata DB and limits (API and workers alike)."""
    limits = Limits(max_upload_bytes=settings.max_upload_bytes, stale_after_s=settings.stale_job_s,
                    max_attempts=settings.max_job_attempts)
    policy = AdaptationPolicy(threshold=settings.patern_threshold, auto_deploy=settings.auto_deploy_adaptations,
                              visual_steps=settings.patern_visual_steps, proprio_steps=settings.patern_proprio_steps,
                              ambiguity_ratio=settings.patern_ambiguity)
    return Service(settings.data_dir, settings.db_url or None, limits, adaptation=policy,
                   encoder_serving=settings.encoder_serving)


def create_app(settings: Settings, consumers: int | None = None) -> FastAPI:
    """The app for ``settings``; ``consumers`` in-process job threads (default: settings.workers)."""
    service = make_service(settings)
    queue = JobQueue(service, settings.queue_url)
    n_consumers = settings.workers if consumers is None else consumers

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        stop = threading.Event()
        threads = queue.start_threads(n_consumers, stop)
        reaper = start_reaper(service, stop)
        yield
        stop.set()
        app.state.inference.shutdown()
        for t in threads + [reaper]:
            t.join(timeout=2.0)  # a job still running is left to the reaper after exit

    app = FastAPI(title="alignav", version=__version__, description=API_DESCRIPTION, lifespan=lifespan)
    app.state.settings, app.state.service, app.state.queue = settings, service, queue
    app.state.inference = InferencePool(settings.inference_lanes or None, max_waiting=settings.max_waiting_queries)
    app.state.metrics = Metrics(service, app.state.inference)
    app.state.robots = RobotRegistry()  # who streams to /v1/stream, for /v1/robots and its watchers
    app.state.robot_cells = RobotCells()  # what robots posting /v1/plan with their pose have costed
    app.add_middleware(RequestGuard, max_json_bytes=int(settings.max_json_kb * 1024), body_timeout_s=settings.body_timeout_s)
    app.add_middleware(LatencyMiddleware, metrics=app.state.metrics)  # outside the guard: it counts its 408s and 413s
    app.add_exception_handler(AlignavError, alignav_error_handler)
    app.add_exception_handler(RequestValidationError, validation_error_handler)
    for r in (health, recordings, frames, datasets, models, jobs, deployments, costs, robots, demonstrations, policies,
              social):
        app.include_router(r.router)
    return app
