"""Prometheus metrics: request counts and latencies per route (an ASGI middleware), jobs per
queue (enqueued by this process; queued, started, finished and failed as RQ's registries count
them at scrape time)."""

from __future__ import annotations

import time

from prometheus_client import CollectorRegistry, Counter, Histogram
from prometheus_client.core import GaugeMetricFamily
from rq import Queue
from rq.registry import FailedJobRegistry, FinishedJobRegistry, StartedJobRegistry

from .jobs import QUEUES


class _QueueCollector:
    def __init__(self, app):
        self.app = app

    def collect(self):
        gauge = GaugeMetricFamily("rodpump_jobs", "jobs per queue and state", labels=["queue", "state"])
        redis = getattr(self.app.state, "redis", None)
        if redis is not None:
            try:
                for name in QUEUES:
                    q = Queue(name, connection=redis)
                    gauge.add_metric([name, "queued"], q.count)
                    gauge.add_metric([name, "started"], StartedJobRegistry(name, connection=redis).count)
                    gauge.add_metric([name, "finished"], FinishedJobRegistry(name, connection=redis).count)
                    gauge.add_metric([name, "failed"], FailedJobRegistry(name, connection=redis).count)
            except Exception:  # Redis down: scrape still answers with the request metrics
                pass
        yield gauge


class Metrics:
    def __init__(self, app):
        self.registry = CollectorRegistry()
        self.requests = Counter(
            "rodpump_http_requests", "HTTP requests", ["route", "method", "status"], registry=self.registry
        )
        self.latency = Histogram(
            "rodpump_http_request_duration_seconds", "HTTP request latency", ["route", "method"],
            buckets=(0.001, 0.002, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10),
            registry=self.registry,
        )
        self.jobs_enqueued = Counter("rodpump_jobs_enqueued", "jobs enqueued", ["queue"], registry=self.registry)
        self.registry.register(_QueueCollector(app))


class MetricsMiddleware:
    """Pure ASGI middleware (no per-request task switch) timing each request by route template."""

    def __init__(self, app, metrics: Metrics):
        self.app = app
        self.metrics = metrics

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        start = time.perf_counter()
        status = {"code": 500}

        async def send_wrapper(message):
            if message["type"] == "http.response.start":
                status["code"] = message["status"]
            await send(message)

        try:
            await self.app(scope, receive, send_wrapper)
        finally:
            route = scope.get("route")
            path = getattr(route, "path", "unmatched")
            self.metrics.requests.labels(path, scope["method"], str(status["code"])).inc()
            self.metrics.latency.labels(path, scope["method"]).observe(time.perf_counter() - start)
