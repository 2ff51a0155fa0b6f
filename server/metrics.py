"""Prometheus metrics: request latency per route; jobs by state, the deployed version and this process's background
errors by where they happened (read at scrape)."""

from __future__ import annotations

import logging
import time

from prometheus_client import CollectorRegistry, Counter, Histogram, generate_latest
from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily
from starlette.requests import ClientDisconnect
from starlette.types import ASGIApp, Receive, Scope, Send

from alignav.store.background import background_error_counts
from alignav.store.errors import Conflict
from alignav.store.service import Service

from .inference import InferencePool

log = logging.getLogger(__name__)

HTTP_METHODS = frozenset({"GET", "HEAD", "POST", "PUT", "PATCH", "DELETE", "OPTIONS"})
CLIENT_CLOSED = 499  # nginx's status for a request whose client closed the connection first
LATENCY_BUCKETS = (0.005, 0.01, 0.02, 0.03, 0.05, 0.075, 0.1, 0.15, 0.25, 0.5, 1, 2.5, 5, 10, 30)


class _StateCollector:
    def __init__(self, service: Service, inference: InferencePool):
        self.service, self.inference = service, inference

    def collect(self):
        waiting = GaugeMetricFamily("alignav_inference_waiting", "cost queries waiting for an inference thread")
        waiting.add_metric([], self.inference.waiting)
        yield waiting
        running = GaugeMetricFamily("alignav_inference_running", "cost queries being answered now")
        running.add_metric([], self.inference.running)
        yield running
        dropped = CounterMetricFamily("alignav_inference_dropped", "cost queries answered without being run: "
                                      "superseded by a newer frame of the same robot (409), or refused with "
                                      "too many waiting (503)", labels=["reason"])
        for reason in ("superseded", "overloaded"):
            dropped.add_metric([reason], self.inference.dropped[reason])
        yield dropped
        jobs = GaugeMetricFamily("alignav_jobs", "jobs by state", labels=["state"])
        for state, n in self.service.jobs.counts().items():
            jobs.add_metric([state], n)
        yield jobs
        version = GaugeMetricFamily("alignav_deployed_model_version", "version of the deployed model (0: none)")
        try:
            dep = self.service.active_deployment()
            version.add_metric([], self.service.get_model(dep.model_id).version)
        except Conflict:
            version.add_metric([], 0)
        yield version
        serving = GaugeMetricFamily("alignav_encoder_serving", "1 per loaded cost model: the path its visual encoder "
                                    "serves on (chosen by measurement at load, models/serving.py)",
                                    labels=["model", "revision", "path"])
        for (model_id, revision), report in self.service.costs.serving().items():
            serving.add_metric([model_id, str(revision), report.chosen], 1)
        yield serving
        path_ms = GaugeMetricFamily("alignav_encoder_path_milliseconds", "median time of each serving path on one "
                                    "costmap's patches, as measured in this process", labels=["arch", "batch", "path"])
        for (arch, batch), timings in list(self.service.serving_speeds.timings.items()):
            for path, ms in timings.items():
                path_ms.add_metric([arch, str(batch), path], ms)
        yield path_ms
        # Counted since this process started (job bugs, heartbeats, the reaper, queue consumers: store.background).
        errors = CounterMetricFamily("alignav_background_errors", "errors in background threads of this process, "
                                     "by where they happened (each logged with its traceback)", labels=["where"])
        for where, n in sorted(background_error_counts().items()):
            errors.add_metric([where], n)
        yield errors


class Metrics:
    def __init__(self, service: Service, inference: InferencePool):
        self.registry = CollectorRegistry()
        self.latency = Histogram("alignav_request_seconds", "HTTP request latency", ["method", "route", "status"],
                                 buckets=LATENCY_BUCKETS, registry=self.registry)
        self.stream_messages = Counter("alignav_stream_messages", "messages sent on /v1/stream", ["type"],
                                       registry=self.registry)
        self.registry.register(_StateCollector(service, inference))

    def render(self) -> bytes:
        return generate_latest(self.registry)


class LatencyMiddleware:
    """Times every HTTP request under its route template (``/v1/models/{model_id}``), not its raw path."""

    def __init__(self, app: ASGIApp, metrics: Metrics):
        self.app, self.metrics = app, metrics

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        t0 = time.perf_counter()
        status = {"code": 500}

        async def send_wrapper(message):
            if message["type"] == "http.response.start":
                status["code"] = message["status"]
            await send(message)
        try:
            await self.app(scope, receive, send_wrapper)
        except ClientDisconnect:
            # The client went away mid-request (an upload cut off): nothing to answer, not a server error.
            status["code"] = CLIENT_CLOSED
            log.info("%s %s: the client disconnected before the request was read", scope["method"], scope["path"][:200])
        finally:
            route = scope.get("route")
            name = getattr(route, "path", "unmatched")
            # Only known methods get a label of their own: a made-up one per request would add series for good.
            method = scope["method"] if scope["method"] in HTTP_METHODS else "other"
            self.metrics.latency.labels(method, name, str(status["code"])).observe(time.perf_counter() - t0)
