from __future__ import annotations

from fastapi import APIRouter, Request, Response
from prometheus_client import CONTENT_TYPE_LATEST, generate_latest

from .health import OPEN

router = APIRouter(tags=["metrics"])


@router.get("/metrics", openapi_extra=OPEN)
def metrics(request: Request) -> Response:
    """Prometheus text format: requests and latencies per route, jobs per queue and state."""
    return Response(generate_latest(request.app.state.metrics.registry), media_type=CONTENT_TYPE_LATEST)
